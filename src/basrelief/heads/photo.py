"""A 3D head rendered as a photograph: its colour map under Lambert light with ambient and cast shadows, on a plain
background, with the maps (depth, normals, mask) it was rendered from.

Training (the landmark model's response) and the tests' ground truth render their photos here; the true relief
of such a photo is its depth through the paper's compression (``tests/support/groundtruth.py``).
"""

from __future__ import annotations

import numpy as np

from ..core import geometry


def render_head_photo(mesh, *, yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0, light=(0.0, 0.3, 1.0),
                      ambient: float = 0.35, shape: tuple[int, int] = (512, 512), fill: float = 0.75,
                      background: float = 0.8, cast_shadows: bool = True, framing: tuple | None = None):
    """``(photo, maps)``: ``mesh`` rendered as a photograph (H, W, 3) in [0, 1], and its
    :class:`~basrelief.heads.raster.RasterMaps`.

    ``shape`` is (H, W); ``fill`` is how much of the frame height the head takes, like a portrait;
    ``framing`` = (scale, centre) of :func:`~basrelief.heads.raster.default_framing` fixes the camera instead
    (one camera for several expressions of a face, so that their pixels correspond).
    """
    from .raster import default_framing, lambert_rgb, rasterize

    rot = geometry.head_rotation(yaw, pitch, roll)
    scale, centre = default_framing(mesh, rot, shape, fill=fill) if framing is None else framing
    maps = rasterize(mesh, rot, shape, scale=scale, center=centre)
    rgb = lambert_rgb(maps, light, ambient=ambient, cast_shadows=cast_shadows)
    photo = np.where(maps.mask[..., None], rgb, np.float32(background)).astype(np.float32)
    return np.clip(photo, 0.0, 1.0), maps
