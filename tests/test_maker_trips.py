"""Issue 28, "What a maker trips over": each case as a maker meets it, on the bundled photos.

A small photo, several faces, an upside-down photo, a face index that is not there, an output that cannot
be written, a depth map that is no depth map, shape from shading without a mask, the --help texts and a batch
rerun with other options: each must say what happened (a warning, a usage error) instead of quietly making
something else.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from basrelief import cli
from basrelief.face.detect import detect_faces
from basrelief.face.landmarks import NOSE_TIP, find_landmarks
from basrelief.face.segment import person_probability, subject_mask
from basrelief.imageio import read_image
from basrelief.options import run_config
from basrelief.pipeline import make_relief
from conftest import ASTRONAUT

SMALL = "281x337"  # a small working frame: the same code, a fifth of the pixels
FAST = ["--frame-size", SMALL, "--no-mesh", "--no-sheet"]
USAGE = 2


def run_main(argv, capsys) -> tuple[int, list[str]]:
    """``basrelief argv`` in this process: (exit code, stderr lines)."""
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    return rc, capsys.readouterr().err.strip().splitlines()


def save(path: Path, rgb: np.ndarray) -> Path:
    Image.fromarray((np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8)).save(path)
    return path


@pytest.fixture(scope="module")
def astronaut() -> np.ndarray:
    return read_image(ASTRONAUT, colour=True)


@pytest.fixture(scope="module")
def two_people(astronaut) -> np.ndarray:
    """The astronaut and, beside her, a 0.75 copy of her photo: the selfie model makes one piece of the two."""
    small = cv2.resize(astronaut, (384, 384), interpolation=cv2.INTER_AREA)
    canvas = np.zeros((512, 896, 3), np.float32)
    canvas[:, :512] = astronaut
    canvas[128:, 512:] = small
    return canvas


# ------------------------------------------------------------------------------ 7: a photo too small

def test_a_tiny_photo_is_said_to_be_magnified(astronaut, tmp_path, capsys):
    tiny = save(tmp_path / "tiny.png", cv2.resize(astronaut, (64, 64), interpolation=cv2.INTER_AREA))
    rc, err = run_main(["make", tiny, "-o", tmp_path / "r", *FAST], capsys)
    assert rc == 0, err
    warned = [w for w in json.loads((tmp_path / "r" / "report.json").read_text())["warnings"] if "64x64" in w]
    assert len(warned) == 1 and "281x337" in warned[0], warned
    assert any("64x64" in line for line in err)  # and on stderr
    rc, err = run_main(["make", ASTRONAUT, "-o", tmp_path / "a", *FAST], capsys)
    assert rc == 0 and not any("magnifies" in line for line in err), err  # the bundled photo is large enough


def test_a_speck_of_noise_is_said_to_be_magnified(tmp_path, capsys):
    noise = np.random.default_rng(28).random((12, 12, 3))
    rc, err = run_main(["make", save(tmp_path / "n.png", noise), "-o", tmp_path / "r", *FAST], capsys)
    assert rc == 0, err
    assert any("12x12" in line and "281x337" in line for line in err), err


# ------------------------------------------------------------------------------ 8: several faces

def test_the_other_person_is_left_out_of_the_silhouette(two_people):
    faces = detect_faces(two_people)
    assert len(faces) == 2 and faces[0].centre[0] < 512 < faces[1].centre[0]
    nose = find_landmarks(two_people).points[NOSE_TIP, :2]
    together = person_probability(two_people) > 0.5
    mask = subject_mask(two_people, nose=nose, face=(faces[0].centre, faces[0].size),
                        others=[(faces[1].centre, faces[1].size)]).mask
    (ox, oy), (mx, my) = np.round(faces[1].centre).astype(int), np.round(faces[0].centre).astype(int)
    assert together[oy, ox] and together[:, 650:].mean() > 0.3  # the selfie model sees both people
    assert mask[my, mx] and not mask[oy, ox]
    assert mask[:, 650:].mean() < 0.01  # nothing of the second person's body either
    assert mask[:, :300].mean() > 0.5  # while the astronaut's own bust is whole


def test_several_faces_are_counted_in_a_warning(two_people):
    relief = make_relief(two_people, run_config({"frame_size": SMALL}).pipeline)
    said = [w for w in relief.warnings if "2 faces" in w]
    assert len(said) == 1 and "--face" in said[0], relief.warnings


# ------------------------------------------------------------------------------ 10: --face N out of range

def test_a_face_index_that_is_not_there_is_a_usage_error(tmp_path, capsys):
    rc, err = run_main(["make", ASTRONAUT, "-o", tmp_path / "r", "--face", "3", *FAST], capsys)
    assert rc == USAGE, err
    assert len(err) == 1 and "1 face(s)" in err[0] and "--face 3" in err[0], err
    assert not (tmp_path / "r").exists()
