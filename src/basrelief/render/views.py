"""A relief seen from an oblique direction (paper Fig. 8c: "appearance from different viewing directions").

The camera stays orthographic and turns around the middle of the relief; the light stays fixed to the
relief, as when one tilts a medal in the hand under a lamp. Each output pixel's ray is marched through
the height field in the relief's own frame (one bilinear lookup of the whole image per half-pixel
stride, then a secant refinement), which gives the nearest surface point and so the occlusion of
a z-buffer without building triangles. Shading is :func:`basrelief.render.metal.shade_normals`,
the same BRDF as the frontal picture.
"""

from __future__ import annotations

from typing import Iterable

import cv2
import numpy as np

from ..core.errors import ConfigError
from ..core.geometry import RENDER_LIGHT, as_height_field, height_to_normals, rot_x, rot_y
from .metal import DEFAULT_AMBIENT, DEFAULT_EXPOSURE, DEFAULT_INTENSITY, Material, cast_shadow, shade_normals, to_display

DEFAULT_BACKGROUND = (0.13, 0.13, 0.14)  # sRGB: a neutral dark cloth behind the tilted relief
_OFF_FIELD = -1e9  # height "outside" the field while marching


def camera_rotation(yaw: float, pitch: float) -> np.ndarray:
    """Rotation from the relief's frame to the camera's, for a camera at ``yaw`` degrees towards +x
    (the relief's right side comes nearer) and ``pitch`` degrees towards +y (looking down on it)."""
    return rot_x(pitch) @ rot_y(-yaw)


# A ray may cross the field this many times its size in grid pixels as it falls through the relief's
# depth: a relief that deep (1e8 over 100 pixels) is a mistake, and marching it would never end.
MAX_TRAVEL = 50.0


def trace_height_field(heights: np.ndarray, yaw: float, pitch: float, *, exaggerate: float = 1.0,
                       step: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each pixel of an oblique view meets the height field.

    Returns ``(rows, cols, hit)``: float32 (H, W) grid coordinates of the nearest surface point seen
    through each output pixel, and a bool (H, W) that is False where the ray misses the field (there
    ``rows, cols`` are meaningless). The output has the input's size and pixel scale; the view turns
    around the centre of the field at mid-height.
    """
    h = (np.asarray(heights, dtype=np.float32) * np.float64(exaggerate)).astype(np.float32)
    # The picture does not change when every height moves by one constant; standing the field on 0
    # keeps the ray arithmetic below in range for heights near the float32 limit (a flat 3e38 field).
    lo64 = float(h.min())
    if float(h.max()) - lo64 <= float(np.finfo(np.float32).max):
        h = (h.astype(np.float64) - lo64).astype(np.float32)
    H, W = h.shape
    m = camera_rotation(yaw, pitch)
    v = m[2]  # towards the camera, in the relief's frame
    lo, hi = float(h.min()), float(h.max())
    zc = 0.5 * (lo + hi)
    cr, cc = (H - 1) / 2.0, (W - 1) / 2.0
    # Output pixel (row, col) is the camera ray through (x, y) = (col - cc, cr - row); its point at camera
    # depth 0 is x m[0] + y m[1] in the relief's frame (origin at the field's centre, mid-height), and
    # p(z) = p0 + (z - zc - p0_z) / v_z * v reaches relief height z. Where it crosses z = 0 is affine in
    # (row, col), so it is built from its coefficients.
    def crossing(axis):
        k = v[axis] / v[2]
        a_col = m[0, axis] - m[0, 2] * k  # per output column
        a_row = -(m[1, axis] - m[1, 2] * k)  # per output row
        const = -zc * k - a_col * cc - a_row * cr
        return a_col, a_row, const

    ax, bx, cx = crossing(0)
    ay, by, cy = crossing(1)
    ocol = np.arange(W, dtype=np.float64)[None, :]
    orow = np.arange(H, dtype=np.float64)[:, None]
    col0 = (ax * ocol + bx * orow + (cx + cc)).astype(np.float32)  # grid column where the ray meets z = 0
    row0 = (cr - (ay * ocol + by * orow + cy)).astype(np.float32)
    dcol_dz, drow_dz = np.float32(v[0] / v[2]), np.float32(-v[1] / v[2])
    travel = float(np.hypot(dcol_dz, drow_dz))  # grid pixels crossed per unit of height

    def sample(z, border=cv2.BORDER_REPLICATE):
        f = cv2.remap(h, col0 + z * dcol_dz, row0 + z * drow_dz, cv2.INTER_LINEAR, borderMode=border,
                      borderValue=_OFF_FIELD)
        f -= z
        return f

    span = hi - lo
    if not travel * span <= MAX_TRAVEL * max(H, W):  # would march for ever (and NaN / inf spans too)
        raise ConfigError(f"the relief is {span:.3g} deep over {W}x{H} pixels: too deep to view obliquely "
                          "(lower the exaggeration, or view it straight on)")
    n = 1 if span <= 0 or travel * span <= step else int(np.ceil(travel * span / step))
    zs = np.linspace(hi, lo, n + 1).astype(np.float32)
    dz = np.float32(span / n)
    hit = np.zeros((H, W), bool)
    z_hit = np.full((H, W), lo, np.float32)
    for z in zs:
        # Off the field the lookup blends in a huge depth, so a ray there never counts as a hit.
        new = sample(np.float32(z), cv2.BORDER_CONSTANT) >= 0
        new &= ~hit
        np.copyto(z_hit, z, where=new)
        hit |= new
    # Secant refinement between the stride above the first hit (or the top) and the hit.
    z_miss = np.minimum(z_hit + dz, np.float32(hi))
    f_miss = np.minimum(sample(z_miss), np.float32(-1e-6))
    f_hit = sample(z_hit)
    for _ in range(2):
        denom = np.where(np.abs(f_hit - f_miss) > 1e-9, f_hit - f_miss, np.float32(1.0))
        z_new = np.clip(z_hit - f_hit * (z_hit - z_miss) / denom, np.minimum(z_hit, z_miss), np.maximum(z_hit, z_miss))
        f_new = sample(z_new)
        below = f_new >= 0
        z_miss = np.where(below, z_miss, z_new)
        f_miss = np.where(below, f_miss, f_new)
        z_hit = np.where(below, z_new, z_hit)
        f_hit = np.where(below, f_new, f_hit)
    cols = np.clip(col0 + z_hit * dcol_dz, 0, W - 1).astype(np.float32)
    rows = np.clip(row0 + z_hit * drow_dz, 0, H - 1).astype(np.float32)
    return rows, cols, hit


def oblique_view(heights: np.ndarray, mask: np.ndarray | None, yaw: float, pitch: float, *,
                 material: str | Material = "gold", light: Iterable[float] = RENDER_LIGHT,
                 exaggerate: float = 1.0, ambient: float = DEFAULT_AMBIENT,
                 intensity: float = DEFAULT_INTENSITY, exposure: float = DEFAULT_EXPOSURE,
                 shadows: bool = True, background: tuple[float, float, float] | None = None,
                 auto_exposure: bool = True) -> np.ndarray:
    """Picture (H, W, 3) float32 sRGB in [0, 1] of the relief seen from ``yaw``, ``pitch`` degrees.

    ``light`` is fixed to the relief (its frame at yaw = pitch = 0 is the camera frame of
    :mod:`basrelief.core.geometry`). Rays that miss the field show :data:`DEFAULT_BACKGROUND`; with a
    ``mask`` and a ``background`` colour, the field outside the mask shows that colour instead of metal.
    ``exaggerate`` multiplies the heights, to judge the relief's shape from the side.
    ``auto_exposure`` does what a photographer would: a metal seen obliquely reflects a darker part of
    the room, so the exposure is raised by the square root (at most 3x) of the factor by which the flat
    field darkened against the frontal view; the shading across the relief is untouched.
    """
    h, mask = as_height_field(heights, mask, dtype=np.float32)
    if not (abs(yaw) < 90 and abs(pitch) < 90):
        raise ConfigError(f"view angles must be within (-90, 90) degrees, got ({yaw}, {pitch})")
    if not exaggerate > 0:
        raise ConfigError(f"exaggerate must be positive, got {exaggerate}")
    h = (h * np.float64(exaggerate)).astype(np.float32)  # float32(1e300) would be inf, and 0 * inf NaN
    rows, cols, hit = trace_height_field(h, yaw, pitch)
    normals = cv2.remap(height_to_normals(h), cols, rows, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    normals /= np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-6)
    lit = None
    if shadows:
        lit = cv2.remap(cast_shadow(h, light), cols, rows, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    view_dir = camera_rotation(yaw, pitch)[2]
    if auto_exposure:
        flat = np.array([[[0.0, 0.0, 1.0]]], np.float32)
        lum = [float(np.mean(shade_normals(flat, material_name=material, light=light, view_dir=vd,
                                            ambient=ambient, intensity=intensity))) for vd in ((0, 0, 1), view_dir)]
        exposure = exposure * float(np.clip(np.sqrt(lum[0] / max(lum[1], 1e-6)), 1.0, 3.0))
    rgb = to_display(shade_normals(normals, material_name=material, light=light, view_dir=view_dir,
                                   ambient=ambient, intensity=intensity, lit=lit), material, exposure)
    rgb[~hit] = np.asarray(DEFAULT_BACKGROUND, np.float32)
    if background is not None and mask is not None:
        inside = cv2.remap(mask.astype(np.uint8), cols, rows, cv2.INTER_NEAREST) > 0
        rgb[hit & ~inside] = np.asarray(background, np.float32)
    return rgb
