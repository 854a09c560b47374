"""The bust's truncation: it ends in a curve under the shoulders, as on a medal, not in the frame's straight edge."""

import numpy as np
import pytest

from basrelief.config import PipelineConfig
from basrelief.core.imageio import read_image
from basrelief.face.landmarks import CHIN, NOSE_TIP
from basrelief.relief.locate import TRUNCATION_MARGIN, truncation
from basrelief.relief.pipeline import make_relief
from basrelief.variants import REGIONS

from conftest import ASTRONAUT

SIZE = (701, 841)


def _points(chin=(350.0, 460.0), nose=(352.0, 380.0)):
    """468 landmark points, all at the frame's centre but the chin, the nose tip and the forehead."""
    p = np.tile(np.array([[350.0, 400.0, 0.0]]), (468, 1))
    p[CHIN, :2], p[NOSE_TIP, :2] = chin, nose
    p[10, :2] = (350.0, 250.0)  # the forehead: a face 210 px high
    return p


def test_the_bust_keeps_all_above_the_chin_but_the_frames_margin_and_a_half_ellipse_below_it():
    keep = truncation(_points(), REGIONS["bust"], SIZE)
    w, h = SIZE
    top, side = int(np.ceil(TRUNCATION_MARGIN * h)), int(np.ceil(TRUNCATION_MARGIN * w))
    assert keep.shape == (h, w)
    assert keep[top:461, side:-side].all()  # down to the chin's row, everything but the margin along the frame
    assert not keep[:top - 1].any() and not keep[:, :side - 1].any() and not keep[:, -side + 1:].any()
    lowest = int(np.flatnonzero(keep[:, 352]).max())
    assert abs(lowest - (h - 1 - TRUNCATION_MARGIN * h)) <= 1  # the curve's foot: the margin above the frame's bottom
    assert not keep[-int(TRUNCATION_MARGIN * h):].any()  # the frame's bottom strip is field
    # a curve, not a line: the cut rises toward the sides, and is the same either side of the midline
    side = int(np.flatnonzero(keep[:, 352 + 250]).max())
    assert side < lowest - 100
    assert abs(side - int(np.flatnonzero(keep[:, 352 - 250]).max())) <= 1
    assert not keep[600:, :int(TRUNCATION_MARGIN * w)].any() and not keep[600:, -int(TRUNCATION_MARGIN * w):].any()


def test_the_head_region_ends_its_neck_in_a_curve_as_deep_as_it_asks():
    keep = truncation(_points(), REGIONS["head"], SIZE)
    deepest = int(np.flatnonzero(keep[:, 352]).max())
    assert abs(deepest - (460 + REGIONS["head"].below_chin * 210)) <= 1.5
    assert int(np.flatnonzero(keep[:, 352 + 150]).max()) < deepest - 10  # rounded, not cut straight across


def test_a_chin_at_the_frame_bottom_keeps_what_lies_above_it():
    keep = truncation(_points(chin=(350.0, 830.0)), REGIONS["bust"], SIZE)
    assert keep[30:816, 30:-30].all() and not keep[-1].any()


@pytest.fixture(scope="module")
def astronaut_bust():
    return make_relief(read_image(ASTRONAUT), PipelineConfig())


def test_the_astronauts_bust_ends_in_a_curve_inside_the_frame(astronaut_bust):
    r = astronaut_bust
    h, w = r.mask.shape
    # The photo's bust runs off its bottom edge; the relief's stops short of the frame's bottom and sides below the
    # chin, so no height stands at the plaque's edge.
    assert not r.mask[-int(TRUNCATION_MARGIN * h) + 1:].any()
    assert np.all(r.heights[-int(TRUNCATION_MARGIN * h) + 1:] == 0)
    rows = [np.flatnonzero(r.mask[:, c]).max() for c in (w // 2, w // 8, w - w // 8) if r.mask[:, c].any()]
    assert len(rows) == 3 and rows[0] > max(rows[1:]) + 40  # lowest under the chest, rising to the shoulders (814, 663)
    # it meets the field with the bounded edge's slope, as the silhouette does (measured 0.35 px per px)
    gy, gx = np.gradient(r.heights.astype(np.float64))
    foot = r.mask & (np.arange(h)[:, None] > h - 0.1 * h)
    assert float(np.hypot(gx, gy)[foot].max()) <= 0.5
