"""Pictures of a relief in metal, as the paper shows its results (section 6: gold or silver, light (0, 0.5, 1)).

A struck coin is a constant-albedo metal surface, so its picture is all specular: a microfacet BRDF
(Cook & Torrance 1982, with Walter et al.'s 2007 GGX distribution, Smith's height-correlated masking and
Schlick's Fresnel approximation from the metal's reflectance ``F0`` colour) for the one directional light,
plus a sky-like environment (brighter above and in front of the relief, darker below) integrated with
Karis' 2013 analytic split-sum approximation. The moderate roughness is what makes it satin, like a
freshly struck medal, rather than a mirror or plastic. ``"plain"`` is the grey Lambert picture the
pipeline's stages are compared with.

Light and view directions are in the frame of :mod:`basrelief.core.geometry` (x right, y up, z to the viewer).
Everything here is a pure function of arrays; shading happens in linear light and is tone-mapped and
sRGB-encoded only at the end.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import cv2
import numpy as np

from ..core.errors import ConfigError
from ..core.geometry import RENDER_LIGHT, lambert, unit


@dataclass(frozen=True)
class Material:
    """A surface: reflectance at normal incidence (linear RGB), GGX roughness (perceptual, 0..1), metal or not."""

    f0: tuple[float, float, float]
    roughness: float
    metal: bool = True


# Linear-RGB F0 of the pure metals (the values real-time renderers tabulate from measured spectra),
# bronze a copper-tin alloy between copper (0.95, 0.64, 0.54) and a darker, yellower tone.
MATERIALS: dict[str, Material] = {
    "gold": Material((1.00, 0.71, 0.29), 0.25),
    "silver": Material((0.97, 0.96, 0.91), 0.25),
    "bronze": Material((0.80, 0.50, 0.30), 0.30),
    "plain": Material((0.80, 0.80, 0.80), 1.0, metal=False),
}

DEFAULT_AMBIENT = 0.3  # sky radiance relative to the light: enough to read the relief where the light grazes
DEFAULT_INTENSITY = 2.4  # irradiance of the directional light on a surface facing it
DEFAULT_EXPOSURE = 1.0
_EPS = 1e-4


def material(name: str | Material) -> Material:
    """The :class:`Material` called ``name`` (a Material passes through); refuses unknown names."""
    if isinstance(name, Material):
        return name
    try:
        return MATERIALS[name]
    except (KeyError, TypeError):
        raise ConfigError(f"material must be one of {', '.join(MATERIALS)}, got {name!r}") from None


# --------------------------------------------------------------------------------------------- BRDF

def sky_radiance(d_y: np.ndarray, d_z: np.ndarray, ambient: float) -> np.ndarray:
    """Radiance of the environment seen along unit directions with components ``d_y`` (up), ``d_z``.

    A soft studio sky: brightest overhead and in front of the relief, dim below and behind, never black,
    so that any slope reads as a different brightness even where the light grazes it.
    """
    s = np.float32(0.32) + np.float32(0.55) * d_y + np.float32(0.18) * d_z
    return np.float32(ambient) * np.maximum(s, np.float32(0.12))


def _env_brdf(f0: np.ndarray, roughness: float, n_dot_v: np.ndarray) -> np.ndarray:
    """Karis' (2013, "Physically based shading on mobile") fit of the split-sum environment BRDF."""
    r0 = (roughness * np.array([-1.0, -0.0275, -0.572, 0.022]) + np.array([1.0, 0.0425, 1.04, -0.04])).astype(np.float32)
    a004 = np.minimum(r0[0] * r0[0], np.exp2(np.float32(-9.28) * n_dot_v)) * r0[0] + r0[1]
    a = np.float32(-1.04) * a004 + r0[2]
    b = np.float32(1.04) * a004 + r0[3]
    return f0 * a[..., None] + b[..., None]


def _ggx_direct(n: np.ndarray, v: np.ndarray, l: np.ndarray, f0: np.ndarray, roughness: float) -> np.ndarray:
    """Cook-Torrance specular radiance per unit irradiance, times n.l: D * Vis * F * (n.l), (H, W, 3).

    ``v`` and ``l`` are single unit vectors (orthographic camera, directional light), so the half
    vector and the Fresnel colour are the same everywhere; only D and Vis vary per pixel.
    """
    alpha = max(roughness * roughness, 1e-3)
    a2 = np.float32(alpha * alpha)
    h = (l + v) / max(float(np.linalg.norm(l + v)), _EPS)
    n_dot_l = np.clip(n @ l, 0.0, 1.0)
    n_dot_v = np.clip(n @ v, _EPS, 1.0)
    n_dot_h = np.clip(n @ h.astype(np.float32), 0.0, 1.0)
    v_dot_h = float(np.clip(v @ h, 0.0, 1.0))
    d = a2 / (np.float32(np.pi) * (n_dot_h * n_dot_h * (a2 - 1) + 1) ** 2)
    vis = np.float32(0.5) / np.maximum(n_dot_l * np.sqrt(n_dot_v * n_dot_v * (1 - a2) + a2)
                                       + n_dot_v * np.sqrt(n_dot_l * n_dot_l * (1 - a2) + a2), np.float32(_EPS))
    fresnel = (f0 + (1.0 - f0) * (1.0 - v_dot_h) ** 5).astype(np.float32)
    return (d * vis * n_dot_l)[..., None] * fresnel


def shade_normals(normals: np.ndarray, *, material_name: str | Material = "gold",
                  light: Iterable[float] = RENDER_LIGHT, view_dir: Iterable[float] = (0.0, 0.0, 1.0),
                  ambient: float = DEFAULT_AMBIENT, intensity: float = DEFAULT_INTENSITY,
                  lit: np.ndarray | None = None) -> np.ndarray:
    """Linear-light RGB (H, W, 3) float32 of unit ``normals`` under one directional light and the sky.

    ``view_dir`` points from the surface to the (orthographic) camera, in the same frame as the normals
    and the light. ``lit`` (H, W) in [0, 1] scales the direct light (cast shadows); the sky is unshadowed.
    This is the one shading function: :func:`render_relief` and :mod:`.views` both call it.
    """
    mat = material(material_name)
    n = np.asarray(normals, dtype=np.float32)
    l = unit(light).astype(np.float32)
    v = unit(view_dir).astype(np.float32)
    lit = None if lit is None else np.asarray(lit, np.float32)
    if not mat.metal:
        # The pipeline's own grey pictures: albedo * max(0, n.l), no sky and no tone mapping.
        grey = lambert(n, l, float(mat.f0[0])) * (1.0 if lit is None else lit)
        return np.repeat(grey[..., None], 3, axis=-1).astype(np.float32)
    f0 = np.asarray(mat.f0, np.float32)
    direct = _ggx_direct(n, v, l, f0, mat.roughness)
    direct *= np.float32(intensity) if lit is None else (np.float32(intensity) * lit)[..., None]
    n_dot_v = np.clip(n @ v, _EPS, 1.0)
    # Mirror direction r = 2 (n.v) n - v, pulled towards n for rougher lobes (Filament's dominant
    # direction); r.n = n.v gives its length without another per-pixel norm.
    k = np.float32(mat.roughness ** 2)
    two_nv = 2 * n_dot_v
    length = np.sqrt((1 - k) ** 2 + k * k + 2 * k * (1 - k) * n_dot_v)
    r_y = ((1 - k) * (two_nv * n[..., 1] - v[1]) + k * n[..., 1]) / length
    r_z = ((1 - k) * (two_nv * n[..., 2] - v[2]) + k * n[..., 2]) / length
    env = _env_brdf(f0, mat.roughness, n_dot_v)
    env *= sky_radiance(r_y, r_z, ambient)[..., None]
    direct += env
    return direct


_SRGB_LUT = np.linspace(0.0, 1.0, 4096, dtype=np.float64)
_SRGB_LUT = np.where(_SRGB_LUT <= 0.0031308, 12.92 * _SRGB_LUT, 1.055 * _SRGB_LUT ** (1 / 2.4) - 0.055).astype(np.float32)


def tonemap(linear: np.ndarray, exposure: float = DEFAULT_EXPOSURE) -> np.ndarray:
    """Linear RGB to sRGB-encoded [0, 1] float32 with Narkowicz's ACES filmic fit.

    The filmic shoulder lets a highlight on gold go towards pale yellow-white instead of clipping to a
    flat patch, which is how a photographed metal looks. The sRGB curve is a 4096-entry table
    (its steps are under 0.81/255 everywhere).
    """
    x = np.maximum(np.asarray(linear, np.float32) * np.float32(exposure), np.float32(0.0))
    y = (x * (np.float32(2.51) * x + np.float32(0.03))) / (x * (np.float32(2.43) * x + np.float32(0.59)) + np.float32(0.14))
    idx = np.clip(y * np.float32(4095.0) + np.float32(0.5), 0, 4095).astype(np.int32)
    return _SRGB_LUT[idx]


def to_display(linear: np.ndarray, material_name: str | Material, exposure: float = DEFAULT_EXPOSURE) -> np.ndarray:
    """What :func:`shade_normals` gave, ready to show: metals tone-mapped to sRGB, "plain" kept linear
    (it is the same Lambert image the pipeline's stages work with)."""
    if material(material_name).metal:
        return tonemap(linear, exposure)
    return np.clip(np.asarray(linear, np.float32) * exposure, 0.0, 1.0)


# --------------------------------------------------------------------------------------------- shadows

def cast_shadow(heights: np.ndarray, light: Iterable[float], *, softness: float = 1.5,
                step: float = 0.75) -> np.ndarray:
    """Fraction (H, W) float32 in [0, 1] of the direct light reaching each pixel of a height field.

    Marches from every pixel towards the light with ``step``-pixel strides (vectorised over the image,
    one bilinear lookup per stride) and keeps the largest amount by which the terrain rises above the
    ray; ``softness`` pixels of such rise fade the light out, a cheap penumbra for an extended light.
    """
    h = np.ascontiguousarray(heights, dtype=np.float32)
    l = unit(light)
    horiz = float(np.hypot(l[0], l[1]))
    rise = float(h.max()) - float(h.min()) if h.size else 0.0  # in float64: a float32 span can overflow
    if l[2] <= 0:
        return np.zeros(h.shape, np.float32)
    if horiz < 1e-6 or rise <= 0:
        return np.ones(h.shape, np.float32)
    slope = l[2] / horiz  # height gained by the ray per pixel travelled
    # The light's (x, y) as (col, row) steps: row = -y.
    dc, dr = l[0] / horiz * step, -l[1] / horiz * step
    rows, cols = np.mgrid[0:h.shape[0], 0:h.shape[1]].astype(np.float32)
    block = np.zeros(h.shape, np.float32)
    # March until the ray has risen above everything, or has left the picture (nothing outside it casts
    # a shadow): heights of 1e8 would otherwise mean 1e8 strides.
    across = np.ceil(np.hypot(*h.shape) / step) + 1
    # (compared before dividing: a rise near the float64 limit over a low light's slope would overflow)
    strides = across if rise >= slope * step * across else min(np.ceil(rise / (slope * step)), across)
    for k in range(1, int(strides) + 1):
        ahead = cv2.remap(h, cols + np.float32(k * dc), rows + np.float32(k * dr), cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE)
        # fmax: where heights near the float32 limit make the lookup NaN (or overflow), the terrain blocks nothing.
        with np.errstate(over="ignore", invalid="ignore"):
            np.fmax(block, ahead - h - np.float32(k * step * slope), out=block)
    return np.clip(1.0 - block / softness, 0.0, 1.0).astype(np.float32)


# --------------------------------------------------------------------------------------------- pictures
