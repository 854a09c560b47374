"""Inflation prior and bounded edges: domes over silhouettes a die can strike."""

import functools
import inspect

import numpy as np
import pytest

from basrelief.core.errors import ConfigError
from basrelief.prior.inflate import inflate, poisson_inflation
from basrelief.shape.edge import _distance_inside, bounded_edge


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


@pytest.fixture(scope="module")
def astronaut_relief():
    """The astronaut's fused bust relief before its strikeable edge (a cap of slope 10 is no cap), 351x421, made as
    it was before the prior was refined by the photo's shading (and with its finest band at 3 px). The refined face
    is deeper, so at the same 50:1 the rim of the bust lies lower and the default bound caps it only within 3 px
    of the silhouette: no crease to see. Even this relief's crease is thin (a few pixels): a weak test."""
    from dataclasses import replace

    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.prior import relief as prior_relief
    from basrelief.relief.pipeline import make_relief
    from basrelief.shape import edge
    from basrelief.variants import SHAPE_METHODS
    from conftest import ASTRONAUT

    fused = SHAPE_METHODS["fused"]
    with pytest.MonkeyPatch.context() as mp:  # the stages' keywords as they were then
        mp.setitem(SHAPE_METHODS, "fused", replace(fused, prior_params={**fused.prior_params, "shading": False}))
        mp.setattr(prior_relief, "fuse", functools.partial(prior_relief.fuse, fine_sigma=0.0043))
        mp.setattr(edge, "bounded_edge", functools.partial(edge.bounded_edge, max_slope=10.0, roll=0.0))
        r = make_relief(read_image(ASTRONAUT, colour=True), PipelineConfig(size=(351, 421)))
    return r.heights, r.mask


def test_a_relief_rolls_over_into_its_ramp_within_the_bound(astronaut_relief):
    """``roll`` (the pipeline's default): the cut blurred before it is taken rounds the crease where the relief
    meets its ramp, and on a real relief (the astronaut's bust, fused, at 351x421) keeps the slope bound where the
    relief meets the field, the ramp's foot above the field, and the relief's interior."""
    import cv2

    fused, mask = astronaut_relief
    slope = inspect.signature(bounded_edge).parameters["max_slope"].default  # the pipeline's
    hard = bounded_edge(fused, mask, slope, smooth=0.0, roll=0.0)
    rolled = bounded_edge(fused, mask, slope, smooth=0.0, roll=12.0)
    assert np.all(rolled[~mask] == 0) and np.all(rolled <= hard + 1e-4)  # only ever lowered
    assert _edge_slope(rolled, mask) <= slope * 1.06  # as the dome's: central differences overshoot a little
    rim = mask & (_distance_inside(mask) < 4)
    assert np.mean(rolled[rim] > 0) > 0.99  # the ramp starts at the silhouette, not a foot inside it
    far = mask & (_distance_inside(mask) > 80)
    assert np.abs(rolled - hard)[far].max() < 0.02 * hard.max()  # the interior keeps its own heights and detail
    # the crease, the ridge where the hard min passes from the cap to the relief, is rounded: it bends less there
    capped = (fused > hard + 1e-4).astype(np.uint8)
    crease = (cv2.dilate(capped, np.ones((3, 3), np.uint8)) > capped) & mask & (_distance_inside(mask) > 4)
    bend = lambda h: float(np.mean(-cv2.Laplacian(h.astype(np.float32), cv2.CV_32F)[crease]))  # noqa: E731
    assert bend(rolled) < 0.6 * bend(hard)  # measured 0.47
