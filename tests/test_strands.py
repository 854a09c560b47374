"""Hair and beard carved into strands along their flow (issue 26, step 3: prior/strands.py): the strands run the way
the photo's hair runs, fall from the crown where the photo shows no flow, stay on the hair and fade in from its
edge, and in the pipeline change the hair alone (``hair="smooth"`` leaves them out)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from basrelief.commands.make import EXAMPLE_PHOTO
from basrelief.config import PipelineConfig
from basrelief.core.errors import ConfigError
from basrelief.core.imageio import read_image
from basrelief.prior.strands import STRAND_SHARE, STRAND_SPACING, carved_strands
from basrelief.relief.pipeline import make_relief

UNIT = 200.0  # face height, pixels: strands 6 px apart
SPACING = STRAND_SPACING * UNIT
DEPTH = 14.0  # the relief's depth, pixels (701 px at 50:1)


@pytest.fixture(scope="module")
def astronaut():
    return read_image(EXAMPLE_PHOTO, colour=True)


def _orientation(h: np.ndarray, where: np.ndarray) -> np.ndarray:
    """Per pixel of ``where``, the direction the ridges of ``h`` run (radians in [0, pi), image axes: x right, y down):
    the structure tensor's minor axis over a few strands."""
    gx = cv2.Sobel(h, cv2.CV_32F, 1, 0)
    gy = cv2.Sobel(h, cv2.CV_32F, 0, 1)
    blur = lambda a: cv2.GaussianBlur(a, (0, 0), 2 * SPACING)  # noqa: E731
    exx, exy, eyy = blur(gx * gx), blur(gx * gy), blur(gy * gy)
    across = 0.5 * np.arctan2(2 * exy, exx - eyy)  # the gradient's direction
    return np.mod(across + np.pi / 2, np.pi)[where]


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles between undirected directions, degrees in [0, 90]."""
    d = np.abs(np.mod(a - b, np.pi))
    return np.degrees(np.minimum(d, np.pi - d))


def _disc(shape, centre, radius) -> np.ndarray:
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    return (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 < radius ** 2


def test_strands_follow_the_hair_the_photo_shows():
    """Hair combed at 30 degrees (stripes in the photo 1.5 strand spacings apart): the strands run at 30 degrees
    (measured: 0.8 degrees median), evenly deep (a swing of 0.96 of the share), inside the hair alone."""
    shape, angle = (300, 300), np.radians(30.0)
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float32)
    across = -xx * np.sin(angle) + yy * np.cos(angle)  # the coordinate across the combing
    photo = (0.4 + 0.1 * np.sin(2 * np.pi * across / (1.5 * SPACING))).astype(np.float32)
    hair = _disc(shape, (150, 150), 110)
    h = carved_strands(photo, hair, eyes=np.array([150.0, 400.0]), up=np.array([0.0, -1.0]), unit=UNIT,
                       relief_depth=DEPTH)
    inner = _disc(shape, (150, 150), 80)
    assert np.median(_angle(_orientation(h, inner), np.full(inner.sum(), angle))) < 8.0
    assert np.all(h[~hair] == 0)  # nothing off the hair
    swing = np.percentile(h[inner], 95) - np.percentile(h[inner], 5)
    assert 0.6 * STRAND_SHARE * DEPTH < swing <= STRAND_SHARE * DEPTH + 1e-6


def test_strands_fall_from_the_crown_where_the_photo_shows_no_flow():
    """A plain hair mass over the head (no texture in the photo at all): the strands still cover it, and run away
    from the crown above the eyes, not across."""
    shape = (320, 400)
    eyes, up = np.array([200.0, 300.0]), np.array([0.0, -1.0])
    crown = eyes + 0.9 * UNIT * up
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float32)
    hair = (np.hypot(xx - crown[0], yy - crown[1]) < 170) & (yy < 250)
    h = carved_strands(np.full(shape, 0.3, np.float32), hair, eyes, up, UNIT, DEPTH)
    inner = cv2.erode(hair.astype(np.uint8), np.ones((41, 41), np.uint8)).astype(bool)
    inner &= np.hypot(xx - crown[0], yy - crown[1]) > 60  # the crown itself has no one direction
    radial = np.arctan2(yy - crown[1], xx - crown[0])[inner]
    assert np.median(_angle(_orientation(h, inner), radial)) < 10.0  # measured 2.9 degrees
    assert np.percentile(np.abs(h[inner]), 75) > 0.2 * STRAND_SHARE * DEPTH  # not left bare: measured 0.47


def test_strands_fade_in_from_the_edge_of_the_hair():
    shape = (300, 300)
    rng = np.random.default_rng(3)
    photo = cv2.GaussianBlur(rng.random(shape).astype(np.float32), (0, 0), 1.0)
    hair = _disc(shape, (150, 150), 110)
    h = carved_strands(photo, hair, np.array([150.0, 400.0]), np.array([0.0, -1.0]), UNIT, DEPTH)
    edge = hair & ~cv2.erode(hair.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert np.abs(h[edge]).max() < 0.05 * STRAND_SHARE * DEPTH  # measured 0.038: a pixel into the fade


def test_strands_cut_the_mass_without_reshaping_it():
    """Hair as a photo shows it, streaks of every width running down: the strands carry nothing coarser than a strand
    (prior.strands.UNDULATION). Blurred over one strand spacing, what is left of them is 0.6 % of their RMS
    (measured; 2.5 % before the swells were taken off, which reshaped the mass under them)."""
    shape = (300, 300)
    rng = np.random.default_rng(5)
    streaks = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), sigmaX=1.5, sigmaY=12.0)
    photo = (0.4 + 0.1 * streaks / streaks.std()).astype(np.float32)
    hair = _disc(shape, (150, 150), 110)
    h = carved_strands(photo, hair, np.array([150.0, 400.0]), np.array([0.0, -1.0]), UNIT, DEPTH)
    inner = _disc(shape, (150, 150), 100)
    coarse = cv2.GaussianBlur(h, (0, 0), SPACING)
    assert np.std(coarse[inner]) < 0.012 * np.std(h[inner])
    swing = np.percentile(h[inner], 95) - np.percentile(h[inner], 5)
    assert swing > 0.6 * STRAND_SHARE * DEPTH  # the strands themselves keep their depth


def test_no_hair_no_strands():
    h = carved_strands(np.full((100, 100), 0.5, np.float32), np.zeros((100, 100), bool), np.array([50.0, 50.0]),
                       np.array([0.0, -1.0]), UNIT, DEPTH)
    assert not h.any()


def test_the_astronauts_bob_is_carved_and_her_face_is_not(astronaut):
    """The default relief against ``hair="smooth"``: the strands' band (1-3 px) in the hair is 3.6 times as strong
    (measured), and the face's is what it was (1.000 of it: the relief is scaled to its depth again, so not to the
    bit)."""
    from support.groundtruth import band_pass

    from basrelief.face.parts import FACE, HAIR

    carved = make_relief(astronaut, PipelineConfig())
    smooth = make_relief(astronaut, PipelineConfig(hair="smooth"))
    labels = np.asarray(carved.parts.labels)

    def inside(part):
        return cv2.erode((labels == part).astype(np.uint8), np.ones((25, 25), np.uint8)).astype(bool) & carved.mask

    hair, face = inside(HAIR), inside(FACE)
    detail_c = band_pass(carved.heights, carved.mask, (1.0, 3.0))
    detail_s = band_pass(smooth.heights, smooth.mask, (1.0, 3.0))
    assert np.std(detail_c[hair]) > 3.0 * np.std(detail_s[hair])
    assert abs(np.std(detail_c[face]) / np.std(detail_s[face]) - 1.0) < 0.03


def test_the_hair_option_is_checked():
    with pytest.raises(ConfigError, match="hair must be one of carved, smooth"):
        PipelineConfig(hair="curly")


def test_over_the_hair_the_fused_relief_is_its_mass_not_the_recovered_detail(astronaut):
    """The photo's hair is strands of colour, which the shape recovery reads as grooves and bumps: over the hair the
    fused relief takes the prior's low-pass alone (relief.pipeline._fine_bands), its texture the strands'. Without
    strands, the fused relief's 1-2 px band correlates with the recovered detail's 0.08 inside the hair (0.67 before)
    and 0.65 in the face, as before (measured)."""
    from basrelief.face.parts import FACE, HAIR

    r = make_relief(astronaut, PipelineConfig(hair="smooth"))
    labels = np.asarray(r.parts.labels)

    def inside(k):
        return cv2.erode((labels == k).astype(np.uint8), np.ones((31, 31), np.uint8)).astype(bool) & r.mask

    def band(a):
        return cv2.GaussianBlur(a, (0, 0), 1.0) - cv2.GaussianBlur(a, (0, 0), 2.0)

    fused, detail = band(r.heights), band(r.images["detail"])
    hair, face = inside(HAIR), inside(FACE)
    assert np.corrcoef(fused[hair], detail[hair])[0, 1] < 0.3
    assert np.corrcoef(fused[face], detail[face])[0, 1] > 0.5


def test_over_a_beard_the_fused_relief_is_its_mass_not_the_recovered_detail(astronaut):
    """A beard is strands of colour too (a beard painted on the astronaut at her landmarks, support.props.paint_beard):
    over it, as over the hair, the fused relief keeps neither finer band (relief.pipeline._fine_bands). Without
    strands, the fused relief's 1-2 px band against the recovered detail's (their standard deviations' ratio) is 0.13
    of the face's over the beard (0.57 before), the face's own the same (13.4 and 13.6; measured)."""
    from support.props import paint_beard

    from basrelief.face.landmarks import find_landmarks
    from basrelief.face.parts import BEARD, FACE

    bearded, _ = paint_beard(astronaut, find_landmarks(astronaut).points, seed=3)
    r = make_relief(bearded, PipelineConfig(hair="smooth"))
    labels = np.asarray(r.parts.labels)

    def inside(k, side):
        return cv2.erode((labels == k).astype(np.uint8), np.ones((side, side), np.uint8)).astype(bool) & r.mask

    def band(a):
        return cv2.GaussianBlur(a, (0, 0), 1.0) - cv2.GaussianBlur(a, (0, 0), 2.0)

    fused, detail = band(r.heights), band(r.images["detail"])
    beard, face = inside(BEARD, 15), inside(FACE, 31)
    assert beard.sum() > 1000, "the painted beard was not found"
    kept = [np.std(fused[m]) / np.std(detail[m]) for m in (beard, face)]
    assert kept[0] < 0.3 * kept[1], kept
