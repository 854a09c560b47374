"""The edge every relief needs to be struck: the relief meets the flat field with a bounded slope, no cliff.

A die cannot strike a vertical wall, and a mesh's silhouette should not stand as a cliff; :func:`bounded_edge`
caps the slope along the silhouette with a distance ramp that rolls the relief over into it, as a head curves away.
The subject's dome (:func:`basrelief.prior.inflate.inflate`) and every portrait relief end in it.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from ..core.errors import ConfigError
from ..core.geometry import as_height_field, mask_box
from ..core.numerics import HALF_GRID_SIGMA, blur_reach, masked_gaussian, pyramid_blur


def _distance_inside(mask: np.ndarray) -> np.ndarray:
    """Euclidean distance (pixels) from each mask pixel's centre to the silhouette edge, half a pixel
    short of the nearest outside pixel's centre; 0 outside. The image border counts as outside."""
    m = cv2.copyMakeBorder(np.asarray(mask, np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    d = cv2.distanceTransform(m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1] - np.float32(0.5)
    return np.maximum(d, 0.0, out=d)  # outside, the transform's 0 goes to 0 (a mask pixel's is >= 1)


def _distances(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_distance_inside` of ``mask`` and of its complement, read-only, kept for the last mask asked.

    A portrait's relief takes its edge twice on one silhouette (the dome of :func:`basrelief.prior.inflate.inflate`,
    then the finished relief), and the two distance transforms are a third of an edge's work."""
    m = np.asarray(mask, bool)
    key = (m.shape, np.packbits(m).tobytes())
    last = _LAST_DISTANCES[0]
    if last is not None and last[0] == key:
        return last[1], last[2]
    d, outside = _distance_inside(m), _distance_inside(~m)
    d.setflags(write=False)
    outside.setflags(write=False)
    _LAST_DISTANCES[0] = (key, d, outside)  # one assignment: another thread sees the old entry or this one
    return d, outside


_LAST_DISTANCES: list = [None]  # (key, inside, outside) of _distances' last mask


def _smooth_distance(d: np.ndarray, outside: np.ndarray, mask: np.ndarray, sigma: float) -> np.ndarray:
    """:func:`smooth_distance_inside` from the distances inside and outside ``mask`` (any crop of the frame's: its
    values within the blur's reach of the crop's edge are then the crop's own)."""
    signed = np.where(mask, d, -outside)  # edge-to-centre distances: steps of 1 across it
    smooth = cv2.GaussianBlur(signed, (0, 0), sigma)
    smooth -= np.float32(1.0)
    np.maximum(smooth, 0.0, out=smooth)
    np.minimum(smooth, d + np.float32(0.5), out=smooth)
    # a pixel sticking out of the silhouette blurs to <= 0; it keeps half a pixel (still 1-Lipschitz: a max)
    return np.maximum(smooth, np.minimum(d, 0.5), out=smooth)


def smooth_distance_inside(mask: np.ndarray, sigma: float) -> np.ndarray:
    """A distance to the silhouette that is 1-Lipschitz, 0 outside, > 0 inside, free of a pixel mask's staircase.

    ``max(min(d + 1/2, max(G_sigma * sd - 1, 0)), min(d, 1/2))`` with ``d`` the distance inside (``d + 1/2``: to the
    nearest outside pixel's centre) and ``sd`` the signed distance: all are 1-Lipschitz (a Gaussian blur keeps a
    Lipschitz bound, and so do min and max), so a ramp built on it has slope at most its factor, while the blur
    rounds the jaggies a ramp on ``d`` alone streaks. The blurred distance is lowered by a pixel so that it, not the
    staircase's ``d``, is the smaller almost everywhere: with ``min(d, G_sigma * sd)`` the staircase would win along
    every notch of a segmentation mask and stand as ribs across a shoulder ramp (the astronaut's)."""
    if sigma <= 0:
        return _distance_inside(mask)
    m = np.asarray(mask, bool)
    return _smooth_distance(*_distances(m), m, sigma)


class EdgeRamp(NamedTuple):
    """What :func:`bounded_edge` reads of a silhouette alone (:func:`edge_ramp`), so that a caller who knows the
    silhouette before its heights can make it beside other work: the mask's box grown by the blurs' reach and the cap
    ``max_slope * d`` on it."""

    mask: np.ndarray
    max_slope: float
    smooth: float
    box: tuple[slice, slice]
    cap: np.ndarray


def edge_ramp(mask: np.ndarray, max_slope: float = 0.45, *, smooth: float = 1.5) -> EdgeRamp:
    """The ramp :func:`bounded_edge` caps a relief on ``mask`` with (its parameters of the same names)."""
    m = np.asarray(mask, bool)
    if m.ndim != 2:
        raise ConfigError(f"a mask is (H, W), got shape {m.shape}")
    if not max_slope > 0:
        raise ConfigError(f"max_slope must be positive, got {max_slope}")
    if smooth < 0:
        raise ConfigError(f"smooth must be >= 0, got {smooth}")
    # All of it in the mask's box grown by the blurs' reach, with the same result (to a blur's last bit, which may
    # change with the box's width): outside the mask the relief is 0 and so is what the cap cuts off (the roll's
    # blur pads with zeros), and the other blurs read no farther than the box.
    box = mask_box(m, max(blur_reach(4 * smooth), blur_reach(smooth)) + 1)
    mb = m[box]
    if smooth > 0:  # wide: rounds the staircase of a pixel mask
        cap = _smooth_distance(*(d[box] for d in _distances(m)), mb, 4 * smooth)
    else:
        cap = _distance_inside(mb)  # the box keeps a pixel of background around the mask: the same distances
    cap *= np.float32(max_slope)
    return EdgeRamp(m, float(max_slope), float(smooth), box, cap)


def bounded_edge(heights: np.ndarray, mask: np.ndarray, max_slope: float = 0.45, *, smooth: float = 1.5,
                 roll: float = 12.0, ramp: EdgeRamp | None = None) -> np.ndarray:
    """A height field that meets the flat field (0 outside ``mask``) with slope at most ``max_slope``.

    Parameters
    ----------
    heights : (H, W) heights in pixel units, larger = nearer (values outside ``mask`` are ignored).
    mask : (H, W) bool, the relief's silhouette.
    max_slope : the largest slope (height per pixel) allowed where the relief meets the field: a portrait's
        default, 24 degrees at 50:1, meets it with no cliff yet leaves the jaw and cheeks their own slopes (a
        lower bound caps them too).
    smooth : Gaussian sigma, pixels, of a blur of the capped relief that rounds its kinks.
    roll : Gaussian sigma, pixels, over which the relief rolls over into the cap (0: a hard ``min``): by default as
        a head curves away, not at a ridge.

    Returns
    -------
    (H, W) float32: ``min(heights, max_slope * d)`` with ``d`` the distance to the silhouette, 0 outside
    ``mask``. With ``roll``, what the cap cuts off is blurred before it is taken off (and capped again), so the
    relief rolls over into the ramp like a head curving away, over about ``2 * roll`` pixels inside the crease,
    instead of meeting it at a ridge; the relief's own detail stays up to there, where the hard ``min`` leaves a
    straight ramp, so the head's curvature and the face's detail are kept better (bench/README.md, "Tuning
    record": ``roll``). The blur is a plain one, the field's zeros included: near the silhouette it spreads the cut
    thinner (a normalised blur there would average the deeper cuts inside and sink the ramp's foot to 0, past the
    bound). That
    holds for a relief that rises gently at its own silhouette, as a fused relief does (its prior is a masked
    low-pass there); on one that stands steepest at its edge (a hemisphere) the cuts inside are deep enough to
    sink the foot all the same, so the dome of :func:`inflate` takes no roll (tests/test_inflate.py checks the
    bound, the foot and the interior on the astronaut's relief). Then the ``smooth`` blur (normalised over the
    mask, so the field's zeros do not pull the relief down) rounds what is left, such as a low step of the relief
    a few pixels inside its edge, and the cap is taken once more. Near the edge the cap is
    active and its gradient is ``max_slope`` (the distance's gradient has unit length), so the bound holds
    exactly wherever it is active; heights farther than ~``2 * roll`` from the crease change by the blur only.
    ``ramp``: :func:`edge_ramp` of this ``mask``, ``max_slope`` and ``smooth``, when the caller has made it.
    """
    h, m = as_height_field(heights, mask, dtype=np.float32)
    if m is None:
        raise ConfigError("bounded_edge needs the relief's mask")
    if not max_slope > 0:
        raise ConfigError(f"max_slope must be positive, got {max_slope}")
    if smooth < 0 or roll < 0:
        raise ConfigError(f"smooth and roll must be >= 0, got {smooth} and {roll}")
    if ramp is None:
        ramp = edge_ramp(m, max_slope=max_slope, smooth=smooth)
    elif (ramp.max_slope, ramp.smooth) != (max_slope, smooth) or not np.array_equal(ramp.mask, m):
        raise ConfigError("bounded_edge was given the ramp of another mask, slope or smoothing")
    box, cap = ramp.box, ramp.cap
    result = np.zeros(m.shape, np.float32)
    h, mb = h[box], m[box]
    h = np.where(mb, np.maximum(h, 0.0), 0.0)
    out = np.minimum(h, cap)
    if roll > 0:
        # A plain blur (the field's zeros padded around the box too), wide enough to be made on the half grid: a
        # sixth of the work, and the astronaut's relief the same to 4e-6 of its range (tests/test_edge.py bounds a
        # ragged, holed mask's).
        cut = (pyramid_blur(h - out, roll, cv2.BORDER_CONSTANT) if roll >= HALF_GRID_SIGMA else
               cv2.GaussianBlur(h - out, (0, 0), roll, borderType=cv2.BORDER_CONSTANT))
        out = np.minimum(np.subtract(h, cut, out=cut), cap, out=cut)
    if smooth > 0:
        out = np.minimum(masked_gaussian(out, mb, smooth), cap)
    result[box] = np.where(mb, np.maximum(out, 0.0), 0.0)
    return result
