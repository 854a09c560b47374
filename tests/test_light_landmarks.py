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
from basrelief.prior.fit import _landmark_model, fit_face, solve_coefficients
from basrelief.prior.landmark_response import (LIGHT_NOISE_MODES, N_LIGHT_FEATURES, LandmarkResponse,
                                               landmark_response, learn_light_noise, learn_response, light_features)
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


def test_the_light_noise_is_learned_as_it_was_made():
    """Faces whose points each move between lights along two patterns of their own amplitude, beyond a light term:
    what is learned spans those two patterns, and is as large against the landmarks' residual as they are."""
    rng = np.random.default_rng(2)
    k, n_faces, n_lights = 468, 40, 8
    modes = np.zeros((k, 3, 2))
    modes[:, :2, :] = rng.normal(0, 1, (k, 2, 2))
    modes /= np.linalg.norm(modes.reshape(-1, 2), axis=0)  # unit patterns, x and y only
    none = LandmarkResponse(np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((57, k, 3)), np.ones(k),
                            np.zeros((N_LIGHT_FEATURES, k, 3)))
    face = np.repeat(np.arange(n_faces), n_lights)
    amplitude = rng.normal(0, [3.0, 2.0], (len(face), 2))  # cm along each pattern
    offsets = (rng.normal(0, 0.3, (n_faces, k, 3))[face]  # each face's own constant offset: not the light's
               + np.einsum("kcm,nm->nkc", modes, amplitude) + rng.normal(0, 0.02, (len(face), k, 3)))
    lights = np.tile([0.0, 0.0, 1.0], (len(face), 1))
    learned = learn_light_noise(none, offsets, np.zeros(len(face)), lights, face, modes=2).light_noise
    assert learned.shape == (k, 3, 2) and np.all(learned[:, 2] == 0.0)
    basis = np.linalg.qr(learned.reshape(-1, 2))[0]
    assert np.linalg.norm(basis.T @ modes.reshape(-1, 2), axis=0).min() > 0.98  # the same two patterns
    r2 = np.mean(offsets[..., 0] ** 2 + offsets[..., 1] ** 2, axis=0) / 2  # each point's residual, as learn_response's
    unit = 1.0 / np.mean(1.0 / (r2 + 0.15**2))  # the noise a weight of 1 stands for
    assert np.linalg.norm(learned.reshape(-1, 2), axis=0) * np.sqrt(unit) == pytest.approx([3.0, 2.0], rel=0.25)


def test_the_bundled_response_holds_the_light_noise():
    noise = landmark_response().light_noise
    assert noise.shape == (468, 3, LIGHT_NOISE_MODES)
    assert np.all(noise[:, 2] == 0.0)  # x and y: the fit reads no z
    sizes = np.linalg.norm(noise.reshape(-1, LIGHT_NOISE_MODES), axis=0)
    assert np.all(np.diff(sizes) <= 1e-6) and sizes[0] > 3.0  # leading first, and larger than one point's noise


def test_the_coefficients_are_the_generalised_least_squares_solution():
    """The Woodbury solve equals the dense one: the points' noise C = sigma^2 (W^-1 + N N^T) over x and y."""
    model = _landmark_model(100, 0, 1.0, False, True, light_noise=1.0)
    rng = np.random.default_rng(3)
    residual = rng.normal(0, 0.3, (468, 3))
    sigma, prior = 1.5, 0.25
    w, _ = solve_coefficients(model, residual, np.eye(3), np.array([1.0, 1.0, 0.0]), np.zeros(0),
                              landmark_sigma=sigma, identity_prior=prior, expression_l2=0.1, expression_l1=0.1)
    j = model.basis[:, :2, :].reshape(-1, model.basis.shape[-1])  # x, y rows
    n = model.light_noise[:, :2, :].reshape(-1, model.light_noise.shape[-1])
    cov = np.diag(np.repeat(1.0 / model.weights, 2)) + n @ n.T
    hess = j.T @ np.linalg.solve(cov, j) / sigma**2 + prior * np.eye(j.shape[1])
    dense = np.linalg.solve(hess, j.T @ np.linalg.solve(cov, residual[:, :2].ravel()) / sigma**2)
    assert np.allclose(w, dense, rtol=1e-6, atol=1e-8)


def test_the_fit_weighing_the_light_noise_follows_the_light_less():
    """A held-out face (5005) under the paper's six Fig. 11 lights: the fitted head's landmark vertices spread
    less across them, and its identity moves less, when the fit weighs half the light's noise."""
    mesh = ict_face(np.random.default_rng(5005).standard_normal(100))
    cases = []
    for az, el in ((0, 0), (0, 20), (-15, 20), (15, 20), (-25, 0), (25, 0)):
        photo, _ = render_head_photo(mesh, light=geometry.yale_light(az, el), ambient=0.35)
        photo = srgb_encode(photo)
        points = find_landmarks(photo).points
        cases.append((points, landmark_light(photo @ geometry.LUMA, points)))

    def spread(noise: bool) -> tuple[float, float]:
        fits = [fit_face(points, light=light, light_noise=0.5 if noise else 0.0) for points, light in cases]
        at = np.stack([f.landmarks[:, :2] for f in fits])
        identity = np.stack([f.identity for f in fits])
        return (float(np.sqrt(((at - at.mean(0)) ** 2).sum(-1).mean())), float(np.sqrt(identity.var(0).sum())))

    (with_noise, id_with), (without, id_without) = spread(True), spread(False)
    assert with_noise < 0.85 * without, (with_noise, without)  # 0.83 against 1.11 px
    assert id_with < 0.75 * id_without, (id_with, id_without)  # 0.20 against 0.32
