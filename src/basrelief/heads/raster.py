"""A vectorised orthographic rasteriser: a :class:`~basrelief.heads.mesh.Mesh` to depth, normal,
albedo and mask images, and Lambertian pictures of them with attached and cast shadows.

Camera and image conventions are those of :mod:`basrelief.core.geometry`: the camera looks down -z, x is
``col`` and y is ``-row``; depth is in pixel units, larger = nearer. Pixel ``(row, col)`` samples the
point at its centre, ``x = col``, ``y = -row`` (integer coordinates).

The core is scan conversion without a Python loop over triangles or pixels: every triangle's
bounding box is enumerated into candidate (pixel, triangle) pairs with ``repeat``/``arange``,
barycentric coordinates come from per-triangle edge equations, and the z-buffer is resolved
with ``np.maximum.at``. Triangles are processed in chunks so that memory stays bounded.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..core import geometry
from ..config import FRAME_SIZE
from ..core.errors import ConfigError
from ..core.geometry import LUMA
from .mesh import Mesh

# Fraction of the frame the rotated mesh's bounding box fills by default (its longer side, in
# units of the image side it is compared with).
DEFAULT_FILL = 0.9
# At most this many candidate (pixel, triangle) pairs are held in memory at once (~100 MB).
_CHUNK = 3_000_000
# Barycentric tolerance: pixels on a shared edge belong to both triangles (no cracks); the
# z-buffer picks one.
_EPS = 1e-9


@dataclass(frozen=True, eq=False)
class Maps:
    """What :func:`rasterize` sees: per-pixel depth, normals, albedo and coverage.

    depth    (H, W) float32, pixel units, larger = nearer the viewer, 0 outside ``mask``
             (the mesh's farthest point, after rotation, is at depth 0).
    normals  (H, W, 3) float32 unit camera-frame normals with z >= 0 on ``mask``, 0 outside.
    albedo   (H, W, 3) float32 in [0, 1], 0 outside.
    mask     (H, W) bool, pixels the mesh covers.
    face     (H, W) int32 index of the visible triangle, -1 outside.
    rotation (3, 3) head frame -> camera frame; ``scale`` pixels per mesh unit; ``offset`` the
             (col, row, depth) of the camera-frame origin. See :meth:`project`.
    mesh     the mesh rendered (for cast shadows), or None.
    """

    depth: np.ndarray
    normals: np.ndarray
    albedo: np.ndarray
    mask: np.ndarray
    face: np.ndarray
    rotation: np.ndarray
    scale: float
    offset: np.ndarray
    mesh: Mesh | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.mask.shape

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Head-frame points (..., 3) (e.g. vertices or landmarks) to ``(cols, rows, depth)``
        in this image's pixel units (depth comparable with :attr:`depth`)."""
        return _project(np.asarray(points, dtype=np.float64), self.rotation, self.scale, self.offset)

    def unproject(self, cols, rows, depth) -> np.ndarray:
        """The head-frame points (..., 3) that :meth:`project` sends to ``(cols, rows, depth)``."""
        c0, r0, d0 = self.offset
        cam = np.stack([(np.asarray(cols, float) - c0) / self.scale,
                        -(np.asarray(rows, float) - r0) / self.scale,
                        (np.asarray(depth, float) - d0) / self.scale], axis=-1)
        return cam @ self.rotation  # R is orthonormal: R^-1 = R^T, and (R^T c^T)^T = c R

    def points(self) -> np.ndarray:
        """The visible surface as (H, W, 3) pixel-space camera coordinates ``(col, -row, depth)``."""
        h, w = self.shape
        rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
        return np.stack([cols, -rows, self.depth.astype(np.float64)], axis=-1)


def _project(points, rotation, scale, offset):
    cam = points @ rotation.T
    return scale * cam[..., 0] + offset[0], -scale * cam[..., 1] + offset[1], scale * cam[..., 2] + offset[2]


# --------------------------------------------------------------------------------------------- core

@dataclass(frozen=True)
class _Fragments:
    """Per-pixel result of scan conversion: the winning triangle and its barycentrics."""

    face: np.ndarray  # (H, W) int32, -1 where empty
    zbuf: np.ndarray  # (H, W) float64, -inf where empty
    bary: np.ndarray  # (3, K) float32 for the K covered pixels, in ``np.flatnonzero(face >= 0)`` order (a row a corner)


@dataclass(frozen=True)
class _Planes:
    """The triangles that are drawn, each as affine functions of the offset (dc, dr) from its bounding box's
    top-left pixel: barycentrics ``l_i = k_i + a_i dc + b_i dr`` (corners i = 0, 1, 2, ``l_0 = 1 - l_1 - l_2``) and
    depth ``z = zc_0 + l_1 zc_1 + l_2 zc_2``."""

    idx: np.ndarray  # (T,) indices of the drawn triangles among those given
    a: tuple[np.ndarray, ...]  # the three corners' (T,) arrays: columns, as the scan reads them
    b: tuple[np.ndarray, ...]
    k: tuple[np.ndarray, ...]
    zc: tuple[np.ndarray, ...]
    base: np.ndarray  # (T,) flat pixel index of the box's top-left pixel
    bw: np.ndarray  # (T,) box width, pixels
    bh: np.ndarray  # (T,) box height, pixels


@dataclass(frozen=True)
class _Spans:
    """Scanline spans: per (triangle, row) pair the run of ``cnt`` columns from ``lo`` it covers, and the
    barycentrics and depth at the run's first pixel (``l1_s``, ``l2_s``, ``z_s``), ``z_j`` per column along it."""

    t_row: np.ndarray  # index into _Planes
    dr: np.ndarray
    lo: np.ndarray
    cnt: np.ndarray
    l1_s: np.ndarray
    l2_s: np.ndarray
    z_s: np.ndarray
    z_j: np.ndarray
    lin_s: np.ndarray  # flat pixel index of the run's first pixel


def _planes(cols, rows, z, tris, shape: tuple[int, int], cull: bool) -> _Planes:
    """The triangles that face the viewer (all with ``cull`` False), are finite and cover a pixel's box.

    Column-wise: each corner's coordinates are an (M,) array of their own, so that every step is an elementwise
    ufunc over long arrays (reductions over a short last axis are several times slower in numpy); the boxes are
    worked out only for the triangles that pass the area and finiteness tests."""
    h, w = shape
    t0, t1, t2 = (np.ascontiguousarray(tris[:, i]) for i in range(3))
    c0, c1, c2 = cols[t0], cols[t1], cols[t2]
    r0, r1, r2 = rows[t0], rows[t1], rows[t2]
    # Twice the signed area in the (col, row) plane; rows point down, so a counter-clockwise
    # triangle in (x, y) is clockwise here and has a negative area.
    e1c, e2c, e1r, e2r = c1 - c0, c2 - c0, r1 - r0, r2 - r0
    d = e1c * e2r - e2c * e1r
    ok = (d < -1e-12) if cull else (np.abs(d) > 1e-12)
    bad = ~(np.isfinite(cols) & np.isfinite(rows) & np.isfinite(z))
    if bad.any():  # a triangle with a corner at infinity or NaN is not drawn
        ok &= ~(bad[t0] | bad[t1] | bad[t2])
    idx = np.flatnonzero(ok)
    c0, c1, c2, r0, r1, r2 = (v[idx] for v in (c0, c1, c2, r0, r1, r2))
    e1c, e2c, e1r, e2r, d = (v[idx] for v in (e1c, e2c, e1r, e2r, d))
    bc0 = np.maximum(np.ceil(np.minimum(np.minimum(c0, c1), c2)), 0)
    bc1 = np.minimum(np.floor(np.maximum(np.maximum(c0, c1), c2)), w - 1)
    br0 = np.maximum(np.ceil(np.minimum(np.minimum(r0, r1), r2)), 0)
    br1 = np.minimum(np.floor(np.maximum(np.maximum(r0, r1), r2)), h - 1)
    inside = (bc1 >= bc0) & (br1 >= br0)
    if not inside.all():
        sub = np.flatnonzero(inside)
        idx = idx[sub]
        c0, r0, e1c, e2c, e1r, e2r, d, bc0, bc1, br0, br1 = (
            v[sub] for v in (c0, r0, e1c, e2c, e1r, e2r, d, bc0, bc1, br0, br1))
    inv = 1.0 / d
    a1, b1 = e2r * inv, -e2c * inv
    a2, b2 = -e1r * inv, e1c * inv
    a0, b0 = -(a1 + a2), -(b1 + b2)
    ec, er = bc0 - c0, br0 - r0
    k1 = a1 * ec + b1 * er
    k2 = a2 * ec + b2 * er
    k0 = 1.0 - k1 - k2
    zz0, zz1, zz2 = z[tris[idx, 0]], z[tris[idx, 1]], z[tris[idx, 2]]
    bc0, bc1, br0, br1 = (v.astype(np.int64) for v in (bc0, bc1, br0, br1))
    return _Planes(idx, (a0, a1, a2), (b0, b1, b2), (k0, k1, k2), (zz0, zz1 - zz0, zz2 - zz0),
                   br0 * w + bc0, bc1 - bc0 + 1, br1 - br0 + 1)


def _spans(pl: _Planes, w: int) -> _Spans:
    """Each (triangle, row) pair's exact run of columns where all three barycentrics are >= -eps, so candidates
    are (nearly) only covered pixels even for the long thin triangles whose bounding boxes are mostly empty.

    Corner by corner: barycentric i bounds the run from below where ``a_i > 0``, from above where ``a_i < 0``, and
    empties it where ``a_i`` is 0 and the row is outside; each bound is one column array, folded into the run's
    ends in place."""
    t_row = np.repeat(np.arange(len(pl.idx)), pl.bh)
    dr = (np.arange(len(t_row)) - np.repeat(np.cumsum(pl.bh) - pl.bh, pl.bh)).astype(np.float64)
    lo = np.zeros(len(t_row))
    hi = pl.bw[t_row].astype(np.float64) - 1.0
    dead = np.zeros(len(t_row), bool)
    for i in range(3):
        ar = pl.a[i][t_row]
        rest = pl.b[i][t_row]
        rest *= dr
        rest += pl.k[i][t_row]
        np.subtract(-_EPS, rest, out=rest)  # need a_i dc >= rest_i
        pos, neg = ar > 0, ar < 0
        flat = np.abs(ar) < 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = rest / np.where(flat, 1.0, ar)
        np.maximum(lo, np.ceil(bound), out=lo, where=pos)
        np.minimum(hi, np.floor(bound), out=hi, where=neg)
        dead |= flat & (rest > 0)
    cnt = hi - lo
    cnt += 1
    np.maximum(cnt, 0, out=cnt)
    cnt[dead] = 0
    keep = np.flatnonzero(cnt > 0)
    t_row, dr, lo, cnt = t_row[keep], dr[keep], lo[keep], cnt[keep].astype(np.int64)
    # Along a span everything is affine in the column step j: value = value_at_lo + j * per_column.
    a1, a2 = pl.a[1][t_row], pl.a[2][t_row]
    l1_s = pl.k[1][t_row] + a1 * lo + pl.b[1][t_row] * dr
    l2_s = pl.k[2][t_row] + a2 * lo + pl.b[2][t_row] * dr
    zc1, zc2 = pl.zc[1][t_row], pl.zc[2][t_row]
    z_s = pl.zc[0][t_row] + l1_s * zc1 + l2_s * zc2
    z_j = a1 * zc1 + a2 * zc2
    lin_s = pl.base[t_row] + dr.astype(np.int64) * w + lo.astype(np.int64)
    return _Spans(t_row, dr, lo, cnt, l1_s, l2_s, z_s, z_j, lin_s)


def _depth_test(sp: _Spans, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The z-buffer over ``n`` pixels: per pixel the nearest depth (-inf where empty), the span that wins
    (-1 where empty) and the column step along it. Spans are taken in chunks of at most ``_CHUNK`` candidates;
    between chunks the earlier wins a tie, within one the later candidate (the last write of a repeated index)."""
    zbuf = np.full(n, -np.inf)
    # int32 suffices (n <= 64 M pixels, fewer spans than candidates) and halves these frames' memory traffic.
    win_span = np.full(n, -1, dtype=np.int32)
    win_j = np.zeros(n, dtype=np.int32)
    scratch = None
    cnt = sp.cnt
    ends = np.cumsum(cnt)
    start = 0
    while start < len(cnt):
        # As many spans as fit in the candidate budget (at least one).
        done = int(ends[start - 1]) if start else 0
        stop = max(int(np.searchsorted(ends, done + _CHUNK, side="right")), start + 1)
        sl = slice(start, stop)
        cn = cnt[sl]
        span = np.repeat(np.arange(start, stop, dtype=np.int32), cn)
        j = np.arange(int(cn.sum()), dtype=np.int32) - np.repeat((ends[sl] - cn - done).astype(np.int32), cn)
        zv = sp.z_s[span]
        zv += sp.z_j[span] * j
        lin = sp.lin_s[span] + j
        if not start:
            # The first chunk (the only one, for a head at 701x841) meets an empty buffer: its maxima go straight
            # into it, and every candidate that equals its pixel's maximum wins (depths are finite).
            np.maximum.at(zbuf, lin, zv)
            win = zv == zbuf[lin]
        else:
            if scratch is None:
                scratch = np.full(n, -np.inf)
            np.maximum.at(scratch, lin, zv)
            win = (zv == scratch[lin]) & (zv > zbuf[lin])
            scratch[lin] = -np.inf
            zbuf[lin[win]] = zv[win]
        lw = lin[win]
        win_span[lw] = span[win]
        win_j[lw] = j[win]
        start = stop
    return zbuf, win_span, win_j


def _scan(cols: np.ndarray, rows: np.ndarray, z: np.ndarray, tris: np.ndarray, shape: tuple[int, int],
          *, cull: bool = True) -> _Fragments:
    """Z-buffered scan conversion of triangles given in pixel coordinates (nearest = largest z).

    With ``cull`` only triangles wound counter-clockwise in the camera's (x, y) = (col, -row) plane
    are drawn: those facing the viewer for an outward-oriented mesh.
    """
    h, w = shape
    pl = _planes(cols, rows, z, tris, shape, cull)
    sp = _spans(pl, w)
    zbuf, win_span, win_j = _depth_test(sp, h * w)
    face = np.full(h * w, -1, dtype=np.int32)
    cov = np.flatnonzero(win_span >= 0)
    s, jj = win_span[cov], win_j[cov]
    t = sp.t_row[s]
    face[cov] = pl.idx[t]
    l1buf = sp.l1_s[s] + pl.a[1][t] * jj
    l2buf = sp.l2_s[s] + pl.a[2][t] * jj
    # Pixels on an edge may sit a hair outside their triangle; pull them onto it.
    l1c = np.minimum(np.maximum(l1buf, 0.0), 1.0).astype(np.float32)
    l2c = np.minimum(np.maximum(l2buf, 0.0), 1.0 - l1c).astype(np.float32)
    bary = np.stack([1.0 - l1c - l2c, l1c, l2c])  # corner by corner, as _interp reads them
    return _Fragments(face.reshape(h, w), zbuf.reshape(h, w), bary)


def triangle_index(points: np.ndarray, triangles: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Which triangle covers each pixel centre: (H, W) int32, -1 where none does.

    ``points`` (N, >=2) are ``(col, row)`` pixel coordinates (a third column is ignored), ``triangles`` (T, 3)
    index them, in either winding; ``shape`` is (H, W). Where triangles overlap (folds) the later one wins, and a
    pixel centre on an edge two triangles share goes to the later. The scan conversion of :func:`rasterize`,
    with each triangle's depth its index.
    """
    tri = np.asarray(triangles, np.int64)
    corners = np.asarray(points, np.float64)[:, :2][tri].reshape(-1, 2)  # each triangle's own three corners
    depth = np.repeat(np.arange(len(tri), dtype=np.float64), 3)
    return _scan(corners[:, 0], corners[:, 1], depth, np.arange(3 * len(tri)).reshape(-1, 3), shape,
                 cull=False).face


def _interp(values: np.ndarray, corner_index, bary: np.ndarray) -> np.ndarray:
    """Barycentric interpolation of per-vertex ``values`` at fragments with corners ``corner_index`` (three (K,)
    arrays, or (3, K)) and barycentrics ``bary`` (3, K)."""
    if values.ndim == 1:
        return _interp(values[:, None], corner_index, bary)[:, 0]
    ci = corner_index
    b = np.asarray(bary, dtype=values.dtype)[..., None]
    out = np.take(values, ci[0], axis=0)
    out *= b[0]
    tmp = np.empty_like(out)
    for k in (1, 2):  # gathers into one reused buffer: this is the hot loop of attribute interpolation
        np.take(values, ci[k], axis=0, out=tmp)
        tmp *= b[k]
        out += tmp
    return out


def _unit_rows(a: np.ndarray) -> np.ndarray:
    n = np.sqrt(np.einsum("ij,ij->i", a, a))
    return a / np.maximum(n, 1e-20)[:, None]


def sample_texture(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear samples (K, C) of an (Ht, Wt, C) texture at OBJ uvs (K, 2): v = 0 is the bottom row.

    The texture wraps around, as uvs slightly outside [0, 1] do in real-time renderers.
    """
    ht, wt = texture.shape[:2]
    k = len(uv)
    width = 4096  # cv2.remap wants maps under 32767 on a side, so the K samples are laid out in rows
    rows = max(1, -(-k // width))
    mx = np.zeros(rows * width, np.float32)
    my = np.zeros(rows * width, np.float32)
    mx[:k] = uv[:, 0] * wt - 0.5
    my[:k] = (1.0 - uv[:, 1]) * ht - 0.5
    out = cv2.remap(np.ascontiguousarray(texture, dtype=np.float32), mx.reshape(rows, width), my.reshape(rows, width),
                    interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    return out.reshape(rows * width, -1)[:k]


# --------------------------------------------------------------------------------------------- public

def default_framing(mesh: Mesh, rotation: np.ndarray, shape: tuple[int, int], fill: float = DEFAULT_FILL):
    """Scale (pixels per mesh unit) and head-frame centre that fit the rotated mesh's bounding
    box into ``fill`` of the frame (the tighter of height and width), centred.

    When the mesh names its chin and crown vertices (``Mesh.frame``), only the vertices between
    their heights count: the head from chin to crown fills the frame, not the neck and shoulders.
    """
    v = mesh.vertices
    if mesh.frame is not None:
        y0, y1 = sorted(v[list(mesh.frame), 1])
        band = (v[:, 1] >= y0) & (v[:, 1] <= y1)
        if band.sum() >= 3:
            v = v[band]
    cam = v @ rotation.T
    lo, hi = cam.min(axis=0), cam.max(axis=0)
    ext = np.maximum(hi - lo, 1e-12)
    h, w = shape
    scale = fill * min(h / ext[1], w / ext[0])
    centre_cam = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0])
    return float(scale), centre_cam @ rotation  # back to the head frame


def _camera(mesh: Mesh, rotation, shape, scale, center) -> tuple[np.ndarray, float, np.ndarray]:
    """``(rotation, scale, offset)`` of a render (see :class:`Maps`), checked; the defaults of :func:`rasterize`."""
    h, w = shape
    rot = np.asarray(rotation, dtype=np.float64)
    if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6):
        raise ConfigError("rotation must be a 3x3 orthonormal matrix (see geometry.head_rotation)")
    s0, c0 = default_framing(mesh, rot, (h, w))
    s = s0 if scale is None else float(scale)
    if not (np.isfinite(s) and s > 0):
        raise ConfigError(f"scale must be a positive number of pixels per mesh unit, got {scale}")
    centre = c0 if center is None else np.asarray(center, dtype=np.float64).reshape(3)
    cc = rot @ centre
    zmin = float((mesh.vertices @ rot[2]).min())
    return rot, s, np.array([(w - 1) / 2 - s * cc[0], (h - 1) / 2 + s * cc[1], -s * zmin])


def _corners(triangles: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, ...]:
    """The three corners' indices (each (K,)) of triangles ``f``."""
    return tuple(np.take(triangles[:, i], f) for i in range(3))


def _surface(mesh: Mesh, rot: np.ndarray, f: np.ndarray, bary: np.ndarray, normal_map: bool):
    """Unit camera-frame normals (K, 3), z >= 0, and albedo (K, 3) of the K covered pixels (triangles ``f``,
    barycentrics ``bary`` (3, K))."""
    mapped = normal_map and mesh.normal_map is not None
    # One table of per-vertex attributes, interpolated in one pass: normal, then tangent and handedness.
    table = [mesh.vertex_normals @ rot.T]
    if mapped:
        tan, hand = mesh.tangent_frames
        table += [tan @ rot.T, hand[:, None]]
    # Each corner's vertex indices as a (K,) array of its own: three 1-D gathers, no (K, 3) copy to transpose.
    corners = _corners(mesh.triangles, f)
    attrs = _interp(np.concatenate(table, axis=1).astype(np.float32), corners, bary)
    n = _unit_rows(attrs[:, :3])
    uv = None
    if mesh.uv is not None and (mesh.albedo is not None or mapped):
        uv_corners = corners if mesh.tri_uv is mesh.triangles else _corners(mesh.tri_uv, f)
        uv = _interp(mesh.uv.astype(np.float32), uv_corners, bary)
    if mapped:
        t = attrs[:, 3:6]
        t = _unit_rows(t - n * np.einsum("ij,ij->i", t, n)[:, None])
        b = np.cross(n, t)
        b *= np.where(attrs[:, 6:7] < 0, np.float32(-1), np.float32(1))
        ts = sample_texture(mesh.normal_map, uv)
        n = ts[:, 0:1] * t + ts[:, 1:2] * b + ts[:, 2:3] * n
    # Interpolated (and mapped) normals can tip past the silhouette; the visible side has z >= 0.
    n[:, 2] = np.maximum(n[:, 2], 0.0)
    n = _unit_rows(n)
    if mesh.albedo is not None:
        alb = sample_texture(mesh.albedo, uv)  # bilinear: stays within the texture's [0, 1]
    else:
        alb = np.broadcast_to(np.asarray(mesh.colour, dtype=np.float32), (len(f), 3))
    return n, alb


def rasterize(mesh: Mesh, rotation: np.ndarray = np.eye(3), shape: tuple[int, int] = FRAME_SIZE[::-1],
              scale: float | None = None, center=None, *, normal_map: bool = True, cull: bool = True) -> Maps:
    """Render ``mesh`` orthographically, viewed along -z, into depth, normal, albedo and mask maps.

    Parameters
    ----------
    mesh : Mesh
        In the head frame (x to the image's right, y up, z out of the face).
    rotation : (3, 3) array
        Head frame -> camera frame, e.g. ``geometry.head_rotation(yaw, pitch, roll)``.
    shape : (H, W)
        Image shape in pixels, numpy's order (default the paper's 841 x 701 frame).
    scale : float, optional
        Pixels per mesh unit. Default (:func:`default_framing`): the rotated head, chin to crown
        for the bundled heads (whole mesh otherwise), fills 90 % of the frame's height, or of its
        width if that is tighter; neck and shoulders run out of the frame.
    center : 3 floats, optional
        The head-frame point placed at the image centre ``((W-1)/2, (H-1)/2)``. Default: the centre
        of that rotated bounding box (in x and y).
    normal_map : bool
        Perturb the interpolated vertex normals by the mesh's tangent-space normal map, if any.
    cull : bool
        Skip triangles facing away from the viewer (meshes here are wound outward).

    Returns
    -------
    Maps
        Depth in pixel units with the rotated mesh's farthest point at 0; see :class:`Maps`.
    """
    h, w = (int(s) for s in shape)
    if h < 1 or w < 1 or h * w > 64_000_000:
        raise ConfigError(f"a render must be between 1x1 and 64 megapixels, got {w}x{h}")
    rot, s, offset = _camera(mesh, rotation, (h, w), scale, center)
    cols, rows, z = _project(mesh.vertices, rot, s, offset)
    frag = _scan(cols, rows, z, mesh.triangles, (h, w), cull=cull)

    mask = frag.face >= 0
    cov = np.flatnonzero(mask)
    n, alb = _surface(mesh, rot, frag.face.ravel()[cov], frag.bary, normal_map)
    depth = np.maximum(frag.zbuf.ravel(), 0.0).astype(np.float32)  # the buffer is -inf where empty: 0 there
    normals = np.zeros((h * w, 3), np.float32)
    normals[cov] = n
    albedo = np.zeros((h * w, 3), np.float32)
    albedo[cov] = alb
    return Maps(depth.reshape(h, w), normals.reshape(h, w, 3), albedo.reshape(h, w, 3), mask, frag.face,
                rot, s, offset, mesh)


# --------------------------------------------------------------------------------------------- shading

def posed_maps(mesh: Mesh, rotation: np.ndarray, scale: float, translation: np.ndarray, size: tuple[int, int], *,
               factor: float = 1.0) -> Maps:
    """Rasterise ``mesh`` posed as ``scale * rotation @ v + translation`` (camera-frame pixels: column ``x``,
    row ``-y``) into an image of ``size = (W, H)``, as a fitted head is posed. Depth is the rasteriser's.

    ``factor`` < 1: the same view at that fraction of the resolution, on the grid :func:`enlarged` takes back to
    ``size``: pixel ``p`` of the full image is ``factor * p + (factor - 1) / 2`` of this one, so that both grids'
    pixel centres cover the same extent (the image is a little larger than ``factor * size``, to reach its corners)."""
    w, h = (int(v) for v in size)
    f = float(factor)
    if not 0 < f <= 1:
        raise ConfigError(f"a render's resolution factor must be in (0, 1], got {factor}")
    shift = 0.5 * (f - 1.0)  # the full grid's pixel p is the reduced grid's f p + shift
    s = scale * f
    off = (f * translation[0] + shift, -f * translation[1] + shift)  # the reduced grid's column and row offsets
    rw, rh = (int(np.ceil(f * (n - 1) + shift)) + 2 if f < 1 else n for n in (w, h))
    # rasterize puts rotation @ center at the image centre; choose center so columns are x and rows -y.
    cc = np.array([((rw - 1) / 2 - off[0]) / s, (off[1] - (rh - 1) / 2) / s, 0.0])
    return rasterize(mesh, rotation, (rh, rw), scale=s, center=np.asarray(rotation).T @ cc)


def enlarged(maps: Maps, size: tuple[int, int], factor: float) -> Maps:
    """Maps rendered at ``factor`` of the resolution (:func:`posed_maps`' grid) brought to ``size = (W, H)``:
    depth and albedo interpolated over the covered pixels alone (the background's zeros would darken and sink the
    silhouette's pixels), normals interpolated and made unit again, coverage where over half the neighbours are
    covered, the triangle index the nearest pixel's; the camera the full grid's, so :meth:`Maps.project` gives full
    pixels. All of it on the head's box alone: the rest is background (bench/README.md, "Speed (issue 30), stop 45")."""
    w, h = (int(v) for v in size)
    f = float(factor)
    shift = 0.5 * (f - 1.0)
    c0, r0, d0 = maps.offset
    offset = np.array([(c0 - shift) / f, (r0 - shift) / f, d0 / f])
    out = Maps(np.zeros((h, w), np.float32), np.zeros((h, w, 3), np.float32), np.zeros((h, w, 3), np.float32),
               np.zeros((h, w), bool), np.full((h, w), -1, np.int32), maps.rotation, maps.scale / f, offset, maps.mesh)
    rows, cols = np.flatnonzero(maps.mask.any(axis=1)), np.flatnonzero(maps.mask.any(axis=0))
    if not rows.size:
        return out
    # The full grid's pixels whose reduced positions lie within a pixel of a covered one: the box to fill.
    top, left = (max(int(np.floor((v[0] - 1 - shift) / f)), 0) for v in (rows, cols))
    bottom, right = (min(int(np.ceil((v[-1] + 1 - shift) / f)) + 1, n) for v, n in ((rows, h), (cols, w)))
    to_reduced = np.array([[f, 0.0, f * left + shift], [0.0, f, f * top + shift]])

    def warp(a, interpolation=cv2.INTER_LINEAR):
        return cv2.warpAffine(np.ascontiguousarray(a), to_reduced, (right - left, bottom - top),
                              flags=interpolation | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    covered = warp(maps.mask.astype(np.float32))
    mask = covered >= 0.5
    # 1 / coverage on the mask, 0 off it: the interpolated sums of the covered pixels divided by their weight (the
    # rendered depth and albedo are 0 off the mask already, so their plain interpolation is that sum).
    weight = np.divide(mask, covered, out=np.zeros_like(covered), where=mask)
    depth = warp(maps.depth)
    depth *= weight * np.float32(1.0 / f)  # pixel units of the full grid
    albedo = warp(maps.albedo)
    albedo *= weight[..., None]
    np.minimum(albedo, np.float32(1.0), out=albedo)  # rounding only: a weighted mean of values in [0, 1]
    normals = warp(maps.normals)  # the background's zero normals weigh nothing in a direction: made unit again
    length = np.sqrt(np.einsum("ijk,ijk->ij", normals, normals))
    normals *= np.divide(mask, length, out=np.zeros_like(length), where=mask & (length > 1e-6))[..., None]
    face = warp(maps.face.astype(np.float32), cv2.INTER_NEAREST).astype(np.int32)
    face[~mask] = -1
    inside = (slice(top, bottom), slice(left, right))
    for whole, part in ((out.depth, depth), (out.normals, normals), (out.albedo, albedo), (out.mask, mask),
                        (out.face, face)):
        whole[inside] = part
    return out


def light_frame(light) -> np.ndarray:
    """A rotation whose third row is the unit ``light``: it turns the light direction into +z."""
    l = geometry.unit(light)
    helper = np.array([0.0, 1.0, 0.0]) if abs(l[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    a = np.cross(helper, l)
    a /= np.linalg.norm(a)
    return np.stack([a, np.cross(l, a), l])


def _occluder(maps: Maps) -> tuple[np.ndarray, np.ndarray]:
    """The occluding surface in pixel-space camera coordinates (col, -row, depth): the mesh when
    the maps carry it, else a triangulated grid over the depth map's covered pixels."""
    if maps.mesh is not None:
        cols, rows, z = maps.project(maps.mesh.vertices)
        return np.stack([cols, -rows, z], axis=1), maps.mesh.triangles
    h, w = maps.shape
    pts = maps.points().reshape(-1, 3)
    m = maps.mask
    quad = m[:-1, :-1] & m[1:, :-1] & m[:-1, 1:] & m[1:, 1:]
    rr, cc = np.nonzero(quad)
    i00 = rr * w + cc
    i10, i01, i11 = i00 + w, i00 + 1, i00 + w + 1
    # Counter-clockwise in (x, y) = (col, -row): (r,c) -> (r+1,c) -> (r+1,c+1) goes down, then right.
    tris = np.concatenate([np.stack([i00, i10, i11], 1), np.stack([i00, i11, i01], 1)])
    return pts, tris


def shadow_visibility(maps: Maps, light, *, bias: float = 1.0) -> np.ndarray:
    """(H, W) bool: pixels the light reaches, by a shadow map (False outside the mask).

    The occluder is rasterised as seen from the light at one light-map pixel per image pixel; a
    point is lit unless the light map holds a surface more than ``bias`` pixels nearer the light.
    Points are pushed ``bias`` pixels along their normal first (normal-offset shadow mapping), which
    keeps surfaces from shadowing themselves through the light map's discretisation.
    """
    l = geometry.unit(light)
    rl = light_frame(l)
    m = maps.mask
    p = maps.points()[m] + bias * maps.normals[m].astype(np.float64)
    pl = p @ rl.T  # light frame: x right, y up, z towards the light
    # The light map need only cover where the visible points fall in it: occluders elsewhere
    # (a bust's shoulders out of frame) cannot shadow them.
    lo = pl[:, :2].min(axis=0) - 2
    hi = pl[:, :2].max(axis=0) + 2
    sw, sh = (int(np.ceil(v)) + 1 for v in (hi - lo))
    if sw * sh > 64_000_000:
        raise ConfigError("the shadow map would be too large; render at a smaller size")
    pts, tris = _occluder(maps)
    q = pts @ rl.T
    frag = _scan(q[:, 0] - lo[0], hi[1] - q[:, 1], q[:, 2], tris, (sh, sw), cull=False)
    c = np.clip(np.rint(pl[:, 0] - lo[0]).astype(np.int64), 0, sw - 1)
    r = np.clip(np.rint(hi[1] - pl[:, 1]).astype(np.int64), 0, sh - 1)
    # Nearest light-map texel; the max over the 2x2 block around it would darken contact edges more.
    blocker = frag.zbuf[r, c]
    vis = np.zeros(maps.shape, bool)
    vis[m] = ~(blocker > pl[:, 2] + bias)
    return vis


def _shading(maps: Maps, light, ambient: float, cast_shadows: bool) -> np.ndarray:
    if not 0.0 <= ambient <= 1.0:
        raise ConfigError(f"ambient must be in [0, 1], got {ambient}")
    shade = geometry.lambert(maps.normals, light)
    if cast_shadows:
        shade = shade * shadow_visibility(maps, light)
    out = ambient + (1.0 - ambient) * shade
    return np.where(maps.mask, out, 0.0).astype(np.float32)


def lambert_image(maps: Maps, light, *, ambient: float = 0.0, cast_shadows: bool = False) -> np.ndarray:
    """Grey Lambertian picture (H, W) float32 in [0, 1] of rendered maps under a distant ``light``.

    ``luma(albedo) * (ambient + (1 - ambient) * max(0, n . l) * visible)``, where ``visible`` is the
    cast-shadow test of :func:`shadow_visibility` when ``cast_shadows`` (else 1). Background is 0.
    """
    grey = maps.albedo @ LUMA
    return np.clip(grey * _shading(maps, light, ambient, cast_shadows), 0.0, 1.0).astype(np.float32)


def lambert_rgb(maps: Maps, light, *, ambient: float = 0.0, cast_shadows: bool = False) -> np.ndarray:
    """Colour Lambertian picture (H, W, 3) float32 in [0, 1]; as :func:`lambert_image` with RGB albedo."""
    shade = _shading(maps, light, ambient, cast_shadows)
    return np.clip(maps.albedo * shade[..., None], 0.0, 1.0).astype(np.float32)
