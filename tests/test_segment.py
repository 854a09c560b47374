"""The subject's mask: a person's silhouette, a salient animal, a refused blank image."""

from importlib import resources

import numpy as np
import pytest

from basrelief.core.errors import FaceNotFoundError
from basrelief.face import find_landmarks
from basrelief.face.segment import person_probability, subject_mask
from basrelief.core.imageio import read_image


def _photo(name):
    return read_image(resources.files("basrelief") / "assets" / "photos" / name, colour=True)


@pytest.fixture(scope="module")
def astronaut():
    return _photo("astronaut.png")


def test_person_probability_is_a_photo_sized_probability(astronaut):
    p = person_probability(astronaut)
    assert p.shape == astronaut.shape[:2] and p.dtype == np.float32
    assert 0.0 <= p.min() and p.max() <= 1.0


def test_astronaut_mask_covers_hair_and_collar_not_the_background(astronaut):
    sm = subject_mask(astronaut)
    assert sm.kind == "person"
    oval = find_landmarks(astronaut).points  # the face oval the relief used to be cut to
    top, chin, cx = int(oval[:, 1].min()), int(oval[:, 1].max()), int(np.median(oval[:, 0]))
    hair = sm.mask[max(0, top - 30) : top - 8, cx - 20 : cx + 20]  # above the oval's top: her hair
    collar = sm.mask[chin + 15 : chin + 45, cx - 30 : cx + 30]  # below the chin: neck ring and suit collar
    assert hair.mean() > 0.9 and collar.mean() > 0.9  # measured 1.0, 1.0
    assert not sm.mask[:40, :40].any() and not sm.mask[:40, -40:].any()  # flag and shuttle corners


def test_the_cat_close_up_is_the_whole_frame_not_a_person():
    cat = _photo("chelsea.png")
    sm = subject_mask(cat)
    assert sm.kind != "person"  # the selfie network says 91 % "person"; no human face is in it
    # Its salient region (58 % of the frame) runs off the top, bottom and left sides and cut through an eye and an
    # ear: a close-up, whose subject only the frame bounds.
    assert sm.kind == "frame" and sm.mask.all()


@pytest.mark.slow
def test_a_cup_on_its_table_is_a_salient_subject():
    from skimage import data

    cup = data.coffee().astype(np.float32) / 255.0  # a cup on a saucer, the table running off the bottom edge
    sm = subject_mask(cup)
    assert sm.kind == "salient"
    assert sm.mask[90:150, 240:340].all()  # the coffee in the cup
    for corner in (sm.mask[:20, :20], sm.mask[:20, -20:], sm.mask[-20:, :20], sm.mask[-20:, -20:]):
        assert not corner.any()  # measured: the cup, 20 % of the frame (GrabCut's start seeded: the same every run)
    assert np.array_equal(subject_mask(cup).mask, sm.mask)


@pytest.mark.parametrize("value", [0.0, 0.5, 1.0])
def test_a_uniform_image_has_nothing_to_sculpt(value):
    rng = np.random.default_rng(3)
    img = np.full((240, 320, 3), value, np.float32) + rng.normal(0, 0.002, (240, 320, 3)).astype(np.float32)
    with pytest.raises(FaceNotFoundError, match="nothing to sculpt in blank.png"):
        subject_mask(np.clip(img, 0, 1), source="blank.png")
