"""A shape prior for what no template covers (hair volume, shoulders, an animal): inflation of the
subject's silhouette, and the bounded edge every relief needs to be struck.

Inflation follows Johnston's Lumo (2002) and Sykora et al.'s Ink-and-Ray (2014): solve the Poisson
equation ``-Laplacian(h) = 1`` inside the silhouette with ``h = 0`` outside, then take ``sqrt(h)``,
which turns the parabolic cross-section into a rounded, cushion-like one (for a disc of radius R,
``sqrt(h)`` is exactly a hemisphere of radius R scaled by 1/2). Its height at a point grows with the
local width of the region, so a neck stays lower than a head. The square root's edge is vertical,
so :func:`bounded_edge` then caps the slope where the dome meets the field: a die can strike it.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..core.numerics import masked_gaussian, poisson_dirichlet
from ..errors import ConfigError
from ..geometry import as_height_field

SOLVE_SIDE = 128  # longer side, pixels, of the grid the Poisson equation is solved on


def poisson_inflation(mask: np.ndarray) -> np.ndarray:
    """``h`` with ``-Laplacian(h) = 1`` on the mask's pixels and ``h = 0`` on all others (5-point
    Laplacian, unit grid spacing), float64; 0 outside. A sparse direct solve over the mask's pixels."""
    m = np.asarray(mask, bool)
    return poisson_dirichlet(np.ones(m.shape), m)


def _distance_inside(mask: np.ndarray) -> np.ndarray:
    """Euclidean distance (pixels) from each mask pixel's centre to the silhouette edge, half a pixel
    short of the nearest outside pixel's centre; 0 outside. The image border counts as outside."""
    m = np.pad(np.asarray(mask, np.uint8), 1)
    d = cv2.distanceTransform(m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    return np.where(mask, np.maximum(d - 0.5, 0.0), 0.0).astype(np.float32)


def smooth_distance_inside(mask: np.ndarray, sigma: float) -> np.ndarray:
    """A distance to the silhouette that is 1-Lipschitz, 0 outside, > 0 inside, free of a pixel mask's staircase.

    ``max(min(d + 1/2, max(G_sigma * sd - 1, 0)), min(d, 1/2))`` with ``d`` the distance inside (``d + 1/2``: to the
    nearest outside pixel's centre) and ``sd`` the signed distance: all are 1-Lipschitz (a Gaussian blur keeps a
    Lipschitz bound, and so do min and max), so a ramp built on it has slope at most its factor, while the blur
    rounds the jaggies a ramp on ``d`` alone streaks. The blurred distance is lowered by a pixel so that it, not the
    staircase's ``d``, is the smaller almost everywhere: with ``min(d, G_sigma * sd)`` the staircase won along
    every notch of a segmentation mask, and stood as ribs across the astronaut's shoulder ramps."""
    d = _distance_inside(mask)
    if sigma <= 0:
        return d
    outside = _distance_inside(~np.asarray(mask, bool))
    signed = np.where(mask, d, -outside).astype(np.float32)  # edge-to-centre distances: steps of 1 across it
    smooth = np.minimum(d + 0.5, np.maximum(cv2.GaussianBlur(signed, (0, 0), sigma) - 1.0, 0.0))
    # a pixel sticking out of the silhouette blurs to <= 0; it keeps half a pixel (still 1-Lipschitz: a max)
    return np.maximum(smooth, np.minimum(d, 0.5))


def bounded_edge(heights: np.ndarray, mask: np.ndarray, max_slope: float, *, smooth: float = 1.5,
                 roll: float = 0.0) -> np.ndarray:
    """A height field that meets the flat field (0 outside ``mask``) with slope at most ``max_slope``.

    Parameters
    ----------
    heights : (H, W) heights in pixel units, larger = nearer (values outside ``mask`` are ignored).
    mask : (H, W) bool, the relief's silhouette.
    max_slope : the largest slope (height per pixel) allowed where the relief meets the field.
    smooth : Gaussian sigma, pixels, of a blur of the capped relief that rounds its kinks.
    roll : Gaussian sigma, pixels, over which the relief rolls over into the cap (0: a hard ``min``).

    Returns
    -------
    (H, W) float32: ``min(heights, max_slope * d)`` with ``d`` the distance to the silhouette, 0 outside
    ``mask``. With ``roll``, what the cap cuts off is blurred before it is taken off (and capped again), so the
    relief rolls over into the ramp like a head curving away, over about ``2 * roll`` pixels inside the crease,
    instead of meeting it at a ridge; the relief's own detail stays up to there, where the hard ``min`` left a
    straight ramp (held-out busts, tuning seeds 6101-6103, bench_portrait.py's measures, ramp 0.35: head
    curvature 0.844 -> 0.857 and face detail 0.693 -> 0.745 at ``roll`` 12, without the ``smooth`` blur after it).
    The blur is a plain one, the field's zeros included: near the silhouette it spreads the cut thinner (a
    normalised blur there averaged the deeper cuts inside and sank the ramp's foot to 0, past the bound). That
    holds for a relief that rises gently at its own silhouette, as a fused relief does (its prior is a masked
    low-pass there); on one that stands steepest at its edge (a hemisphere) the cuts inside are deep enough to
    sink the foot all the same, so the dome of :func:`inflate` takes no roll (tests/test_inflate.py checks the
    bound, the foot and the interior on the astronaut's relief). Then the ``smooth`` blur (normalised over the
    mask, so the field's zeros do not pull the relief down) rounds what is left, such as a low step of the relief
    a few pixels inside its edge, and the cap is taken once more. Near the edge the cap is
    active and its gradient is ``max_slope`` (the distance's gradient has unit length), so the bound holds
    exactly wherever it is active; heights farther than ~``2 * roll`` from the crease change by the blur only.
    """
    h, m = as_height_field(heights, mask, dtype=np.float32)
    if m is None:
        raise ConfigError("bounded_edge needs the relief's mask")
    if not max_slope > 0:
        raise ConfigError(f"max_slope must be positive, got {max_slope}")
    if smooth < 0 or roll < 0:
        raise ConfigError(f"smooth and roll must be >= 0, got {smooth} and {roll}")
    cap = np.float32(max_slope) * smooth_distance_inside(m, 4 * smooth)  # wide: rounds the staircase of a pixel mask
    h = np.where(m, np.maximum(h, 0.0), 0.0).astype(np.float32)
    out = np.minimum(h, cap)
    if roll > 0:
        cut = cv2.GaussianBlur(h - out, (0, 0), roll, borderType=cv2.BORDER_CONSTANT)
        out = np.minimum(h - cut, cap)
    if smooth > 0:
        out = np.minimum(masked_gaussian(out, m, smooth), cap)
    return np.where(m, np.maximum(out, 0.0), 0.0).astype(np.float32)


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
    m = np.asarray(mask, bool)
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
    dome = np.sqrt(poisson_inflation(small)).astype(np.float32)
    dome = cv2.resize(dome, (wid, hgt), interpolation=cv2.INTER_LINEAR)
    if smooth > 0:
        dome = cv2.GaussianBlur(dome, (0, 0), smooth)
    top = float(dome[m].max())
    if top <= 0:  # a silhouette thinner than a solve pixel: only the ramp is left
        dome = np.where(m, 1.0, 0.0).astype(np.float32)
        top = 1.0
    return bounded_edge(dome * np.float32(height / top), m, edge_slope, smooth=smooth)
