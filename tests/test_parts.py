"""The portrait's parts (issue 26, step 1: face skin, hair, headwear, glasses, beard and moustache, neck, clothes,
background) against ground truth: held-out dressed busts (an ICT head in a peaked cap and a uniform, every pixel's
part known), the bundled photos (no glasses or beard where there are none, the astronaut's hair found), and glasses
and a beard drawn on rendered and real faces at their landmarks (the detectors find them).

The thresholds were tuned on the identities 6104-6109 (bench/bench_parts.py --seeds 6104,...,6109); the busts here,
7001-7003, are held out, and the bounds asserted are what they measured, less a margin."""

from __future__ import annotations

import numpy as np
import pytest

from basrelief.core.imageio import read_image
from basrelief.face.landmarks import find_landmarks
from basrelief.face.parts import (BACKGROUND, BEARD, CLOTHES, FACE, GLASSES, HAIR, PART_NAMES, Parts, face_axes,
                                  part_areas)
from conftest import ASTRONAUT
from support.groundtruth import bust_parts_in_frame, located_parts, part_scores, render_bust_photo
from support.props import draw_glasses, dressed_bust, paint_beard

HELD_OUT = (7001, 7002, 7003)
SIZE = (701, 841)
# Per part, the least IoU on every held-out bust, frontal, in the 701x841 frame: measured 0.908 (face), 0.876
# (headwear), 0.890 (neck), 0.997 (clothes), 0.999 (background) at the least of the three, less a margin.
LEAST_IOU = {"face": 0.86, "headwear": 0.82, "neck": 0.84, "clothes": 0.99, "background": 0.995}


@pytest.fixture(scope="module")
def busts():
    """Each held-out bust's photo, its true parts (photo pixels), and the parts found with the photo-to-frame
    affine."""
    out = []
    for seed in HELD_OUT:
        truth, parts = render_bust_photo(dressed_bust(np.random.default_rng(seed).standard_normal(100)),
                                         shape=(720, 720))
        found, affine = located_parts(truth.photo, SIZE)
        out.append((truth.photo, parts, found, affine))
    return out


@pytest.fixture(scope="module")
def astronaut():
    return read_image(ASTRONAUT, colour=True)


def test_the_parts_of_held_out_busts_match_their_truth(busts):
    """Face (its bare head and ears with it), the cap and its peak (headwear), the neck, the collar and shoulders
    (clothes) and the background, per pixel in the working frame."""
    for photo, parts, found, affine in busts:
        assert found.labels.shape == SIZE[::-1] and found.labels.dtype == np.int8 and found.names == PART_NAMES
        scores = part_scores(found.labels, bust_parts_in_frame(parts, affine, SIZE), PART_NAMES)
        for name, least in LEAST_IOU.items():
            assert scores[name]["iou"] >= least, (name, scores[name])


def test_a_bust_has_no_hair_glasses_or_beard(busts):
    """The busts are bald under their caps and clean-shaven: nothing of hair, glasses or a beard is found (a few
    pixels of hair at most, where the cap's edge blends into the background)."""
    for photo, parts, found, affine in busts:
        areas = found.areas()
        assert "glasses" not in areas and "beard" not in areas, areas
        assert areas.get("hair", {"share": 0.0})["share"] < 0.002, areas


def test_the_astronaut_has_hair_and_no_glasses_or_beard(astronaut):
    found, affine = located_parts(astronaut, SIZE)
    areas = found.areas()
    assert "glasses" not in areas and "beard" not in areas, areas
    assert areas["hair"]["share"] > 0.08 and areas["face"]["share"] > 0.06, areas
    # Her hair is on her head: above and beside the face, none of it below the chin.
    lm = find_landmarks(astronaut)
    frame_points = lm.points[:, :2] @ np.asarray(affine)[:, :2].T + np.asarray(affine)[:, 2]
    axes = face_axes(frame_points)
    u, v = axes.grid(found.labels.shape)
    hair = found.labels == HAIR
    assert np.mean(v[hair] > 0.0) > 0.6  # most of it above the eyes
    assert np.mean(v[hair] < -0.6) < 0.02  # hardly any below the chin
    assert np.mean(np.abs(u[hair]) < 1.0) > 0.98  # within reach of the head


def test_the_camera_man_has_no_glasses_or_beard():
    """scikit-image's camera man: a grey photo (the skin by its lightness alone) of a face turned to its camera."""
    from skimage.data import camera

    found, _ = located_parts(camera().astype(np.float32) / 255.0, SIZE)
    areas = found.areas()
    assert "glasses" not in areas and "beard" not in areas, areas
    assert areas["face"]["share"] > 0.05 and areas["hair"]["share"] > 0.05, areas


@pytest.mark.parametrize("on", ["bust", "astronaut"])
def test_glasses_drawn_at_the_eyes_are_found(on, busts, astronaut):
    photo = busts[0][0] if on == "bust" else astronaut
    worn, drawn = draw_glasses(photo, find_landmarks(photo).points)
    found, affine = located_parts(worn, SIZE)
    glasses = found.labels == GLASSES
    assert glasses.any(), found.areas()
    drawn_in_frame = Parts(drawn.astype(np.int8)).moved(affine, SIZE).labels == 1
    # What is found is the frame (measured 0.89 on the bust, 0.82 on the astronaut: a strand of hair at her temple
    # and the shadow by her nose join it), and most of the frame is found (0.66 and 0.67: the rims' tops, under the
    # brows, are left out with the brows).
    near = _grown(drawn_in_frame, 3)
    assert np.mean(near[glasses]) > 0.75
    assert np.mean(glasses[drawn_in_frame]) > 0.5
    # Nothing else changes much: the glasses take the face's pixels, not the hair's or the cap's.
    plain = located_parts(photo, SIZE)[0].labels
    assert np.mean(plain[glasses] == FACE) > 0.9


@pytest.mark.parametrize("on", ["bust", "astronaut"])
def test_a_beard_painted_on_the_lower_face_is_found(on, busts, astronaut):
    photo = busts[2][0] if on == "bust" else astronaut  # 7003: its landmarks hold under the beard
    bearded, painted = paint_beard(photo, find_landmarks(photo).points, seed=3)
    found, affine = located_parts(bearded, SIZE)
    beard = found.labels == BEARD
    assert beard.any(), found.areas()
    painted_in_frame = Parts(painted.astype(np.int8)).moved(affine, SIZE).labels == 1
    # What is found is the beard (measured 0.996 on the bust, 0.975 on the astronaut), and most of it is found
    # (0.84 and 0.86).
    assert np.mean(_grown(painted_in_frame, 6)[beard]) > 0.9
    assert np.mean(beard[painted_in_frame]) > 0.65


@pytest.mark.parametrize("seed, yaw", [(7001, 15.0), (6105, 0.0)])
def test_a_beard_as_geometry_is_found_turned_and_round_an_open_mouth(seed, yaw):
    """A beard and moustache as geometry (support.props) with strands in its albedo: turned 15 degrees, the far side
    shows less of it (its share of where a beard grows there is what counts, not its pixels: 7001 was missed so),
    and round a wide open mouth the landmark model puts the lower lip low (the chin's test looks at two places: 6105
    was missed so). The moustache on the upper lip is found with it (face.parts.moustache_mask)."""
    import cv2

    from support.groundtruth import render_bust_photo
    from support.props import PARTS, dress

    truth, parts = render_bust_photo(dress(np.random.default_rng(seed).standard_normal(100), None, ("beard",)),
                                     yaw=yaw)
    from basrelief.core.imageio import srgb_encode

    # As bench_accessories makes its photos: skin-coloured skin, strands in the beard's albedo, sRGB.
    strands = cv2.GaussianBlur(np.random.default_rng(seed).standard_normal(parts.shape).astype(np.float32), (0, 0),
                               sigmaX=0.7, sigmaY=9.0)
    haired = (parts == PARTS.index("beard"))[..., None]
    skin = np.isin(parts, [PARTS.index(k) for k in ("face", "scalp", "neck")])[..., None]
    linear = truth.photo * np.where(skin, np.array([1.0, 0.84, 0.74], np.float32), 1.0)
    linear = linear * np.where(haired, np.clip(1.0 + 0.35 * strands[..., None] / strands.std(), 0.3, 1.7), 1.0)
    photo = srgb_encode(np.clip(linear, 0, 1)).astype(np.float32)
    found, affine = located_parts(photo, SIZE)
    beard = found.labels == BEARD
    true = Parts((parts == PARTS.index("beard")).astype(np.int8)).moved(affine, SIZE).labels == 1
    # measured IoU 0.73 (7001, turned) and 0.74 (6105); none was found before (IoU 0)
    assert (beard & true).sum() / max((beard | true).sum(), 1) > 0.55, found.areas()
    # and the moustache with it: the upper lip, between the nose and the mouth (none of it was found before)
    from basrelief.face.parts import upper_lip

    lip = upper_lip(find_landmarks(photo).points, parts.shape)
    lip_in_frame = Parts(lip.astype(np.int8)).moved(affine, SIZE).labels == 1
    assert np.mean(beard[lip_in_frame]) > 0.8


def test_part_areas_count_pixels_and_shares_of_the_subject():
    labels = np.zeros((10, 10), np.int8)
    labels[:5] = FACE
    labels[5:8] = CLOTHES
    labels[8, :4] = HAIR
    areas = part_areas(labels)
    assert list(areas) == ["background", "face", "hair", "clothes"]  # label order, only the parts present
    assert areas["face"] == {"pixels": 50, "share": round(50 / 84, 4)}
    assert areas["background"] == {"pixels": 16, "share": 0.16}  # of the frame
    assert sum(v["pixels"] for v in areas.values()) == 100
    moved = Parts(labels).moved(np.array([[1.0, 0, 2], [0, 1, 0]]), (12, 10)).labels  # two columns to the right
    assert moved.shape == (10, 12) and np.array_equal(moved[:, 2:], labels) and np.all(moved[:, :2] == BACKGROUND)


def _grown(mask: np.ndarray, radius: int) -> np.ndarray:
    import cv2

    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    return cv2.dilate(mask.astype(np.uint8), k).astype(bool)


def test_a_framed_relief_cuts_its_parts_with_it():
    from dataclasses import replace

    from basrelief.relief.framing import crop_relief
    from test_framing import relief

    whole = relief()
    labels = np.zeros(whole.heights.shape, np.int8)
    labels[whole.mask] = FACE
    labels[:5] = HAIR
    cut = crop_relief(replace(whole, parts=Parts(labels)), (0.2, 0.25, 0.5, 0.5))
    assert cut.parts.labels.shape == cut.heights.shape
    assert np.array_equal(cut.parts.labels, labels[10:30, 6:21])  # the frame's box, as the heights
