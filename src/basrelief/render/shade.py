"""The picture of a relief seen from the front, in metal or plain grey (paper section 6: gold or silver,
light (0, 0.5, 1)); other views are drawn by :mod:`.views`, the shading itself is :mod:`.metal`'s.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from ..core.errors import ConfigError
from ..core.geometry import RENDER_LIGHT, as_height_field, height_to_normals
from .metal import DEFAULT_AMBIENT, DEFAULT_EXPOSURE, DEFAULT_INTENSITY, Material, cast_shadow, shade_normals, to_display
from .views import oblique_view


def render_relief(heights: np.ndarray, mask: np.ndarray | None = None, *, material: str | Material = "gold",
                  light: Iterable[float] = RENDER_LIGHT, view: tuple[float, float] = (0.0, 0.0),
                  ambient: float = DEFAULT_AMBIENT, intensity: float = DEFAULT_INTENSITY,
                  exposure: float = DEFAULT_EXPOSURE, shadows: bool = True,
                  background: tuple[float, float, float] | None = None, exaggerate: float = 1.0) -> np.ndarray:
    """Picture (H, W, 3) float32 sRGB in [0, 1] of a height field as a metal relief.

    Parameters
    ----------
    heights : (H, W) heights in pixel units, larger = nearer the viewer.
    mask : foreground; only used with ``background``. By default the flat field the relief stands on is
        rendered in the same metal, as on a coin.
    material : "gold", "silver", "bronze" (Cook-Torrance metals) or "plain" (grey Lambert).
    light : direction towards the light, camera frame; normalised. The paper's default is (0, 0.5, 1).
    view : (yaw, pitch) in degrees of the camera around the relief; anything but (0, 0) is drawn by
        :func:`basrelief.render.views.oblique_view`.
    ambient, intensity, exposure : sky radiance, light irradiance, and exposure before tone mapping.
    shadows : cast shadows of the direct light (soft, from :func:`cast_shadow`).
    background : an sRGB colour for pixels outside ``mask`` instead of the metal field.
    exaggerate : multiply heights before shading (1 = as given).
    """
    h, mask = as_height_field(heights, mask, dtype=np.float32)
    if not (ambient >= 0 and intensity >= 0 and exposure > 0 and exaggerate > 0):
        raise ConfigError("ambient and intensity must be >= 0, exposure and exaggerate > 0")
    top = float(np.abs(h).max()) * float(exaggerate)
    if not top <= float(np.finfo(np.float32).max):  # also catches an infinite or NaN factor
        raise ConfigError(f"exaggerate {exaggerate:g} makes the heights overflow (the highest would be {top:.3g})")
    yaw, pitch = (float(a) for a in view)
    if not (abs(yaw) < 90 and abs(pitch) < 90):
        raise ConfigError(f"view angles must be within (-90, 90) degrees, got {view}")
    if yaw != 0.0 or pitch != 0.0:
        return oblique_view(h, mask, yaw, pitch, material=material, light=light, ambient=ambient,
                            intensity=intensity, exposure=exposure, shadows=shadows, background=background,
                            exaggerate=exaggerate)
    h = (h * np.float64(exaggerate)).astype(np.float32)  # float32(1e300) would be inf, and 0 * inf NaN
    lit = cast_shadow(h, light) if shadows else None
    rgb = to_display(shade_normals(height_to_normals(h), material_name=material, light=light,
                                   ambient=ambient, intensity=intensity, lit=lit), material, exposure)
    if background is not None and mask is not None:
        rgb[~mask] = np.asarray(background, np.float32)
    return rgb
