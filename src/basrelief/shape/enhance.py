"""Salient-feature enhancement after photometric stereo (paper section 5, "the same postprocessing
as in our previous work", Wu et al., CAD 2013): unsharp masking in the gradient domain.

The recovered gradients are split into a base, their Gaussian smoothing over the foreground, and
the detail above it; the detail is boosted: ``g' = g_base + (1 + k) (g - g_base)``. Working on
gradients rather than heights keeps the boost local to creases (eyes, lips, nostrils) instead of
raising whole regions, and the Poisson integration after it turns the boosted field back into the
nearest surface. The smoothing is a normalised convolution restricted to the mask, so the
background neither enters the base nor gains detail at the silhouette.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import ConfigError
from ..core.geometry import gradients_to_normals, mask_box, normals_to_gradients
from ..core.numerics import TINY_WEIGHT, blur_reach, gaussian, zero_outside


def enhance_gradients(p: np.ndarray, q: np.ndarray, mask: np.ndarray | None = None, *,
                      strength: float = 1.0, sigma: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """Boosted gradients ``g_base + (1 + strength) (g - g_base)``, base = Gaussian (``sigma`` px) over ``mask``.

    ``strength = 0`` returns the input. Outside the mask the gradients are returned as 0.
    """
    if strength < 0 or not np.isfinite(strength):
        raise ConfigError(f"enhancement strength must be >= 0, got {strength}")
    if not (sigma > 0):
        raise ConfigError(f"enhancement sigma must be positive, got {sigma}")
    p = np.asarray(p, dtype=np.float32)
    q = np.asarray(q, dtype=np.float32)
    if p.shape != q.shape or p.ndim != 2:
        raise ConfigError(f"gradients p and q must be two arrays of one (H, W) shape, got {p.shape} and {q.shape}")
    m = np.ones(p.shape, np.float32) if mask is None else np.asarray(mask, bool).astype(np.float32)
    if strength == 0 or mask is None or not m.any():
        return _boosted(p, q, m, strength, sigma)
    # On the mask's box grown by the blur's reach: outside the mask the gradients are 0 and so is what the blurs
    # carry in; the frame's edges, where the box meets them, reflect as before.
    box = mask_box(m > 0, blur_reach(sigma))
    out = (np.zeros(p.shape, np.float32), np.zeros(p.shape, np.float32))
    out[0][box], out[1][box] = _boosted(p[box], q[box], m[box], strength, sigma)
    return out


def _boosted(p: np.ndarray, q: np.ndarray, m: np.ndarray, strength: float, sigma: float):
    """:func:`enhance_gradients` of float32 ``p``, ``q`` over the 0/1 float32 weight ``m``, on the arrays given."""
    inside = m > 0
    p, q = zero_outside(p, inside), zero_outside(q, inside)
    if strength == 0:
        return p, q
    # masked_gaussian(g, m, sigma) of both, sharing the blurred weight (g is 0 where the 0/1 weight m is: g m = g)
    weight = np.maximum(gaussian(m, sigma), np.float32(TINY_WEIGHT))
    out = []
    for g in (p, q):
        base = gaussian(g, sigma)
        base /= weight
        detail = g - base
        detail *= np.float32(1.0 + strength)
        detail += base
        detail *= m
        out.append(detail)
    return out[0], out[1]


def enhance_normals(normals: np.ndarray, mask: np.ndarray | None = None, *,
                    strength: float = 1.0, sigma: float = 4.0, min_nz: float = 0.05) -> np.ndarray:
    """:func:`enhance_gradients` on a normal field; returns unit normals (0 outside the mask)."""
    p, q = normals_to_gradients(normals, min_nz=min_nz)
    p, q = enhance_gradients(p, q, mask, strength=strength, sigma=sigma)
    n = gradients_to_normals(p, q)
    if mask is not None:
        n[~np.asarray(mask, bool)] = 0.0
    return n
