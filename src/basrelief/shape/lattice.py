"""Reliefs recovered on a lattice of every s-th pixel of the frame, brought back to the frame's grid.

A method that keeps only a band of the recovered relief coarser than the lattice's spacing (the fused method keeps
the band between the Gaussians of 5 and 7 px, :func:`~basrelief.prior.relief.fuse`) needs its relief images and
its shape recovery on no finer a grid: the mapping networks are evaluated on the lattice's pixels
(:func:`~basrelief.mapping.network.predict_images` with a stride, each still reading its neighbourhood at the
frame's resolution) and the recovery runs on the lattice, a quarter of the pixels at a stride of 2.

The lattice's pixel ``(i, j)`` is the frame's ``(s i, s j)``: it is a sample of the frame, not an average over a
block, so the way back to the grid is an interpolation that puts each lattice value on its own pixel.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..core.errors import ConfigError
from .scale import scale_to_ratio


def lattice_to_grid(values: np.ndarray, stride: int, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) = ``shape`` float32: ``values`` (h, w) sampled at every ``stride``-th pixel from (0, 0),
    interpolated bilinearly onto every pixel (beyond the last sample, its value)."""
    if not (isinstance(stride, (int, np.integer)) and stride >= 1):
        raise ConfigError(f"the lattice's stride must be a positive integer, got {stride!r}")
    v = np.asarray(values, np.float32)
    h, w = shape
    if v.shape != (-(-h // stride), -(-w // stride)):
        raise ConfigError(f"a lattice of stride {stride} on {shape} is {(-(-h // stride), -(-w // stride))}, "
                          f"got {v.shape}")
    if stride == 1:
        return v.copy()
    to_lattice = np.array([[1.0 / stride, 0.0, 0.0], [0.0, 1.0 / stride, 0.0]])  # a frame pixel's place on the lattice
    return cv2.warpAffine(v, to_lattice, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REPLICATE)


def images_from_lattice(images: np.ndarray, lattice_mask: np.ndarray, stride: int,
                        shape: tuple[int, int]) -> np.ndarray:
    """Images made on the lattice (``images`` (k, h, w), known over ``lattice_mask``) on the frame's grid of
    ``shape``: each image's values carried outward to the lattice's background pixels nearest them (so that the
    mask's edge interpolates no background in), interpolated (:func:`lattice_to_grid`). (k, H, W) float32.

    For a method whose networks may run on a coarser grid than its recovery (``ShapeMethod.mapping_stride``): their
    relief images are smooth at the lattice's spacing, and photometric stereo on them interpolated keeps its held-out
    figures (bench/README.md, "Speed (issue 30), stop 44")."""
    lm = np.asarray(lattice_mask, bool)
    stack = np.asarray(images, np.float32)
    if stack.ndim != 3 or stack.shape[1:] != lm.shape:
        raise ConfigError(f"images on a {lm.shape} lattice must be (k, {lm.shape[0]}, {lm.shape[1]}), "
                          f"got {stack.shape}")
    if not lm.any():
        return np.stack([lattice_to_grid(v, stride, shape) for v in stack])
    if not lm.all():  # one nearest-pixel map for every image: they share the mask
        _, nearest = cv2.distanceTransformWithLabels((~lm).astype(np.uint8), cv2.DIST_L2, 5,
                                                     labelType=cv2.DIST_LABEL_PIXEL)
        stack = np.stack([v[lm][nearest - 1] for v in stack])  # labels number the known pixels in raster order
    return np.stack([lattice_to_grid(v, stride, shape) for v in stack])


def heights_from_lattice(heights: np.ndarray, lattice_mask: np.ndarray, mask: np.ndarray, stride: int,
                         width_to_depth: float) -> np.ndarray:
    """A relief recovered on the lattice (``heights`` over ``lattice_mask``, ``mask[::stride, ::stride]``) on the
    frame's grid over ``mask``: each lattice height carried outward to the lattice's background pixels nearest it
    (so that the mask's edge interpolates no background in), interpolated (:func:`lattice_to_grid`), and scaled to
    ``width_to_depth`` over ``mask``. (H, W) float32, 0 off the mask."""
    from .sfs import filled_prior

    m = np.asarray(mask, bool)
    lm = np.asarray(lattice_mask, bool)
    if lm.shape != m[::stride, ::stride].shape:
        raise ConfigError(f"the lattice's mask is {lm.shape}, a stride of {stride} on {m.shape} gives "
                          f"{m[::stride, ::stride].shape}")
    if not lm.any():
        return np.zeros(m.shape, np.float32)
    carried, _ = filled_prior(np.where(lm, heights, np.nan), lm)
    return scale_to_ratio(np.where(m, lattice_to_grid(carried, stride, m.shape), 0.0), m, width_to_depth)
