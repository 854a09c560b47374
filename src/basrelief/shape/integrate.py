"""Integrating a gradient (or normal) field into a height field: least squares, Neumann boundaries.

The discretisation: heights live on pixels and the gradient lives on the *edges* between
4-neighbours. An edge's value is the height difference across it, so the least-squares height is
the solution of the discrete Poisson equation ``L h = div g`` with the 5-point graph Laplacian of
the edges that take part. On the full frame that Laplacian with reflecting (Neumann) borders is
diagonalised by the type-II DCT (Frankot & Chellappa 1988 in its cosine form; Simchony, Chellappa
& Shao 1990), so one forward and one inverse DCT solve it exactly. Given the exact forward
differences of a surface, the recovered surface is that surface up to a constant, to rounding.

With a foreground mask, only edges with both ends inside take part: nothing is integrated across
the silhouette, and the background can hold anything (NaN included). The masked Laplacian is no
longer diagonal in the DCT basis; it is solved by conjugate gradients preconditioned with the
full-frame DCT solve (a fictitious-domain preconditioner), which converges in about ten
iterations on a face-sized mask because the two operators differ only along the silhouette.

Base level: the mean height over each connected part of the mask is 0 (over the whole frame
without a mask); background pixels are 0. Callers that want a relief standing on 0 use
:func:`basrelief.shape.scale.scale_to_ratio` after.
"""

from __future__ import annotations

import functools
from typing import Callable

import cv2
import numpy as np
import scipy.fft as sfft

from ..core.errors import ConfigError
from ..core.geometry import mask_box, normals_to_gradients
from ..core.numerics import (NEIGHBOURS, conjugate_gradients, dct_inverse, gradient_adjoint,
                             laplacian_eigenvalues, poisson_neumann)


def _edge_values(p: np.ndarray, q: np.ndarray, sampling: str) -> tuple[np.ndarray, np.ndarray]:
    """Height differences across column edges (h[r,c+1]-h[r,c]) and row edges (h[r+1,c]-h[r,c])."""
    if sampling == "centre":  # p, q sampled at pixel centres: the trapezoid rule along each edge
        gx = 0.5 * (p[:, :-1] + p[:, 1:])
        gy = -0.5 * (q[:-1, :] + q[1:, :])
    elif sampling == "forward":  # p[r,c] = h[r,c+1]-h[r,c], q[r,c] = h[r,c]-h[r+1,c] (q = -dh/drow)
        gx = p[:, :-1].copy()
        gy = -q[:-1, :]
    else:
        raise ConfigError(f"gradient sampling must be 'centre' or 'forward', got {sampling!r}")
    return gx, gy


@functools.lru_cache(maxsize=8)
def _full_frame_inverse(shape: tuple[int, int], dtype: str):
    """The full frame's Neumann Poisson solve (:func:`dct_inverse`), made once per frame and dtype: the lights'
    integrations and the relief's each ask for one of a few frames."""
    return dct_inverse(laplacian_eigenvalues(shape).astype(dtype))


def _masked_laplacian(mask: np.ndarray, dtype) -> Callable[[np.ndarray], np.ndarray]:
    """``x -> G^T W G x`` for the edge graph of ``mask`` (an edge counts where both its ends are inside), for ``x``
    that is 0 off the mask, as the conjugate gradients' iterates are (their start and directions are kept to the
    mask): each pixel's in-mask degree times its value less its in-mask neighbours' sum, 0 off the mask. The same
    operator as ``neg_laplacian`` with the edges weighted by the mask, to rounding, in one OpenCV filter: a third
    of the time at 720x576."""
    m = mask.astype(dtype)
    kernel = NEIGHBOURS.astype(dtype)
    degree = cv2.filter2D(m, -1, kernel, borderType=cv2.BORDER_CONSTANT) * m

    def apply(x):
        return (degree * x - cv2.filter2D(x, -1, kernel, borderType=cv2.BORDER_CONSTANT)) * m

    return apply


def _masked_pcg(gx, gy, mask, parts: tuple[int, np.ndarray], tol: float, max_iter: int) -> tuple[np.ndarray, int]:
    """Least-squares heights on ``mask`` (a cropped box) from masked edge values, by DCT-PCG; ``parts``: the mask's
    :func:`_parts`.

    With several parts, each part's mean is kept out of the right-hand side and of the preconditioned directions.
    Each part's level is free in the masked system (a constant on it is in the Laplacian's null space), and the
    full-frame preconditioner does not know the parts: in float32 its rounding fed their levels' difference, which
    nothing damps, until the iterates diverged (two plateaus cut apart: 200 iterations and a residual 1000 times the
    start's). One part's level the full-frame solve already keeps out."""
    dtype = gx.dtype
    eh = (mask[:, :-1] & mask[:, 1:]).astype(dtype)
    ev = (mask[:-1, :] & mask[1:, :]).astype(dtype)
    m = mask.astype(dtype)
    full_frame = _full_frame_inverse(mask.shape, np.dtype(dtype).str)
    several = parts[0] > 2  # label 0 is the background

    def precond(r):  # (-L_full)^-1 of r, kept to the mask (and, with several parts, to each part's mean 0)
        z = full_frame(r) * m
        return _zero_mean_parts(z, mask, parts) if several else z

    b = gradient_adjoint(eh * gx, ev * gy)  # SPD system on the masked edge graph: G^T W G x = G^T W g
    if several:
        b = _zero_mean_parts(b, mask, parts)
    # The start: the full-frame solution with the silhouette edges cut, a good one.
    return conjugate_gradients(_masked_laplacian(mask, dtype), b, precond=precond, x0=precond(b), rtol=tol,
                               maxiter=max_iter)


def _parts(mask: np.ndarray) -> tuple[int, np.ndarray]:
    """``mask``'s 4-connected parts: OpenCV's label count (the background's label 0 included) and labels."""
    return cv2.connectedComponents(mask.astype(np.uint8), connectivity=4, ltype=cv2.CV_32S)


def _zero_mean_parts(x: np.ndarray, mask: np.ndarray, parts: tuple[int, np.ndarray]) -> np.ndarray:
    """Each 4-connected part of ``mask`` (``parts``, its :func:`_parts`) shifted to mean 0 (the means summed in
    float64, taken off in ``x``'s dtype); background 0; ``x``'s dtype.

    OpenCV's labelling, and for one part (the usual case) OpenCV's masked mean: a tenth of the time of
    ``ndimage.label`` and ``ndimage.mean`` at 705x576, the same mean to rounding; several parts: one ``bincount``."""
    count, labels = parts
    if count < 2:  # label 0 is the background: no part
        return np.zeros_like(x)
    if count == 2:
        shift = x.dtype.type(cv2.mean(x, mask.astype(np.uint8))[0])
    else:
        flat = labels.ravel()
        areas = np.maximum(np.bincount(flat, minlength=count), 1)
        means = np.bincount(flat, weights=x.ravel(), minlength=count) / areas
        shift = means.astype(x.dtype)[labels]
    return np.where(mask, x - shift, 0).astype(x.dtype, copy=False)


def integrate_gradients(
    p: np.ndarray,
    q: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    sampling: str = "centre",
    tol: float = 1e-5,
    max_iter: int = 200,
) -> np.ndarray:
    """Least-squares height field (H, W) float32 from camera-frame gradients ``p = dh/dcol``, ``q = -dh/drow``.

    Parameters
    ----------
    p, q : (H, W) arrays
        Gradients in the conventions of :mod:`basrelief.core.geometry`. Values outside ``mask`` are ignored.
    mask : (H, W) bool, optional
        Foreground. Only the edges between two foreground pixels are integrated (Neumann boundary
        on the silhouette, no bleeding). None: the whole frame, solved by one DCT pair.
    sampling : "centre" or "forward"
        "centre": ``p, q`` are slopes at pixel centres (from normals, or from
        :func:`geometry.height_gradients`); an edge takes the mean of its two ends. "forward":
        ``p[r, c] = h[r, c+1] - h[r, c]`` and ``q[r, c] = h[r, c] - h[r+1, c]``, the differences this
        solver's Laplacian is built from; exact forward differences integrate back exactly.
    tol : float
        Relative residual at which the masked conjugate-gradient solve stops.
    max_iter : int
        Cap on the masked solve's iterations.

    Returns
    -------
    (H, W) float32 heights in pixel units: mean 0 over each connected part of the mask (over the
    frame without a mask), 0 on the background.
    """
    p = np.asarray(p)
    q = np.asarray(q)
    if p.ndim != 2 or p.shape != q.shape:
        raise ConfigError(f"gradients p and q must be two arrays of one (H, W) shape, got {p.shape} and {q.shape}")
    if mask is None:
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            raise ConfigError("gradients hold NaN or infinite values; pass a mask that leaves them out")
        if min(p.shape) < 2:  # a single row or column: the DCT needs two; the masked solve pads
            return integrate_gradients(p, q, np.ones(p.shape, bool), sampling=sampling, tol=tol, max_iter=max_iter)
        gx, gy = _edge_values(p.astype(np.float64), q.astype(np.float64), sampling)
        h = poisson_neumann(gradient_adjoint(gx, gy))
        return (h - h.mean()).astype(np.float32)

    mask = np.asarray(mask, dtype=bool)
    if mask.shape != p.shape:
        raise ConfigError(f"the mask is {mask.shape} but the gradients are {p.shape}")
    out = np.zeros(p.shape, np.float32)
    if not mask.any():
        return out
    box = mask_box(mask)
    m = mask[box]
    # The solve runs on the mask's bounding box padded (with background) to sizes the FFT is quick
    # at: a prime side such as 701 makes a DCT three times slower than 720.
    # A part one pixel thin (a row or column) still has its edges along it: pad to two at least.
    fh, fw = (sfft.next_fast_len(max(2, n), real=True) for n in m.shape)
    # float32 halves the time and reaches relative residuals of ~1e-6; tighter asks need float64.
    dtype = np.float32 if tol >= 1e-6 else np.float64
    mp = np.zeros((fh, fw), bool)
    mp[: m.shape[0], : m.shape[1]] = m
    padded = []
    for g in (p, q):  # the slopes on the mask, 0 on the background and the padding (what is there is not read)
        gp = np.zeros((fh, fw), dtype)
        np.copyto(gp[: m.shape[0], : m.shape[1]], g[box], where=m, casting="unsafe")
        if not np.all(np.isfinite(gp)):
            raise ConfigError("gradients hold NaN or infinite values inside the mask")
        padded.append(gp)
    gx, gy = _edge_values(*padded, sampling)
    parts = _parts(mp)  # labelled once, for the solve and the parts' means (the padding is background)
    x, _ = _masked_pcg(gx, gy, mp, parts, tol, max_iter)
    h, w = m.shape
    out[box] = _zero_mean_parts(x[:h, :w], m, (parts[0], parts[1][:h, :w]))
    return out


def integrate_normals(
    normals: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    min_nz: float = 0.05,
    tol: float = 1e-5,
    max_iter: int = 200,
) -> np.ndarray:
    """Height field (H, W) float32 of a unit-normal field (H, W, 3), see :func:`integrate_gradients`.

    ``min_nz`` bounds the slope a grazing normal may claim (|gradient| <= ~1/min_nz, 20 by default),
    so that a few near-horizontal normals at a silhouette or a crease cannot dominate the solve.
    """
    n = np.asarray(normals)
    if n.ndim != 3 or n.shape[-1] != 3:
        raise ConfigError(f"normals must be an (H, W, 3) array, got shape {n.shape}")
    if mask is None:
        p, q = normals_to_gradients(n, min_nz=min_nz)
        return integrate_gradients(p, q, None, sampling="centre", tol=tol, max_iter=max_iter)
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != n.shape[:2]:
        raise ConfigError(f"the mask is {mask.shape} but the normals are {n.shape[:2]}")
    # The solve reads the mask's bounding box alone: the slopes are needed there only (the same result).
    box = mask_box(mask)
    out = np.zeros(mask.shape, np.float32)
    p, q = normals_to_gradients(n[box], min_nz=min_nz)
    out[box] = integrate_gradients(p, q, mask[box], sampling="centre", tol=tol, max_iter=max_iter)
    return out
