"""A portrait, not a mask: the subject's whole silhouette in the relief (head, hair, neck, shoulders), the
template head grown out of a dome of it, edges a die can strike, and any subject when there is no face."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from basrelief.config import PipelineConfig
from basrelief.face.align import transform_points
from basrelief.core.imageio import read_image
from basrelief.relief.pipeline import make_relief
from basrelief.prior.portrait import poisson_from_gradients, portrait_depth
from basrelief.shape.edge import bounded_edge
from conftest import ASTRONAUT, CHELSEA

SMALL = (351, 421)  # the default region (bust) at half the paper's frame


def _disc(h, w, cy, cx, r):
    y, x = np.mgrid[:h, :w]
    return (y - cy) ** 2 + (x - cx) ** 2 < r * r


def test_poisson_from_exact_gradients_gives_the_surface_back():
    m = _disc(60, 70, 30, 35, 25)
    y, x = np.mgrid[:60, :70].astype(np.float64)
    h = np.where(m, 625.0 - (y - 30) ** 2 - (x - 35) ** 2, 0.0)  # a paraboloid, 0 on the disc's edge
    gx, gy = np.zeros_like(h), np.zeros_like(h)
    gx[:, :-1], gy[:-1, :] = np.diff(h, axis=1), np.diff(h, axis=0)
    out = poisson_from_gradients(m, gx, gy)
    assert np.abs(out - h)[m].max() < 1e-6 * h.max() and np.all(out[~m] == 0)


def test_the_template_stands_on_the_dome_with_its_own_shape():
    h, w = 200, 160
    subject = _disc(h, w, 120, 80, 70)
    face = _disc(h, w, 100, 80, 30)
    y, x = np.mgrid[:h, :w].astype(np.float32)
    nose = 20.0 * np.exp(-((y - 100) ** 2 + (x - 80) ** 2) / 60.0)  # a bump the dome does not have
    depth = portrait_depth(subject, np.where(face, 50.0 + nose, 0.0), face, dome_height=30.0)
    assert np.all(depth[~subject] == 0) and np.all(depth[subject] >= 0)
    assert depth[100, 80] > depth[100, 55] + 10  # the nose's bump stands out of the face
    ring = _disc(h, w, 100, 80, 34) & ~_disc(h, w, 100, 80, 31)
    assert np.ptp(depth[ring]) < 20  # no cliff around the template: it joins the dome
    assert depth[100, 80] > depth[185, 80]  # the head above the shoulders' dome


def test_a_template_cut_inside_the_subject_leaves_no_shelf():
    """The template's neck ends inside a bust (on its collar and chest) at a level above the dome's: the join
    spreads the difference over a band instead of creasing along the cut. Measured: the crease along the cut
    1.6 times the surface's curvature elsewhere (6 times with a hard switch of gradients at the cut)."""
    h, w = 400, 320
    y, x = np.mgrid[:h, :w].astype(np.float32)
    subject = ((y - 230) / 160) ** 2 + ((x - 160) / 140) ** 2 < 1
    head = (((y - 150) / 110) ** 2 + ((x - 160) / 60) ** 2 < 1) & (y < 260)  # its neck cut at row 260
    depth = portrait_depth(subject, np.where(head, 80.0 - 0.1 * (y - 150), 0.0), head, dome_height=30.0)
    bend = np.abs(np.diff(depth[:, 160].astype(np.float64), 2))  # down the middle column, across the cut
    assert bend[240:280].max() < 2.0 * np.r_[bend[150:230], bend[290:330]].max()


@pytest.fixture(scope="module")
def astronaut_bust():
    return make_relief(read_image(ASTRONAUT, colour=True), PipelineConfig(size=SMALL))


def _head_and_template(head: tuple[float, float, float], template: tuple[float, float, float]):
    """A 300x260 silhouette and a template head inside it, each an ellipse ``(centre row, half height, half width)``
    about column 130, the template a 60 px half-ellipsoid: ``(rows, silhouette, template's mask, its radius^2, its
    depth)``."""
    y, x = np.mgrid[:300, :260].astype(np.float32)
    silhouette = ((y - head[0]) / head[1]) ** 2 + ((x - 130) / head[2]) ** 2 < 1
    r2 = ((y - template[0]) / template[1]) ** 2 + ((x - 130) / template[2]) ** 2
    known = r2 < 1
    return y, silhouette, known, r2, np.where(known, 60.0 * np.sqrt(np.clip(1 - r2, 0, 1)), 0.0)


def _laplacian(depth):
    """The smoothed (4 px) Laplacian: its sign is convexity."""
    import cv2

    return cv2.Laplacian(cv2.GaussianBlur(depth.astype(np.float32), (0, 0), 4.0), cv2.CV_32F)


def test_hair_wider_than_the_skull_curves_less_as_a_terrace():
    """The fitted skull's outline 25 px inside the hair's (as on the bench's held-out heads): where the template's
    steep edge gives way to the dome's shallow slope the scalp stands as a terrace, concave across the hair. Told
    where the hair is, the join grows the skull out under it (its ball dilation): the concave curvature across the
    hair (the positive 4 px smoothed Laplacian, summed) falls by 54 % (measured; 39 % with the share of the concave
    part taken off that it replaced), and the face below it keeps its form."""
    import cv2

    y, head, skull, skull_r, template = _head_and_template((160, 120, 95), (170, 95, 70))
    hair = head & (y < 150)
    inside = hair & cv2.erode(head.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)

    plain = portrait_depth(head, template, skull, dome_height=30.0)
    grown = portrait_depth(head, template, skull, dome_height=30.0, scalp=hair)
    concave = [float(np.clip(_laplacian(d)[inside], 0, None).sum()) for d in (plain, grown)]
    assert concave[1] < 0.6 * concave[0]
    assert np.all(grown[~head] == 0)
    # The face keeps the template's form: the same curvature, the hair's rise carried into it as a gentle tilt.
    face = skull & (y > 200) & (skull_r < 0.6)
    assert np.corrcoef(_laplacian(plain)[face], _laplacian(grown)[face])[0, 1] > 0.95


def test_a_beard_wider_than_the_jaw_holds_the_surface_up_to_its_outline():
    """A beard widens the jaw (its silhouette here 15 px outside the fitted face's at the sides). Before, the jaw
    turned away inside the beard and the dome's shallow slope met it there, concave where a beard is convex; now the
    jaw is grown out under the beard by a ball of its own (prior.portrait._grown_out) before the beard hangs from
    the chin (prior.masses.draped). Measured: the concave curvature across the beard (the positive 4 px smoothed
    Laplacian, summed) 63.8 before, 3.7 now; the convex share 0.875 and 0.986; the depth beyond the jaw's own outline
    13.9 and 18.2 px; the face above unchanged (r 0.99999)."""
    import cv2

    from basrelief.prior.masked import zero_outside
    from basrelief.prior.masses import draped

    y, head, face, face_r, template = _head_and_template((150, 130, 95), (140, 120, 80))
    beard = head & (y > 170)
    inside = beard & cv2.erode(head.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)

    hung = zero_outside(draped(portrait_depth(head, template, face, dome_height=30.0), beard), head)  # as before
    grown = portrait_depth(head, template, face, dome_height=30.0, drape=beard)
    concave = [float(np.clip(_laplacian(d)[inside], 0, None).sum()) for d in (hung, grown)]
    assert concave[1] < 0.3 * concave[0]
    assert np.mean(_laplacian(grown)[inside] < 0) > 0.95
    beyond = inside & ~face
    assert grown[beyond].mean() > hung[beyond].mean() + 2.0
    assert np.all(grown[~head] == 0)
    above = face & (y < 150) & (face_r < 0.6)
    assert np.corrcoef(_laplacian(hung)[above], _laplacian(grown)[above])[0, 1] > 0.99


def test_ball_dilation_is_the_offset_surface():
    """A plane keeps its level inside; one known point grows into the ball's cap, its rim ``radius`` away, nothing
    beyond it; on a coarse grid (scale 0.5) the ball is twice as tall in the depth's units."""
    from basrelief.prior.portrait import ball_dilation

    known = np.zeros((41, 41), bool)
    known[10:31, 10:31] = True
    plane = ball_dilation(np.full((41, 41), 5.0), known, 6.0)
    assert np.allclose(plane[known], 5.0)
    assert np.isfinite(plane[4, 20]) and not np.isfinite(plane[3, 20])  # 6 px out, and 7
    assert plane[4, 20] == pytest.approx(5.0 - 6.0)  # the rim: the ball's side, its full radius below the top
    point = np.zeros((41, 41), bool)
    point[20, 20] = True
    cap = ball_dilation(np.zeros((41, 41)), point, 6.0, scale=0.5)
    assert cap[20, 23] == pytest.approx(np.sqrt(12.0 ** 2 - 6.0 ** 2) - 12.0)
    assert np.isinf(cap[20, 27])


def test_the_bust_holds_hair_and_collar_and_meets_the_field_without_a_cliff(astronaut_bust):
    r = astronaut_bust
    pts = transform_points(r.landmarks, r.affine)
    top = int(pts[:, 1].min())  # the highest landmark (the forehead)
    col = int(pts[1, 0])
    above = r.heights[max(top - 25, 0):top - 5, col - 10:col + 10]  # hair above the face oval
    assert r.mask[top - 15, col] and above.min() > 0.1 * r.depth
    chin = int(pts[152, 1])
    collar = r.heights[chin + 60:chin + 80, col - 60:col + 60]  # the suit below the chin
    assert collar.mean() > 0.1 * r.depth
    assert r.depth == pytest.approx(351 / 50, rel=1e-4)
    # Edges a die can strike: the slope where the relief meets the field is bounded.
    gy, gx = np.gradient(r.heights.astype(np.float64))
    edge = r.mask & ~np.roll(r.mask, 2, 0) | r.mask & ~np.roll(r.mask, -2, 0)
    bound = inspect.signature(bounded_edge).parameters["max_slope"].default  # the pipeline's
    assert np.hypot(gx, gy)[edge].max() <= bound * 1.1
    assert np.all(r.heights[~r.mask] == 0)


def test_a_held_out_head_is_raised_whole_and_convex(tmp_path):
    """ICT seed 5003 (never in training): >= 90% of the head (face, scalp, ears, neck) above the field, every
    landmark convexity check right. Measured at 351x421: 99.5% raised, 5/5 checks, curvature 74%."""
    from basrelief.heads.models import ict_face
    from support.groundtruth import _interior, convexity, render_photo, truth_in_frame

    truth = render_photo(ict_face(np.random.default_rng(5003).standard_normal(100)), yaw=10.0,
                         light=(0.25, 0.35, 1.0))
    r = make_relief(truth.photo, PipelineConfig(size=SMALL))
    _, head = truth_in_frame(truth, r.affine, SMALL)
    head = _interior(head, 3)
    assert np.mean(r.heights[head] > 0.05 * r.depth) >= 0.9
    assert all(convexity(r.heights, transform_points(r.landmarks, r.affine)).values())


def test_a_cat_is_sculpted_without_a_human_face():
    r = make_relief(read_image(CHELSEA, colour=True), PipelineConfig(size=SMALL))
    assert r.landmarks.shape == (0, 3) and "main subject" in r.warnings[0]
    h, w = r.heights.shape
    assert r.mask[h // 2, w // 2] and r.heights[h // 2, w // 2] > 0.3 * r.depth  # the cat's face is raised
    assert not r.mask[2, 2] and not r.mask[2, w - 3]  # the corners are field
    # No human template anywhere: the low frequencies are the dome of the cat's own silhouette.
    from basrelief.prior.inflate import inflate
    from support.groundtruth import _interior

    inner = _interior(r.mask, 5)
    dome = inflate(r.mask, height=1.0)
    low = r.images["prior"]
    assert np.corrcoef(low[inner], dome[inner])[0, 1] > 0.9


def test_over_the_clothes_the_finest_band_is_the_recoverys_not_the_compressions_rings(astronaut_bust):
    """Under the head the prior is the silhouette's dome, whose finest band is only the AHE's bins: rings of ripples
    across the chest, a bin apart. Over the clothes the fused relief's 1-2 px band is the recovery's (the suit's
    folds and its collar's rims): it correlates 0.77 with the recovered detail's there and 0.51 with the prior's
    (0.50 and 0.94 before); the face's is the prior's as before (0.97). Measured at this size."""
    import cv2

    from basrelief.face.parts import CLOTHES, FACE

    r = astronaut_bust
    labels = np.asarray(r.parts.labels)

    def inside(k):
        return cv2.erode((labels == k).astype(np.uint8), np.ones((15, 15), np.uint8)).astype(bool) & r.mask

    def band(a):
        return cv2.GaussianBlur(a, (0, 0), 1.0) - cv2.GaussianBlur(a, (0, 0), 2.0)

    fused, detail, prior = band(r.heights), band(r.images["detail"]), band(r.images["prior"])
    cloth, face = inside(CLOTHES), inside(FACE)
    assert np.corrcoef(fused[cloth], detail[cloth])[0, 1] > 0.65
    assert np.corrcoef(fused[cloth], prior[cloth])[0, 1] < 0.75
    assert np.corrcoef(fused[face], prior[face])[0, 1] > 0.9


def test_a_subject_with_no_face_keeps_the_recoverys_finest_band_over_its_dome():
    # Without a face the prior is the silhouette's dome, which holds nothing finer than its roundness: the finest
    # band is the recovery's (prior.relief.DOME_FINE_SIGMA). A held-out sculpted object with exact truth
    # (support.objects, bench/bench_objects.py), at the default frame: before, detail r 0.065 and convexity 65.7 %.
    from support.groundtruth import _interior, curvature_agreement, detail_correlation, heights_in_frame, mask_in_frame
    from support.objects import object_photo

    truth = object_photo(105)
    r = make_relief(truth.photo, PipelineConfig())
    assert r.landmarks.shape == (0, 3)
    size = r.mask.shape[::-1]
    depth, mask = heights_in_frame(truth.depth, r.affine, size), mask_in_frame(truth.mask, r.affine, size)
    region = _interior(mask, 3) & r.mask
    assert detail_correlation(r.heights, r.mask, depth, mask, region) >= 0.11  # measured 0.137
    assert curvature_agreement(r.heights, r.mask, depth, mask, region) >= 0.675  # measured 0.692


def test_the_face_region_is_the_papers():
    r = make_relief(read_image(ASTRONAUT, colour=True), PipelineConfig(size=SMALL, region="face"))
    pts = transform_points(r.landmarks, r.affine)
    face_px = pts[152, 1] - pts[10, 1]
    assert not r.mask[int(pts[10, 1] - 0.4 * face_px), int(pts[1, 0])]  # no hair
    assert "subject" in r.images and r.mask.mean() < 0.35
