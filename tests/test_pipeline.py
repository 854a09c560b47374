"""The whole method end to end: the bundled photos, a rendered head with ground truth,
determinism, the landmarks' convexity, and `basrelief make`'s files."""

import json

import numpy as np
import pytest

from basrelief import cli
from basrelief.config import PipelineConfig
from basrelief.core.errors import FaceNotFoundError
from basrelief.face.align import transform_points
from support.groundtruth import compare, convexity, render_photo, truth_in_frame
from basrelief.core.imageio import read_height, read_image
from basrelief.relief.pipeline import make_relief
from basrelief.heads.models import ict_face
from conftest import PHOTOS

SMALL = dict(size=(351, 421))  # half the paper's frame: the same method, 4x fewer pixels
SMALL_FACE = dict(size=(351, 421), region="face")  # the paper's region: the face fills the frame


@pytest.fixture(scope="module")
def astronaut():
    return read_image(PHOTOS / "astronaut.png", colour=True)


@pytest.fixture(scope="module")
def astronaut_relief(astronaut):
    return make_relief(astronaut)


@pytest.mark.slow
def test_astronaut_relief_at_the_papers_size_and_ratio(astronaut_relief):
    r = astronaut_relief
    assert r.heights.shape == (841, 701)
    assert r.heights.dtype == np.float32 and np.all(np.isfinite(r.heights))
    assert r.depth == pytest.approx(701 / 50, rel=0.05)
    assert np.all(r.heights[~r.mask] == 0)
    assert set(r.timings) == {"face", "subject", "align", "npr", "relight", "mapping", "shape"}
    for name in ("input", "npr", "relit", "relief_images"):
        assert np.all(np.isfinite(r.images[name]))
    assert r.images["relit"].shape == (2, 841, 701)


@pytest.mark.slow
def test_astronaut_relief_is_convex_where_a_face_is(astronaut_relief):
    r = astronaut_relief
    checks = convexity(r.heights, transform_points(r.landmarks, r.affine))
    assert all(checks.values()), checks


@pytest.mark.slow
def test_the_affine_maps_photo_landmarks_into_the_relief(astronaut_relief):
    r = astronaut_relief
    nose = transform_points(r.landmarks[[1]], r.affine)[0]
    assert 0 <= nose[0] < 701 and 0 <= nose[1] < 841
    assert r.mask[int(nose[1]), int(nose[0])]


def test_the_relief_carries_the_portraits_parts_and_the_sheet_shows_them(astronaut_relief, monkeypatch):
    from basrelief.face.parts import FACE, HAIR
    from basrelief.outputs import relief_sheet

    parts = astronaut_relief.parts
    assert parts.labels.shape == astronaut_relief.heights.shape
    assert np.mean(parts.labels[astronaut_relief.mask] > 0) > 0.95  # what the relief holds is the subject's
    assert {FACE, HAIR} <= set(np.unique(parts.labels).tolist())
    shown = []
    monkeypatch.setattr("basrelief.render.sheet.contact_sheet", lambda panels, **kw: shown.extend(panels))
    relief_sheet(astronaut_relief)
    (picture,) = [img for name, img in shown if name == "parts"]
    assert picture.shape == (*parts.labels.shape, 3)


@pytest.mark.slow
def test_deterministic(astronaut):
    cfg = PipelineConfig(**SMALL)
    a = make_relief(astronaut, cfg).heights
    b = make_relief(astronaut, cfg).heights
    assert np.array_equal(a, b)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["fused", "sfs", "ps"])
def test_rendered_head_against_its_true_relief(method):
    """An ICT identity the mapping never saw (seed 5001), turned and lit outside the training poses; the
    paper's face region, whose truth is the head's own relief (the bust is measured in test_portrait)."""
    mesh = ict_face(np.random.default_rng(5001).standard_normal(100))
    truth = render_photo(mesh, yaw=7.0, pitch=-4.0, light=(0.25, 0.35, 1.0))
    cfg = PipelineConfig(method=method, **SMALL_FACE)
    r = make_relief(truth.photo, cfg)
    true_relief, true_mask = truth_in_frame(truth, r.affine, SMALL_FACE["size"])
    scores = compare(r.heights, true_relief, r.mask & true_mask)
    # Measured at 351x421 (ICT template, final weights): fused 0.90 deg, r = 0.87; sfs 1.19 deg, r = 0.80;
    # ps 1.30 deg, r = 0.81; every convexity check right for all three.
    # Without the learned mapping (the relit images straight to SFS) r was 0.15-0.2: a tilted face.
    assert scores["median_normal_error_deg"] < 2.0, scores
    assert scores["height_correlation"] > 0.7, scores
    checks = convexity(r.heights, transform_points(r.landmarks, r.affine))
    assert all(checks.values()), checks


@pytest.mark.slow
def test_no_face_makes_the_subject_unless_a_face_is_required():
    noise = np.random.default_rng(0).random((300, 300)).astype(np.float32)
    with pytest.raises(FaceNotFoundError, match="no face"):
        make_relief(noise, PipelineConfig(**SMALL, require_face=True))
    r = make_relief(noise, PipelineConfig(**SMALL))
    assert r.warnings and "no face" in r.warnings[0] and "main subject" in r.warnings[0]
    assert r.landmarks.shape == (0, 3) and r.mask.any() and r.depth == pytest.approx(351 / 50, rel=1e-4)
    with pytest.raises(FaceNotFoundError, match="nothing to sculpt"):
        make_relief(np.full((300, 300), 0.4, np.float32), PipelineConfig(**SMALL))


def test_make_writes_every_promised_file(tmp_path, capsys):
    out = tmp_path / "relief"
    code = cli.main(["make", str(PHOTOS / "astronaut.png"), "-o", str(out), "--frame-size", "351x421", "--quiet"])
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert {"height.tiff", "height.png", "relief.stl", "render.png", "sheet.png", "report.json"} <= names
    report = json.loads((out / "report.json").read_text())
    assert report["method"] == "fused" and len(report["landmarks_photo_px"]) == 468
    parts = report["parts"]  # the portrait's parts found, in height-map pixels (issue 26)
    assert {"background", "face", "hair", "clothes"} <= set(parts) and not {"glasses", "beard"} & set(parts)
    assert sum(v["pixels"] for v in parts.values()) == 351 * 421
    assert abs(sum(v["share"] for k, v in parts.items() if k != "background") - 1.0) < 1e-3
    assert np.array(report["affine_photo_to_height"]).shape == (2, 3)
    h = read_height(out / "height.tiff")
    assert h.shape == (421, 351)
    assert np.max(np.abs(read_height(out / "height.png") - h)) <= report["height_png_scale"]["per_level"]
    assert capsys.readouterr().err == ""


@pytest.mark.slow
def test_make_on_a_photo_without_a_face_makes_its_subject_or_refuses_when_asked(tmp_path, capsys):
    out = tmp_path / "cat"
    code = cli.main(["make", str(PHOTOS / "chelsea.png"), "-o", str(out), "--frame-size", "351x421", "--require-face"])
    assert code == 4
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no face" in err[0]
    assert not out.exists() and list(tmp_path.iterdir()) == []
    code = cli.main(["make", str(PHOTOS / "chelsea.png"), "-o", str(out), "--frame-size", "351x421", "--no-mesh"])
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["landmarks_photo_px"] == [] and "main subject" in report["warnings"][0]
    assert "parts" not in report  # no face, no portrait's parts
    assert "main subject" in capsys.readouterr().err  # the warning is on stderr too
