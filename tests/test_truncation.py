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


def test_the_bust_is_an_oval_inside_the_frames_margin_its_lower_half_an_ellipse():
    keep = truncation(_points(), REGIONS["bust"], SIZE)
    w, h = SIZE
    top, side = int(np.ceil(TRUNCATION_MARGIN * h)), int(np.ceil(TRUNCATION_MARGIN * w))
    assert keep.shape == (h, w)
    half = min(352, w - 1 - 352) - TRUNCATION_MARGIN * w  # round the nose's column, as far as the nearer side allows
    assert keep[460, int(np.ceil(352 - half)):int(352 + half) + 1].all()  # at the chin's row, all that width
    assert not keep[460, :int(352 - half)].any()
    assert keep[top:461, 352].all()  # up the midline, to the frame's top less its margin
    assert not keep[:top - 1].any() and not keep[:, :side - 1].any() and not keep[:, -side + 1:].any()
    lowest = int(np.flatnonzero(keep[:, 352]).max())
    assert abs(lowest - (h - 1 - TRUNCATION_MARGIN * h)) <= 1  # the curve's foot: the margin above the frame's bottom
    assert not keep[-int(TRUNCATION_MARGIN * h):].any()  # the frame's bottom strip is field
    # a curve, not a line: the cut rises toward the sides, and is the same either side of the midline
    side_row = int(np.flatnonzero(keep[:, 352 + 250]).max())
    assert side_row < lowest - 100
    assert abs(side_row - int(np.flatnonzero(keep[:, 352 - 250]).max())) <= 1
    assert not keep[600:, :int(TRUNCATION_MARGIN * w)].any() and not keep[600:, -int(TRUNCATION_MARGIN * w):].any()


def test_above_the_chin_the_oval_narrows_toward_the_top_as_a_curve_not_the_frames_straight_side():
    keep = truncation(_points(), REGIONS["bust"], SIZE)
    w, h = SIZE
    # the frame's top corners are field: a back or big hair running off the frame is cut by the arc
    assert not keep[:120, :60].any() and not keep[:120, -60:].any()
    left = np.array([np.flatnonzero(keep[r]).min() for r in range(40, 461, 20)])  # the arc's column, top to chin
    assert np.all(np.diff(left) <= 0) and left[0] - left[-1] > 150  # widening all the way down, not a straight edge
    assert left[-1] <= 26  # at the chin, the oval's widest: the nose's column less its half-width
    # a head of the usual size keeps all of itself: two thirds of a face height each side of the midline, a third
    # of one above the forehead (the points' face: 210 px from forehead to chin)
    assert keep[250 - 70:461, 352 - 140:352 + 141].all()


def test_the_head_region_ends_its_neck_in_a_curve_as_deep_as_it_asks():
    keep = truncation(_points(), REGIONS["head"], SIZE)
    deepest = int(np.flatnonzero(keep[:, 352]).max())
    assert abs(deepest - (460 + REGIONS["head"].below_chin * 210)) <= 1.5
    assert int(np.flatnonzero(keep[:, 352 + 150]).max()) < deepest - 10  # rounded, not cut straight across


def test_a_chin_at_the_frame_bottom_keeps_what_lies_above_it():
    keep = truncation(_points(chin=(350.0, 830.0)), REGIONS["bust"], SIZE)
    assert keep[700:816, 30:-30].all() and keep[30:816, 352].all() and not keep[-1].any()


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


def test_the_astronauts_shoulders_have_an_outline_without_notches(astronaut_bust):
    """The person model's silhouette, snapped to the photo's edges, follows the suit's straps and latch in small
    steps; on the relief's edge they stood as notches along her shoulder. Its outline in the frame is smoothed over
    0.012 of the frame's height (relief.locate._warp_mask): below the chin the outline departs 0.21 px on average
    from its own 8 px smoothing (measured), 0.26 px when it was smoothed over 0.004."""
    import cv2

    m = astronaut_bust.mask
    lower = np.zeros(m.shape, bool)
    lower[int(0.45 * m.shape[0]):] = True
    smooth = cv2.GaussianBlur(m.astype(np.float32), (0, 0), 8.0) >= 0.5
    edge = cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)).astype(bool) & lower
    assert ((smooth != m) & lower).sum() / (edge.sum() / 2) < 0.235


def test_a_back_running_off_the_frames_side_is_cut_by_a_curve_not_the_frames_straight_edge():
    import skimage.data

    # The camera man's coat and the back of his head run off the photo's left: the oval's arc cuts them, where the
    # frame's straight inset once stood 273 rows of one column.
    r = make_relief(skimage.data.camera().astype(np.float32) / 255.0, PipelineConfig())
    rows = np.flatnonzero(r.mask.any(axis=1))
    left = np.array([np.flatnonzero(r.mask[i]).min() for i in rows])
    straight = max(len(run) for run in np.split(left, np.flatnonzero(np.diff(left)) + 1))
    assert straight <= 120, straight  # measured 85: the arc's steepest stretch, near its widest point
    assert left.min() > TRUNCATION_MARGIN * r.mask.shape[1] + 10  # the oval round his nose, inside the margin
