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

from ..core import geometry
from ..core.errors import ConfigError, InputError
from ..core.numerics import gaussian, masked_gaussian, zero_outside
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


@dataclass(frozen=True, eq=False)
class _FitSamples:
    """The bootstrap at the fit's pixels: its basis ``A`` (N, 3, P), or for a factored bootstrap (objects of one
    shape) the objects' albedos (N, P) and the shape's shading (3, P), ``A_i = albedo_i * shading``, which the fit's
    sums read without making ``A``: a ninth of the work (the Gram matrix's 3x3 blocks of one shading)."""

    basis: np.ndarray | None
    albedos: np.ndarray | None
    shading: np.ndarray | None

    def sums(self, y: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(G, b)``: ``G = sum_i A_i^T W A_i`` (3, 3) and ``b_i = A_i^T W y`` (N, 3), float64."""
        if self.albedos is None:
            return _gram_and_b(self.basis, y, w)
        wf = w.astype(np.float32)
        s = self.shading
        # sum_i A_i^T W A_i = S diag(w * sum_i albedo_i^2) S^T, and b_i = S (albedo_i * w * y)
        g = (s * (wf * np.einsum("np,np->p", self.albedos, self.albedos))) @ s.T
        b = (self.albedos * (wf * y.astype(np.float32))) @ s.T
        return g.astype(np.float64), b.astype(np.float64)

    def model(self, alpha: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The fitted model at the samples, ``sum_i alpha_i A_i x`` (P,) float32."""
        if self.albedos is None:
            weights = (alpha[:, None] * x[None, :]).astype(np.float32).ravel()  # (N * 3,): object i's light k
            return weights @ self.basis.reshape(-1, self.basis.shape[-1])
        return (alpha.astype(np.float32) @ self.albedos) * (x.astype(np.float32) @ self.shading)


def _fit_samples(bootstrap: Bootstrap, stride: int) -> tuple[np.ndarray, _FitSamples]:
    """Flat indices of every ``stride``-th reliable pixel and the bootstrap there (:class:`_FitSamples`), cached
    per bootstrap."""
    key = ("fit", stride)
    if key not in bootstrap._flat:
        grid = np.zeros(bootstrap.shape, bool)
        grid[::stride, ::stride] = True
        idx = np.flatnonzero(grid & bootstrap.reliable)
        if bootstrap.factored:
            n = bootstrap.n_objects
            found = _FitSamples(None, np.take(bootstrap.albedos.reshape(n, -1), idx, axis=1),
                                np.take(bootstrap.shading.reshape(3, -1), idx, axis=1))
        else:
            found = _FitSamples(bootstrap.samples(idx), None, None)
        bootstrap._flat[key] = (idx, found)
    return bootstrap._flat[key]


def _gram_and_b(A: np.ndarray, y: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`_FitSamples.sums` of a basis ``A`` (N, 3, P) given whole."""
    n = A.shape[0]
    flat = A.reshape(n * 3, -1)
    Aw = flat * w.astype(np.float32)
    gram = (Aw @ flat.T).astype(np.float64)  # (3N, 3N); its diagonal blocks are A_i^T W A_i
    G = sum(gram[3 * i:3 * i + 3, 3 * i:3 * i + 3] for i in range(n))
    return G, (Aw @ y.astype(np.float32)).astype(np.float64).reshape(n, 3)


def solve_coefficients(A: np.ndarray | _FitSamples, y: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Light ``x`` (3,) and albedo coefficients ``alpha`` (N,) minimising ``sum_i |W^1/2 (A_i x - alpha_i y)|^2``
    subject to ``sum alpha = N``.

    ``A`` is (N, 3, P) (or the fit's samples, :class:`_FitSamples`), ``y`` and ``w`` (P,). Only 3x3 and NxN
    systems are solved: the pixel sums are ``G = sum_i A_i^T W A_i``, ``b_i = A_i^T W y`` and ``y^T W y``.
    """
    G, b = A.sums(y, w) if isinstance(A, _FitSamples) else _gram_and_b(A, y, w)
    n = b.shape[0]
    wf = w.astype(np.float32)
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


def regularise_quotient(q: np.ndarray, reliability: np.ndarray, mask: np.ndarray, *, quotient_max: float,
                        fill_sigma: float) -> np.ndarray:
    """Clip the raw quotient to ``[0, quotient_max * median]`` and replace it, where it is unreliable, by a
    smooth fill: the reliability-weighted mean at ``fill_sigma`` (a fraction of the frame's longer side), and
    at 4x that scale (then the median) where the fine scale has too little support (large shadows). The fill
    is smooth, so it is computed on a grid a few times coarser than the image and interpolated back.
    :func:`fit_quotient` gives both parameters."""
    r = (reliability * mask).astype(np.float32)
    good = r > 0.5
    med = float(np.median(q[good])) if np.any(good) else 1.0
    qc = np.clip(q, 0.0, quotient_max * med).astype(np.float32)
    h, w = q.shape
    sigma = fill_sigma * max(h, w)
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
    return zero_outside(qc + (1.0 - r) * (fill - qc), mask)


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


def _check_parameters(dark: float, bright: float, iterations: int, fit_stride: int, outlier_ratio: float,
                      quotient_max: float, shadow_ratio: float, shadow_margin: float, fill_sigma: float) -> None:
    """Refuse, naming it, a parameter of :func:`fit_quotient` outside its range."""
    problems = [
        (0 <= dark < bright <= 1, f"need 0 <= dark < bright <= 1, got dark={dark}, bright={bright}"),
        (iterations > 0, f"iterations must be positive, got {iterations}"),
        (fit_stride > 0, f"fit_stride must be positive, got {fit_stride}"),
        (outlier_ratio > 1, f"outlier_ratio must be > 1, got {outlier_ratio}"),
        (quotient_max > 1, f"quotient_max must be > 1, got {quotient_max}"),
        (0 <= shadow_ratio < 1, f"shadow_ratio must be in [0, 1), got {shadow_ratio}"),
        (0 <= shadow_margin < 0.2, f"shadow_margin must be in [0, 0.2), got {shadow_margin}"),
        (0 < fill_sigma <= 1, f"fill_sigma must be in (0, 1], got {fill_sigma}"),
    ]
    for ok, message in problems:
        if not ok:
            raise ConfigError(message)


def _fit_light(A: _FitSamples, ys: np.ndarray, w0: np.ndarray, n_objects: int, *, dark: float, iterations: int,
               outlier_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """The light ``x`` and albedo mix ``alpha`` on the samples ``ys`` weighted ``w0``; each pass after the first
    drops the samples the previous fit calls shadow (model below ``dark``) or outlier (quotient ``outlier_ratio``
    or more from the median, either way)."""
    w = w0
    for it in range(iterations):
        x, alpha = solve_coefficients(A, ys, w)
        if it + 1 == iterations:
            break
        d = A.model(alpha, x)
        ratio = ys / np.maximum(d, 1e-6)
        keep = w0 & (d > dark)
        if np.count_nonzero(keep) < 3 + n_objects:
            break
        med = np.median(ratio[keep])
        w = keep & (np.abs(np.log(np.maximum(ratio, 1e-6) / med)) < np.log(outlier_ratio))
    return x, alpha


def _reliability(y: np.ndarray, d: np.ndarray, q: np.ndarray, reliable: np.ndarray, m: np.ndarray, *, dark: float,
                 bright: float, keep_dark: bool, shadow_ratio: float, shadow_margin: float) -> np.ndarray:
    """Where the quotient ``q`` of ``y`` over the model ``d`` is the measured ratio (1), the fill (0), or between."""
    rel = _smoothstep(d, dark, 2 * dark)
    if not keep_dark:
        rel *= _smoothstep(y, dark, 2 * dark)
    rel *= (y < bright) & reliable & m
    if shadow_ratio > 0 and not keep_dark:
        # A quotient far below the typical one is a shadow the model does not know (cast shadows lit by
        # ambient and inter-reflected light are not dark enough for the threshold above), or a very dark feature.
        med = float(np.median(q[rel > 0.5])) if np.any(rel > 0.5) else 1.0
        rel *= _smoothstep(q * np.float32(1.0 / med), shadow_ratio, 1.5 * shadow_ratio)
    # Penumbrae and the terminator are neither lit nor dark: widen every unreliable region by a margin.
    r = int(round(shadow_margin * max(y.shape)))
    if r > 0:
        rel = cv2.erode(rel, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)),
                        borderType=cv2.BORDER_REPLICATE) * m
    return rel


def fit_quotient(image: np.ndarray, bootstrap: Bootstrap, mask: np.ndarray | None = None, *,
                 fit_mask: np.ndarray | None = None, dark: float = 0.05, bright: float = 0.98, iterations: int = 2,
                 fit_stride: int = 2, outlier_ratio: float = 3.0, quotient_max: float = 4.0, keep_dark: bool = True,
                 shadow_ratio: float = 0.4, shadow_margin: float = 0.01, fill_sigma: float = 0.03) -> QuotientFit:
    """Fit the quotient image of an aligned grey ``image`` (H, W) in [0, 1] against ``bootstrap``.

    Parameters
    ----------
    mask : (H, W) bool, the foreground the quotient is made for (default: the bootstrap's).
    fit_mask : the part of it the light and the albedo mix are estimated on (default: all of it) - the face,
        where the bootstrap is a face, when ``mask`` also holds hair and shoulders. See the module docstring.
    dark : input or model values below this are shadow: left out of the fit, their quotient filled.
    bright : input values above this are saturated: left out of the fit.
    iterations : fit passes; later passes drop pixels the previous fit calls shadow or outlier.
    fit_stride : the fit (3 + N unknowns) uses every stride-th pixel in each direction.
    outlier_ratio : pixels whose quotient is this far (either way) from the median leave the fit.
    quotient_max : the quotient is clipped to [0, quotient_max x its median].
    keep_dark : dark input pixels are features (NPR lines, pupils, brows), not shadows: their quotient is kept.
        False: they and low quotients (``shadow_ratio``) count as shadow and are filled smoothly - for photos
        under harsh directional light (paper Fig. 11), at the cost of dark features.
    shadow_ratio : with ``keep_dark`` off, a quotient below this x its median counts as unknown shadow and is
        filled (0 = off).
    shadow_margin : unreliable regions are widened by this fraction of the frame's longer side.
    fill_sigma : smoothing scale (fraction of the frame's longer side) of the fill of the unreliable quotient.
    """
    _check_parameters(dark, bright, iterations, fit_stride, outlier_ratio, quotient_max, shadow_ratio, shadow_margin,
                      fill_sigma)
    y = _check_image(image, bootstrap)
    m = bootstrap.mask if mask is None else np.asarray(mask, dtype=bool) & bootstrap.mask
    if m.shape != bootstrap.shape:
        raise InputError(f"the mask is {m.shape}, the bootstrap frame is {bootstrap.shape}")
    idx, A = _fit_samples(bootstrap, fit_stride)
    ys = y.ravel()[idx]
    fm = m if fit_mask is None else m & np.asarray(fit_mask, dtype=bool)
    w0 = fm.ravel()[idx] & (ys > dark) & (ys < bright)
    if np.count_nonzero(w0) < 3 + bootstrap.n_objects:
        raise InputError("relighting: the face has almost no lit, unsaturated pixels (is the image black or white?)")
    x, alpha = _fit_light(A, ys, w0, bootstrap.n_objects, dark=dark, iterations=iterations, outlier_ratio=outlier_ratio)
    if np.sum(alpha) < 0 or not np.all(np.isfinite(x)):
        raise InputError("relighting: the light of the image could not be estimated")
    # The virtual object is the alpha-weighted *mean* of the bootstrap (sum alpha = N), so a quotient of 1
    # means "the bootstrap's average albedo"; the factor cancels in every relit image.
    virtual = bootstrap.combine(alpha / bootstrap.n_objects)
    d = np.tensordot(x.astype(np.float32), virtual, axes=(0, 0))
    if np.median(d[fm & (y > dark)]) <= 0:
        raise InputError("relighting: the estimated light does not light the face; is the image aligned?")
    q = y / np.maximum(d, 1e-6)
    rel = _reliability(y, d, q, bootstrap.reliable, m, dark=dark, bright=bright, keep_dark=keep_dark,
                       shadow_ratio=shadow_ratio, shadow_margin=shadow_margin)
    quotient = regularise_quotient(q, rel, m, quotient_max=quotient_max, fill_sigma=fill_sigma)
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


def relight_many(image: np.ndarray, bootstrap: Bootstrap, lights, mask: np.ndarray | None = None, *,
                 strength: float | None = None, **fit) -> np.ndarray:
    """Fit once (:func:`fit_quotient`, which takes ``mask`` and the keywords ``fit``: ``fit_mask`` and its
    parameters) and relight to each of ``lights`` (k, 3) at ``strength`` (:func:`relight`): (k, H, W) float32."""
    L = np.atleast_2d(np.asarray(lights, dtype=np.float64))
    if L.ndim != 2 or L.shape[1] != 3:
        raise ConfigError(f"lights must be (k, 3), got {L.shape}")
    fit = fit_quotient(image, bootstrap, mask, **fit)
    return np.stack([relight(fit, bootstrap, l, strength) for l in L])
