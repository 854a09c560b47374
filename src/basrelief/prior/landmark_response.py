"""How the landmark model's 468 points respond to an ICT face, learned from renders of training faces:
the observation model the fit (:mod:`.fit`) inverts instead of taking each point for its vertex.

MediaPipe's landmarks are not the ICT vertices they are mapped to (:func:`~basrelief.relight.template.
landmark_vertices`): on renders of ICT faces with known geometry they lie millimetres from them, and much of
that is systematic -- the same for every face (a landmark that sits a little lower on every nose), or following
the expression (the landmark model under-reports a frown). A fit that takes the points at face value explains
that bias with spurious shape: on neutral faces it fires jawOpen and mouthStretch and ends further from the
truth than the mean face (bench/README.md, "Tuning record": the landmark response).

So the fit models an observed landmark, in the head frame, as

    o_k = m_k + b_k + a_k yaw + L_k f(l) + B_k w + (E_k + D_k) e,

with ``b`` (468, 3) the mean offset, ``a`` (468, 3) its change with the head's turn (per radian), ``L`` (5, 468, 3)
its change with the photo's light and ``D`` (57, 468, 3) the expression-dependent offset, learned by ridge
regression of the offsets ``o - v`` (:meth:`~basrelief.training.fit_observations.Observations.offsets`) on the true
yaw, the light and the expression weights over training renders. The yaw term matters most: the landmark model
exaggerates a turn by a degree or more, a pose off by 2 degrees costs more depth error than the whole identity fit
wins, and a yaw-free mean offset can only split the difference between the yaws it is learned at. Each landmark is
then weighted by how reliable it is after that, ``weight_k ~ 1 / (r_k^2 + floor^2)`` with ``r_k`` its RMS (x, y)
residual (the face oval, which slides along the silhouette, and the eyelids come out least reliable). This is the
"learn what the sensor reports" step of discriminative-plus-generative face fitting (cf. Saragih et al. 2011,
"Deformable model fitting by regularized landmark mean-shift": per-landmark reliability), kept linear so the fit
stays a closed-form least-squares problem.

The light term is there because the points move toward the light: between the paper's Fig. 11 lights they sit a
few pixels apart (up under a raised light, toward the side a side light comes from), the fitted head's pitch and
proportions followed them, and the relief changed with the light. ``f(l)`` (:func:`light_features`) is the light's
direction in the head frame to second order, ``(x, y, xy, x^2, y^2)``: 0 for a frontal light. The light is the one
:func:`~basrelief.prior.shading.landmark_light` finds on the photo, in training as in use, so the term learns what
the points do under the light the fit will be told, the estimate's own bias included.

What the light term cannot predict is how *this* face's points move: between the six Fig. 11 lights the eyes of one
tuning face spread 5-7.5 px further apart and its nose tip slid 7 px, where another's hardly moved, and a fit told the
mean move turned the first head by up to 2 degrees either way. So the table also holds that spread as noise:
``light_noise`` (468, 3, K), the leading modes of the points' moves between lights on one face, after the light term
(renders of each training identity under several lights, :func:`learn_light_noise`). It is in units of the landmarks'
own residual noise, the one a weight of 1 stands for, so a fit asked to (``fit_face(light_noise=...)``, the share of
it assumed) scales it by the noise it assumes (``landmark_sigma``) and weighs the points by it as correlated noise
(generalised least squares, :func:`~basrelief.prior.fit.solve_coefficients`): a pattern of moves the light makes on
some faces and not others then shapes and turns the head less. It is not the default: the same patterns hold some of
the face's own proportions, and the fit knows them less well for it (bench/README.md, "Tuning record": the light's
noise).

The table is ``assets/template/fit_response.npz``;
:func:`basrelief.training.fit_observations.regenerate_response` makes it again from renders of the
training identities (seeds 0-23 and 1000-1007, random expressions; the fit's held-out faces are 5000 on,
and the paper's Fig. 10 expressions are none of its cases) at yaw 0 and 15 either way, each case under a light of
its own -- about 4 minutes on one core; :func:`basrelief.training.fit_observations.regenerate_light_noise` adds its
``light_noise`` (the same identities, neutral, each under eight random lights at each turn: 2.5 minutes).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

RESPONSE_FILE = Path(__file__).resolve().parent.parent / "assets" / "template" / "fit_response.npz"
TRAINING_SEEDS = tuple(range(0, 24)) + tuple(range(1000, 1008))
TRAINING_YAWS = (0.0, 15.0, -15.0)  # degrees: each case at each turn


@dataclass(frozen=True, eq=False)
class LandmarkResponse:
    """``bias`` (468, 3) cm, ``yaw_delta`` (468, 3) cm per radian of yaw, ``expression_delta``
    (57, 468, 3) cm per unit weight, ``reliability`` (468,) landmark weights with mean 1, ``light_delta``
    (5, 468, 3) cm per unit of each of :func:`light_features`, ``light_noise`` (468, 3, K) the modes of what the
    light term leaves, in units of the residual a weight of 1 stands for (K = 0: none; see the module docstring).
    All in the head frame."""

    bias: np.ndarray
    yaw_delta: np.ndarray
    expression_delta: np.ndarray
    reliability: np.ndarray
    light_delta: np.ndarray
    light_noise: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((468, 3, 0)))


N_LIGHT_FEATURES = 5
# The light's noise modes kept: the first 20 of the moves' covariance hold 99.6 % of it on the training renders, and 20
# and 40 gave the same spread across the six lights (bench/README.md, "Tuning record": the light's noise).
LIGHT_NOISE_MODES = 20
FLOOR = 0.15  # cm added in quadrature to every landmark's residual, so no landmark's weight runs away


def light_features(light_in_head: np.ndarray | None) -> np.ndarray:
    """``(x, y, xy, x^2, y^2)`` of a unit light direction in the head frame (5,): the light term's variables, 0 for
    a light from straight ahead, and for an unknown light (None)."""
    if light_in_head is None:
        return np.zeros(N_LIGHT_FEATURES)
    x, y = float(light_in_head[0]), float(light_in_head[1])
    return np.array([x, y, x * y, x * x, y * y])


def learn_response(offsets: np.ndarray, yaw: np.ndarray, expression: np.ndarray, light: np.ndarray | None = None,
                   ridge: float = 10.0, floor: float = FLOOR) -> LandmarkResponse:
    """Fit the observation model to training offsets.

    Parameters
    ----------
    offsets : (N, 468, 3) observed minus true landmark positions, head frame, cm
    yaw : (N,) the cases' true yaw, degrees (:func:`~basrelief.core.geometry.head_rotation`'s)
    expression : (N, 57) the cases' true expression weights
    light : (N, 3) the cases' lights in the head frame, as the fit will be told them (None: all frontal, no term)
    ridge : Tikhonov weight on ``D`` (in units of cases): a blend shape seen in few cases keeps a
        small response rather than one fitted to their noise
    floor : cm added in quadrature to every landmark's residual, so no landmark's weight runs away

    Returns
    -------
    LandmarkResponse
    """
    n = len(offsets)
    f = np.zeros((n, N_LIGHT_FEATURES)) if light is None else np.stack([light_features(l) for l in light])
    x = np.column_stack([np.ones(n), np.radians(yaw), f, expression])  # (N, 64)
    y = offsets.reshape(n, -1)  # (N, 1404)
    reg = ridge * np.eye(x.shape[1])
    shared = 2 + N_LIGHT_FEATURES  # the mean offset, the yaw and light terms are seen in every case: not shrunk
    reg[:shared, :shared] = 0.0
    if light is None:  # no light seen: its columns are 0, and held at 0
        reg[2:shared, 2:shared] = np.eye(N_LIGHT_FEATURES)
    beta = np.linalg.solve(x.T @ x + reg, x.T @ y)  # (64, 1404)
    resid = (y - x @ beta).reshape(offsets.shape)
    r2 = np.mean(resid[..., 0] ** 2 + resid[..., 1] ** 2, axis=0) / 2  # per-axis x, y variance
    rel = 1.0 / (r2 + floor**2)
    k = offsets.shape[1]
    return LandmarkResponse(beta[0].reshape(k, 3), beta[1].reshape(k, 3), beta[shared:].reshape(-1, k, 3),
                            rel / rel.mean(), beta[2:shared].reshape(-1, k, 3))


def learn_light_noise(response: LandmarkResponse, offsets: np.ndarray, yaw: np.ndarray, light: np.ndarray,
                      face: np.ndarray, modes: int = LIGHT_NOISE_MODES, floor: float = FLOOR) -> LandmarkResponse:
    """``response`` with its ``light_noise`` learned from neutral faces each seen under several lights.

    ``offsets`` (N, 468, 3) observed minus true positions (head frame, cm), ``yaw`` (N,) degrees, ``light`` (N, 3)
    the lights found (head frame), ``face`` (N,) which identity and turn each case is (the cases of one face differ
    only in their light). What the response predicts is taken off, then each face's mean: what is left is how
    that face's points moved between its lights. Its covariance's leading ``modes`` (x and y: the fit reads no z),
    scaled to the residual a landmark weight of 1 stands for (``1 / mean(1 / (r_k^2 + floor^2))``, as
    :func:`learn_response` weighs the landmarks), are the noise."""
    f = np.stack([light_features(l) for l in light])
    predicted = (response.bias[None] + np.radians(yaw)[:, None, None] * response.yaw_delta[None]
                 + np.einsum("nf,fkc->nkc", f, response.light_delta))
    resid = offsets - predicted
    resid[..., 2] = 0.0
    r2 = np.mean(resid[..., 0] ** 2 + resid[..., 1] ** 2, axis=0) / 2
    unit = 1.0 / np.mean(1.0 / (r2 + floor**2))  # cm^2: the variance a weight of 1 stands for
    faces = np.unique(face)
    moves = np.concatenate([resid[face == k] - resid[face == k].mean(axis=0) for k in faces]).reshape(len(resid), -1)
    cov = moves.T @ moves / max(len(moves) - len(faces), 1)
    var, vec = np.linalg.eigh(cov)
    top = np.argsort(var)[::-1][:modes]
    noise = (vec[:, top] * np.sqrt(np.maximum(var[top], 0.0) / unit)).reshape(offsets.shape[1], 3, -1)
    noise[:, 2] = 0.0  # the eigenvectors' rounding there
    return dataclasses.replace(response, light_noise=noise)


@functools.lru_cache(maxsize=1)
def landmark_response() -> LandmarkResponse | None:
    """The bundled response table (None where the file is missing: the fit then takes the points at
    face value)."""
    if not RESPONSE_FILE.is_file():
        return None
    with np.load(RESPONSE_FILE, allow_pickle=False) as z:
        light = (z["light_delta"] if "light_delta" in z.files
                 else np.zeros((N_LIGHT_FEATURES, *z["bias"].shape)))  # a table from before the light term
        noise = (z["light_noise"] if "light_noise" in z.files
                 else np.zeros((*z["bias"].shape, 0)))  # a table from before the light's noise
        r = LandmarkResponse(z["bias"].astype(np.float64), z["yaw_delta"].astype(np.float64),
                             z["expression_delta"].astype(np.float64), z["reliability"].astype(np.float64),
                             light.astype(np.float64), noise.astype(np.float64))
    for a in (r.bias, r.yaw_delta, r.expression_delta, r.reliability, r.light_delta, r.light_noise):
        a.flags.writeable = False
    return r


def save_response(response: LandmarkResponse, path: str | Path = RESPONSE_FILE) -> Path:
    """Write the table (atomically); ``expression_delta`` as float16 (its values are < 2 cm: 1e-3 cm steps)."""
    from ..core.files import atomic_path

    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, bias=response.bias.astype(np.float32), yaw_delta=response.yaw_delta.astype(np.float32),
                                expression_delta=response.expression_delta.astype(np.float16),
                                light_delta=response.light_delta.astype(np.float32),
                                light_noise=response.light_noise.astype(np.float32),
                                reliability=response.reliability.astype(np.float32))
    landmark_response.cache_clear()
    return Path(path)
