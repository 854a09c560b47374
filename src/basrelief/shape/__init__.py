"""Shape recovery: relief heights from images of a relief under known lights (paper sections 3.4, 5).

Interchangeable routes behind :func:`recover`: structure-preserving shape from shading on each
image and the average of the scaled surfaces (``"sfs"``), or photometric stereo with the
salient-feature enhancement (``"ps"``); both end in least-squares integration and the paper's
linear scaling to a width:depth ratio. Beside them the two earlier single-image methods the paper
compares with (Fig. 13): reliefs as images (``"image_match"``) and restoration from a rubbing (``"rubbing"``).
:mod:`.lattice` brings a relief recovered on every s-th pixel back to the frame's grid (the fused method's), and
relief images made there (``ps``'s networks).
"""

from __future__ import annotations

import numpy as np

from ..core.errors import ConfigError
from .enhance import enhance_gradients, enhance_normals
from .image_match import image_match_relief
from .rubbing import rubbing_layers, rubbing_relief
from .integrate import integrate_gradients, integrate_normals
from .lattice import heights_from_lattice, images_from_lattice, lattice_to_grid
from .photometric import PSResult, photometric_stereo, ps_least_squares, ps_orthogonal, ps_relief
from .scale import scale_to_ratio
from .sfs import sfs_average, sfs_normals, sfs_relief

# The recoveries a method of basrelief.variants.SHAPE_METHODS names; each function's keywords are its parameters.
RECOVERIES = {"sfs": sfs_average, "ps": ps_relief, "image_match": image_match_relief, "rubbing": rubbing_relief}

__all__ = [
    "RECOVERIES", "recover", "integrate_gradients", "integrate_normals", "sfs_normals", "sfs_relief", "sfs_average",
    "PSResult", "ps_orthogonal", "ps_least_squares", "photometric_stereo", "ps_relief", "enhance_gradients",
    "enhance_normals", "scale_to_ratio", "image_match_relief", "rubbing_layers", "rubbing_relief",
    "heights_from_lattice", "images_from_lattice", "lattice_to_grid",
]


def recover(images, lights, mask: np.ndarray | None, recovery: str, *, width_to_depth: float,
            init: np.ndarray | None = None, **params) -> np.ndarray:
    """Relief heights (H, W) float32 from ``images`` under ``lights`` (one per image, camera frame), by the
    ``recovery`` of :data:`RECOVERIES`, ``params`` its keywords (its own defaults for the rest).

    ``"sfs"``: :func:`sfs_average` (any number of images); ``"ps"``: :func:`ps_relief` (3 or more images).
    ``"image_match"``: :func:`image_match_relief` (Alexa & Matusik 2010: the images are what the relief's
    shading under each light is to show). ``"rubbing"``: :func:`rubbing_relief` (Li et al. 2012: one image taken
    as a rubbing, no lights).
    ``init``: optional prior heights (H, W) in the images' pixel units, at the depth of the relief the
    images show (a face prior); SFS then refines from it (:func:`sfs_normals`). PS ignores it (three lights
    fix the normals without one), and so do the single-image methods.
    """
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

