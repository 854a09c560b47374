"""False-colour pictures of a height field (paper Fig. 8a), without a plotting library.

The ramp is viridis (van der Walt & Smith, 2015): perceptually uniform with luminance rising
monotonically, so that brighter always means nearer and a grey print still reads as depth.
It is stored as nine sRGB stops and interpolated linearly between them.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import ConfigError

# viridis at 0, 1/8, ..., 1 (sRGB, 0-255).
_VIRIDIS = np.array([
    (68, 1, 84), (71, 44, 122), (59, 81, 139), (44, 113, 142), (33, 144, 141),
    (39, 173, 129), (92, 200, 99), (170, 220, 50), (253, 231, 37),
], dtype=np.float32) / 255.0

OUTSIDE_GREY = (0.5, 0.5, 0.5)
CONTOUR_COLOUR = (0.05, 0.05, 0.05)


def colormap(t: np.ndarray) -> np.ndarray:
    """sRGB colours (..., 3) float32 of values ``t`` in [0, 1] (clipped) on the viridis ramp."""
    t = np.clip(np.nan_to_num(np.asarray(t, np.float32)), 0.0, 1.0) * (len(_VIRIDIS) - 1)
    i = np.minimum(t.astype(np.int64), len(_VIRIDIS) - 2)
    f = (t - i)[..., None]
    return (_VIRIDIS[i] * (1.0 - f) + _VIRIDIS[i + 1] * f).astype(np.float32)


def contour_lines(heights: np.ndarray, step: float) -> np.ndarray:
    """Bool (H, W): pixels where the height crosses a multiple of ``step`` to a right or lower neighbour."""
    if not step > 0:
        raise ConfigError(f"contour step must be positive, got {step}")
    band = np.floor(np.asarray(heights, np.float64) / step)
    lines = np.zeros(band.shape, bool)
    lines[:, :-1] |= band[:, :-1] != band[:, 1:]
    lines[:-1, :] |= band[:-1, :] != band[1:, :]
    return lines


def height_colormap(heights: np.ndarray, mask: np.ndarray | None = None, *, contour_step: float | None = None,
                    lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """False-colour picture (H, W, 3) float32 sRGB of a height field.

    The ramp spans ``lo``..``hi`` (default: the heights' range inside ``mask``); pixels outside the mask
    are :data:`OUTSIDE_GREY`. With ``contour_step``, dark lines are drawn every ``contour_step`` height
    units (pixel units for the pipeline's heights) inside the mask.
    """
    h = np.asarray(heights, np.float32)
    if h.ndim != 2:
        raise ConfigError(f"a height field is a 2-D array, got shape {h.shape}")
    m = np.ones(h.shape, bool) if mask is None else np.asarray(mask, bool)
    if m.shape != h.shape:
        raise ConfigError(f"mask shape {m.shape} does not match the height field {h.shape}")
    inside = h[m]
    lo = float(inside.min()) if lo is None and inside.size else (0.0 if lo is None else float(lo))
    hi = float(inside.max()) if hi is None and inside.size else (1.0 if hi is None else float(hi))
    t = (h - lo) / (hi - lo) if hi > lo else np.zeros_like(h)
    rgb = colormap(t)
    if contour_step is not None:
        rgb[contour_lines(h, contour_step) & m] = np.asarray(CONTOUR_COLOUR, np.float32)
    rgb[~m] = np.asarray(OUTSIDE_GREY, np.float32)
    return rgb
