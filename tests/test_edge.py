"""The bounded edge's bookkeeping: its work in the mask's box, its distances kept for the next edge."""

import cv2
import numpy as np

from basrelief.core.numerics import HALF_GRID_SIGMA, masked_gaussian
from basrelief.shape import edge


def _blob(h, w, cy, cx, r, seed=0):
    rr, cc = np.mgrid[0:h, 0:w]
    m = (rr - cy) ** 2 + (cc - cx) ** 2 < r * r
    m &= np.random.default_rng(seed).random(m.shape) > 0.03  # a ragged, holed silhouette
    return m


def _relief(m):
    rr, cc = np.mgrid[0:m.shape[0], 0:m.shape[1]]
    return np.where(m, 20.0 + 5.0 * np.sin(rr / 7.0) * np.cos(cc / 5.0), 0.0).astype(np.float32)


def _on_the_whole_frame(h, m, max_slope=0.45, smooth=1.5, roll=12.0):
    """bounded_edge's steps (its docstring) on the whole frame: what its work in the mask's box must give."""
    cap = np.float32(max_slope) * edge.smooth_distance_inside(m, 4 * smooth)
    h = np.where(m, np.maximum(h, 0.0), 0.0).astype(np.float32)
    out = np.minimum(h, cap)
    if roll > 0:
        out = np.minimum(h - cv2.GaussianBlur(h - out, (0, 0), roll, borderType=cv2.BORDER_CONSTANT), cap)
    if smooth > 0:
        out = np.minimum(masked_gaussian(out, m, smooth), cap)
    return np.where(m, np.maximum(out, 0.0), 0.0)


def test_the_edge_worked_in_the_masks_box_is_the_edge_worked_on_the_whole_frame():
    for m in (_blob(260, 240, 130, 110, 60), _blob(200, 180, 150, 40, 70, seed=4)):  # inside; off two sides
        h = _relief(m)
        for kw in ({}, {"smooth": 2.0, "roll": 0.0}, {"smooth": 0.0, "roll": 6.0}, {"smooth": 0.0, "roll": 0.0},
                   {"roll": 2.0}):
            # To a blur's last bits, which may change with the width of its rows; a wide roll's blur is made on the
            # half grid, whose pixels fall where the box starts: to 2e-3 there (measured 8e-4), of heights up to 25.
            exact = kw.get("roll", 12.0) < HALF_GRID_SIGMA
            assert np.abs(edge.bounded_edge(h, m, **kw) - _on_the_whole_frame(h, m, **kw)).max() < (
                1e-5 if exact else 2e-3)


def test_the_distances_kept_are_the_last_masks_and_cannot_be_written():
    a, b = _blob(120, 100, 60, 50, 40, seed=1), _blob(120, 100, 50, 45, 30, seed=2)
    fresh = {k: (edge._distance_inside(m), edge._distance_inside(~m)) for k, m in (("a", a), ("b", b))}
    for k, m in (("a", a), ("b", b), ("b", b), ("a", a)):
        d, outside = edge._distances(m)
        # OpenCV's precise transform itself varies in the last bits from one call to the next (measured 1e-6)
        assert np.abs(d - fresh[k][0]).max() < 1e-5 and np.abs(outside - fresh[k][1]).max() < 1e-5
        assert not d.flags.writeable and not outside.flags.writeable
    assert np.abs(edge.smooth_distance_inside(a, 0) - fresh["a"][0]).max() < 1e-5


def test_an_edge_given_its_ramp_made_before_is_the_edge_made_at_once_and_a_foreign_ramp_is_refused():
    import pytest

    from basrelief.core.errors import ConfigError

    m, other = _blob(260, 240, 130, 110, 60), _blob(260, 240, 120, 100, 50, seed=3)
    h = _relief(m)
    for kw in ({}, {"smooth": 2.0}, {"smooth": 0.0}):
        ramp = edge.edge_ramp(m, **kw)
        # to the last bits OpenCV's precise distance transform varies by between calls (smooth 0 makes it afresh)
        assert np.abs(edge.bounded_edge(h, m, ramp=ramp, **kw) - edge.bounded_edge(h, m, **kw)).max() < 1e-5
    for wrong in (edge.edge_ramp(other), edge.edge_ramp(m, 0.3), edge.edge_ramp(m, smooth=2.0)):
        with pytest.raises(ConfigError, match="ramp of another"):
            edge.bounded_edge(h, m, ramp=wrong)
