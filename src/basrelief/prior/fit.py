"""The ICT face model fitted to one photo's 468 landmarks: this person's pose, proportions and expression.

The model (the ICT Face Model, :func:`~basrelief.render.head.ict_face`) is a mean face plus 100
identity modes scaled so that ``w ~ N(0, 1)`` and 57 ARKit-style expression blend shapes with weights
in [0, 1]. Landmark ``k`` of the face seen in the image is, orthographically,

    p_k = s R (m_k + B_k w + E_k e) + t,

with ``(x, y) = (col, -row)`` from the image and ``z`` from the landmark model's relative depth (less
reliable than x and y, so it carries its own weight). The fit is the classic alternation of 3D
morphable-model fitting to sparse landmarks (Blanz & Vetter 1999, "A morphable model for the synthesis
of 3D faces"; with blend-shape expressions as in Cao et al. 2014, "FaceWarehouse"): with the shape
fixed, the pose ``(s, R, t)`` by a weighted Procrustes start refined by Gauss-Newton; with the pose
fixed, the coefficients by regularised least squares in closed form -- a Tikhonov (Gaussian) prior on
the identity, a box [0, 1] with an L2 + L1 prior on the expression, the identity eliminated exactly
(a Schur complement) and the 57-variable box QP solved by projected Newton (Bertsekas 1982).

The landmark model's points are not taken for the vertices they are mapped to: by default the fit
inverts its learned response to a face (:mod:`.landmark_response`: a mean offset per landmark, one
that follows the head's yaw, one per expression blend shape, and per-landmark reliability weights),
so that MediaPipe's systematic errors are neither explained by spurious expressions nor turn the pose. Asked
to (``light_noise``), it also weighs what its light term leaves (how this face's points move with the light) as
correlated noise: a generalised least squares, through the Woodbury identity, in both solves.

The 468-landmark rows of the bases and the Gram blocks the normal equations need are computed once
(cached), so an alternation costs a few 157 x 157 products.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from threadpoolctl import threadpool_limits  # a scikit-learn dependency

from ..config import FRAME_SIZE
from ..core.errors import ConfigError
from ..core.geometry import unit
from .landmark_response import N_LIGHT_FEATURES, light_features

N_LANDMARKS = 468


@dataclass(frozen=True, eq=False)
class FittedFace:
    """The ICT model fitted to a photo's landmarks.

    identity    (100,) identity weights (0 past ``n_identity``)
    expression  (57,) expression weights in [0, 1] (names: :func:`~basrelief.render.head.ict_expression_names`)
    rotation    (3, 3) head frame -> camera frame (x right, y up, z to the viewer)
    scale       pixels per centimetre
    translation (3,) camera-frame pixels: a head-frame point ``v`` lands at ``scale * rotation @ v + translation``,
                i.e. at column ``x`` and row ``-y`` of the image the landmarks came from
    residual    mean distance (pixels, in the image) between the given landmarks and where the landmark
                model is expected to report the fitted head's (with its learned offsets, if used)
    landmarks   (468, 3) the fitted head's landmark vertices posed in the image as (col, row, z), like
                the input points
    """

    identity: np.ndarray
    expression: np.ndarray
    rotation: np.ndarray
    scale: float
    translation: np.ndarray
    residual: float
    landmarks: np.ndarray

    def expression_weights(self) -> dict[str, float]:
        """The expression as ``{name: weight}`` for the blend shapes in use (weight > 0.01)."""
        from ..heads.models import ict_expression_names

        return {n: float(v) for n, v in zip(ict_expression_names(), self.expression) if v > 0.01}


# --------------------------------------------------------------------------------------------- model

@dataclass(frozen=True, eq=False)
class _LandmarkModel:
    """The ICT model at the 468 landmark vertices, with the weights and Gram blocks of the normal equations."""

    mean: np.ndarray  # (468, 3) where the landmark model reports the mean face's landmarks, head frame, cm
    basis: np.ndarray  # (468, 3, K) identity then expression modes of those reports
    vertex_mean: np.ndarray  # (468, 3) the mean face's landmark vertices themselves (ict_face's centring)
    vertex_basis: np.ndarray  # (468, 3, K) and the model's modes there
    yaw_delta: np.ndarray  # (468, 3) how the reports move per radian of the head's yaw (0 without a response)
    light_delta: np.ndarray  # (5, 468, 3) and per unit of each of the light's features (0 without a response)
    light_noise: np.ndarray  # (468, 3, M) the light's moves the term leaves, as noise modes (M = 0: none)
    weights: np.ndarray  # (468,) per-landmark weights
    gram: np.ndarray  # (3, 3, K, K): gram[i, j] = sum_k weights_k B_k[i]^T B_k[j]
    noise_cross: np.ndarray  # (3, 3, K, M): sum_k weights_k B_k[i]^T N_k[j], N the noise modes
    noise_gram: np.ndarray  # (3, 3, M, M): sum_k weights_k N_k[i]^T N_k[j]
    n_identity: int
    expression_index: np.ndarray  # which of the 57 blend shapes the expression columns are


GAZE_PREFIXES = ("eyeLook", "PupilDilate")
# With glasses on, the landmark model's eyes sit 2-3 px low and its brows 3-9 px high, on the rims (renders of six
# tuning faces with and without wire glasses, ~200 px a face height): the fit trusts those points this much.
GLASSES_TRUST = 0.25
# The share of the learned light noise (landmark_response.LandmarkResponse.light_noise) the fit assumes by default:
# its variance times this. 0: weighed as noise, the light's moves take with them what of the face's proportions
# lies along them. At 0.5 (and landmark_sigma 1.5 cm) the relief's spread across the six Fig. 11 lights went from
# 1.26 % to 1.15 % on the held-out faces, but the frontal light's convexity from 95.5 % to 95.3 % and the fit's depth
# error on six held-out faces from 5.20 to 5.27 px (bench/README.md, "Tuning record": the light's noise). Ask for it
# where one person's photos under several lights should give one relief.
LIGHT_NOISE_SHARE = 0.0


@functools.lru_cache(maxsize=8)
def _landmark_model(n_identity: int, n_expression: int, oval_weight: float, gaze: bool,
                    learned_response: bool = False, glasses: bool = False, light_noise: float = 0.0) -> _LandmarkModel:
    from ..face.landmarks import FACE_OVAL, LEFT_BROW, LEFT_EYE, RIGHT_BROW, RIGHT_EYE
    from ..relight.template import landmark_vertices
    from ..heads.models import ict_model
    from .landmark_response import landmark_response

    d = ict_model()
    idx = landmark_vertices("ict")
    neutral = d["neutral"].astype(np.float64)
    centre = 0.5 * (neutral.min(axis=0) + neutral.max(axis=0))  # as ict_face re-centres its meshes
    expression_index = np.array([j for j in range(n_expression)
                                 if gaze or not d["names"][j].startswith(GAZE_PREFIXES)], dtype=np.int64)
    modes = np.concatenate([d["identity_modes"][:n_identity, idx].astype(np.float64),
                            d["expression_modes"][expression_index][:, idx].astype(np.float64)])
    vertex_basis = np.ascontiguousarray(np.moveaxis(modes, 0, -1))  # (468, 3, K)
    vertex_mean = neutral[idx] - centre
    mean, basis = vertex_mean, vertex_basis
    weights = np.ones(N_LANDMARKS)
    yaw_delta = np.zeros_like(vertex_mean)
    light_delta = np.zeros((N_LIGHT_FEATURES, *vertex_mean.shape))
    noise = np.zeros((*vertex_mean.shape, 0))
    response = landmark_response() if learned_response else None
    if response is not None:
        # The landmark model's reports are the vertices plus its learned offsets (identity: none learned).
        mean = vertex_mean + response.bias
        delta = np.zeros_like(vertex_basis)
        delta[:, :, n_identity:] = np.moveaxis(response.expression_delta[expression_index], 0, -1)
        basis = vertex_basis + delta
        weights = response.reliability.copy()
        yaw_delta = response.yaw_delta
        light_delta = response.light_delta
        if light_noise > 0:
            noise = response.light_noise * np.sqrt(light_noise)  # its variance, times the share assumed
    weights[list(FACE_OVAL)] *= oval_weight
    if glasses:
        weights[list(RIGHT_EYE + LEFT_EYE + RIGHT_BROW + LEFT_BROW)] *= GLASSES_TRUST
    wb = basis * weights[:, None, None]
    gram = np.einsum("nic,njd->ijcd", wb, basis, optimize=True)
    noise_cross = np.einsum("nic,njd->ijcd", wb, noise, optimize=True)
    noise_gram = np.einsum("nic,njd->ijcd", noise * weights[:, None, None], noise, optimize=True)
    arrays = (mean, basis, vertex_mean, vertex_basis, yaw_delta, light_delta, noise, weights, gram, noise_cross,
              noise_gram)
    for a in (*arrays, expression_index):
        a.flags.writeable = False
    return _LandmarkModel(*arrays, n_identity, expression_index)


def yaw_of(rotation: np.ndarray) -> float:
    """The head's yaw (radians, :func:`~basrelief.core.geometry.head_rotation`'s sign: the face turned to
    +x is positive) from a head -> camera rotation: the angle of its forward axis out of the y-z plane."""
    return float(np.arcsin(np.clip(rotation[0, 2], -1.0, 1.0)))


# --------------------------------------------------------------------------------------------- pose

def weighted_similarity(src: np.ndarray, dst: np.ndarray, weights: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Weighted least-squares similarity ``dst ~ s R src + t`` of two (N, 3) point sets (Umeyama 1991,
    "Least-squares estimation of transformation parameters between two point patterns"); a proper
    rotation (no reflection). Returns ``(s, R, t)``."""
    w = weights / weights.sum()
    mu_s, mu_d = w @ src, w @ dst
    a, b = src - mu_s, dst - mu_d
    cov = (b * w[:, None]).T @ a
    u, sig, vt = np.linalg.svd(cov)
    flip = np.ones(3)
    flip[2] = np.sign(np.linalg.det(u) * np.linalg.det(vt)) or 1.0
    rot = (u * flip) @ vt
    var = float(w @ np.einsum("ij,ij->i", a, a))
    s = float(np.sum(sig * flip) / max(var, 1e-300))
    return s, rot, mu_d - s * rot @ mu_s


def _skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices (N, 3, 3) of vectors (N, 3): skew(v) @ x = v x x."""
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], -1),
                     np.stack([v[:, 2], z, -v[:, 0]], -1),
                     np.stack([-v[:, 1], v[:, 0], z], -1)], axis=1)


def refine_pose(shape: np.ndarray, target: np.ndarray, weights: np.ndarray, axis_weights: np.ndarray,
                s: float, rot: np.ndarray, t: np.ndarray, steps: int,
                noise: np.ndarray | None = None) -> tuple[float, np.ndarray, np.ndarray]:
    """Gauss-Newton steps on ``sum_k weights_k |diag(axis_weights)^(1/2) (s R shape_k + t - target_k)|^2``
    over log-scale, a rotation increment ``R <- R exp([d]x)`` and the shift (7 unknowns).

    Procrustes cannot weigh z apart from x and y; this can, and converges in a step or two from it.
    ``noise`` (N, 3, K), head frame: modes of correlated noise in the points, in units of the noise a weight of 1
    stands for (:attr:`~basrelief.prior.landmark_response.LandmarkResponse.light_noise`); the steps are then
    generalised least squares, and a move along those modes turns and moves the head less."""
    sw = np.sqrt(weights)[:, None] * np.sqrt(axis_weights)[None, :]  # (N, 3)
    for _ in range(steps):
        rx = shape @ rot.T  # R shape_k
        pred = s * rx + t
        jac = np.empty((len(shape), 3, 7))
        jac[:, :, 0] = s * rx  # d/d log s
        jac[:, :, 1:4] = -s * np.einsum("ij,njk->nik", rot, _skew(shape))  # d/d rotation increment
        jac[:, :, 4:7] = np.eye(3)
        jw = (jac * sw[:, :, None]).reshape(-1, 7)
        rw = ((target - pred) * sw).ravel()
        if noise is None or noise.shape[-1] == 0:
            delta = np.linalg.lstsq(jw, rw, rcond=None)[0]
        else:
            # Whitened, the noise is I + V V^T (V the modes in the camera's weighted axes; the scale s cancels):
            # its inverse is I - V (I + V^T V)^-1 V^T (Woodbury), applied to the Jacobian. An unseen axis (z at
            # weight 0) leaves the normal matrix singular: the least-norm step, as lstsq gives it above.
            v = (np.einsum("ij,njk->nik", rot, noise) * sw[:, :, None]).reshape(-1, noise.shape[-1])
            whitened = jw - v @ np.linalg.solve(np.eye(v.shape[1]) + v.T @ v, v.T @ jw)
            delta = np.linalg.lstsq(jw.T @ whitened, whitened.T @ rw, rcond=None)[0]
        s *= float(np.exp(delta[0]))
        rot = rot @ _rodrigues(delta[1:4])
        t = t + delta[4:7]
    return s, rot, t


def _rodrigues(v: np.ndarray) -> np.ndarray:
    """The rotation exp([v]x) (Rodrigues' formula)."""
    theta = float(np.linalg.norm(v))
    k = _skew(v[None])[0]
    if theta < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + np.sin(theta) / theta * k + (1 - np.cos(theta)) / theta**2 * (k @ k)


# --------------------------------------------------------------------------------------------- shape

def box_qp(h: np.ndarray, g: np.ndarray, x0: np.ndarray, iterations: int = 50) -> np.ndarray:
    """``argmin 0.5 x^T h x - g^T x`` over the box ``0 <= x <= 1`` (``h`` symmetric positive definite),
    by projected Newton with an epsilon-active set (Bertsekas 1982, "Projected Newton methods for
    optimization problems with simple constraints"); exact once the active set settles."""
    x = np.clip(x0, 0.0, 1.0)

    def f(v):
        return 0.5 * v @ h @ v - g @ v

    fx = f(x)
    for _ in range(iterations):
        grad = h @ x - g
        eps = min(1e-6 + np.linalg.norm(x - np.clip(x - grad, 0, 1)), 1e-2)
        bound = ((x <= eps) & (grad > 0)) | ((x >= 1 - eps) & (grad < 0))
        free = ~bound
        if not free.any():
            break
        step = np.zeros_like(x)
        step[free] = -np.linalg.solve(h[np.ix_(free, free)], grad[free])
        alpha = 1.0
        while True:  # Armijo along the projected arc
            xn = np.clip(x + alpha * step, 0.0, 1.0)
            fn = f(xn)
            if fn <= fx + 1e-4 * grad @ (xn - x) or alpha < 1e-8:
                break
            alpha *= 0.5
        done = np.max(np.abs(xn - x)) < 1e-9
        x, fx = xn, fn
        if done:
            break
    return x


def solve_coefficients(model: _LandmarkModel, residual: np.ndarray, rot: np.ndarray, axis_weights: np.ndarray,
                       e0: np.ndarray, *, landmark_sigma: float, identity_prior: float, expression_l2: float,
                       expression_l1: float) -> tuple[np.ndarray, np.ndarray]:
    """Identity and expression for a fixed pose, from ``residual`` (468, 3) = the landmarks brought back
    to model units minus the mean face, rotated: ``(target - t) / s - R m``.

    Minimises ``(R B c - residual)^T C^-1 (R B c - residual) + identity_prior |w|^2 + l2 |e|^2 + l1 sum(e)``,
    ``e`` in [0, 1], with the points' noise ``C = sigma^2 (W^-1 + N N^T)``: each landmark's own (``W``, the
    weights as :func:`fit_face` documents them) and the light's modes ``N`` (``model.light_noise``) that move
    many at once; ``w`` eliminated exactly, the box QP in ``e`` by :func:`box_qp`."""
    ni = model.n_identity
    metric = rot.T @ np.diag(axis_weights) @ rot  # the camera-frame axis weights seen in the head frame
    normal = np.tensordot(metric, model.gram, axes=([0, 1], [0, 1]))  # sum_ij M_ij G_ij, (K, K)
    back = (residual * model.weights[:, None]) @ np.diag(axis_weights) @ rot  # R^T W r_k per landmark
    rhs = np.einsum("nic,ni->c", model.basis, back)
    modes = model.light_noise
    if modes.shape[-1]:
        # Woodbury: (W^-1 + N N^T)^-1 = W - W N (I + N^T W N)^-1 N^T W, each product through the axis metric.
        b_wn = np.tensordot(metric, model.noise_cross, axes=([0, 1], [0, 1]))  # B^T W N, (K, M)
        core = np.eye(modes.shape[-1]) + np.tensordot(metric, model.noise_gram, axes=([0, 1], [0, 1]))
        normal = normal - b_wn @ np.linalg.solve(core, b_wn.T)
        rhs = rhs - b_wn @ np.linalg.solve(core, np.einsum("nid,ni->d", modes, back))
    inv_var = 1.0 / landmark_sigma**2
    hess = normal * inv_var
    grad = rhs * inv_var
    idx_i, idx_e = slice(0, ni), slice(ni, None)
    hess[idx_i, idx_i] += identity_prior * np.eye(ni)
    n_e = hess.shape[0] - ni
    hess[idx_e, idx_e] += expression_l2 * np.eye(n_e)  # the objective is halved: 0.5 (data + priors)
    grad[idx_e] -= 0.5 * expression_l1
    if ni == 0:
        return np.zeros(0), box_qp(hess, grad, e0) if n_e else np.zeros(0)
    chol = cho_factor(hess[idx_i, idx_i])
    if n_e == 0:
        return cho_solve(chol, grad[idx_i]), np.zeros(0)
    # w(e) = H_ii^-1 (g_i - H_ie e); what remains for e is the Schur complement.
    hi_ie = cho_solve(chol, hess[idx_i, idx_e])
    hi_g = cho_solve(chol, grad[idx_i])
    schur = hess[idx_e, idx_e] - hess[idx_e, idx_i] @ hi_ie
    e = box_qp(0.5 * (schur + schur.T), grad[idx_e] - hess[idx_e, idx_i] @ hi_g, e0)
    return hi_g - hi_ie @ e, e


# --------------------------------------------------------------------------------------------- fit

def _as_points(points) -> np.ndarray:
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError("landmark points must be a numeric (468, 3) array") from None
    if p.ndim != 2 or p.shape[0] != N_LANDMARKS or p.shape[1] not in (2, 3):
        raise ConfigError(f"landmark points must be a (468, 3) array (x = col, y = row, z), got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ConfigError("landmark points hold NaN or infinite values; the landmark model failed on this photo")
    if np.ptp(p[:, 0]) < 1e-6 or np.ptp(p[:, 1]) < 1e-6:
        raise ConfigError("landmark points are degenerate (all on one line); cannot fit a face to them")
    return p


def fit_face(points, *, iterations: int = 6, pose_steps: int = 2, n_identity: int = 100, n_expression: int = 57,
             gaze: bool = False, landmark_sigma: float = 2.0, z_weight: float = 0.0, oval_weight: float = 1.0,
             identity_prior: float = 0.25, expression_l2: float = 0.1, expression_l1: float = 0.1,
             learned_response: bool = True, light=None, glasses: bool = False,
             light_noise: float = LIGHT_NOISE_SHARE) -> FittedFace:
    """Fit the ICT face model's pose, identity and expression to 468 landmarks.

    Noise and priors are in the model's units (centimetres of face), so the fit does not depend on how
    large the face is in the picture. MediaPipe's points lie 0.25 cm (x, y) and 0.7 cm (z, RMS) from the
    true vertices, but their errors are correlated within a face, so a fit trusting them that much chases
    them: the defaults trust them less, and were chosen on renders of ICT faces by the fitted head's depth
    error and the recovery of the expression (``bench/bench_fit.py --tune``).

    Parameters
    ----------
    points : (468, 3) array
        MediaPipe landmarks as (col, row, z) in any image's pixels (a photo or the working frame),
        z larger = nearer the viewer (as :func:`~basrelief.face.landmarks.find_landmarks` gives them);
        (468, 2) fits x and y alone.
    iterations : int
        Alternations of pose and shape solves (1 to 100).
    pose_steps : int
        Gauss-Newton steps of the pose per alternation (1 to 20).
    n_identity : int
        Identity modes fitted, the model's first ones (0 to 100); 0: the mean proportions.
    n_expression : int
        Expression blend shapes fitted, the model's first ones (0 to 57); 0: neutral.
    gaze : bool
        Fit the eyeLook*/PupilDilate shapes too. They turn the eyeballs and shape no face, and on held-out
        faces they fired on MediaPipe's eye-contour errors, so they are left out by default.
    landmark_sigma : float
        Effective landmark noise in x and y, cm. The points move with the photo's light (a few pixels between the
        paper's six Fig. 11 lights), and a fit that trusts them less follows the light less: 2 cm against 1 cm
        took the relief's spread across those lights from 1.34 % to 1.19 % of its range, for the same depth
        error and an expression recovery r of 0.69 against 0.72 (bench/README.md, "Tuning record"). With the fit
        told the light (``light``) 2 cm still gives the most convex reliefs for a spread within 0.02 % of 3 cm's.
        The light's noise (``light_noise``) is scaled by it too.
    z_weight : float
        Weight of the landmark model's z against x and y, in [0, 1] (its raw noise ratio, 0.15, fits worse). Its z
        follows the light most of all; without it the fit's depth error is the same and the relief moves less
        with the light, so it is 0 by default: the pose and shape come from x and y through the 3D model.
    oval_weight : float
        Extra weight of the face-oval landmarks, in [0, 1] (their learned reliability already is low).
    identity_prior : float
        Tikhonov weight on ``|w|^2`` (1: the model's own N(0, 1)).
    expression_l2 : float
        Gaussian prior weight on ``|e|^2``.
    expression_l1 : float
        Sparsity prior weight on ``sum(e)``: few blend shapes at once. Weaker holds real expressions back
        less but lets neutral faces pull the mouth.
    learned_response : bool
        Fit the landmark model's learned response to a face (its systematic offsets and per-landmark
        reliability, :mod:`.landmark_response`), not the points at face value.
    light : (3,) array or None
        The photo's light, a camera-frame direction (:func:`~basrelief.prior.shading.landmark_light` of the photo the
        points came from): the landmark model's points move toward the light, and the learned response takes that
        move off. None: a light from straight ahead.
    glasses : bool
        The photo shows glasses (:func:`~basrelief.face.parts.find_spectacles`): the landmark model's points of the
        eyes and the brows move onto the rims, so they weigh :data:`GLASSES_TRUST` as much as they would.
    light_noise : float
        The share of the learned response's light noise the fit assumes, 0 for none (its ``light_noise``: how
        the points of one face move between lights beyond what the light term predicts, weighed as correlated
        noise): the head then changes less with the light, and knows a little less of the face's proportions
        (:data:`LIGHT_NOISE_SHARE`, 0 by default; bench/README.md, "Tuning record": the light's noise).

    Returns
    -------
    FittedFace
        Its pose puts the model's landmarks on ``points`` in the same image: see :func:`fitted_maps`.

    Raises
    ------
    ConfigError
        the points are not (468, 2 or 3), hold NaN or infinities, or are degenerate; a parameter is out of range.
    """
    _check_fit(iterations=iterations, pose_steps=pose_steps, n_identity=n_identity, n_expression=n_expression,
               gaze=gaze, learned_response=learned_response, landmark_sigma=landmark_sigma,
               identity_prior=identity_prior, z_weight=z_weight, oval_weight=oval_weight,
               expression_l2=expression_l2, expression_l1=expression_l1, light_noise=light_noise)
    p = _as_points(points)
    light = None if light is None else unit(light)
    priors = dict(landmark_sigma=landmark_sigma, identity_prior=identity_prior, expression_l2=expression_l2,
                  expression_l1=expression_l1)
    # The products here are 157 x 157 at most: BLAS threads only add wake-up latency, and on a busy
    # machine that latency can be ten times the work (bench/README.md, "Tuning record": BLAS threads).
    with threadpool_limits(1, user_api="blas"):
        model = _landmark_model(n_identity, n_expression, float(oval_weight), gaze, learned_response, bool(glasses),
                                float(light_noise))
        return _fit(p, model, iterations, pose_steps, z_weight, priors, light)


def _check_fit(**v) -> None:
    def check(cond, message):
        if not cond:
            raise ConfigError(message)

    for name in ("iterations", "pose_steps", "n_identity", "n_expression"):
        check(isinstance(v[name], (int, np.integer)) and not isinstance(v[name], bool),
              f"fit {name} must be an integer, got {v[name]!r}")
    for name in ("gaze", "learned_response"):
        check(isinstance(v[name], bool), f"fit {name} must be true or false, got {v[name]!r}")
    check(1 <= v["iterations"] <= 100, f"fit iterations must be 1 to 100, got {v['iterations']}")
    check(1 <= v["pose_steps"] <= 20, f"fit pose_steps must be 1 to 20, got {v['pose_steps']}")
    check(0 <= v["n_identity"] <= 100,
          f"fit n_identity must be 0 to 100 (the ICT model has 100), got {v['n_identity']}")
    check(0 <= v["n_expression"] <= 57,
          f"fit n_expression must be 0 to 57 (the ICT model has 57), got {v['n_expression']}")
    for name in ("landmark_sigma", "identity_prior"):
        check(np.isfinite(v[name]) and v[name] > 0, f"fit {name} must be positive and finite, got {v[name]}")
    for name in ("z_weight", "oval_weight"):
        check(np.isfinite(v[name]) and 0 <= v[name] <= 1, f"fit {name} must be in [0, 1], got {v[name]}")
    for name in ("expression_l2", "expression_l1", "light_noise"):
        check(not isinstance(v[name], bool) and np.isfinite(v[name]) and v[name] >= 0,
              f"fit {name} must be a non-negative, finite number, got {v[name]!r}")


def _fit(p: np.ndarray, model: _LandmarkModel, iterations: int, pose_steps: int, z_weight: float,
         priors: dict, light: np.ndarray | None = None) -> FittedFace:
    has_z = p.shape[1] == 3
    target = np.column_stack([p[:, 0], -p[:, 1], p[:, 2] if has_z else np.zeros(len(p))])  # camera frame
    axis_w = np.array([1.0, 1.0, z_weight if has_z else 0.0])
    w, e = np.zeros(model.n_identity), np.zeros(len(model.expression_index))

    shape = model.mean
    # Start: Procrustes with the landmark model's z taken at face value (it is good enough for a start;
    # without z, a frontal face is the start and Gauss-Newton finds the turn).
    if has_z:
        s, rot, t = weighted_similarity(shape, target, model.weights)
    else:
        s, rot, t = weighted_similarity(shape[:, :2] @ np.eye(2, 3), target, model.weights)
        rot, t = np.eye(3), t * np.array([1, 1, 0])
    for _ in range(iterations):
        s, rot, t = refine_pose(shape, target, model.weights, axis_w, s, rot, t, pose_steps, model.light_noise)
        # the reports' offsets follow the turn found so far, and the light as the head so turned sees it
        light_seen = light_features(None if light is None else rot.T @ light)
        mean = model.mean + yaw_of(rot) * model.yaw_delta + np.tensordot(light_seen, model.light_delta, 1)
        residual = (target - t) / s - mean @ rot.T  # camera-frame axes, where the axis weights apply
        w, e = solve_coefficients(model, residual, rot, axis_w, e, **priors)
        shape = mean + model.basis @ np.concatenate([w, e])
    s, rot, t = refine_pose(shape, target, model.weights, axis_w, s, rot, t, pose_steps, model.light_noise)

    reported = s * shape @ rot.T + t  # where the fitted head's landmarks are expected to be reported
    err = float(np.mean(np.hypot(reported[:, 0] - p[:, 0], -reported[:, 1] - p[:, 1])))
    c = np.concatenate([w, e])
    fitted = s * (model.vertex_mean + model.vertex_basis @ c) @ rot.T + t  # the head's own landmark vertices
    landmarks = np.column_stack([fitted[:, 0], -fitted[:, 1], fitted[:, 2]]).astype(np.float32)
    identity = np.zeros(100)
    identity[: model.n_identity] = w
    expression = np.zeros(57)
    expression[model.expression_index] = e
    return FittedFace(identity, expression, rot, float(s), t, err, landmarks)


# --------------------------------------------------------------------------------------------- outputs

def fitted_mesh(fit: FittedFace, *, eyeballs: bool = True):
    """The fitted head as a :class:`~basrelief.render.head.Mesh` in the head frame (cm)."""
    from ..heads.models import ict_face

    return ict_face(fit.identity, fit.expression, eyeballs=eyeballs)


def fitted_maps(fit: FittedFace, size: tuple[int, int] = FRAME_SIZE, *, eyeballs: bool = True):
    """Raster :class:`~basrelief.heads.raster.Maps` (depth, normals, mask...) of the fitted head posed as
    in the image the landmarks came from (``size = (W, H)`` of that image, e.g. the working frame), so
    its projected landmarks fall on the fitted ones (``fit.landmarks``)."""
    from ..heads.raster import posed_maps

    return posed_maps(fitted_mesh(fit, eyeballs=eyeballs), fit.rotation, fit.scale, fit.translation, size)
