"""Inflation prior and bounded edges: domes over silhouettes a die can strike."""

import functools
import inspect

import numpy as np
import pytest

from basrelief.core.errors import ConfigError
from basrelief.prior.inflate import inflate, poisson_inflation
from basrelief.shape.edge import _distance_inside, bounded_edge


# The pipeline's edge: bounded_edge's defaults.
SLOPE = inspect.signature(bounded_edge).parameters["max_slope"].default
ROLL = inspect.signature(bounded_edge).parameters["roll"].default


def _disc(h=300, w=300, r=110, cy=150, cx=150):
    rr, cc = np.mgrid[0:h, 0:w]
    return (rr - cy) ** 2 + (cc - cx) ** 2 < r * r


def _edge_slope(heights, mask, band=4.0):
    gy, gx = np.gradient(heights.astype(np.float64))
    near = mask & (_distance_inside(mask) < band)
    return float(np.hypot(gx, gy)[near].max())


def test_poisson_inflation_of_a_disc_is_the_paraboloid():
    m = _disc(81, 81, 30, 40, 40)
    h = poisson_inflation(m)
    rr, cc = np.mgrid[0:81, 0:81]
    exact = (30**2 - (rr - 40) ** 2 - (cc - 40) ** 2) / 4.0  # -Laplacian = 1 on a disc
    assert abs(h[40, 40] - exact[40, 40]) / exact[40, 40] < 0.03  # measured 0.5 %
    assert np.all(h[~m] == 0)


def test_dome_is_zero_outside_positive_inside_and_meets_the_field_with_a_bounded_slope():
    m = _disc()
    h = inflate(m, height=30.0, edge_slope=0.4)
    assert h.dtype == np.float32 and np.all(h[~m] == 0) and np.all(h[m] > 0)
    assert abs(h.max() - 30.0) < 0.5
    assert _edge_slope(h, m) <= 0.4 * 1.05  # central differences on a pixel disc: 2-3 % over
    # rounded like a cushion: half way out a hemisphere keeps 0.87 of its height, a paraboloid 0.75, a cone 0.5
    soft = inflate(m, height=30.0, edge_slope=2.0)  # a ramp steep enough not to reach r = 55
    assert soft[150, 150 + 55] > 0.8 * soft[150, 150]


def test_a_neck_like_strip_is_lower_than_the_head_like_disc():
    m = _disc(400, 300, 100, 130, 150)
    m[200:400, 125:175] = True  # a 50 px wide neck below a 200 px head
    h = inflate(m, height=40.0, edge_slope=0.5)
    assert h[330, 150] < 0.5 * h[130, 150]  # measured ratio ~0.35


def test_bounded_edge_caps_a_cliff_and_keeps_the_interior():
    m = _disc()
    cliff = np.where(m, 25.0, 0.0).astype(np.float32)  # today's relief: a vertical cliff at the silhouette
    out = bounded_edge(cliff, m, 0.3, roll=0.0)
    assert np.all(out[~m] == 0)
    assert _edge_slope(out, m) <= 0.3 * 1.05  # measured 0.307
    assert abs(out[150, 150] - 25.0) < 1e-3  # far from the edge, unchanged


def test_bounded_edge_on_a_real_subject_mask():
    from importlib import resources

    from basrelief.face.segment import subject_mask
    from basrelief.core.imageio import read_image

    rgb = read_image(resources.files("basrelief") / "assets" / "photos" / "astronaut.png", colour=True)
    m = subject_mask(rgb).mask
    h = inflate(m, height=30.0, edge_slope=0.5)
    # central differences overshoot a Lipschitz bound where two ramps meet (a medial ridge): 6 % allowed
    assert _edge_slope(h, m) <= 0.5 * 1.06  # measured 0.525
    assert np.all(h[~m] == 0)


def test_bad_parameters_are_refused():
    with pytest.raises(ConfigError):
        inflate(_disc(), height=-1)
    with pytest.raises(ConfigError):
        bounded_edge(np.zeros((10, 10)), np.ones((10, 10), bool), 0.0)
    assert not inflate(np.zeros((20, 20), bool)).any()


def _relief_before_its_edge(ratio: float):
    """The astronaut's bust relief (fused, 351x421, today's pipeline) before its strikeable edge: a bound of slope 10
    caps nothing, and no roll (the edge's ramp, which the pipeline makes beside, of that slope too)."""
    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.relief.pipeline import make_relief
    from basrelief.shape import edge
    from conftest import ASTRONAUT

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(edge, "bounded_edge", functools.partial(edge.bounded_edge, max_slope=10.0, roll=0.0))
        mp.setattr(edge, "edge_ramp", functools.partial(edge.edge_ramp, max_slope=10.0))
        r = make_relief(read_image(ASTRONAUT, colour=True), PipelineConfig(size=(351, 421), width_to_depth=ratio))
    return r.heights, r.mask


@pytest.fixture(scope="module")
def astronaut_relief():
    """At the paper's 50:1. Its rim meets the default bound within 3 px of the silhouette: no crease inside."""
    return _relief_before_its_edge(50.0)


@pytest.fixture(scope="module")
def deep_relief():
    """At 20:1 (``--ratio 20``), two and a half times as deep: the default bound caps its rim up to 16 px inside
    the silhouette (90th percentile), so the crease where the cap meets the relief lies inside, for the roll to
    round."""
    return _relief_before_its_edge(20.0)


def _crease(unbounded, mask, slope):
    """The ridge where a hard cap passes to the relief, away from the silhouette's own band."""
    import cv2

    capped = (unbounded > bounded_edge(unbounded, mask, slope, smooth=0.0, roll=0.0) + 1e-4).astype(np.uint8)
    return (cv2.dilate(capped, np.ones((3, 3), np.uint8)) > capped) & mask & (_distance_inside(mask) > 4)


def _bend(heights, where) -> float:
    """How sharply the surface folds down at ``where``: the mean negative Laplacian (> 0 on a ridge)."""
    import cv2

    return float(np.mean(-cv2.Laplacian(heights.astype(np.float32), cv2.CV_32F)[where]))


@pytest.mark.slow
def test_the_pipelines_edge_keeps_its_bound_its_foot_and_the_interior_on_a_real_relief(astronaut_relief):
    """``bounded_edge`` as the pipeline calls it (its defaults: the slope bound, the roll, the blur) on the relief it
    calls it on: the roll lowering only, the slope bound where the relief meets the field, the ramp's foot above the field
    (it starts at the silhouette, not a foot inside it), the interior untouched."""
    heights, mask = astronaut_relief
    hard = bounded_edge(heights, mask, SLOPE, roll=0.0)
    edged = bounded_edge(heights, mask, SLOPE, roll=ROLL)
    assert np.all(edged[~mask] == 0) and np.all(edged <= hard + 1e-4)  # the roll only lowers
    assert _edge_slope(heights, mask) > 1.3 * SLOPE  # measured 0.63: there is a cliff to cap
    assert _edge_slope(edged, mask) <= SLOPE * 1.06  # measured 0.412; central differences overshoot
    rim = mask & (_distance_inside(mask) < 4)
    assert np.mean(edged[rim] > 0) > 0.99  # measured 1.0
    far = mask & (_distance_inside(mask) > 80)
    assert np.array_equal(edged[far], hard[far])  # the roll changes nothing there


@pytest.mark.slow
def test_a_roll_rounds_the_crease_where_the_cap_meets_the_relief(deep_relief):
    """``roll`` (the pipeline's): the cut blurred before it is taken rounds the ridge a hard ``min``
    leaves where the cap passes to the relief, lowering only, the foot kept and the interior untouched."""
    heights, mask = deep_relief
    hard = bounded_edge(heights, mask, SLOPE, smooth=0.0, roll=0.0)
    rolled = bounded_edge(heights, mask, SLOPE, smooth=0.0, roll=ROLL)
    crease = _crease(heights, mask, SLOPE)
    assert crease.sum() > 500  # measured 966 px (1331 at stop 41): a crease to round, inside the silhouette
    assert _bend(hard, crease) > 0.05  # measured 0.111: the hard cap leaves a ridge there
    assert _bend(rolled, crease) < 0.4 * _bend(hard, crease)  # measured 0.29 of it at 7743972, 0.32 with the light term
    assert np.all(rolled[~mask] == 0) and np.all(rolled <= hard + 1e-4)  # only ever lowered
    rim = mask & (_distance_inside(mask) < 4)
    assert np.mean(rolled[rim] > 0) > 0.99  # measured 0.994
    far = mask & (_distance_inside(mask) > 80)
    assert np.abs(rolled - hard)[far].max() < 0.02 * hard.max()  # measured 0


@pytest.mark.slow
def test_a_rolled_deep_relief_keeps_the_slope_bound_where_it_meets_the_field(deep_relief):
    """At 20:1 the rolled edge meets the field at 0.473 against the bound's 0.45 (central differences overshoot,
    and the roll's blur adds a little where the crease lies inside). It was 0.57 before this turn, when a strict
    xfail stood here; the bust no longer runs into the frame's bottom at full height (its truncation)."""
    heights, mask = deep_relief
    assert _edge_slope(bounded_edge(heights, mask, SLOPE, roll=0.0), mask) <= SLOPE * 1.06  # 0.461
    rolled = bounded_edge(heights, mask, SLOPE, roll=ROLL)
    assert _edge_slope(rolled, mask) <= SLOPE * 1.1  # 0.473
