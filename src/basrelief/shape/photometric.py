"""Photometric stereo (paper section 5; Woodham 1980): normals from k >= 3 images under known lights.

For a Lambertian surface ``I_i = rho * n . l_i``. With the paper's three orthonormal lights the
system inverts by a transpose, ``rho n = [l1 l2 l3] [I1 I2 I3]^T`` (eq. 2). For any other k >= 3
independent lights the least-squares solution is the pseudo-inverse; a pixel in attached shadow
under some light (``I_i ~ 0``, where ``n . l_i < 0`` and the linear model is wrong) drops that light
when enough others remain.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from ..config import WIDTH_TO_DEPTH
from ..core.errors import ConfigError
from ..core.geometry import normals_to_gradients, ps_lights, unit
from ..core.numerics import zero_outside
from .enhance import enhance_gradients
from .integrate import integrate_gradients
from .scale import scale_to_ratio


class PSResult(NamedTuple):
    normals: np.ndarray  # (H, W, 3) float32 unit normals, z >= 0; 0 where albedo is 0 or outside the mask
    albedo: np.ndarray  # (H, W) float32, the length of rho * n


def _stack(images, lights) -> tuple[np.ndarray, np.ndarray]:
    """The images as one (H, W, k) float32 stack and the lights as unit rows (k, 3), checked."""
    imgs, ls = _planes(images, lights)
    return np.stack(imgs, axis=-1), ls


def _planes(images, lights) -> tuple[list[np.ndarray], np.ndarray]:
    """The images as contiguous float32 planes and the lights as unit rows (k, 3), checked: at least three images
    of one (H, W) size, all finite, one light each, three of them independent."""
    imgs = [np.ascontiguousarray(i, dtype=np.float32) for i in images]
    if len(imgs) < 3:
        raise ConfigError(f"photometric stereo needs at least 3 images, got {len(imgs)}")
    ls = np.stack([unit(v) for v in lights]) if lights is not None else None
    if ls is None or len(ls) != len(imgs):
        raise ConfigError(f"photometric stereo needs one light per image, got {len(imgs)} images and "
                          f"{0 if ls is None else len(ls)} lights")
    shape = imgs[0].shape
    if len(shape) != 2 or any(i.shape != shape for i in imgs):
        raise ConfigError(f"photometric stereo needs grey images of one (H, W) size, got {[i.shape for i in imgs]}")
    if not all(np.isfinite(i).all() for i in imgs):
        raise ConfigError("a photometric-stereo image holds NaN or infinite values")
    if np.linalg.matrix_rank(ls, tol=1e-6) < 3:
        raise ConfigError("photometric stereo needs three linearly independent light directions")
    return imgs, ls


def _finish(b: np.ndarray | list[np.ndarray], mask) -> PSResult:
    """``rho * n`` ((H, W, 3), or its three planes) to unit normals facing the viewer and albedo."""
    # On contiguous planes: numpy's norms and broadcasts over an interleaved last axis are several times slower.
    bx, by, bz = b if isinstance(b, list) else cv2.split(np.ascontiguousarray(b, dtype=np.float32))
    np.maximum(bz, 0.0, out=bz)  # a visible surface cannot face away from the viewer
    rho = bx * bx
    rho += by * by
    rho += bz * bz
    np.sqrt(rho, out=rho)
    length = np.maximum(rho, 1e-12)
    planes = [np.divide(c, length, out=c) for c in (bx, by, bz)]
    if mask is not None:
        planes, rho = [zero_outside(c, mask) for c in planes], zero_outside(rho, mask)
    return PSResult(cv2.merge(planes), rho)


def is_orthonormal(lights, tol: float = 1e-6) -> bool:
    """Whether three light directions are orthonormal (so eq. 2 of the paper applies)."""
    l = np.asarray(lights, dtype=np.float64)
    return l.shape == (3, 3) and bool(np.allclose(l @ l.T, np.eye(3), atol=tol))


def ps_orthogonal(images3, lights=None, mask: np.ndarray | None = None) -> PSResult:
    """Paper eq. 2: ``rho n = [l1 l2 l3] [I1 I2 I3]^T`` for three orthonormal lights (default :func:`geometry.ps_lights`)."""
    imgs, ls = _planes(images3, ps_lights() if lights is None else lights)
    if not is_orthonormal(ls):
        raise ConfigError("eq. 2 needs three orthonormal lights; use ps_least_squares for others")
    # Each plane of rho n a sum of the three images weighted by a column of the lights, written in place: no
    # (H, W, 3) stack to multiply and split again.
    l = ls.astype(np.float32)
    planes = []
    for j in range(3):
        b = np.multiply(imgs[0], l[0, j])
        b += np.multiply(imgs[1], l[1, j])
        b += np.multiply(imgs[2], l[2, j])
        planes.append(b)
    return _finish(planes, mask)


def ps_least_squares(images, lights, mask: np.ndarray | None = None, *, shadow: float = 0.02) -> PSResult:
    """Least-squares photometric stereo for k >= 3 known lights.

    With k > 3, observations darker than ``shadow`` are taken as attached shadow and left out of a
    pixel's solve as long as three independent lights remain; pixels grouped by which lights they
    keep share one pseudo-inverse, so the cost is one matrix product per group.
    """
    stack, ls = _stack(images, lights)
    h, w, k = stack.shape
    flat = stack.reshape(-1, k)
    b = np.zeros((h * w, 3), np.float32)
    if k == 3:
        b[:] = flat @ np.linalg.inv(ls).T.astype(np.float32)
        return _finish(b.reshape(h, w, 3), mask)
    lit = flat > shadow
    if mask is not None:
        lit &= np.asarray(mask, bool).reshape(-1, 1)
    if k > 62:
        raise ConfigError(f"photometric stereo takes at most 62 lights, got {k}")
    codes = lit.astype(np.int64) @ (np.int64(1) << np.arange(k, dtype=np.int64))
    uniq, inverse = np.unique(codes, return_inverse=True)
    full = np.linalg.pinv(ls).astype(np.float32)  # (3, k)
    order = np.argsort(inverse, kind="stable")
    bounds = np.cumsum(np.bincount(inverse, minlength=len(uniq)))[:-1]
    for rows in np.split(order, bounds):
        keep = lit[rows[0]]
        if keep.sum() >= 3 and np.linalg.matrix_rank(ls[keep], tol=1e-6) == 3:
            b[rows] = flat[rows][:, keep] @ np.linalg.pinv(ls[keep]).T.astype(np.float32)
        else:  # too few lit observations: every light, shadows included
            b[rows] = flat[rows] @ full.T
    return _finish(b.reshape(h, w, 3), mask)


def photometric_stereo(images, lights=None, mask: np.ndarray | None = None, *, shadow: float = 0.02) -> PSResult:
    """Eq. 2 when the lights are the three orthonormal ones it needs, least squares otherwise."""
    if lights is None:
        lights = ps_lights()
    ls = np.stack([unit(v) for v in lights])
    if len(ls) == 3 and is_orthonormal(ls):
        return ps_orthogonal(images, ls, mask)
    return ps_least_squares(images, ls, mask, shadow=shadow)


def ps_relief(images, lights=None, mask: np.ndarray | None = None, *, width_to_depth: float = WIDTH_TO_DEPTH,
              enhance: float = 1.0, enhance_sigma: float = 4.0, shadow: float = 0.02,
              integration_tol: float = 1e-5) -> np.ndarray:
    """The paper's PS route: normals (eq. 2 or least squares), enhancement, integration, scaling.

    Parameters
    ----------
    enhance : strength of the enhancement of salient features (:func:`~basrelief.shape.enhance.enhance_gradients`;
        0 = off).
    enhance_sigma : scale (pixels) of the base that the enhancement boosts the detail against.
    shadow : with more than 3 lights, observations darker than this are left out as shadow.
    integration_tol : relative residual where the integration of the slopes stops
        (:func:`~basrelief.shape.integrate.integrate_gradients`).

    Returns heights (H, W) float32 spanning ``W / width_to_depth`` over the mask, 0 outside.
    """
    if not (enhance >= 0 and enhance_sigma > 0 and 0 <= shadow < 1 and 0 < integration_tol < 1):
        raise ConfigError(f"enhance must be >= 0, enhance_sigma positive, shadow in [0, 1) and integration_tol in "
                          f"(0, 1), got {enhance}, {enhance_sigma}, {shadow} and {integration_tol}")
    res = photometric_stereo(images, lights, mask, shadow=shadow)
    m = np.ones(res.albedo.shape, bool) if mask is None else np.asarray(mask, bool)
    p, q = normals_to_gradients(res.normals, min_nz=0.05)
    p, q = enhance_gradients(p, q, m, strength=enhance, sigma=enhance_sigma)
    h = integrate_gradients(p, q, mask, tol=integration_tol)
    return scale_to_ratio(h, m, width_to_depth)
