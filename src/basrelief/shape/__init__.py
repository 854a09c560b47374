"""Shape recovery: relief heights from images of a relief under known lights (paper sections 3.4, 5).

Interchangeable routes behind :func:`recover`: structure-preserving shape from shading on each
image and the average of the scaled surfaces (``"sfs"``), or photometric stereo with the
salient-feature enhancement (``"ps"``); both end in least-squares integration and the paper's
linear scaling to a width:depth ratio. Beside them the two earlier single-image methods the paper
compares with (Fig. 13): reliefs as images (``"image_match"``) and restoration from a rubbing (``"rubbing"``).
"""

from __future__ import annotations

import numpy as np

from ..core.errors import ConfigError
from .enhance import enhance_gradients, enhance_normals
from .image_match import image_match_relief
from .rubbing import rubbing_layers, rubbing_relief
from .integrate import integrate_gradients, integrate_normals
from .photometric import PSResult, photometric_stereo, ps_least_squares, ps_orthogonal, ps_relief
from .scale import scale_to_ratio
from .sfs import sfs_average, sfs_normals, sfs_relief

# The recoveries a method of basrelief.variants.SHAPE_METHODS names; each function's keywords are its parameters.
RECOVERIES = {"sfs": sfs_average, "ps": ps_relief, "image_match": image_match_relief, "rubbing": rubbing_relief}

__all__ = [
    "RECOVERIES", "recover", "integrate_gradients", "integrate_normals", "sfs_normals", "sfs_relief", "sfs_average",
    "PSResult", "ps_orthogonal", "ps_least_squares", "photometric_stereo", "ps_relief", "enhance_gradients",
    "enhance_normals", "scale_to_ratio", "image_match_relief", "rubbing_layers", "rubbing_relief",
]


def recover(images, lights, mask: np.ndarray | None, recovery: str, *, width_to_depth: float,
            init: np.ndarray | None = None, resolution: float = 1.0, **params) -> np.ndarray:
    """Relief heights (H, W) float32 from ``images`` under ``lights`` (one per image, camera frame), by the
    ``recovery`` of :data:`RECOVERIES`, ``params`` its keywords (its own defaults for the rest).

    ``"sfs"``: :func:`sfs_average` (any number of images); ``"ps"``: :func:`ps_relief` (3 or more images).
    ``"image_match"``: :func:`image_match_relief` (Alexa & Matusik 2010: the images are what the relief's
    shading under each light is to show). ``"rubbing"``: :func:`rubbing_relief` (Li et al. 2012: one image taken
    as a rubbing, no lights).
    ``init``: optional prior heights (H, W) in the images' pixel units, at the depth of the relief the
    images show (a face prior); SFS then refines from it (:func:`sfs_normals`). PS ignores it (three lights
    fix the normals without one), and so do the single-image methods.
    ``resolution`` (0, 1]: the recovery runs on the images and mask area-averaged to this fraction of their size
    (:func:`_recovered_coarse`), its heights brought back to the full grid: for a caller that keeps only a band of
    the relief coarser than that grid's pixels (the fused method's detail band).
    """
    if not 0 < resolution <= 1:
        raise ConfigError(f"the recovery's resolution must be in (0, 1], got {resolution}")
    if resolution < 1:
        return _recovered_coarse(images, lights, mask, recovery, resolution, width_to_depth=width_to_depth,
                                 init=init, **params)
    images = list(images)
    lights = [tuple(map(float, l)) for l in lights]
    if recovery != "rubbing" and len(images) != len(lights):
        raise ConfigError(f"each image needs its light: got {len(images)} images and {len(lights)} lights")
    if recovery not in RECOVERIES:
        raise ConfigError(f"shape recovery must be one of {', '.join(RECOVERIES)}, got {recovery!r}")
    solve = RECOVERIES[recovery]
    if recovery == "sfs":
        return solve(images, lights, mask, width_to_depth=width_to_depth, init=init, **params)
    if recovery == "rubbing":  # one photo, taken as a rubbing: no lights
        if len(images) != 1:
            raise ConfigError(f"rubbing restores a relief from one image, got {len(images)}")
        return solve(images[0], mask, width_to_depth=width_to_depth, **params)
    return solve(images, lights, mask, width_to_depth=width_to_depth, **params)


def _recovered_coarse(images, lights, mask: np.ndarray | None, recovery: str, resolution: float, *,
                      width_to_depth: float, init: np.ndarray | None = None, **params) -> np.ndarray:
    """:func:`recover` on the images, mask and ``init`` area-averaged to ``resolution`` of their size, the heights
    interpolated back (bilinear, from the coarse mask's heights carried outward to its nearest, so that the full
    mask's edge reads no background) and scaled to the ratio on the full mask: (H, W) float32, 0 off the mask.

    A quarter of the pixels at one half: every stage of the recovery costs about a quarter. What is lost is the
    band finer than the coarse grid's pixels, which a caller asking for this does not keep."""
    import cv2

    from .sfs import filled_prior

    images = [np.asarray(i, np.float32) for i in images]
    if not images:
        raise ConfigError("shape recovery needs at least one image")
    h, w = images[0].shape[:2]
    m = np.ones((h, w), bool) if mask is None else np.asarray(mask, bool)
    if m.shape != (h, w):
        raise ConfigError(f"the mask is {m.shape}, the images {(h, w)}")
    small = (max(2, round(w * resolution)), max(2, round(h * resolution)))
    shrink = [cv2.resize(i, small, interpolation=cv2.INTER_AREA) for i in images]
    m_small = cv2.resize(m.astype(np.float32), small, interpolation=cv2.INTER_AREA) >= 0.5
    if not m_small.any() or not m.any():
        return np.zeros((h, w), np.float32)
    init_small = None
    if init is not None:  # heights in pixel units, NaN where unknown: the known ones averaged, in coarse pixels
        z = np.asarray(init, np.float32)
        known = np.isfinite(z)
        num = cv2.resize(np.where(known, z, 0).astype(np.float32), small, interpolation=cv2.INTER_AREA)
        den = cv2.resize(known.astype(np.float32), small, interpolation=cv2.INTER_AREA)
        init_small = np.where(den >= 0.5, num / np.maximum(den, 1e-6) * np.float32(resolution), np.nan)
    coarse = recover(shrink, lights, m_small, recovery, width_to_depth=width_to_depth, init=init_small, **params)
    carried, _ = filled_prior(np.where(m_small, coarse, np.nan), m_small)
    back = cv2.resize(carried.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    return scale_to_ratio(np.where(m, back, 0.0), m, width_to_depth)
