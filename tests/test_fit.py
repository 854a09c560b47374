"""The ICT face model fitted to landmarks (issue 15): on a render of a held-out face with known geometry."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import binary_fill_holes

from basrelief.core import geometry
from basrelief.core.errors import ConfigError
from basrelief.face.align import similarity_from_landmarks, transform_points
from basrelief.face.landmarks import find_landmarks
from support.groundtruth import render_photo
from support.fit_truth import depth_error, face_region, truth_in_frame
from basrelief.prior.fit import fit_face, fitted_maps, fitted_mesh
from basrelief.prior.landmark_response import landmark_response
from basrelief.relight.template import fitted_template_maps, landmark_vertices, template_maps
from basrelief.heads.models import ict_expression_names, ict_face
from basrelief.heads.raster import default_framing, rasterize

FRAME = (701, 841)
EXPRESSION = {"jawOpen": 0.6, "mouthSmile_L": 0.6, "mouthSmile_R": 0.6}
# The mean face placed by the same landmarks: pose only, the points taken at face value.
MEAN_FACE = dict(n_identity=0, n_expression=0, learned_response=False, oval_weight=0.5)


def _case(seed: int, expression: dict, yaw: float):
    size = (512, 512)
    mesh = ict_face(np.random.default_rng(seed).standard_normal(100), expression)
    photo = render_photo(mesh, yaw=yaw, shape=size)
    rot = geometry.head_rotation(yaw)
    scale, centre = default_framing(mesh, rot, size, fill=0.75)
    photo_maps = rasterize(mesh, rot, size, scale=scale, center=centre)
    points = find_landmarks(photo.photo).points
    affine = similarity_from_landmarks(points, FRAME)
    frame_points = transform_points(points, affine).astype(np.float32)
    return frame_points, truth_in_frame(mesh, photo_maps, affine, FRAME)


@pytest.fixture(scope="module")
def case():
    """A held-out identity (seed 5003: the response table was learned on seeds 0-23 and 1000-1007, the
    defaults tuned on 1000-1003) with an open-mouthed smile, rendered at yaw 10; its landmarks and
    true head in the working frame."""
    return _case(5003, EXPRESSION, 10.0)


@pytest.fixture(scope="module")
def neutral_case():
    """Another held-out identity, neutral, at yaw 5."""
    return _case(5004, {}, 5.0)


@pytest.fixture(scope="module")
def fitted(case):
    return fit_face(case[0])


def _errors(points, truth):
    region = face_region(points, FRAME)
    base = depth_error(fitted_maps(fit_face(points, **MEAN_FACE), FRAME), truth, region)
    return depth_error(fitted_maps(fit_face(points), FRAME), truth, region), base


def test_fitted_depth_is_clearly_closer_to_the_truth_than_the_mean_face(case):
    err, base = _errors(*case)
    # Measured: 7.15 px against 11.20 px (ratio 0.64; 0.61 before the learned response).
    assert err < 0.75 * base, (err, base)


def test_a_neutral_face_is_fitted_no_worse_than_the_mean_face(neutral_case):
    # Taking MediaPipe's points at face value, the fit explained their systematic offsets with spurious
    # expressions (jawOpen 0.4-0.7 on neutral faces) and was worse than the mean face; the learned
    # response removes them.
    err, base = _errors(*neutral_case)
    # Measured: 8.69 px against 10.61 px (ratio 0.82). On bench_fit.py's held-out neutral faces at yaw 0 the
    # ratio is 0.95-1.06 (it was 1.27-1.38): "no worse" holds here with a margin, not on every face.
    assert err <= 1.0 * base, (err, base)
    e = fit_face(neutral_case[0]).expression
    names = ict_expression_names()
    assert max(e[names.index("jawOpen")], e[names.index("mouthStretch_L")], e[names.index("mouthStretch_R")]) < 0.2


def test_the_learned_response_is_bundled():
    r = landmark_response()
    assert r is not None, "assets/template/fit_response.npz is missing: run basrelief.prior.landmark_response.regenerate()"
    assert r.bias.shape == (468, 3) and r.yaw_delta.shape == (468, 3) and r.expression_delta.shape == (57, 468, 3)
    # The face oval slides along the silhouette: less reliable than the nose bridge.
    from basrelief.face.landmarks import FACE_OVAL
    assert np.mean(r.reliability[list(FACE_OVAL)]) < r.reliability[168]


def test_the_open_mouth_and_the_smile_come_back(fitted):
    names = ict_expression_names()
    e = fitted.expression
    assert e[names.index("jawOpen")] > 0.3  # measured 0.46 (truth 0.6)
    assert e[names.index("mouthSmile_L")] + e[names.index("mouthSmile_R")] > 0.3  # measured 0.88 (truth 1.2)
    assert np.all((e >= 0) & (e <= 1))


def test_the_fitted_head_lands_on_the_landmarks(case, fitted):
    points, _ = case
    assert fitted.residual < 5.0  # px in the working frame; measured 1.1 (the mean face: 7.6)
    maps = fitted_maps(fitted, FRAME)
    cols, rows, _ = maps.project(fitted_mesh(fitted).vertices[landmark_vertices("ict")])
    # The render's axes agree with the fit's: y up in the mesh is a row going up in the image.
    assert np.max(np.hypot(cols - fitted.landmarks[:, 0], rows - fitted.landmarks[:, 1])) < 1e-3
    assert np.mean(np.hypot(cols - points[:, 0], rows - points[:, 1])) < 5.0
    # The nose tip (landmark 1) is visible and is nearer the viewer than the eye corners.
    nose, eye = np.rint(points[1, :2]).astype(int), np.rint(points[33, :2]).astype(int)
    assert maps.mask[nose[1], nose[0]] and maps.depth[nose[1], nose[0]] > maps.depth[eye[1], eye[0]] + 5


def test_the_fit_is_deterministic(case, fitted):
    again = fit_face(case[0])
    for name in ("identity", "expression", "rotation", "translation", "landmarks"):
        assert np.array_equal(getattr(again, name), getattr(fitted, name)), name
    assert again.scale == fitted.scale


def test_bad_points_are_refused(case):
    points = case[0].copy()
    points[7, 1] = np.nan
    with pytest.raises(ConfigError, match="NaN"):
        fit_face(points)
    with pytest.raises(ConfigError, match="468"):
        fit_face(case[0][:100])
    with pytest.raises(ConfigError, match="468"):
        fit_face(np.zeros((468, 4)))
    with pytest.raises(ConfigError, match="degenerate"):
        fit_face(np.zeros((468, 3)))


@pytest.mark.parametrize("bad", [dict(z_weight=2.0), dict(n_identity=101), dict(landmark_sigma=0.0),
                                 dict(expression_l1=-1.0), dict(iterations=0), dict(n_expression=1.5)])
def test_bad_parameters_are_refused(case, bad):
    with pytest.raises(ConfigError):
        fit_face(case[0], **bad)


def test_the_fitted_template_follows_the_person(case, fitted):
    points, truth = case
    maps, landmarks = fitted_template_maps(fitted, FRAME)
    mean_maps, _ = template_maps(FRAME)
    # Its landmarks are the fitted head's, where the photo's are: the mean template's need a warp to get there.
    assert np.array_equal(landmarks, np.column_stack(maps.project(fitted_mesh(fitted).vertices[landmark_vertices("ict")])).astype(np.float32))
    assert np.mean(np.hypot(*(landmarks[:, :2] - points[:, :2]).T)) < 6.0
    # The open mouth is a hole in the model: filled, so the teeth get a surface.
    region = face_region(points, FRAME)
    assert maps.mask[region].mean() > 0.99
    raw = fitted_maps(fitted, FRAME).mask
    hole = binary_fill_holes(raw) & ~raw
    assert hole.sum() > 200 and maps.mask[hole].all()  # measured: 2588 px of open mouth, all covered
    for a in (maps.albedo[hole], maps.normals[hole][:, 2]):  # and filled with values a face could have
        assert a.min() >= 0.0 and a.max() <= 1.0
    # It wears the mean template's skin: the same colours over the face.
    skin = maps.albedo[region & mean_maps.mask]
    assert np.std(skin[:, 0]) > 0.02 and abs(np.median(skin[:, 0]) - np.median(mean_maps.albedo[mean_maps.mask][:, 0])) < 0.1
    assert np.all(np.isfinite(maps.depth)) and np.allclose(np.linalg.norm(maps.normals[maps.mask], axis=-1), 1, atol=1e-3)
