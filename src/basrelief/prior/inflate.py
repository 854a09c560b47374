"""A shape prior for what no template covers (hair volume, shoulders, an animal): inflation of the
subject's silhouette.

Inflation follows Johnston's Lumo (2002) and Sykora et al.'s Ink-and-Ray (2014): solve the Poisson
equation ``-Laplacian(h) = 1`` inside the silhouette with ``h = 0`` outside, then take ``sqrt(h)``,
which turns the parabolic cross-section into a rounded, cushion-like one (for a disc of radius R,
``sqrt(h)`` is exactly a hemisphere of radius R scaled by 1/2). Its height at a point grows with the
local width of the region, so a neck stays lower than a head. The square root's edge is vertical,
so :func:`basrelief.shape.edge.bounded_edge` then caps the slope where the dome meets the field: a die can strike it.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..core.errors import ConfigError
from ..shape.edge import bounded_edge
from ..core.numerics import poisson_dirichlet

SOLVE_SIDE = 128  # longer side, pixels, of the grid the Poisson equation is solved on
SOLVE_RTOL = 1e-4  # its relative residual (conjugate gradients: bench/README.md, "Speed (issue 30), stop 46")


def poisson_inflation(mask: np.ndarray, rtol: float | None = None) -> np.ndarray:
    """``h`` with ``-Laplacian(h) = 1`` on the mask's pixels and ``h = 0`` on all others (5-point
    Laplacian, unit grid spacing), float64; 0 outside. A sparse direct solve over the mask's pixels, or with
    ``rtol`` conjugate gradients to that residual (:func:`~basrelief.core.numerics.poisson_dirichlet`)."""
    m = np.asarray(mask, bool)
    return poisson_dirichlet(np.ones(m.shape), m, rtol=rtol)


def inflate(mask: np.ndarray, *, height: float = 1.0, edge_slope: float = 0.5, smooth: float = 2.0) -> np.ndarray:
    """A smooth dome over a silhouette (Poisson inflation with Ink-and-Ray's square-root profile).

    Parameters
    ----------
    mask : (H, W) bool silhouette (a subject mask, hair, shoulders).
    height : the dome's peak, pixel units (at the widest part of the silhouette).
    edge_slope : the largest slope (height per pixel) where the dome meets the field.
    smooth : Gaussian sigma, pixels, against the faceting of the low-resolution solve.

    Returns
    -------
    (H, W) float32 heights, 0 outside ``mask``, positive inside, rounded like a cushion; a part's height
    grows with its width, so thin parts (a neck) stay lower than wide ones (a head).

    The equation is solved on a grid of :data:`SOLVE_SIDE` pixels on its longer side (the dome is smooth,
    so nothing is lost) and upsampled.
    """
    m = np.ascontiguousarray(mask, bool)
    if m.ndim != 2 or min(m.shape) < 2:
        raise ConfigError(f"a mask is a 2-D array of at least 2x2, got shape {m.shape}")
    if not (height > 0 and edge_slope > 0 and smooth >= 0):
        raise ConfigError(f"height and edge_slope must be positive and smooth >= 0, got {height}, {edge_slope}, {smooth}")
    if not m.any():
        return np.zeros(m.shape, np.float32)
    hgt, wid = m.shape
    s = min(1.0, SOLVE_SIDE / max(hgt, wid))
    small_size = (max(2, round(wid * s)), max(2, round(hgt * s)))
    small = cv2.resize(m.astype(np.float32), small_size, interpolation=cv2.INTER_AREA) >= 0.5
    dome = np.sqrt(poisson_inflation(small, rtol=SOLVE_RTOL)).astype(np.float32)
    dome = cv2.resize(dome, (wid, hgt), interpolation=cv2.INTER_LINEAR)
    if smooth > 0:
        dome = cv2.GaussianBlur(dome, (0, 0), smooth)
    top = cv2.minMaxLoc(dome, m.view(np.uint8))[1]  # the mask's highest, without gathering its pixels
    if top <= 0:  # a silhouette thinner than a solve pixel: only the ramp is left
        dome = np.where(m, 1.0, 0.0).astype(np.float32)
        top = 1.0
    return bounded_edge(dome * np.float32(height / top), m, edge_slope, smooth=smooth, roll=0.0)
