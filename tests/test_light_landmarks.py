"""The photo's light read at the landmarks, and the fit told it (issue 31): the landmark model's points move toward
the light, and the fit's learned response takes that move off. On renders of a held-out ICT face (seed 5004: the
response was learned on seeds 0-23 and 1000-1007) with known lights."""

from __future__ import annotations

import numpy as np
import pytest

from basrelief.core import geometry
from basrelief.core.imageio import srgb_decode, srgb_encode
from basrelief.face.landmarks import FOREHEAD, find_landmarks
from basrelief.heads.models import ict_face
from basrelief.heads.photo import render_head_photo
from basrelief.prior.fit import fit_face
from basrelief.prior.landmark_response import N_LIGHT_FEATURES, landmark_response, learn_response, light_features
from basrelief.prior.shading import landmark_light, landmark_normals

SEED = 5004
# Yale's (azimuth, elevation): frontal, raised (two of the paper's Fig. 11 lights), from the side, a hard window.
LIGHTS = ((0, 0), (0, 20), (-25, 0), (40, 10))


@pytest.fixture(scope="module")
def photos():
    """{light: (grey sRGB photo, the landmark model's points)} of one face, one camera."""
    mesh = ict_face(np.random.default_rng(SEED).standard_normal(100))
    out = {}
    for az, el in LIGHTS:
        photo, _ = render_head_photo(mesh, light=geometry.yale_light(az, el), ambient=0.2 if az == 40 else 0.35)
        photo = srgb_encode(photo)
        out[(az, el)] = (photo @ geometry.LUMA, find_landmarks(photo).points)
    return out


def test_srgb_decoding_undoes_the_encoding():
    x = np.linspace(0.0, 1.0, 101)
    assert np.allclose(srgb_decode(srgb_encode(x)), x, atol=1e-6)
    assert srgb_encode(np.array([0.5]))[0] == pytest.approx(0.7354, abs=1e-3)  # mid grey is encoded bright


def test_the_face_mesh_on_the_landmarks_faces_the_viewer(photos):
    grey, points = photos[(0, 0)]
    n = landmark_normals(points)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-6)
    assert (n[:, 2] >= 0).all()
    assert np.median(n[:, 2]) > 0.6  # a frontal face: most of it faces the camera
    assert n[FOREHEAD, 2] > 0.85 and abs(n[FOREHEAD, 0]) < 0.3  # the forehead's middle, straight at it


def test_the_light_is_found_at_the_landmarks(photos):
    errors = []
    for (az, el), (grey, points) in photos.items():
        found = landmark_light(grey, points)
        assert found is not None, f"no light found under az {az} el {el}"
        errors.append(np.degrees(np.arccos(np.clip(found @ geometry.yale_light(az, el), -1.0, 1.0))))
    assert np.median(errors) < 10.0, errors
    assert max(errors) < 20.0, errors
    # the side a side light comes from is never mistaken
    assert landmark_light(*photos[(-25, 0)])[0] > 0.2 and landmark_light(*photos[(40, 10)])[0] < -0.3


def test_a_dark_photo_has_no_light():
    grey, points = np.zeros((512, 512), np.float32), np.zeros((468, 3))
    points[:, :2] = np.random.default_rng(0).uniform(100, 400, (468, 2))
    assert landmark_light(grey, points) is None


def test_the_light_term_is_learned_as_it_was_made():
    rng = np.random.default_rng(1)
    n, k = 400, 468
    lights = np.stack([geometry.yale_light(a, e) for a, e in rng.uniform([-45, -15], [45, 35], (n, 2))])
    truth = rng.normal(0, 0.1, (N_LIGHT_FEATURES, k, 3))
    features = np.stack([light_features(l) for l in lights])
    yaw = rng.uniform(-15, 15, n)
    offsets = 0.05 + np.tensordot(features, truth, 1) + rng.normal(0, 0.01, (n, k, 3))
    learned = learn_response(offsets, yaw, np.zeros((n, 57)), lights)
    assert np.abs(learned.light_delta - truth).max() < 0.05 * np.abs(truth).max() + 0.03
    assert np.allclose(learned.bias, 0.05, atol=0.02)
    assert np.allclose(learn_response(offsets, yaw, np.zeros((n, 57))).light_delta, 0.0)  # no light given: no term


def test_the_bundled_response_moves_the_points_toward_the_light():
    r = landmark_response()
    assert r.light_delta.shape == (N_LIGHT_FEATURES, 468, 3)
    def moved(az, el):  # the reports' move (468, 3), cm, under a light against a frontal one
        return np.tensordot(light_features(geometry.yale_light(az, el)), r.light_delta, 1)

    assert moved(0, 20)[:, 1].mean() > 0.03  # a raised light lifts the points (a millimetre or more)
    for az in (-25, 25):  # a side light moves them, one by one, as much
        assert np.sqrt((moved(az, 0)[:, :2] ** 2).sum(axis=1).mean()) > 0.03


def test_the_fit_told_the_light_follows_it_less(photos):
    """The fitted head's landmark vertices under the frontal and the raised light: closer together when the fit is
    told each photo's light than when it is not."""
    def spread(told: bool):
        a, b = [fit_face(points, light=landmark_light(grey, points) if told else None).landmarks[:, :2]
                for grey, points in (photos[(0, 0)], photos[(0, 20)])]
        return float(np.sqrt(((a - b) ** 2).sum(axis=1).mean()))

    assert spread(True) < 0.8 * spread(False), (spread(True), spread(False))
