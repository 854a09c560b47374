"""Quotient-image relighting (Shashua & Riklin-Raviv, "The quotient image: class-based re-rendering and
recognition with varying illuminations", IEEE PAMI 23(2), 2001), as used in Wu et al. section 3.2.

Model: bootstrap object ``i`` under a light with coordinates ``x`` in the basis of the bootstrap lights is
``A_i x`` (``A_i``: its 3 basis images as columns). A novel object of the same class under an unknown light
is ``y = Q * (sum_i alpha_i A_i) x`` with the quotient image ``Q`` = its albedo over the albedo of the
"virtual" object ``sum_i alpha_i A_i``. The fit minimises ``sum_i |A_i x - alpha_i y|^2`` with
``sum alpha = N``: setting the derivative in ``x`` to zero gives ``x = sum_i alpha_i v_i`` with
``v_i = (sum_r A_r^T A_r)^-1 A_i^T y``; the derivative in ``alpha_j`` gives the homogeneous system
``sum_i alpha_i v_i^T A_j^T y - alpha_j y^T y = 0``, solved here together with ``sum alpha = N`` (the exact
constrained minimiser; in the noise-free case it is the paper's null vector). Then
``Q = y / (sum_i alpha_i A_i x)`` and the object under any light ``s`` is ``Q * (sum_i alpha_i A_i s')``,
``s'`` being ``s`` in the basis of the bootstrap lights.

What the paper leaves open and is decided here:

* Shadows. The model is linear, shadows are not: pixels dark in the input (attached or cast shadow),
  saturated, outside the bootstrap's reliable region, or where the fitted model is itself in shadow are
  weighted out of the fit, and a second pass drops pixels whose quotient is an outlier.
* The quotient where it is unreliable (same pixels) is replaced by a smooth fill (normalised convolution
  of the reliable quotient) and clipped to a sane range, so shadows in the input are not baked into every
  relit image as dark albedo -- the failure of the paper's Fig. 11.
* Brightness. A relit image is the object under a light of the *same strength* as the input's, so relighting
  to the input's own light direction gives the input back.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .. import geometry
from ..config import RelightConfig
from ..core.numerics import gaussian, masked_gaussian
from ..errors import ConfigError, InputError
from .bootstrap import Bootstrap


@dataclass(frozen=True, eq=False)
class QuotientFit:
    """The result of :func:`fit_quotient`.

    Attributes
    ----------
    x : (3,) float64
        The input's light in the basis of the bootstrap lights.
    alpha : (N,) float64
        Albedo-combination coefficients, ``sum(alpha) == N``.
    quotient : (H, W) float32
        The regularised quotient image (0 outside ``mask``).
    input_light : (3,) float64
        The input's light in the camera frame, ``bootstrap.lights.T @ x``; its norm is its strength.
    reliability : (H, W) float32
        1 where the quotient is the measured ratio, 0 where it is the fill, blended between.
        The quotient is the input's albedo over the virtual object's, the alpha-weighted mean of the
        bootstrap objects: about 1 for an input like the bootstrap's average.
    mask : (H, W) bool
        Where the quotient (and every relit image) is defined.
    virtual_basis : (3, H, W) float32
        The virtual object ``sum_i alpha_i A_i / N`` under the 3 bootstrap lights.
    """

    x: np.ndarray
    alpha: np.ndarray
    quotient: np.ndarray
    input_light: np.ndarray
    reliability: np.ndarray
    mask: np.ndarray
    virtual_basis: np.ndarray

    @property
    def input_direction(self) -> np.ndarray:
        """The unit direction of the estimated input light."""
        return geometry.unit(self.input_light)


def _combine(basis: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``sum_i weights[i] basis[i]``: the (3, H, W) basis of a virtual object, one matrix-vector product."""
    n, _, h, w = basis.shape
    return (weights.astype(np.float32) @ basis.reshape(n, 3 * h * w)).reshape(3, h, w)


def _fit_samples(bootstrap: Bootstrap, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of every ``stride``-th reliable pixel and the basis there (N, 3, P), cached per bootstrap."""
    key = ("fit", stride)
    if key not in bootstrap._flat:
        grid = np.zeros(bootstrap.shape, bool)
        grid[::stride, ::stride] = True
        idx = np.flatnonzero(grid & bootstrap.reliable)
        n = bootstrap.n_objects
        A = np.ascontiguousarray(bootstrap.basis.reshape(n, 3, -1)[:, :, idx])
        bootstrap._flat[key] = (idx, A)
    return bootstrap._flat[key]


def solve_coefficients(A: np.ndarray, y: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Light ``x`` (3,) and albedo coefficients ``alpha`` (N,) minimising ``sum_i |W^1/2 (A_i x - alpha_i y)|^2``
    subject to ``sum alpha = N``.

    ``A`` is (N, 3, P), ``y`` and ``w`` (P,). Only 3x3 and NxN systems are solved: the pixel sums are
    ``G = sum_i A_i^T W A_i``, ``b_i = A_i^T W y`` and ``y^T W y``.
    """
    n = A.shape[0]
    flat = A.reshape(n * 3, -1)
    wf = w.astype(np.float32)
    Aw = flat * wf
    gram = (Aw @ flat.T).astype(np.float64)  # (3N, 3N); its diagonal blocks are A_i^T W A_i
    G = sum(gram[3 * i:3 * i + 3, 3 * i:3 * i + 3] for i in range(n))
    b = (Aw @ y.astype(np.float32)).astype(np.float64).reshape(n, 3)
    yy = float(np.dot(wf * y, y))
    if yy <= 0 or not np.all(np.isfinite(G)) or np.linalg.cond(G) > 1e10:
        raise InputError("relighting: too few usable (lit, unsaturated) pixels in the face to estimate the light")
    V = np.linalg.solve(G, b.T).T  # v_i as rows
    # Homogeneous system M alpha = 0, M_ji = b_j . v_i - delta_ji y^T y (scaled by 1/yy), with sum alpha = N.
    M = (b @ V.T) / yy - np.eye(n)
    kkt = np.zeros((n + 1, n + 1))
    kkt[:n, :n] = -M  # -M = I - K/yy is positive semi-definite: the Hessian of the objective in alpha
    kkt[:n, n] = kkt[n, :n] = 1.0
    rhs = np.zeros(n + 1)
    rhs[n] = n
    alpha = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:n]
    x = alpha @ V
    return x, alpha


def _smoothstep(v: np.ndarray, lo: float, hi: float) -> np.ndarray:
    t = np.clip((v - np.float32(lo)) * np.float32(1.0 / max(hi - lo, 1e-12)), 0.0, 1.0).astype(np.float32, copy=False)
    return t * t * (3.0 - 2.0 * t)


def _weighted_blur(vw: np.ndarray, ww: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Normalised convolution: the weighted Gaussian mean of values (given premultiplied ``vw``) and the
    local weight ``ww`` at scale ``sigma`` pixels."""
    s = max(0.5, sigma)
    return masked_gaussian(vw, ww, s, premultiplied=True), gaussian(ww, s)


def regularise_quotient(q: np.ndarray, reliability: np.ndarray, mask: np.ndarray, config: RelightConfig) -> np.ndarray:
    """Clip the raw quotient to ``[0, quotient_max * median]`` and replace it, where it is unreliable, by a
    smooth fill: the reliability-weighted mean at ``fill_sigma``, and at 4x that scale (then the median)
    where the fine scale has too little support (large shadows). The fill is smooth, so it is computed on a
    grid a few times coarser than the image and interpolated back."""
    r = (reliability * mask).astype(np.float32)
    good = r > 0.5
    med = float(np.median(q[good])) if np.any(good) else 1.0
    qc = np.clip(q, 0.0, config.quotient_max * med).astype(np.float32)
    h, w = q.shape
    sigma = config.fill_sigma * max(h, w)
    factor = max(1, int(sigma // 3))
    small = (max(1, w // factor), max(1, h // factor))
    vw = cv2.resize(qc * r, small, interpolation=cv2.INTER_AREA)
    ww = cv2.resize(r, small, interpolation=cv2.INTER_AREA)
    sig = sigma * small[0] / w
    fine, cover = _weighted_blur(vw, ww, sig)
    smaller = (max(1, small[0] // 4), max(1, small[1] // 4))
    coarse, cover_c = _weighted_blur(cv2.resize(vw, smaller, interpolation=cv2.INTER_AREA),
                                     cv2.resize(ww, smaller, interpolation=cv2.INTER_AREA), sig)  # 4x sigma, 4x coarser
    coarse = cv2.resize(np.where(cover_c > 1e-3, coarse, med).astype(np.float32), small, interpolation=cv2.INTER_LINEAR)
    a = np.clip(cover / 0.2, 0.0, 1.0)  # coverage 0.2: a fifth of the neighbourhood is measured
    fill = cv2.resize((a * fine + (1.0 - a) * coarse).astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    out = qc + (1.0 - r) * (fill - qc)
    out[~mask] = 0.0
    return out


def _check_image(image: np.ndarray, bootstrap: Bootstrap) -> np.ndarray:
    y = np.asarray(image, dtype=np.float32)
    if y.ndim != 2:
        raise InputError(f"relighting takes a grey image (H, W), got shape {y.shape}")
    if y.shape != bootstrap.shape:
        raise InputError(f"the image is {y.shape[1]}x{y.shape[0]} but the bootstrap frame is "
                         f"{bootstrap.shape[1]}x{bootstrap.shape[0]}; align the photo to the frame first")
    if not np.all(np.isfinite(y)):
        raise InputError("the image to relight holds NaN or infinite values")
    return y


def fit_quotient(image: np.ndarray, bootstrap: Bootstrap, mask: np.ndarray | None = None,
                 config: RelightConfig | None = None, fit_mask: np.ndarray | None = None) -> QuotientFit:
    """Fit the quotient image of an aligned grey ``image`` (H, W) in [0, 1] against ``bootstrap``.

    ``mask`` (H, W) bool is the foreground the quotient is made for (default: the bootstrap's);
    ``fit_mask`` (default: all of it) the part the light and the albedo mix are estimated on - the face,
    where the bootstrap is a face, when ``mask`` also holds hair and shoulders. See the module docstring.
    """
    cfg = config or RelightConfig()
    y = _check_image(image, bootstrap)
    m = bootstrap.mask if mask is None else np.asarray(mask, dtype=bool) & bootstrap.mask
    if m.shape != bootstrap.shape:
        raise InputError(f"the mask is {m.shape}, the bootstrap frame is {bootstrap.shape}")
    s = cfg.fit_stride
    idx, A = _fit_samples(bootstrap, s)
    ys = y.ravel()[idx]
    fm = m if fit_mask is None else m & np.asarray(fit_mask, dtype=bool)
    w0 = fm.ravel()[idx] & (ys > cfg.dark) & (ys < cfg.bright)
    if np.count_nonzero(w0) < 3 + bootstrap.n_objects:
        raise InputError("relighting: the face has almost no lit, unsaturated pixels (is the image black or white?)")
    w = w0
    for it in range(cfg.iterations):
        x, alpha = solve_coefficients(A, ys, w)
        if it + 1 == cfg.iterations:
            break
        d = (alpha[:, None] * x[None, :]).astype(np.float32).ravel() @ A.reshape(-1, A.shape[-1])
        ratio = ys / np.maximum(d, 1e-6)
        keep = w0 & (d > cfg.dark)
        if np.count_nonzero(keep) < 3 + bootstrap.n_objects:
            break
        med = np.median(ratio[keep])
        w = keep & (np.abs(np.log(np.maximum(ratio, 1e-6) / med)) < np.log(cfg.outlier_ratio))
    if np.sum(alpha) < 0 or not np.all(np.isfinite(x)):
        raise InputError("relighting: the light of the image could not be estimated")
    # The virtual object is the alpha-weighted *mean* of the bootstrap (sum alpha = N), so a quotient of 1
    # means "the bootstrap's average albedo"; the factor cancels in every relit image.
    virtual = _combine(bootstrap.basis, alpha / bootstrap.n_objects)
    d = np.tensordot(x.astype(np.float32), virtual, axes=(0, 0))
    if np.median(d[fm & (y > cfg.dark)]) <= 0:
        raise InputError("relighting: the estimated light does not light the face; is the image aligned?")
    q = y / np.maximum(d, 1e-6)
    rel = _smoothstep(d, cfg.dark, 2 * cfg.dark)
    if not cfg.keep_dark:
        rel *= _smoothstep(y, cfg.dark, 2 * cfg.dark)
    rel *= (y < cfg.bright) & bootstrap.reliable & m
    if cfg.shadow_ratio > 0 and not cfg.keep_dark:
        # A quotient far below the typical one is a shadow the model does not know (cast shadows lit by
        # ambient and inter-reflected light are not dark enough for the threshold above), or a very dark feature.
        med = float(np.median(q[rel > 0.5])) if np.any(rel > 0.5) else 1.0
        rel *= _smoothstep(q * np.float32(1.0 / med), cfg.shadow_ratio, 1.5 * cfg.shadow_ratio)
    # Penumbrae and the terminator are neither lit nor dark: widen every unreliable region by a margin.
    r = int(round(cfg.shadow_margin * max(y.shape)))
    if r > 0:
        rel = cv2.erode(rel, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)),
                        borderType=cv2.BORDER_REPLICATE) * m
    quotient = regularise_quotient(q, rel, m, cfg)
    return QuotientFit(x=x, alpha=alpha, quotient=quotient, input_light=bootstrap.lights.T @ x,
                       reliability=rel, mask=m, virtual_basis=virtual)


def relight(fit: QuotientFit, bootstrap: Bootstrap, light, strength: float | None = None) -> np.ndarray:
    """The fitted object under ``light``: ``Q * max(0, sum_i alpha_i A_i s')``, clipped to [0, 1], 0 outside
    the mask. ``light`` is a camera-frame direction; its strength is ``strength``, or by default the
    input's own (so relighting to the input's light gives the input back). The pipeline asks for
    ``strength=1``: a unit light, whatever the photo's exposure, as the mapping was trained on."""
    s_len = float(np.linalg.norm(fit.input_light)) if strength is None else float(strength)
    s = bootstrap.light_coefficients(geometry.unit(light) * s_len)
    shade = np.tensordot(s.astype(np.float32), fit.virtual_basis, axes=(0, 0))
    out = fit.quotient * np.maximum(shade, 0.0)
    return np.where(fit.mask, np.clip(out, 0.0, 1.0), 0.0).astype(np.float32)


def relight_many(image: np.ndarray, bootstrap: Bootstrap, lights, mask: np.ndarray | None = None,
                 config: RelightConfig | None = None, strength: float | None = None,
                 fit_mask: np.ndarray | None = None) -> np.ndarray:
    """Fit once (:func:`fit_quotient`) and relight to each of ``lights`` (k, 3): (k, H, W) float32."""
    L = np.atleast_2d(np.asarray(lights, dtype=np.float64))
    if L.ndim != 2 or L.shape[1] != 3:
        raise ConfigError(f"lights must be (k, 3), got {L.shape}")
    fit = fit_quotient(image, bootstrap, mask, config, fit_mask)
    return np.stack([relight(fit, bootstrap, l, strength) for l in L])
