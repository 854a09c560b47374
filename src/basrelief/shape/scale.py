"""The paper's final step: a linear scaling of the relief to an exact image-width to depth ratio."""

from __future__ import annotations

import cv2
import numpy as np

from ..config import WIDTH_TO_DEPTH
from ..core.errors import ConfigError


def scale_to_ratio(h: np.ndarray, mask: np.ndarray | None = None, width_to_depth: float = WIDTH_TO_DEPTH) -> np.ndarray:
    """Shift and scale ``h`` so that the relief's depth is ``image width / width_to_depth`` pixels.

    Depth is measured over the foreground ``mask`` (the whole image if None): afterwards the lowest
    foreground point is at 0 and the highest at exactly ``W / width_to_depth``. Background pixels are
    set to 0, the flat field the relief stands on. Paper section 3.4: "a target image width to depth
    ratio of 50:1".
    """
    if not (width_to_depth > 0 and np.isfinite(width_to_depth)):
        raise ConfigError(f"width:depth ratio must be positive and finite, got {width_to_depth}")
    h = np.array(h, dtype=np.float64)  # a copy of its own: it is shifted and scaled in place
    m = np.ones(h.shape, bool) if mask is None else np.ascontiguousarray(mask, bool)
    if m.shape != h.shape or h.ndim != 2:
        raise ConfigError(f"a relief and its mask are two (H, W) arrays of one shape, got {h.shape} and {m.shape}")
    if not m.any():
        raise ConfigError("cannot scale a relief with an empty foreground mask")
    lo, hi = cv2.minMaxLoc(h, m.view(np.uint8))[:2]  # over the mask without gathering it: 10x quicker at 701x841
    target = h.shape[1] / width_to_depth
    if not target <= float(np.finfo(np.float32).max):  # a ratio of 1e-320 would make every height inf
        raise ConfigError(f"width:depth ratio {width_to_depth:g} asks for a relief {target:.3g} pixels deep, "
                          "more than a height map can hold")
    if hi > lo:
        h -= lo
        h *= target / (hi - lo)
    else:
        h[...] = 0.0
    out = np.zeros(h.shape, np.float32)  # what lies off the mask (a NaN even) is the flat field
    np.copyto(out, h, casting="same_kind", where=m)
    return out
