"""Depth map to bas-relief in the gradient domain: remove jumps, attenuate, boost detail, re-integrate.

After T. Weyrich, J. Deng, C. Barnes, S. Rusinkiewicz and A. Finkelstein, "Digital bas-relief from 3D
scenes", SIGGRAPH 2007, and J. Kerber, A. Tevs, A. Belyaev, R. Zayer and H.-P. Seidel, "Feature
sensitive bas relief generation", SMI 2009; the attenuation is R. Fattal, D. Lischinski and M. Werman's
(SIGGRAPH 2002) single-scale form ``g * (alpha / |g|) ** (1 - beta)``, which compresses large slopes
and keeps (or lifts) small ones.

The attenuated field is no longer a gradient; its least-squares integral over the foreground is found
by :func:`basrelief.shape.integrate.integrate_gradients`. Every edge across a jump asks for zero
slope, so jumps close up; edges to the background take no part. Parts of the mask that are not
connected get no common level (each is centred on its own mean before the final scaling).
"""

from __future__ import annotations

import numpy as np

from ..core.numerics import masked_gaussian
from ..shape.integrate import integrate_gradients


def _forward_differences(d: np.ndarray, mask: np.ndarray, threshold: float):
    """Row/column forward differences, zero where an edge leaves the foreground or is a jump."""
    dc = np.zeros_like(d)
    dr = np.zeros_like(d)
    dc[:, :-1] = d[:, 1:] - d[:, :-1]
    dr[:-1, :] = d[1:, :] - d[:-1, :]
    ok_c = np.zeros_like(mask)
    ok_r = np.zeros_like(mask)
    ok_c[:, :-1] = mask[:, 1:] & mask[:, :-1]
    ok_r[:-1, :] = mask[1:, :] & mask[:-1, :]
    ok_c &= np.abs(dc) < threshold
    ok_r &= np.abs(dr) < threshold
    return np.where(ok_c, dc, 0.0), np.where(ok_r, dr, 0.0), ok_c, ok_r


def gradient_compress(
    depth: np.ndarray,
    mask: np.ndarray,
    *,
    threshold: float = 5.0,
    alpha: float = 0.1,
    beta: float = 0.9,
    boost: float = 0.0,
    sigma: float = 4.0,
) -> np.ndarray:
    """Gradient-domain compression of a depth map's foreground (unscaled: feed to ``scale_to_ratio``).

    Parameters
    ----------
    depth : (H, W) pixel units, larger = nearer. mask : (H, W) bool foreground.
    threshold : slopes at or above this (pixel units) are jumps and are set to zero.
    alpha : the slope left unchanged by the attenuation, as a fraction of the mean foreground slope;
        larger slopes shrink, smaller grow. beta : the attenuation exponent (1 = none, 0 = all slopes
        become ``alpha``).
    boost : unsharp-mask gain on the attenuated slopes' detail above ``sigma`` pixels (0 = off).

    Returns
    -------
    (H, W) float64 height field, 0 off the foreground; its own offset and scale.
    """
    d = np.where(mask, np.asarray(depth, dtype=np.float64), 0.0)
    dc, dr, ok_c, ok_r = _forward_differences(d, mask, threshold)
    # The magnitude at a pixel from its two outgoing edges; a missing edge counts as flat.
    mag = np.hypot(dc, dr)
    valid = ok_c | ok_r
    if not valid.any():
        return np.zeros_like(d)
    a = alpha * float(mag[valid].mean()) + 1e-12
    scale = np.where(valid, (a / np.maximum(mag, 1e-3 * a)) ** (1.0 - beta), 0.0)
    dc, dr = dc * scale, dr * scale
    if boost > 0:
        # the detail above the slopes' Gaussian average over the valid samples only
        dc = dc + boost * (dc - np.where(ok_c, masked_gaussian(dc, ok_c, sigma), 0.0))
        dr = dr + boost * (dr - np.where(ok_r, masked_gaussian(dr, ok_r, sigma), 0.0))
    # integrate_gradients takes camera-frame forward slopes: p along columns, q = -(row difference).
    h = integrate_gradients(dc, -dr, mask, sampling="forward")
    return np.where(mask, h.astype(np.float64), 0.0)
