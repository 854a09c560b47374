"""How the landmark model's 468 points respond to an ICT face, learned from renders of training faces:
the observation model the fit (:mod:`.fit`) inverts instead of taking each point for its vertex.

MediaPipe's landmarks are not the ICT vertices they are mapped to (:func:`~basrelief.relight.template.
landmark_vertices`): on renders of ICT faces with known geometry they lie millimetres from them, and much of
that is systematic -- the same for every face (a landmark that sits a little lower on every nose), or following
the expression (the landmark model under-reports a frown). A fit that takes the points at face value explains
that bias with spurious shape: on neutral faces it fires jawOpen and mouthStretch and ends further from the
truth than the mean face (bench/README.md, "Tuning record": the landmark response).

So the fit models an observed landmark, in the head frame, as

    o_k = m_k + b_k + a_k yaw + B_k w + (E_k + D_k) e,

with ``b`` (468, 3) the mean offset, ``a`` (468, 3) its change with the head's turn (per radian) and
``D`` (57, 468, 3) the expression-dependent offset, learned by ridge regression of the offsets
``o - v`` (:meth:`~basrelief.training.fit_observations.Observations.offsets`) on the true yaw and expression weights over
training renders. The yaw term matters most: the landmark model exaggerates a turn by a degree or more, a pose
off by 2 degrees costs more depth error than the whole identity fit wins, and a yaw-free mean offset can only
split the difference between the yaws it is learned at. Each landmark is then weighted by how reliable it is
after that, ``weight_k ~ 1 / (r_k^2 + floor^2)`` with ``r_k`` its RMS (x, y) residual (the face oval, which
slides along the silhouette, and the eyelids come out least reliable). This is the "learn what the
sensor reports" step of discriminative-plus-generative face fitting (cf. Saragih et al. 2011,
"Deformable model fitting by regularized landmark mean-shift": per-landmark reliability), kept linear
so the fit stays a closed-form least-squares problem.

The table is ``assets/template/fit_response.npz``;
:func:`basrelief.training.fit_observations.regenerate_response` makes it again from renders of the
training identities (seeds 0-23 and 1000-1007, random expressions; the fit's held-out faces are 5000 on,
and the paper's Fig. 10 expressions are none of its cases) -- about 5 minutes on one core.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

RESPONSE_FILE = Path(__file__).resolve().parent.parent / "assets" / "template" / "fit_response.npz"
TRAINING_SEEDS = tuple(range(0, 24)) + tuple(range(1000, 1008))


@dataclass(frozen=True, eq=False)
class LandmarkResponse:
    """``bias`` (468, 3) cm, ``yaw_delta`` (468, 3) cm per radian of yaw, ``expression_delta``
    (57, 468, 3) cm per unit weight, ``reliability`` (468,) landmark weights with mean 1 (see the
    module docstring). All in the head frame."""

    bias: np.ndarray
    yaw_delta: np.ndarray
    expression_delta: np.ndarray
    reliability: np.ndarray


def learn_response(offsets: np.ndarray, yaw: np.ndarray, expression: np.ndarray, ridge: float = 10.0,
                   floor: float = 0.15) -> LandmarkResponse:
    """Fit the observation model to training offsets.

    Parameters
    ----------
    offsets : (N, 468, 3) observed minus true landmark positions, head frame, cm
    yaw : (N,) the cases' true yaw, degrees (:func:`~basrelief.core.geometry.head_rotation`'s)
    expression : (N, 57) the cases' true expression weights
    ridge : Tikhonov weight on ``D`` (in units of cases): a blend shape seen in few cases keeps a
        small response rather than one fitted to their noise
    floor : cm added in quadrature to every landmark's residual, so no landmark's weight runs away

    Returns
    -------
    LandmarkResponse
    """
    n = len(offsets)
    x = np.column_stack([np.ones(n), np.radians(yaw), expression])  # (N, 59)
    y = offsets.reshape(n, -1)  # (N, 1404)
    reg = ridge * np.eye(x.shape[1])
    reg[0, 0] = reg[1, 1] = 0.0  # the mean offset and the yaw term are seen in every case: not shrunk
    beta = np.linalg.solve(x.T @ x + reg, x.T @ y)  # (59, 1404)
    resid = (y - x @ beta).reshape(offsets.shape)
    r2 = np.mean(resid[..., 0] ** 2 + resid[..., 1] ** 2, axis=0) / 2  # per-axis x, y variance
    rel = 1.0 / (r2 + floor**2)
    k = offsets.shape[1]
    return LandmarkResponse(beta[0].reshape(k, 3), beta[1].reshape(k, 3), beta[2:].reshape(-1, k, 3), rel / rel.mean())


@functools.lru_cache(maxsize=1)
def landmark_response() -> LandmarkResponse | None:
    """The bundled response table (None where the file is missing: the fit then takes the points at
    face value)."""
    if not RESPONSE_FILE.is_file():
        return None
    with np.load(RESPONSE_FILE, allow_pickle=False) as z:
        r = LandmarkResponse(z["bias"].astype(np.float64), z["yaw_delta"].astype(np.float64),
                             z["expression_delta"].astype(np.float64), z["reliability"].astype(np.float64))
    for a in (r.bias, r.yaw_delta, r.expression_delta, r.reliability):
        a.flags.writeable = False
    return r


def save_response(response: LandmarkResponse, path: str | Path = RESPONSE_FILE) -> Path:
    """Write the table (atomically); ``expression_delta`` as float16 (its values are < 2 cm: 1e-3 cm steps)."""
    from ..core.files import atomic_path

    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, bias=response.bias.astype(np.float32), yaw_delta=response.yaw_delta.astype(np.float32),
                                expression_delta=response.expression_delta.astype(np.float16),
                                reliability=response.reliability.astype(np.float32))
    landmark_response.cache_clear()
    return Path(path)
