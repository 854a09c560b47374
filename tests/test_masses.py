"""Hair, headwear and a beard stand on the head as masses with their own outline (issue 26, step 2): the parts the
bald template lacks (prior.masses), alone on a drawn parts map and in the relief of a capped bust."""

from __future__ import annotations

import numpy as np
import pytest

from basrelief.face.parts import BACKGROUND, BEARD, FACE, HAIR, HEADWEAR
from basrelief.prior.masses import FRINGE, LIP, SHELL, part_masses


def _head(top_part: int, beard: bool = False):
    """A drawn parts map (a face disc, a crown of ``top_part`` over its upper third, the temples' skin beside its
    lower part, a background round them) and
    468 landmarks whose eye line, forehead (10) and chin (152) make a face 100 px tall, upright."""
    h, w = 240, 200
    yy, xx = np.mgrid[0:h, 0:w]
    labels = np.full((h, w), BACKGROUND, np.int8)
    head = (xx - 100) ** 2 / 70.0 ** 2 + (yy - 130) ** 2 / 90.0 ** 2 <= 1
    labels[head] = FACE
    labels[head & (yy < 85) & (np.abs(xx - 100) < 50)] = top_part  # the temples' skin beside it
    if beard:
        labels[head & (yy > 175)] = BEARD
    points = np.zeros((468, 3), np.float32)
    points[:, :2] = (100.0, 130.0)
    points[10, :2], points[152, :2] = (100.0, 85.0), (100.0, 185.0)
    from basrelief.face.landmarks import LEFT_EYE, RIGHT_EYE

    points[list(RIGHT_EYE), :2] = (80.0, 120.0)  # the image's left: the subject's right eye
    points[list(LEFT_EYE), :2] = (120.0, 120.0)
    return labels, points, yy, xx


def test_no_part_the_template_lacks_means_no_mass():
    labels, points, _, _ = _head(FACE)
    assert not np.any(part_masses(labels, points))


def test_a_cap_is_a_mass_on_the_scalp_standing_out_at_its_edge_over_the_face():
    labels, points, yy, xx = _head(HEADWEAR)
    m = part_masses(labels, points)
    unit = 100.0
    cap = labels == HEADWEAR
    assert np.all(m[(labels == FACE) & (yy > 95)] == 0)  # nothing on the face below the cap's edge
    assert np.all(m[labels == BACKGROUND] == 0)
    # Well inside the cap's outline (the crown) it is about the shell's thickness; at its edge over the forehead
    # it stands out further (the peak), by most of the lip's height.
    crown = m[60, 100]
    assert 0.8 * SHELL * unit <= crown <= 1.2 * SHELL * unit, crown
    edge = m[80:85, 90:111].max()
    assert edge >= 0.7 * LIP * unit, edge
    # At its sides, where the cap meets the temples, it falls to the skull.
    side = cap & (yy >= 72) & (yy <= 78) & (np.abs(xx - 100) == 49)
    assert side.any() and m[side].max() < 0.5 * edge


def test_hair_stands_out_less_at_a_fringe_than_a_cap_at_its_peak():
    hair, points, _, _ = _head(HAIR)
    hat, _, _, _ = _head(HEADWEAR)
    fringe, peak = part_masses(hair, points)[80:85, 90:111].max(), part_masses(hat, points)[80:85, 90:111].max()
    assert 0.7 * FRINGE * 100 <= fringe < peak


def test_a_caps_peak_ends_in_a_sharper_edge_than_a_fringe(monkeypatch):
    """A cap's lip is rounded by PEAK_SOFT, a fringe's by LIP_SOFT: down the middle of the face, the cap's mass keeps
    more of its height to the last pixels of its edge than it would rounded as a fringe is."""
    import basrelief.prior.masses as masses

    def edge_share():  # the mean of the last four pixels above the edge against the lip's top, the middle columns
        labels, points, _, _ = _head(HEADWEAR)
        column = masses.part_masses(labels, points)[:, 95:106].mean(axis=1)
        last = int(np.nonzero(column[60:100] > 0)[0].max()) + 60
        return float(column[last - 3:last + 1].mean() / column[60:100].max())

    sharp = edge_share()
    monkeypatch.setattr(masses, "PEAK_SOFT", masses.LIP_SOFT)
    soft = edge_share()
    assert sharp > soft + 0.03, (sharp, soft)  # 0.94 against 0.89


def test_hair_stands_further_off_the_scalp_than_a_caps_cloth():
    """Well inside the outline, hair is HAIR_SHELL thick and a cap SHELL: hair has volume, a cap is cloth."""
    from basrelief.prior.masses import HAIR_SHELL

    hair, points, _, _ = _head(HAIR)
    hat, _, _, _ = _head(HEADWEAR)
    on_hair, on_hat = part_masses(hair, points)[60, 100], part_masses(hat, points)[60, 100]
    assert 0.9 * HAIR_SHELL * 100 <= on_hair <= 1.1 * HAIR_SHELL * 100, on_hair
    assert on_hat < 0.8 * on_hair


def test_a_beard_is_a_thinner_mass_over_the_jaw():
    labels, points, yy, _ = _head(HAIR, beard=True)
    m = part_masses(labels, points)
    beard = m[labels == BEARD]
    assert beard.max() > 0 and beard.max() < 0.6 * m[labels == HAIR].max()
    assert np.all(m[(labels == FACE) & (yy > 110) & (yy < 165)] == 0)  # the cheeks between them stay the skull's


def test_a_beard_stands_its_full_thickness_round_the_mouth():
    """A beard round a bare mouth (a drawn ring of beard on the lower face, the lips' skin inside it) is an even
    layer: BEARD_MASS thick across its middle, and already most of it a short way from the lips, where a dome of its
    mask was thinnest and the template's lips stood out of it."""
    from basrelief.prior.masses import BEARD_MASS, BEARD_RAMP

    labels, points, yy, xx = _head(FACE)
    ring = (labels == FACE) & ((xx - 100) ** 2 + (yy - 175) ** 2 < 45 ** 2) & (yy > 150)
    mouth = ((xx - 100) / 18.0) ** 2 + ((yy - 168) / 8.0) ** 2 <= 1
    labels[ring & ~mouth] = BEARD
    m = part_masses(labels, points)
    unit = 100.0
    dist = np.hypot((xx - 100) / 18.0, (yy - 168) / 8.0)  # 1 on the mouth's outline
    assert np.all(m[dist < 0.8] == 0)  # the lips stay the head's (the outline's smoothing moves it a pixel or two)
    near = (labels == BEARD) & (np.abs(xx - 100) < 4) & (yy >= 168 + 8 + 2 * BEARD_RAMP * unit) & (yy < 195)
    assert near.any() and m[near].min() >= 0.85 * BEARD_MASS * unit, m[near].min()
    middle = (labels == BEARD) & (np.abs(xx - 100) < 15) & (yy > 182) & (yy < 200)
    assert np.ptp(m[middle]) <= 0.1 * BEARD_MASS * unit  # even, not a dome


def test_the_masses_keep_to_the_drawn_scale():
    """Sizes are fractions of the face's height: the same head drawn twice as large has masses twice as thick."""
    import cv2

    labels, points, _, _ = _head(HEADWEAR)
    big = cv2.resize(labels, (400, 480), interpolation=cv2.INTER_NEAREST)
    small, large = part_masses(labels, points), part_masses(big, points * np.float32([2, 2, 1]))
    assert large.max() == pytest.approx(2 * small.max(), rel=0.1)


@pytest.mark.slow
def test_the_cap_of_a_dressed_bust_stands_above_the_bald_skull_and_its_peak_over_the_eyes():
    """In the relief of the capped bust (support.props), the cap's region stands above the bald template's skull
    (the same relief without the masses) and the peak's edge stands out over the brow, while the cap stays convex
    where the true cap is. Measured at 351x421 (seed 5101), with the masses and the skull grown out under the cap, and
    without either: the peak's edge 0.277 and 0.115 of the relief's depth above the brow's band below it, the cap's
    median -0.016 and -0.086 of it above the face's, its convex share 0.946 and 0.849, its curvature agreement (both
    signs) 0.856 and 0.667."""
    from unittest import mock

    from basrelief.config import PipelineConfig
    from basrelief.relief import frontend
    from basrelief.relief.pipeline import make_relief
    from support.groundtruth import (_interior, convex_share, curvature_agreement, mask_in_frame,
                                     render_bust_photo, truth_in_frame)
    from support.props import PARTS, dressed_bust

    size = (351, 421)
    bust = dressed_bust(np.random.default_rng(5101).standard_normal(100))
    truth, parts = render_bust_photo(bust, shape=(480, 480))
    cfg = PipelineConfig(size=size)
    worn = make_relief(truth.photo, cfg)
    # Bald: without the masses, and without the skull grown out under the cap (prior.portrait's ``scalp``).
    with mock.patch.object(frontend, "_masses", lambda parts, points, photo=None: None), \
            mock.patch.object(frontend, "_scalp", lambda parts: None):
        bald = make_relief(truth.photo, cfg)
    assert np.allclose(worn.affine, bald.affine)
    cap = _interior(mask_in_frame(parts == PARTS.index("cap"), worn.affine, size), 3) & worn.mask & bald.mask
    # The peak's edge: the cap's lowest rows over the middle of the face, and the brow's band just below them.
    cols = np.flatnonzero(cap.any(axis=0))
    mid = np.zeros_like(cap)
    mid[:, cols[len(cols) // 3]:cols[2 * len(cols) // 3]] = True
    rows = np.flatnonzero((cap & mid).any(axis=1))
    peak = cap & mid & (np.arange(size[1])[:, None] >= rows[-1] - 6)
    brow = mid & ~cap & (np.arange(size[1])[:, None] > rows[-1] + 8) & (np.arange(size[1])[:, None] <= rows[-1] + 20)

    def stand(r):
        return float((np.median(r.heights[peak]) - np.median(r.heights[brow])) / r.depth)

    assert stand(worn) >= max(stand(bald) + 0.03, 0.13), (stand(worn), stand(bald))
    # The cap as a whole stands above the bald skull, relative to the face's own level.
    face = _interior(mask_in_frame(parts == PARTS.index("face"), worn.affine, size), 3)

    def lift(r):
        return float((np.median(r.heights[cap]) - np.median(r.heights[face])) / r.depth)

    # measured: -0.016 against -0.086 (no mass: no lift over the bald skull)
    assert lift(worn) >= lift(bald) + 0.05, (lift(worn), lift(bald))
    t, tm = truth_in_frame(truth, worn.affine, size)
    for measure, floor in ((convex_share, 0.8), (curvature_agreement, 0.68)):
        got, without = (measure(r.heights, r.mask, t, tm, cap) for r in (worn, bald))
        assert got >= max(floor, without + 0.05), (measure.__name__, got, without)


def test_a_parts_outline_smoothed_in_its_box_is_the_whole_frames_smoothing():
    import cv2

    from basrelief.prior.masses import smoothed

    rng = np.random.default_rng(7)
    rr, cc = np.mgrid[:300, :260]
    for cy, cx, r in ((150, 130, 40), (20, 240, 50), (290, 10, 35)):  # inside; over a corner; over another
        m = ((rr - cy) ** 2 + (cc - cx) ** 2 < r * r) & (rng.random(rr.shape) > 0.2)
        for sigma in (0.8, 3.0, 8.6):
            blur = cv2.GaussianBlur(m.astype(np.float32), (0, 0), sigma)
            # the same mask, but where the whole frame's blur is within its last bits of the half
            undecided = np.abs(blur - 0.5) < 1e-6
            assert np.array_equal(smoothed(m, sigma)[~undecided], (blur > 0.5)[~undecided]), (cy, cx, sigma)


def test_a_beard_hangs_from_the_chin_and_ends_in_a_ledge_over_the_neck():
    """Under the chin the head turns back to the neck; a beard hangs on in front of it (prior.masses.draped): within
    the beard the depth falls no faster than BEARD_FALL a pixel, and its lower outline is a step down to the neck."""
    from basrelief.prior.masses import BEARD_FALL, draped

    h, w = 120, 60
    rows = np.arange(h, dtype=np.float32)[:, None] * np.ones((1, w), np.float32)
    depth = np.where(rows < 50, 40.0, np.maximum(40.0 - 3.0 * (rows - 50), 10.0)).astype(np.float32)  # chin at 50
    beard = (rows >= 30) & (rows < 75)
    hung = draped(depth, beard)
    assert np.array_equal(hung[~beard], depth[~beard])  # nothing moves off the beard
    assert np.all(hung >= depth)  # a beard is in front of the head
    fall = -np.diff(hung[30:75, w // 2])
    assert fall.max() <= BEARD_FALL + 1e-5  # it hangs, no steeper than it falls back
    assert hung[74, w // 2] - hung[75, w // 2] > 10.0  # and ends in a ledge over the neck
    assert hung[74, w // 2] > depth[74, w // 2] + 10.0


def test_a_peaks_lip_reaches_up_to_where_the_photo_shows_it_meet_the_crown():
    """A cap's peak is as tall as the photo shows it (prior.masses.visor_width): the line where its colour (or its
    turn) meets the crown's sets how far up the lip gives way to the shell; a cap of one colour keeps LIP_WIDTH."""
    from basrelief.face.parts import face_axes
    from basrelief.prior.masses import LIP_WIDTH, OVER, VISOR_LIP, over_face_edge, visor_width

    labels, points, yy, xx = _head(HEADWEAR)
    cap = labels == HEADWEAR
    photo = np.where(cap, 0.5, 0.7).astype(np.float32)
    plain = photo.copy()
    photo[cap & (yy >= 60)] = 0.2  # a dark peak 25 px (0.25 face heights) tall under a lighter crown
    axes = face_axes(points)
    edge = over_face_edge(cap, labels == FACE, axes.up, OVER * axes.unit)
    assert visor_width(photo, cap, edge, axes.unit) == pytest.approx(24.0, abs=2.0)
    assert visor_width(plain, cap, edge, axes.unit) is None
    with_photo, without = part_masses(labels, points, photo=photo), part_masses(labels, points)
    assert np.array_equal(part_masses(labels, points, photo=plain), without)
    # 12 px above the edge the default lip (10 px) has given way; the photo's peak (24 x VISOR_LIP px) has not
    assert VISOR_LIP * 24 > 12 > LIP_WIDTH * 100
    assert with_photo[72, 100] > without[72, 100] + 0.2 * LIP * 100
