"""Array helpers the priors share for their full-frame work on a subject's mask: zeroing outside a mask
(:func:`~basrelief.core.numerics.zero_outside`, the core's) and normalised-convolution low-passes that blur each mask
once for all the fields on it.

They compute what :func:`~basrelief.core.numerics.masked_gaussian` and ``np.where(mask, a, 0)`` compute, only
on the part of the frame that matters and with fewer passes: at 701x841 ``np.where`` with a boolean mask costs
1.6 ms where OpenCV's masked copy costs 0.1 ms, and a bust's mask fills two thirds of the frame.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..core.numerics import BORDER, HALF_GRID_SIGMA, TINY_WEIGHT, pyramid_blur, zero_outside


class MaskedLowpass:
    """``G_sigma * (v m) / G_sigma * m`` over one mask ``m`` (H, W) bool for any number of fields and sigmas:
    :func:`~basrelief.core.numerics.masked_gaussian`'s normalised convolution (its reflecting border, its fade to
    0 where no weight reaches), the blurred mask made once per sigma. float32 throughout. ``coarse``: blurs of
    :data:`~basrelief.core.numerics.HALF_GRID_SIGMA` and more by :func:`pyramid_blur` (nearly the same, 2.5x
    quicker)."""

    def __init__(self, mask: np.ndarray, coarse: bool = False):
        self.mask = np.ascontiguousarray(mask, bool)
        self.coarse = coarse and min(self.mask.shape) >= 8
        self._weight = self.mask.astype(np.float32)
        self._blurred: dict[float, np.ndarray] = {}

    def _blur(self, a: np.ndarray, sigma: float) -> np.ndarray:
        if self.coarse and sigma >= HALF_GRID_SIGMA:
            return pyramid_blur(a, sigma)
        return cv2.GaussianBlur(a, (0, 0), sigma, borderType=BORDER)

    def weight(self, sigma: float) -> np.ndarray:
        """``max(G_sigma * m, TINY_WEIGHT)``, made once."""
        if sigma not in self._blurred:
            self._blurred[sigma] = np.maximum(self._blur(self._weight, sigma), np.float32(TINY_WEIGHT))
        return self._blurred[sigma]

    def __call__(self, values: np.ndarray, sigma: float) -> np.ndarray:
        """The Gaussian mean of ``values`` over the mask (values off it are not read), everywhere in the frame."""
        return self._blur(zero_outside(values, self.mask), sigma) / self.weight(sigma)


def same_mask(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two masks are the same pixels (``a is b`` answered without a pass)."""
    return a is b or bool(np.array_equal(a, b))


__all__ = ["MaskedLowpass", "same_mask", "zero_outside"]
