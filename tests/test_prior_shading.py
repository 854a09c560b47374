"""The fitted head's depth refined by the photo's own shading (issue 15): the light and the target on exact
Lambertian images, and on a render of a held-out ICT face, a prior measurably closer to the true face."""

from __future__ import annotations

import inspect
from dataclasses import replace

import cv2
import numpy as np
import pytest

from basrelief.core import geometry
from basrelief.config import PipelineConfig
from basrelief.core.errors import ConfigError
from basrelief.face.align import transform_points
from basrelief.face.mask import face_mask, painted_regions
from basrelief.face.landmarks import LEFT_BROW, LIPS, NOSE_TIP, RIGHT_BROW
from basrelief.relief.pipeline import make_relief
from basrelief.prior.shading import cast_shadow, estimate_light, shading_refined_depth, shading_target
from basrelief.relight.bootstrap import smooth_random_albedo
from basrelief.heads.models import ict_face
from basrelief.variants import SHAPE_METHODS
from support.groundtruth import (curvature_agreement, detail_correlation, heights_in_frame,
                                            mask_in_frame, render_photo)

FRAME = (701, 841)
# The refinement's parameters as the pipeline runs it (its defaults), which its helpers are given.
REFINEMENT = {name: p.default for name, p in inspect.signature(shading_refined_depth).parameters.items()
              if p.kind is p.KEYWORD_ONLY}


def _dome(h=200, w=180, r=85.0):
    """A sphere cap's depth (true scale: slopes up to grazing) with ridges 4 px apart on it."""
    rr, cc = np.mgrid[0:h, 0:w].astype(np.float64)
    d2 = (rr - h / 2) ** 2 + (cc - w / 2) ** 2
    mask = d2 < (0.92 * r) ** 2
    z = np.sqrt(np.maximum(r * r - d2, 0.0)) + 0.6 * np.sin(2 * np.pi * cc / 9.0) * np.sin(2 * np.pi * rr / 11.0)
    return np.where(mask, z, 0.0).astype(np.float32), mask


def test_the_light_gain_and_ambient_of_a_lambertian_image_come_back():
    z, mask = _dome()
    normals = geometry.height_to_normals(z)
    light = geometry.unit((0.3, 0.2, 1.0))
    photo = 0.6 * np.clip(normals @ light.astype(np.float32), 0, 1) + 0.25
    inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    got, gain, offset = estimate_light(photo, normals, inner, REFINEMENT["lit"])
    assert np.degrees(np.arccos(np.clip(got @ light, -1, 1))) < 1.0
    assert gain == pytest.approx(0.6, abs=0.02) and offset == pytest.approx(0.25, abs=0.02)


def test_no_light_in_front_of_the_face_is_no_estimate():
    z, mask = _dome()
    normals = geometry.height_to_normals(z)
    lit = REFINEMENT["lit"]
    assert estimate_light(np.zeros(z.shape, np.float32), normals, mask, lit) is None  # black: nothing lit
    assert estimate_light(1.0 - normals[..., 2], normals, mask, lit) is None  # brightest where the face turns away


def test_the_target_is_the_shading_under_a_slowly_changing_albedo():
    z, mask = _dome()
    normals = geometry.height_to_normals(z)
    light = geometry.unit((0.0, 0.3, 1.0))
    shading = np.clip(normals @ light.astype(np.float32), 0, 1)
    rr, cc = np.mgrid[0:z.shape[0], 0:z.shape[1]]
    albedo = 0.7 + 0.07 * np.sin(2 * np.pi * cc / 150.0) * np.cos(2 * np.pi * rr / 170.0)  # slow, 10 %, like skin tone
    photo = (albedo * (shading + 0.3)).astype(np.float32)  # the ambient light is lit by the albedo too
    inner = cv2.erode(mask.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    target = shading_target(photo, shading, inner.astype(np.float32), 8.0, 0.7, 0.21, REFINEMENT["gain_ridge"])
    err = np.abs(target - shading)[inner].mean()
    assert err < 0.01  # measured 0.005
    assert np.abs(photo - shading)[inner].mean() > 4 * err  # the photo as it is: 0.045


def test_bad_shapes_are_refused_and_no_light_leaves_the_depth_as_it_is():
    z, mask = _dome()
    with pytest.raises(ConfigError, match="differ in shape"):
        shading_refined_depth(z, mask, np.zeros((10, 10), np.float32), mask)
    out = shading_refined_depth(z, mask, np.zeros(z.shape, np.float32), mask)
    assert np.array_equal(out, np.where(mask, z, 0.0))


@pytest.fixture(scope="module")
def held_out_face():
    """A held-out ICT identity (seed 5006: in no training, fitting or tuning set), neutral, under the frontal
    light of issue 15's protocol, with a smooth random skin tone; made by the default pipeline with and without
    the shading step, and its true depth and inner face in the frame."""
    mesh = ict_face(np.random.default_rng(5006).standard_normal(100))
    truth = render_photo(mesh, light=geometry.yale_light(0, 0), shape=(FRAME[1], FRAME[0]))
    tone = smooth_random_albedo(truth.mask.shape, np.random.default_rng(5006 + 7919), mean=1.0, spread=0.12)
    photo = np.clip(truth.photo * np.where(truth.mask, tone, 1.0)[..., None], 0, 1).astype(np.float32)
    base = PipelineConfig(size=FRAME, region="bust")
    runs = {}
    for on in (True, False):  # the fused method's preset, with and without the shading step
        with pytest.MonkeyPatch.context() as mp:
            fused = SHAPE_METHODS["fused"]
            mp.setitem(SHAPE_METHODS, "fused", replace(fused, prior_params={**fused.prior_params, "shading": on}))
            runs[on] = make_relief(photo, base)
    run = runs[True]
    t_mask = mask_in_frame(truth.mask, run.affine, FRAME)
    t_depth = heights_in_frame(truth.depth, run.affine, FRAME)
    inner = cv2.erode(t_mask.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    region = face_mask(transform_points(run.landmarks, run.affine), FRAME) & inner & run.mask
    return runs, t_depth, t_mask, region


@pytest.mark.slow
def test_the_photo_s_shading_brings_the_prior_closer_to_this_face(held_out_face):
    runs, t_depth, t_mask, region = held_out_face
    scores = {}
    for on, run in runs.items():
        prior = np.where(run.mask, run.images["prior"], 0.0)
        scores[on] = (detail_correlation(prior, run.mask, t_depth, t_mask, region),
                      curvature_agreement(prior, run.mask, t_depth, t_mask, region))
    # Measured (seed 5006): the prior's detail r 0.636 -> 0.706, convexity 89.6% -> 95.2%; the fused relief's detail
    # 0.643 -> 0.700.
    assert scores[True][0] > scores[False][0] + 0.05
    assert scores[True][1] > scores[False][1]
    detail = {on: detail_correlation(run.heights, run.mask, t_depth, t_mask, region) for on, run in runs.items()}
    assert detail[True] > detail[False] + 0.03  # and so the fused relief


@pytest.mark.slow
def test_the_painted_regions_hold_the_lips_and_brows_and_not_the_nose(held_out_face):
    run = held_out_face[0][True]
    points = transform_points(run.landmarks, run.affine)
    m = painted_regions(points, FRAME)
    for group in (LIPS, LEFT_BROW, RIGHT_BROW):
        cols, rows = np.round(points[list(group), 0]).astype(int), np.round(points[list(group), 1]).astype(int)
        assert m[rows, cols].mean() > 0.8
    nose = np.round(points[NOSE_TIP, :2]).astype(int)
    assert not m[nose[1], nose[0]]
    assert m.sum() < 0.15 * face_mask(points, FRAME).sum()  # features, not the face
    assert painted_regions(points, FRAME, brows=False).sum() < m.sum()


def test_a_cast_shadow_is_found_and_lit_skin_is_not():
    z, mask = _dome()
    normals = geometry.height_to_normals(z)
    light = geometry.unit((0.2, 0.3, 1.0))
    shading = np.clip(normals @ light.astype(np.float32), 0, 1)
    photo = 0.7 * shading + 0.25
    photo[40:70] = 0.25  # a band the direct light does not reach: a cap's peak above it
    dark = cast_shadow(photo, shading, 0.7, 0.25, REFINEMENT["shadow"], 0)
    lit = mask & (shading > 0.2)
    assert dark[40:70][lit[40:70]].all()
    outside = lit.copy()
    outside[38:72] = False
    assert not dark[outside].any()


def test_the_refinement_changes_the_face_and_leaves_the_rest_as_it_was():
    h, w, r = 600, 560, 260.0  # a frame about as wide as the working one: the gain's window is a share of it
    rr, cc = np.mgrid[0:h, 0:w].astype(np.float64)
    d2 = (rr - h / 2) ** 2 + (cc - w / 2) ** 2
    mask = d2 < (0.92 * r) ** 2
    smooth = np.where(mask, np.sqrt(np.maximum(r * r - d2, 0.0)), 0.0)
    ridges = 0.5 * np.sin(2 * np.pi * cc / 6.0) * np.sin(2 * np.pi * rr / 7.0)  # the detail band's scale
    truth = np.where(mask, smooth + ridges, 0.0)
    light = geometry.unit((0.1, 0.2, 1.0))
    photo = 0.7 * np.clip(geometry.height_to_normals(truth) @ light.astype(np.float32), 0, 1) + 0.2
    face = mask & (d2 < 100.0**2)
    out = shading_refined_depth(smooth.astype(np.float32), mask, photo.astype(np.float32), face)
    far = mask & ((np.abs(rr - h / 2) > 160) | (np.abs(cc - w / 2) > 160))
    assert np.array_equal(out[far], smooth[far].astype(np.float32))  # outside the face's box: untouched
    inner = d2 < 90.0**2

    def fine(a):  # the detail band: what the refinement is for (the solve also bends the dome a little)
        return a - cv2.GaussianBlur(np.asarray(a, np.float32), (0, 0), 4.0)

    # Inside, the photo's ridges come back (measured r 0.79; the dome without them 0).
    assert np.corrcoef(fine(out - smooth)[inner], fine(ridges)[inner])[0, 1] > 0.6
