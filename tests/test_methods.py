"""Issue 17: the two earlier single-image methods the paper compares with (its Fig. 13), as real methods.

- image-match (Alexa & Matusik 2010, "reliefs as images"): the relief, lit from its design light, must look
  like the photo (Pearson r >= 0.9 in the relief's frame) on photos the method was not tuned on (it was tuned
  on the Lee Perry-Smith render only): a held-out ICT head (seed 1005) and the camera-man test picture.
- rubbing (Li et al. 2012): a synthetic relief's rubbing must come apart into its known form (base) and
  carving (detail), and the restored relief must have the relief's structure.
- both: at every door like every other method (the method table, the option table), and refusing bad
  input with the same one clear line and no output.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from basrelief.core import geometry
from basrelief.config import WIDTH_TO_DEPTH, PipelineConfig
from basrelief.core.errors import ConfigError
from basrelief.relief.pipeline import make_relief
from basrelief.shape import recover
from basrelief.shape.image_match import image_match_relief, radiance
from basrelief.shape.rubbing import rubbing_layers, rubbing_relief
from test_bad_inputs import BAD_PHOTOS, FAST, USAGE, assert_refused, build_corpus, run_main, snapshot

INTERIOR = (slice(2, -2), slice(2, -2))  # np.gradient is one-sided on the border rows and columns


def corr(a, b) -> float:
    return float(np.corrcoef(np.ravel(a), np.ravel(b))[0, 1])


def relit_likeness(relief, light) -> float:
    """Pearson r of the relief's Lambertian render under ``light`` (the renderer's own normals) with the
    aligned photo it was made from, over the relief's frame."""
    shade = geometry.lambert(geometry.height_to_normals(relief.heights), light)
    return corr(shade[INTERIOR], relief.images["input"][INTERIOR])


# ------------------------------------------------------------------------------------ image-match

@pytest.fixture(scope="module")
def ict_relief():
    """A held-out ICT head (seed 1005: neither trained nor validated on, and not tuned on) as a photo."""
    from basrelief.relight.bootstrap import smooth_random_albedo
    from basrelief.heads.models import ict_face
    from support.groundtruth import render_photo

    t = render_photo(ict_face(np.random.default_rng(1005).standard_normal(100)), light=geometry.yale_light(10, 10),
                     shape=(841, 701))
    skin = smooth_random_albedo(t.mask.shape, np.random.default_rng(1005 + 7919), mean=1.0, spread=0.12)
    photo = np.clip(t.photo * np.where(t.mask[..., None], skin[..., None] * [1.0, 0.84, 0.74], 1.0), 0, 1)
    # The face region, the paper's framing for its experiments (bench/experiments.py too). In the bust framing the
    # render's cut-off neck is stretched down the frame as a band constant along y, which a light from above can
    # only show by ramps whose sides darken the relief (measured r = 0.87 there; see bench/bench_methods.py).
    return make_relief(photo.astype(np.float32), PipelineConfig(method="image-match", region="face"))


@pytest.mark.slow
def test_image_match_of_a_held_out_head_looks_like_the_photo_under_its_design_light(ict_relief):
    r = ict_relief
    assert r.config.design_lights == ((0.0, 0.5, 1.0),)
    np.testing.assert_allclose(r.lights, [geometry.unit((0, 0.5, 1))])
    assert r.mask.all()  # the whole frame, as the paper's Fig. 13 shows [5]
    assert r.depth == pytest.approx(r.heights.shape[1] / 50.0, rel=1e-4)  # within the width:depth bound
    assert relit_likeness(r, (0, 0.5, 1)) >= 0.9


@pytest.mark.slow
def test_image_match_looks_right_under_its_design_light_only(ict_relief):
    """The paper's objection to [5]: under another light the relief no longer shows the photo."""
    design = relit_likeness(ict_relief, (0, 0.5, 1))
    side = relit_likeness(ict_relief, (1, 0, 1))
    assert side < design - 0.3, (design, side)


def test_image_match_of_the_camera_man_looks_like_the_photo():
    import skimage.data

    photo = skimage.data.camera().astype(np.float32) / 255
    r = make_relief(photo, PipelineConfig(method="image-match", size=(351, 421)))
    assert relit_likeness(r, (0, 0.5, 1)) >= 0.9


def test_an_oblique_design_light_is_matched_too():
    """A light from above left has slopes along x and y to work with; the default solve must find them
    (the preconditioner is exact only for lights in a vertical or horizontal plane)."""
    import cv2
    import skimage.data

    photo = cv2.resize(skimage.data.camera(), (281, 337), interpolation=cv2.INTER_AREA) / 255.0
    light = geometry.unit((-1, 1, 1))
    h = image_match_relief([photo], [light]).astype(np.float64)
    assert corr(geometry.lambert(geometry.height_to_normals(h), light)[INTERIOR], photo[INTERIOR]) >= 0.9


def test_image_match_needs_no_face():
    from basrelief.core.imageio import read_image
    from conftest import CHELSEA

    r = make_relief(read_image(CHELSEA, colour=True), PipelineConfig(method="image-match", size=(351, 421)))
    assert any("no face" in w for w in r.warnings) and len(r.landmarks) == 0
    assert r.mask.all() and r.depth == pytest.approx(351 / 50.0, rel=1e-4)
    assert relit_likeness(r, (0, 0.5, 1)) >= 0.9


def test_two_design_lights_each_show_their_own_picture():
    """Alexa & Matusik's multi-light design: one relief, a picture per light. The pictures here are a real
    surface's shading under the two lights, so one relief can show both (one picture under two lights from
    opposite sides cannot be: the slopes across would have to vanish)."""
    yy, xx = np.mgrid[0:120, 0:100] / 100.0
    surface = 3 * np.sin(9 * xx) * np.cos(7 * yy) + 2 * np.exp(-((xx - 0.3) ** 2 + (yy - 0.6) ** 2) / 0.02)
    lights = [geometry.unit((-1, 1, 1)), geometry.unit((1, 1, 1))]
    pictures = [geometry.lambert(geometry.height_to_normals(surface), l) for l in lights]
    h = image_match_relief(pictures, lights, max_iter=30, width_to_depth=10).astype(np.float64)
    mine = [corr(radiance(h, l)[INTERIOR], p[INTERIOR]) for l, p in zip(lights, pictures)]
    crossed = [corr(radiance(h, l)[INTERIOR], p[INTERIOR]) for l, p in zip(lights, pictures[::-1])]
    assert min(mine) >= 0.9 and max(crossed) < min(mine) - 0.2, (mine, crossed)
    assert h.max() == pytest.approx(100 / 10, rel=1e-4)


def test_image_match_refuses_what_it_cannot_design():
    img = np.full((20, 20), 0.5)
    with pytest.raises(ConfigError, match="in front"):
        image_match_relief([img], [(0, 0, -1)])
    with pytest.raises(ConfigError, match="its light"):
        image_match_relief([img, img], [(0, 0, 1), (0, 1, 1), (1, 0, 1)])
    with pytest.raises(ConfigError, match="NaN"):
        image_match_relief([np.full((20, 20), np.nan)], [(0, 0, 1)])
    with pytest.raises(ConfigError, match="z > 0"):
        PipelineConfig(design_lights=((0.0, 1.0, 0.0),))
    with pytest.raises(ConfigError, match="iterations"):
        image_match_relief([img], [(0, 0, 1)], iterations=0)


# ------------------------------------------------------------------------------------ rubbing

def synthetic_relief(shape=(200, 240)):
    """A known relief: a form (a low dome with a raised square plateau: a sharp step) and a carving on it
    (fine ripples). Returns (form, carving)."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    dome = 1.0 - ((xx - w / 2) / w) ** 2 - ((yy - h / 2) / h) ** 2
    plateau = 0.8 * ((np.abs(xx - 0.35 * w) < 0.15 * w) & (np.abs(yy - 0.5 * h) < 0.2 * h))
    carving = 0.06 * np.sin(2 * np.pi * xx / 9.0) * np.sin(2 * np.pi * yy / 11.0)
    return dome + plateau, carving


def test_a_rubbing_comes_apart_into_its_form_and_its_carving():
    form, carving = synthetic_relief()
    height = form + carving
    rubbing = (height - height.min()) / np.ptp(height)  # ink follows height: a rubbing of the stone
    cfg = {"base_sigma": 0.03, "base_range": 0.1}
    layers = rubbing_layers(rubbing, None, **cfg)
    assert corr(layers.base, form) > 0.99  # the form, its step kept by the edge-preserving filter
    assert abs(corr(layers.base, carving)) < 0.1
    assert corr(layers.detail, carving) > 0.8  # the carving, not the form
    assert abs(corr(layers.detail, form)) < 0.2
    # the step stays a step in the base: the plateau's edge is not smeared across the smoothing scale
    row = layers.base[100]
    edge = int(round(0.20 * 240))
    assert row[edge + 4] - row[edge - 4] > 0.5 * (row[edge + 15] - row[edge - 15])
    # with the detail at the carving's true share of the depth, the restored relief is the relief
    share = np.ptp(carving) / np.ptp(form)
    relief = rubbing_relief(rubbing, None, **cfg, detail_weight=share, width_to_depth=10)
    assert corr(relief, height) > 0.95
    assert relief.max() == pytest.approx(24.0, rel=1e-4) and relief.min() == 0.0


def test_a_rubbings_ink_is_on_the_raised_stone():
    form, carving = synthetic_relief((120, 140))
    rubbing = (form + carving - (form + carving).min()) / np.ptp(form + carving)
    bright = rubbing_relief(rubbing, None, raised="bright")
    dark = rubbing_relief(1.0 - rubbing, None, raised="dark")
    np.testing.assert_allclose(bright, dark, atol=1e-4)


def test_rubbing_refuses_a_bad_image_and_takes_one():
    with pytest.raises(ConfigError, match="NaN"):
        rubbing_relief(np.full((10, 10), np.inf))
    with pytest.raises(ConfigError, match="one image"):
        recover([np.zeros((8, 8))] * 2, [], None, "rubbing", width_to_depth=WIDTH_TO_DEPTH)
    with pytest.raises(ConfigError, match="raised"):
        rubbing_relief(np.zeros((8, 8)), raised="up")


# ------------------------------------------------------------------------------------ the doors

def test_both_methods_are_in_the_one_table_and_every_door():
    from basrelief.options import BY_NAME, run_config
    from basrelief.variants import SHAPE_METHODS
    from basrelief.web.app import options_table

    for name in ("image-match", "rubbing"):
        assert name in SHAPE_METHODS and name in BY_NAME["method"].choices
        assert not SHAPE_METHODS[name].networks  # no mapping network: the photo as it is
    table = options_table()
    assert {m["name"] for m in table["methods"]} >= {"image-match", "rubbing"}
    assert any(o["name"] == "design_light" for o in table["options"])
    run = run_config({"method": "image-match", "design_light": "0,0.5,1; -1,1,1"})
    assert len(run.pipeline.design_lights) == 2
    for bad, needle in (("0,0,-1", "behind"), ("1,2", "three numbers"), ("sideways", "X,Y,Z")):
        with pytest.raises(ConfigError, match=needle):
            run_config({"design_light": bad})


def test_make_image_match_records_its_design_lights(tmp_path, capsys):
    from conftest import ASTRONAUT

    out = tmp_path / "r"
    rc, err = run_main(["make", ASTRONAUT, "-o", out, "--method", "image-match", "--design-light", "-1,1,1",
                        "--design-light", "1,1,1", *FAST], capsys)
    assert rc == 0, err
    rep = json.loads((out / "report.json").read_text())
    want = [list(geometry.unit(v).round(6)) for v in ((-1, 1, 1), (1, 1, 1))]
    assert rep["method"] == "image-match"
    np.testing.assert_allclose(rep["design_lights"], want, atol=1e-6)
    np.testing.assert_allclose(rep["config"]["pipeline"]["design_lights"], want, atol=1e-6)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    return build_corpus(tmp_path_factory.mktemp("corpus"))


REFUSALS = [c for c in BAD_PHOTOS if c[0] in ("empty file", "text named .jpg", "truncated PNG", "all white",
                                               "decompression bomb 100000x100000")]


@pytest.mark.parametrize("method", ["image-match", "rubbing"])
@pytest.mark.parametrize("name,code,needle", [c[1:] for c in REFUSALS], ids=[c[0] for c in REFUSALS])
def test_both_methods_refuse_bad_photos_like_every_other(corpus, tmp_path, capsys, method, name, code, needle):
    rc, err = run_main(["make", corpus[name], "-o", tmp_path / "relief", "--method", method, *FAST], capsys)
    assert_refused(rc, err, code, needle)
    assert snapshot(tmp_path) == set(), "a failed run left files behind"


def test_a_bad_design_light_is_a_usage_error_before_anything_is_read(corpus, tmp_path, capsys):
    rc, err = run_main(["make", corpus["text.jpg"], "-o", tmp_path / "r", "--method", "image-match",
                        "--design-light", "0,0,-1", *FAST], capsys)
    assert_refused(rc, err, USAGE, "design_light")
    assert snapshot(tmp_path) == set()
