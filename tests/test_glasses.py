"""Glasses (issue 26): ``--glasses keep`` stands the frames found on the relief in front of the eyes, ``remove`` paints
them out of the photo and leaves the eyes as the face has them. A held-out ICT face (identity 7001, never tuned on)
rendered as a photo, with dark frames drawn at its landmarks (support.props.draw_glasses), against the same photo
without them; and the same identity wearing wire glasses as geometry."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from support.groundtruth import render_photo
from support.props import draw_glasses

from basrelief.config import PipelineConfig
from basrelief.core.errors import ConfigError
from basrelief.face.landmarks import find_landmarks
from basrelief.heads.models import ict_face
from basrelief.options import run_config
from basrelief.relief.pipeline import make_relief

SIZE = (351, 421)
DEPTH = SIZE[0] / 50  # the relief's depth in pixels at the default 50:1


@pytest.fixture(scope="module")
def reliefs():
    mesh = ict_face(np.random.default_rng(7001).standard_normal(100))
    photo = render_photo(mesh, shape=(720, 720), light=(0.3, 0.4, 1.0)).photo
    worn, drawn = draw_glasses(photo, find_landmarks(photo).points)
    made = {"clean": make_relief(photo, PipelineConfig(size=SIZE)),
            "keep": make_relief(worn, PipelineConfig(size=SIZE)),
            "remove": make_relief(worn, PipelineConfig(size=SIZE, glasses="remove"))}
    affine = np.asarray(made["clean"].affine, np.float64)
    rims = cv2.warpAffine((drawn > 0.5).astype(np.uint8), affine, SIZE, flags=cv2.INTER_NEAREST) > 0
    return made, rims & made["clean"].mask, drawn


def _in_frame_of(relief, other, photo_shape):
    """``relief``'s heights brought into ``other``'s frame through the photo's pixels (each relief has its frame: the
    glasses painted out, the face is located again)."""
    from support.groundtruth import heights_in_frame

    back = heights_in_frame(relief.heights, relief.affine, photo_shape[::-1], inverse=True)
    return heights_in_frame(back, other.affine, other.heights.shape[::-1])


def test_kept_glasses_stand_in_front_of_the_eyes(reliefs):
    made, _, drawn = reliefs
    keep = made["keep"]
    rims = cv2.warpAffine((drawn > 0.5).astype(np.uint8), np.asarray(keep.affine, np.float64), SIZE,
                          flags=cv2.INTER_NEAREST) > 0
    rims &= keep.mask
    raised = keep.heights - _in_frame_of(made["remove"], keep, drawn.shape)  # the same photo, frames kept or not
    # Most of the drawn rims (their tops too, which the finder misses along the brows) stand out (measured: all of
    # them, by 0.09 of the depth at the median)...
    assert np.mean(raised[rims] > 0.02 * DEPTH) > 0.6
    assert np.median(raised[rims]) > 0.04 * DEPTH
    assert keep.heights.max() == pytest.approx(SIZE[0] / 50, rel=1e-4)  # still 50:1


def test_raised_frames_move_nothing_away_from_them(reliefs):
    """...and the face away from them is the face: the frames stood on a relief change nothing beyond their reach."""
    from basrelief.relief.accessories import raised_frames

    made, _, drawn = reliefs
    keep = made["keep"]
    frames = cv2.warpAffine((drawn > 0.5).astype(np.uint8), np.asarray(keep.affine, np.float64), SIZE,
                            flags=cv2.INTER_NEAREST) > 0
    stood = raised_frames(keep.heights, frames, keep.mask, DEPTH)
    near = cv2.dilate(frames.astype(np.uint8), np.ones((25, 25), np.uint8)) > 0
    assert np.array_equal(stood[~near], keep.heights[~near])
    assert np.median((stood - keep.heights)[frames & keep.mask]) > 0.04 * DEPTH


def test_removed_glasses_leave_the_eyes_as_the_face_has_them(reliefs):
    made, rims, drawn = reliefs
    band = (cv2.dilate(rims.astype(np.uint8), np.ones((15, 15), np.uint8)) > 0) & made["clean"].mask
    # The glasses painted out, the face is located again on the painted photo: its own frame, brought into the clean
    # face's (measured: 0.55 % of the depth RMS over the band).
    diff = _in_frame_of(made["remove"], made["clean"], drawn.shape) - made["clean"].heights
    assert np.sqrt(np.mean(diff[band] ** 2)) < 0.03 * DEPTH  # within 3 % of the depth of the face without glasses
    assert np.median(diff[rims]) < 0.01 * DEPTH  # no frame left standing


def test_glasses_are_found_and_reported(reliefs):
    made, _, _ = reliefs
    assert "glasses" in made["keep"].parts.areas()
    assert made["clean"].parts is not None and "glasses" not in made["clean"].parts.areas()


def test_the_glasses_option_is_checked():
    assert run_config({"glasses": "remove"}).pipeline.glasses == "remove"
    assert run_config({}).pipeline.glasses == "keep"
    with pytest.raises(ConfigError, match="glasses"):
        run_config({"glasses": "hide"})


# --- frames traced on the photo: glasses as geometry (support.props), with their cast shadows -----------------------

BUST_SIZE = (701, 841)


@pytest.fixture(scope="module")
def worn_bust():
    """A held-out head (identity 7001) wearing wire glasses as geometry, turned 15 degrees and lit from above left (the
    rims cast shadows on the cheeks), its relief, the frame's grey photo and landmarks, and the wire in the frame."""
    from support.groundtruth import mask_in_frame, render_bust_photo
    from support.props import PARTS, dress

    truth, parts = render_bust_photo(dress(np.random.default_rng(7001).standard_normal(100), None, ("glasses",)),
                                     yaw=15.0)
    relief = make_relief(truth.photo, PipelineConfig(size=BUST_SIZE, region="bust"))
    affine = np.asarray(relief.affine, np.float64)
    grey = cv2.warpAffine(truth.photo.mean(axis=-1).astype(np.float32), affine, BUST_SIZE, flags=cv2.INTER_LINEAR)
    points = relief.landmarks[:, :2] @ affine[:, :2].T + affine[:, 2]
    wire = mask_in_frame(parts == PARTS.index("glasses"), affine, BUST_SIZE) & relief.mask
    return truth, relief, grey, points, wire


def _within(a: np.ndarray, b: np.ndarray, px: float) -> float:
    """The share of ``a``'s pixels within ``px`` of one of ``b``'s."""
    return float(np.mean(cv2.distanceTransform((~b).astype(np.uint8), cv2.DIST_L2, 5)[a] <= px))


def test_frames_are_traced_on_the_wire_not_its_shadow(worn_bust):
    from basrelief.face.parts import GLASSES
    from basrelief.relief.accessories import traced_frames

    _, relief, grey, points, wire = worn_bust
    found = np.asarray(relief.parts.labels) == GLASSES
    assert _within(found, wire, 1.5) < 0.8  # the part finder's pixels hold the rims' shadows too...
    frames = traced_frames(grey, points, found)
    assert _within(frames, wire, 1.5) > 0.95  # ...the traced frames lie on the wire,
    assert _within(wire, frames, 1.5) > 0.9  # rims, bridge and temples all but whole
    assert frames.sum() < 1.6 * wire.sum()  # and about as wide (the finder's frames were 2.4 times)


def test_kept_frames_carry_the_wires_detail(worn_bust):
    from support.groundtruth import _interior, detail_correlation, heights_in_frame, truth_in_frame

    truth, relief, _, _, wire = worn_bust
    _, t_mask = truth_in_frame(truth, relief.affine, BUST_SIZE)
    t_depth = heights_in_frame(truth.depth, relief.affine, BUST_SIZE)
    region = cv2.dilate(wire.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool) & _interior(t_mask, 3)
    # the band-passed heights round the wire (2-6 px) follow the true depth's; 0.74 held out in bench/README.md
    assert detail_correlation(relief.heights, relief.mask, t_depth, t_mask, region) > 0.55


def test_the_fit_trusts_the_eyes_and_brows_less_behind_glasses():
    """With wire glasses on (geometry, held-out identity 7001), the landmark model puts the eyes low and the brows high
    on the rims; told of them, the fit's eyes and brows land nearer those it fits to the same face without glasses
    (3.58 px away untold, 3.10 px told, measured)."""
    from support.groundtruth import render_bust_photo
    from support.props import dress

    from basrelief.face.landmarks import LEFT_BROW, LEFT_EYE, RIGHT_BROW, RIGHT_EYE
    from basrelief.face.parts import find_spectacles
    from basrelief.prior.fit import fit_face

    identity = np.random.default_rng(7001).standard_normal(100)
    worn, _ = render_bust_photo(dress(identity, None, ("glasses",)))
    bare, _ = render_bust_photo(dress(identity, None, ()))  # one camera: glasses change neither height nor width
    on, off = find_landmarks(worn.photo).points, find_landmarks(bare.photo).points
    assert find_spectacles(worn.photo, on) is not None and find_spectacles(bare.photo, off) is None
    around = list(RIGHT_EYE + LEFT_EYE + RIGHT_BROW + LEFT_BROW)
    truth = fit_face(off).landmarks[around, :2]

    def distance(fit):
        return float(np.mean(np.hypot(*(fit.landmarks[around, :2] - truth).T)))

    assert distance(fit_face(on, glasses=True)) < 0.92 * distance(fit_face(on))


# --- removed: the frames painted out of the photo, the face located again ------------------------------------------

@pytest.fixture(scope="module")
def painted_bust():
    """Identity 7001 at yaw 15 with wire glasses (geometry, their cast shadows) and without, sRGB-encoded as a camera
    writes them; the glasses' relief made with ``remove``, the clean face's as it is."""
    from support.groundtruth import TruthPhoto, render_bust_photo
    from support.props import dress

    from basrelief.core.imageio import srgb_encode

    identity = np.random.default_rng(7001).standard_normal(100)
    (worn, parts), (clean, _) = (render_bust_photo(dress(identity, None, w), yaw=15.0) for w in (("glasses",), ()))
    worn, clean = (TruthPhoto(srgb_encode(np.clip(t.photo, 0, 1)), t.relief, t.mask, t.depth) for t in (worn, clean))
    removed = make_relief(worn.photo, PipelineConfig(size=BUST_SIZE, region="bust", glasses="remove"))
    return worn, clean, parts, removed


def test_painting_the_frames_out_fills_them_from_the_face_round_them(painted_bust):
    from support.props import PARTS

    from basrelief.relief.accessories import painted_out

    worn, clean, parts, _ = painted_bust
    wire = parts == PARTS.index("glasses")
    painted = painted_out(worn.photo, wire, np.eye(2, 3))  # the frames given in the photo's own pixels
    before, after = (float(np.abs(p - clean.photo)[wire].mean()) for p in (worn.photo, painted))
    assert after < 0.25 * before  # measured: 0.60 to 0.08 of full scale
    away = ~(cv2.dilate(wire.astype(np.uint8), np.ones((15, 15), np.uint8)) > 0)
    assert np.array_equal(painted[away], worn.photo[away].astype(np.float32))  # nothing else is touched


def test_removed_glasses_leave_the_eyes_behind_them_convex_as_the_face_is(painted_bust):
    """Inside the lenses, against the face without glasses: with the frames painted out and the face located again,
    convexity 0.887 and detail r 0.60 (the clean face's own relief: 0.926 / 0.73); the relief made from the photo as
    it was, its rims' dark lines read as shading, 0.837 / 0.62 (measured)."""
    from support.groundtruth import _interior, curvature_agreement, detail_correlation, heights_in_frame, \
        mask_in_frame, truth_in_frame
    from support.props import lens_inside

    worn, clean, parts, removed = painted_bust
    region = _interior(mask_in_frame(lens_inside(parts), removed.affine, BUST_SIZE), 1) & removed.mask
    _, t_mask = truth_in_frame(clean, removed.affine, BUST_SIZE)
    t_depth = heights_in_frame(clean.depth, removed.affine, BUST_SIZE)
    assert curvature_agreement(removed.heights, removed.mask, t_depth, t_mask, region) > 0.87
    assert detail_correlation(removed.heights, removed.mask, t_depth, t_mask, region) > 0.5
