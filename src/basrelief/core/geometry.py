"""The one place for axes, light directions, rotations and the height/gradient/normal conventions.

Camera frame: x to the right, y up, z towards the viewer (orthographic view down -z).
Images are indexed ``[row, col]`` with rows growing downwards, so ``x = col`` and ``y = -row``.
A height field ``h[row, col]`` is in pixel units, larger = nearer the viewer.
Its gradients in the camera frame are ``p = dh/dx = dh/dcol`` and ``q = dh/dy = -dh/drow``,
and the outward unit normal is ``(-p, -q, 1) / sqrt(p^2 + q^2 + 1)``.
"""

from __future__ import annotations

import math
from typing import Iterable

import cv2
import numpy as np

from .errors import ConfigError

# The paper's two lights for shape from shading (section 3.1): above right and above left.
SFS_LIGHTS_RAW = ((1.0, 1.0, 1.0), (-1.0, 1.0, 1.0))
# The lights the paper renders its reliefs under (section 6): the default view light, and the pair of Fig. 8b.
RENDER_LIGHT = (0.0, 0.5, 1.0)
FIG8_LIGHTS = ((0.5, 0.5, 1.0), (-0.5, 0.5, 1.0))
# Rec. 601 luma: the weights a camera's "monochrome" mode uses, and what the paper's MATLAB rgb2gray does.
LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def unit(v: Iterable[float]) -> np.ndarray:
    """``v`` as a float64 unit vector; refuses the zero vector and non-finite values."""
    a = np.asarray(list(v) if not isinstance(v, np.ndarray) else v, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ConfigError(f"a direction needs three finite numbers, got {v!r}")
    n = float(np.linalg.norm(a))
    if n < 1e-12:
        raise ConfigError(f"a direction cannot be the zero vector, got {v!r}")
    return a / n


def parse_vector(text: str) -> np.ndarray:
    """Parse ``"X,Y,Z"`` (as typed on the command line) into a unit vector."""
    parts = [s for s in str(text).replace(" ", "").split(",") if s != ""]
    try:
        values = [float(s) for s in parts]
    except ValueError:
        raise ConfigError(f"a direction is written X,Y,Z (e.g. 1,1,1), got {text!r}") from None
    if len(values) != 3:
        raise ConfigError(f"a direction is written X,Y,Z with three numbers, got {text!r}")
    return unit(values)


def rot_x(deg: float) -> np.ndarray:
    """Right-handed rotation about x by ``deg`` degrees."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=np.float64)


def rot_y(deg: float) -> np.ndarray:
    """Right-handed rotation about y by ``deg`` degrees."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=np.float64)


def rot_z(deg: float) -> np.ndarray:
    """Right-handed rotation about z by ``deg`` degrees."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=np.float64)


def head_rotation(yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """Rotation of a head that faces +z, in degrees.

    ``yaw > 0`` turns the face towards the image's right (+x), ``pitch > 0`` tilts it up (+y),
    ``roll > 0`` turns it counter-clockwise as seen in the image. Applied yaw, then pitch, then roll.
    """
    return rot_z(roll) @ rot_x(-pitch) @ rot_y(yaw)


def sfs_lights() -> np.ndarray:
    """The paper's two SFS lights, (1,1,1) and (-1,1,1) normalised, as rows of a (2, 3) array."""
    return np.stack([unit(v) for v in SFS_LIGHTS_RAW])


def ps_lights() -> np.ndarray:
    """The paper's three orthogonal photometric-stereo lights (section 5), as rows of a (3, 3) array.

    The x, -y and z axes rotated by -45 degrees about y and then -60 degrees about x:
    l1 = (sqrt2/2, sqrt6/4, sqrt2/4) above the head to its left (the image's right),
    l2 = (-sqrt2/2, sqrt6/4, sqrt2/4) above to its right, l3 = (0, -1/2, sqrt3/2) below the chin.
    """
    axes = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # x, z, -y: the paper's order l1, l2, l3
    r = rot_x(-60.0) @ rot_y(-45.0)
    return axes @ r.T


def yale_light(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Light direction of an Extended Yale B image named ``A{azimuth}E{elevation}``.

    Yale's azimuth > 0 is light from the subject's right, which is the image's left (-x).
    """
    a, e = math.radians(azimuth_deg), math.radians(elevation_deg)
    return np.array([-math.sin(a) * math.cos(e), math.sin(e), math.cos(a) * math.cos(e)])


def height_gradients(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference camera-frame gradients ``(p, q)`` of a height field (one-sided at borders)."""
    h = np.asarray(h, dtype=np.float64)
    d_row, d_col = np.gradient(h)
    return d_col, -d_row


def gradients_to_normals(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Unit normals (H, W, 3) float32 of a surface with camera-frame gradients ``p, q``."""
    p = np.asarray(p, np.float64)
    q = np.asarray(q, np.float64)
    inv = 1.0 / np.sqrt(p * p + q * q + 1.0)  # planes, not a norm over an interleaved last axis: 2.5x faster
    return np.stack([-p * inv, -q * inv, inv], axis=-1).astype(np.float32)


def height_to_normals(h: np.ndarray) -> np.ndarray:
    """Unit normals (H, W, 3) float32 of a height field: :func:`gradients_to_normals` of :func:`height_gradients`,
    bit for bit, made in bands of rows side by side on the relief's cores (every relief ends in one, with nothing
    beside it; a band reads one row past each of its ends)."""
    h = np.asarray(h)
    if h.ndim != 2 or min(h.shape) < 2:  # np.gradient's own refusals and its single-row special cases
        return gradients_to_normals(*height_gradients(h))
    from .concurrency import cores, together

    out = np.empty((*h.shape, 3), np.float32)
    bands = max(1, min(cores(), h.size // _BAND_PIXELS))
    edges = np.linspace(0, h.shape[0], bands + 1).astype(int)
    together(*[(lambda a=a, b=b: _normals_of_rows(h, a, b, out)) for a, b in zip(edges[:-1], edges[1:]) if b > a])
    return out


_BAND_PIXELS = 1 << 17  # fewer pixels than this a band: not worth a thread


def _normals_of_rows(h: np.ndarray, a: int, b: int, out: np.ndarray) -> None:
    """Rows ``a:b`` of ``height_to_normals(h)`` into ``out``: np.gradient's central differences (one-sided at the
    frame's edges), then the normal's components, in float64 and rounded once, as :func:`gradients_to_normals` does
    (``-(-d) * inv`` is ``d * inv`` exactly, and ``q * q`` is ``d_row * d_row``)."""
    last = h.shape[0] - 1
    lo, hi = max(a - 1, 0), min(b + 1, last + 1)
    f = h[lo:hi].astype(np.float64)  # the band and the rows either side that its differences read
    rows = f[a - lo:a - lo + (b - a)]
    d_col = np.empty(rows.shape)
    np.subtract(rows[:, 2:], rows[:, :-2], out=d_col[:, 1:-1])
    d_col[:, 1:-1] /= 2.0
    np.subtract(rows[:, 1], rows[:, 0], out=d_col[:, 0])
    np.subtract(rows[:, -1], rows[:, -2], out=d_col[:, -1])
    d_row = np.empty(rows.shape)
    first = 1 if a == 0 else 0  # the frame's first and last rows take one-sided differences
    end = (b - a) - (1 if b == last + 1 else 0)
    centre = slice(a + first - lo, a + end - lo)
    np.subtract(f[centre.start + 1:centre.stop + 1], f[centre.start - 1:centre.stop - 1], out=d_row[first:end])
    d_row[first:end] /= 2.0
    if first:
        np.subtract(f[1], f[0], out=d_row[0])
    if end < b - a:
        np.subtract(f[-1], f[-2], out=d_row[-1])
    inv = d_col * d_col
    inv += d_row * d_row
    inv += 1.0
    np.sqrt(inv, out=inv)
    np.divide(1.0, inv, out=inv)
    band = out[a:b]
    np.multiply(d_col, inv, out=d_col)
    band[..., 0] = np.negative(d_col, out=d_col)
    band[..., 1] = np.multiply(d_row, inv, out=d_row)
    band[..., 2] = inv


def normals_to_gradients(n: np.ndarray, min_nz: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame gradients ``(p, q)`` of unit normals; ``nz`` is clamped to ``min_nz`` so that
    grazing normals give steep but finite slopes. (H, W) float64 each (float32 normals convert exactly)."""
    n = np.asarray(n)
    if n.dtype == np.float32 and n.ndim == 3 and n.shape[-1] == 3:
        # Split into contiguous planes first: arithmetic on the interleaved axis' strided views is ~3x slower.
        nx, ny, nz = (c.astype(np.float64) for c in cv2.split(np.ascontiguousarray(n)))
    else:
        n = np.asarray(n, dtype=np.float64)
        nx, ny, nz = n[..., 0], n[..., 1], n[..., 2]
    nz = np.maximum(nz, min_nz)
    p, q = nx / nz, ny / nz
    return np.negative(p, out=p), np.negative(q, out=q)  # -(x / z) is -x / z exactly


def angular_error_deg(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Per-pixel angle in degrees between two normal fields (restricted to ``mask`` if given)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1) + 1e-12)
    ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return ang[mask] if mask is not None else ang


def lambert(normals: np.ndarray, light: Iterable[float], albedo: np.ndarray | float = 1.0) -> np.ndarray:
    """Lambertian image ``albedo * max(0, n . l)`` (attached shadows), float32, for unit ``light``."""
    l = unit(light)
    shade = np.clip(np.asarray(normals, dtype=np.float64) @ l, 0.0, None)
    return (np.asarray(albedo) * shade).astype(np.float32)


def as_height_field(heights, mask=None, *, dtype=np.float64, need_foreground: bool = False):
    """``(heights, mask)`` checked: a finite 2-D array of at least 2x2 as ``dtype``, and the mask (if any)
    as bool of the same shape (with ``need_foreground``, not empty). Refusals are ConfigErrors."""
    h = np.asarray(heights)
    if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
        raise ConfigError(f"a height field is a 2-D array of at least 2x2, got shape {h.shape}")
    h = h.astype(dtype)
    if not np.all(np.isfinite(h)):
        raise ConfigError("the height field holds NaN or infinite values")
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != h.shape:
            raise ConfigError(f"mask shape {mask.shape} does not match the height field {h.shape}")
        if need_foreground and not mask.any():
            raise ConfigError("the mask has no foreground")
    return h, mask


def mask_box(mask: np.ndarray, pad: int = 0) -> tuple[slice, slice]:
    """The rows and columns of the bounding box of ``mask`` (H, W) grown by ``pad`` pixels, within the frame; the
    whole frame for an empty mask. Work that leaves the background 0 can run in it alone."""
    m = np.asarray(mask, bool)
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    if len(rows) == 0:
        return (slice(0, m.shape[0]), slice(0, m.shape[1]))
    return (slice(max(int(rows[0]) - pad, 0), min(int(rows[-1]) + pad + 1, m.shape[0])),
            slice(max(int(cols[0]) - pad, 0), min(int(cols[-1]) + pad + 1, m.shape[1])))
