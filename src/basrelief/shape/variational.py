"""Variational shape from shading on the heights themselves (Horn 1990; Horn & Brooks 1986).

Worthington-Hancock keeps each normal on its irradiance cone and lets smoothing choose the azimuth;
nothing ties the azimuths to one surface, so the needle map it settles on is not integrable and
its errors survive integration. Horn ("Height and gradient from shading", IJCV 5(1), 1990) makes
the height the unknown, so integrability holds by construction, and minimises

    E(z) = sum_mask (n(z) . l - I)^2 + smooth * sum (L z)^2 + prior * sum_mask (z - z_prior)^2

(the data term summed over the images when there are several of one surface under several
lights), where ``n(z)`` is the unit normal of the central-difference gradient of ``z`` (the one
:func:`basrelief.core.geometry.height_to_normals` renders with), ``L`` the 5-point Laplacian (a
curvature penalty, which unlike a slope penalty does not flatten the relief) and ``z_prior`` the
start. One image fixes only the slope along the light; the rest comes from the start: the data term alone,
from Worthington-Hancock's surface, reaches a residual below the truth's on a surface still degrees off, while
a weak tie to a face prior (a template head's relief) brings it much nearer (bench/README.md, "Tuning record":
variational SFS).

Solver: Levenberg-Marquardt (Gauss-Newton with a damping that grows when a step fails), each
linear system by conjugate gradients preconditioned with the full-frame DCT solve of the
constant-coefficient operator ``c(-L) + smooth L^2 + prior + damping`` (the fictitious-domain
idea of :mod:`basrelief.shape.integrate`), coarse to fine over two pyramid levels, in float32.

Resolution: the solve runs on the mask's box downscaled to ``side`` pixels (200: a quarter of the
paper's 701x841 frame's face), and only its correction to the start is upsampled. The start already
holds the low frequencies, and the caller puts back the fine detail along the light by setting each
full-resolution normal on its irradiance cone, which one image fixes exactly. This is both far faster and more
accurate than solving every pixel (``bench/bench_shape.py --roundtrip``; bench/README.md, "Tuning record":
variational SFS): at full resolution the same few iterations reach less far, and the weights are chosen at
~200 pixels.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..core.numerics import (central_gradient, central_gradient_adjoint, conjugate_gradients, dct_inverse,
                             laplacian_eigenvalues, neg_laplacian)

# The linear solves stop at this relative residual: a solve this exact is enough in float32, and going on makes
# denormal numbers, which are slow.
_CG_RTOL = 1e-6


def _residual(z, l, image, data_w):
    """Shading residuals ``n(z).l_k - I_k`` (k, h, w) and their derivatives with respect to ``p`` and ``q``.

    ``l`` is (k, 3), ``image`` (k, h, w): one image per light. Pixels in attached shadow (``I = 0``)
    only ask that ``n.l <= 0``: no residual once it is.
    """
    p, q = central_gradient(z)
    s = np.sqrt(1.0 + p * p + q * q)
    lx, ly, lz = (l[:, i, None, None] for i in range(3))
    a = -p * lx - q * ly + lz
    r = a / s - image
    dp = -lx / s - a * p / s**3
    dq = -ly / s - a * q / s**3
    w = data_w * ~((image <= 0) & (a < 0))
    return r * w, dp * w, dq * w


def _laplacian(x: np.ndarray) -> np.ndarray:
    """The 5-point Laplacian of ``x`` with reflecting borders, ``-neg_laplacian(x)`` to rounding: OpenCV's filter,
    a third of the time of the differences in the conjugate gradients' inner loop (149x136 float32)."""
    return cv2.Laplacian(x, -1, ksize=1, borderType=cv2.BORDER_REFLECT)


def _energy(z, l, image, data_w, prior_w, z_prior, smooth):
    r = _residual(z, l, image, data_w)[0]
    return float(np.sum(r * r) + smooth * np.sum(neg_laplacian(z) ** 2) + np.sum(prior_w * (z - z_prior) ** 2))


def _refine_level(image, mask, known, l, z, z_prior, smooth, prior, iterations, cg_iterations):
    """Levenberg-Marquardt on one level; arrays are the mask's box, float32."""
    data_w = mask.astype(np.float32)
    prior_w = np.float32(prior) * (mask & known).astype(np.float32)
    den = laplacian_eigenvalues(z.shape).astype(np.float32)  # >= 0
    mu = 1e-3
    energy = _energy(z, l, image, data_w, prior_w, z_prior, smooth)
    for _ in range(iterations):
        r, dp, dq = _residual(z, l, image, data_w)
        # J^T J summed over the lights is, per pixel, the 2x2 form [[a, b], [b, c]] on (p, q).
        jpp, jpq, jqq = np.sum(dp * dp, axis=0), np.sum(dp * dq, axis=0), np.sum(dq * dq, axis=0)
        c = 0.5 * float(np.mean((jpp + jqq)[mask]))
        g = (central_gradient_adjoint(np.sum(dp * r, axis=0), np.sum(dq * r, axis=0))
             + smooth * neg_laplacian(neg_laplacian(z)) + prior_w * (z - z_prior))

        def apply_a(x, diagonal):
            px, qx = central_gradient(x)
            out = central_gradient_adjoint(jpp * px + jpq * qx, jpq * px + jqq * qx)
            out += smooth * _laplacian(_laplacian(x))
            out += diagonal * x
            return out

        for _try in range(4):
            eig = (c * den + smooth * den * den + prior + mu).astype(np.float32)
            diagonal = prior_w + mu  # the prior's tie and the damping, once per try
            step, _ = conjugate_gradients(lambda x: apply_a(x, diagonal), g, precond=dct_inverse(eig),
                                          rtol=_CG_RTOL, maxiter=cg_iterations)
            trial = z - step
            e = _energy(trial, l, image, data_w, prior_w, z_prior, smooth)
            if e < energy:
                z, energy, mu = trial, e, max(mu / 3.0, 1e-8)
                break
            mu *= 4.0
        else:
            break  # no step lowers the energy: converged as far as this level goes
    return z


def _working_shapes(shape: tuple[int, int], side: int, levels: int) -> list[tuple[int, int]]:
    """Pyramid shapes (fine to coarse) of the solve: the finest has its longer side at most ``side``
    (the box itself when it is smaller), each coarser one halves it, none below 48 pixels."""
    h, w = shape
    f = min(1.0, side / max(h, w))
    shapes = [(max(2, round(h * f)), max(2, round(w * f)))]
    for _ in range(levels - 1):
        h, w = shapes[-1]
        if min(h, w) < 48:
            break
        shapes.append(((h + 1) // 2, (w + 1) // 2))
    return shapes


def _resize(a: np.ndarray, shape: tuple[int, int], interpolation=cv2.INTER_AREA) -> np.ndarray:
    return cv2.resize(a, (shape[1], shape[0]), interpolation=interpolation)


def refine_heights(image: np.ndarray, light: np.ndarray, mask: np.ndarray, z0: np.ndarray, *, smooth: float = 1e-2,
                   prior: float = 1e-3, iterations: int = 5, cg_iterations: int = 15, levels: int = 2,
                   side: int = 10**9, known: np.ndarray | None = None) -> np.ndarray:
    """Heights (H, W) float32 that minimise Horn's energy (module docstring) from the start ``z0``.

    Parameters
    ----------
    image : (H, W) float in [0, 1], brightness of a unit-albedo surface under the unit ``light``; or
        (k, H, W) images of one surface under k lights ``light`` (k, 3), whose data terms add up: two
        lights fix both slopes, where one fixes only the slope along itself.
    mask : (H, W) bool foreground (not empty); the data and prior terms count there only.
    z0 : (H, W) heights in pixel units, the start and the prior the heights are tied to.
    smooth, prior : weights of the curvature and the prior terms (at the solve's resolution).
    iterations : Levenberg-Marquardt steps per pyramid level; ``cg_iterations`` per linear solve.
    levels : pyramid levels (1 = the finest only); each coarser level halves the image.
    side : the finest level's longer side at most (the mask's bounding box is downscaled to it).
        The start already holds the low frequencies and the caller puts the fine detail back from
        the image itself (each normal onto its irradiance cone), so the solve need not see every
        pixel: the correction it makes to ``z0`` is smooth and is upsampled to full resolution.
    known : (H, W) bool, optional
        Where ``z0`` is a prior (everywhere by default); elsewhere it is only the start.

    Returns heights on the mask (0 outside) in ``z0``'s pixel units: ``z0`` plus the upsampled correction.
    """
    l = np.asarray(light, np.float32).reshape(-1, 3)
    rows, cols = np.nonzero(np.any(mask, axis=1))[0], np.nonzero(np.any(mask, axis=0))[0]
    box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
    img_b = np.asarray(image, np.float32).reshape((len(l),) + mask.shape)[(slice(None),) + box]
    m_b = np.asarray(mask, bool)[box]
    z_b = np.asarray(z0, np.float32)[box]
    k_b = np.ones(m_b.shape, bool) if known is None else np.asarray(known, bool)[box]
    shapes = _working_shapes(m_b.shape, side, levels)
    z = zp = z_prev = f_prev = None
    for shape in shapes[::-1]:
        f = m_b.shape[1] / shape[1]  # heights are in pixels: a coarser level's heights are smaller by its factor
        full = shape == m_b.shape
        im = img_b if full else np.stack([_resize(i, shape) for i in img_b])
        mk = m_b if full else _resize(m_b.astype(np.float32), shape) > 0.5
        kn = k_b if full else _resize(k_b.astype(np.float32), shape) > 0.5
        zp = z_b if full else _resize(z_b, shape) / np.float32(f)
        z = zp.copy() if z is None else zp + _resize(z - z_prev, shape, cv2.INTER_LINEAR) * np.float32(f_prev / f)
        z = _refine_level(im, mk, kn, l, z, zp, smooth, prior, iterations, cg_iterations)
        z_prev, f_prev = zp, f
    if z.shape != m_b.shape:  # the correction is smooth where the start was right: upsample it, not the heights
        z = z_b + _resize(z - zp, m_b.shape, cv2.INTER_CUBIC) * np.float32(f)
    out = np.zeros(mask.shape, np.float32)
    out[box] = np.where(m_b, z, 0.0)
    return out
