"""Array helpers the priors share for their full-frame work on a subject's mask: zeroing outside a mask, the
mask's bounding box, normalised-convolution low-passes that blur each mask once for all the fields on it, and the
Poisson solve over a mask's pixels.

They compute what :func:`~basrelief.core.numerics.masked_gaussian` and ``np.where(mask, a, 0)`` compute, only
on the part of the frame that matters and with fewer passes: at 701x841 ``np.where`` with a boolean mask costs
1.6 ms where OpenCV's masked copy costs 0.1 ms, and a bust's mask fills two thirds of the frame.
"""

from __future__ import annotations

import cv2
import numpy as np
import scipy.sparse.linalg as spla

from ..core.errors import ConfigError
from ..core.numerics import BORDER, TINY_WEIGHT, dirichlet_laplacian


def zero_outside(a: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``np.where(mask, a, 0)`` for a 2-D float32 ``a`` (whatever it holds outside the mask, NaN included), as a
    new float32 array; an OpenCV masked copy onto zeros."""
    a = np.ascontiguousarray(a, np.float32)
    m = np.ascontiguousarray(mask, bool)
    return cv2.copyTo(a, m.view(np.uint8), np.zeros_like(a))


def blur_reach(sigma: float) -> int:
    """How far (pixels) OpenCV's float Gaussian of ``sigma`` reads: half its kernel, ``round(8 sigma + 1) | 1``
    taps (:func:`~basrelief.core.numerics.gaussian`'s)."""
    return (int(round(8.0 * sigma + 1.0)) | 1) // 2


def mask_box(mask: np.ndarray, margin: int) -> tuple[slice, slice] | None:
    """The bounding box of ``mask``'s pixels grown by ``margin`` on each side, within the frame; None for an empty
    mask.

    A blur of a field that is 0 off the mask, read only on the mask, needs nothing beyond its reach of the box:
    where the box stops short of the frame's edge its border is never read, and where it reaches the edge the
    edge is the frame's own, reflected as it would be."""
    rows, cols = np.nonzero(np.any(mask, axis=1))[0], np.nonzero(np.any(mask, axis=0))[0]
    if not len(rows):
        return None
    h, w = mask.shape
    return (slice(max(0, rows[0] - margin), min(h, rows[-1] + margin + 1)),
            slice(max(0, cols[0] - margin), min(w, cols[-1] + margin + 1)))


COARSE_SIGMA = 3.0  # px: a coarse MaskedLowpass blurs this wide and wider at half resolution


def pyramid_blur(a: np.ndarray, sigma: float) -> np.ndarray:
    """A Gaussian blur of ``sigma`` (> sqrt 2) pixels of a 2-D float32 ``a`` done at half resolution: a pyramid
    step down (OpenCV's 5-tap binomial, which spreads by 1 px^2), the rest of the blur on the half grid, a step
    back up (1 px^2 more). Six times fewer operations than the full blur; a low-pass of 7 px loses next to
    nothing at the half grid's Nyquist frequency (the remaining error is the binomial's and the borders' departure
    from a Gaussian: 0.003 % of the fused relief's range at most, at 5 and 7 px on the astronaut and the camera
    man). Reflecting borders on the way down and on the half grid, OpenCV's default (reflect-101) on the way up."""
    h, w = a.shape
    small = cv2.pyrDown(a, borderType=BORDER)
    small = cv2.GaussianBlur(small, (0, 0), float(np.sqrt(sigma * sigma - 2.0)) / 2.0, borderType=BORDER)
    return cv2.pyrUp(small, dstsize=(w, h))


class MaskedLowpass:
    """``G_sigma * (v m) / G_sigma * m`` over one mask ``m`` (H, W) bool for any number of fields and sigmas:
    :func:`~basrelief.core.numerics.masked_gaussian`'s normalised convolution (its reflecting border, its fade to
    0 where no weight reaches), the blurred mask made once per sigma. float32 throughout. ``coarse``: blurs of
    :data:`COARSE_SIGMA` and more by :func:`pyramid_blur` (nearly the same, 2.5x quicker)."""

    def __init__(self, mask: np.ndarray, coarse: bool = False):
        self.mask = np.ascontiguousarray(mask, bool)
        self.coarse = coarse and min(self.mask.shape) >= 8
        self._weight = self.mask.astype(np.float32)
        self._blurred: dict[float, np.ndarray] = {}

    def _blur(self, a: np.ndarray, sigma: float) -> np.ndarray:
        if self.coarse and sigma >= COARSE_SIGMA:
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


def scaled_to_ratio(h: np.ndarray, mask: np.ndarray, width_to_depth: float) -> np.ndarray:
    """:func:`~basrelief.shape.scale.scale_to_ratio` of a float32 field in float32, its minimum and maximum over the
    mask taken without gathering the mask's pixels (at 701x841 the float64 gathers cost 13 ms, this 1 ms): the
    lowest foreground point at 0, the highest at ``W / width_to_depth`` (to float32's precision), 0 off the mask."""
    if not (width_to_depth > 0 and np.isfinite(width_to_depth)):
        raise ConfigError(f"width:depth ratio must be positive and finite, got {width_to_depth}")
    h = np.ascontiguousarray(h, np.float32)
    m = np.ascontiguousarray(mask, bool)
    if not m.any():
        raise ConfigError("cannot scale a relief with an empty foreground mask")
    target = h.shape[1] / width_to_depth
    if not target <= float(np.finfo(np.float32).max):
        raise ConfigError(f"width:depth ratio {width_to_depth:g} asks for a relief {target:.3g} pixels deep, "
                          "more than a height map can hold")
    lo, hi = cv2.minMaxLoc(h, m.view(np.uint8))[:2]  # 100x quicker than a where= reduction
    gain = np.float32(target / (hi - lo)) if hi > lo else np.float32(0.0)
    return zero_outside((h - np.float32(lo)) * gain, m)


def solve_dirichlet(rhs: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """:func:`~basrelief.core.numerics.poisson_dirichlet`'s ``h`` (``-Laplacian(h) = rhs`` on ``mask``'s pixels,
    0 on all others; (H, W) float64), by a sparse LU that knows the matrix is symmetric with a dominant diagonal:
    a symmetric fill-reducing order (minimum degree on ``A + A^T``) and no pivoting off the diagonal. A quarter
    quicker than the general solve on a subject's silhouette at 128-192 px, the same to 1e-14."""
    m = np.asarray(mask, bool)
    out = np.zeros(m.shape, np.float64)
    if m.any():
        lu = spla.splu(dirichlet_laplacian(m), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options=dict(SymmetricMode=True))
        out[m] = lu.solve(np.asarray(rhs, np.float64)[m])
    return out


__all__ = ["COARSE_SIGMA", "MaskedLowpass", "pyramid_blur", "blur_reach", "mask_box", "same_mask", "scaled_to_ratio", "solve_dirichlet",
           "zero_outside"]
