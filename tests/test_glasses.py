"""Glasses (issue 26): ``--glasses keep`` stands the frames found on the relief in front of the eyes, ``remove`` leaves
the eyes as the face has them. A held-out ICT face (identity 7001, never tuned on) rendered as a photo, with dark
frames drawn at its landmarks (support.props.draw_glasses), against the same photo without them."""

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
    return made, rims & made["clean"].mask


def test_kept_glasses_stand_in_front_of_the_eyes(reliefs):
    made, rims = reliefs
    raised = made["keep"].heights - made["remove"].heights  # the same photo, the frames kept or left out
    # Most of the drawn rims (their tops too, which the finder misses along the brows) stand out...
    assert np.mean(raised[rims] > 0.02 * DEPTH) > 0.6
    assert np.median(raised[rims]) > 0.04 * DEPTH
    # ...and the face away from them is the face: below the eyes' band nothing moves.
    band = cv2.dilate(rims.astype(np.uint8), np.ones((25, 25), np.uint8)) > 0
    away = made["clean"].mask & ~band
    assert np.abs(raised[away]).max() < 0.01 * DEPTH
    assert made["keep"].heights.max() == pytest.approx(SIZE[0] / 50, rel=1e-4)  # still 50:1


def test_removed_glasses_leave_the_eyes_as_the_face_has_them(reliefs):
    made, rims = reliefs
    band = (cv2.dilate(rims.astype(np.uint8), np.ones((15, 15), np.uint8)) > 0) & made["clean"].mask
    diff = made["remove"].heights - made["clean"].heights
    assert np.sqrt(np.mean(diff[band] ** 2)) < 0.03 * DEPTH  # within 3 % of the depth of the face without glasses
    assert np.median(diff[rims]) < 0.01 * DEPTH  # no frame left standing


def test_glasses_are_found_and_reported(reliefs):
    made, _ = reliefs
    assert "glasses" in made["keep"].parts.areas()
    assert made["clean"].parts is not None and "glasses" not in made["clean"].parts.areas()


def test_the_glasses_option_is_checked():
    assert run_config({"glasses": "remove"}).pipeline.glasses == "remove"
    assert run_config({}).pipeline.glasses == "keep"
    with pytest.raises(ConfigError, match="glasses"):
        run_config({"glasses": "hide"})
