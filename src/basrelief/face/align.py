"""Alignment of a face to the canonical frame: a similarity (the paper's coarse alignment by the eye
centres and the nose tip, section 3.2) and a dense piecewise-affine warp through all 468 landmarks.

The canonical frame is ``size = (width, height)`` pixels (the paper's 701x841 by default), the face
upright, centred horizontally, its forehead-to-chin span a fixed fraction of the height, by the region
(:data:`~basrelief.variants.REGIONS`). Its landmark layout is MediaPipe's canonical face model seen
from the front, so every stage that needs "where the nose is" in the canonical frame asks
:func:`canonical_landmarks` and nothing else.

Affines are 2x3 arrays mapping ``(x, y) = (col, row)`` pixel centres of one image to another.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from ..config import FRAME_SIZE
from ..core.errors import ConfigError
from ..variants import DEFAULT_REGION, REGIONS
from .landmarks import CHIN, FOREHEAD, NOSE_TIP, canonical_mesh, eye_centres


# Every stage keeps a few float images of the frame; past this an ordinary machine runs out of memory
# long before a result (the paper's frame is 0.6 megapixels).
MAX_FRAME_PIXELS = 16_000_000
# The dense warp's displacement fades into the similarity over this fraction of the frame height outside the
# mesh (:func:`dense_maps`): hair, neck and background follow the face without a seam.
BLEND_BAND = 0.12


def _size(size) -> tuple[int, int]:
    w, h = size if size is not None else FRAME_SIZE
    if int(w) < 1 or int(h) < 1:
        raise ConfigError(f"a frame size is (width, height) >= 1, got {size!r}")
    if int(w) * int(h) > MAX_FRAME_PIXELS:
        raise ConfigError(f"the working frame {int(w)}x{int(h)} is over {MAX_FRAME_PIXELS / 1e6:.0f} megapixels; "
                          "the paper's is 701x841")
    return int(w), int(h)


def _region(name: str):
    try:
        return REGIONS[name]
    except (KeyError, TypeError):
        raise ConfigError(f"region must be one of {', '.join(REGIONS)}, got {name!r}") from None


def canonical_landmarks(size: tuple[int, int] | None = None, *, region: str = DEFAULT_REGION) -> np.ndarray:
    """The 468 landmark positions (468, 3) float32 of the canonical face in a frame of ``size = (W, H)``
    (default: the paper's working frame).

    The canonical model's x, y projected (y flipped to rows), scaled so that forehead (10) to chin (152)
    spans ``face_height * H`` pixels, centred at column ``W/2`` and row ``face_centre_y * H``, both by
    ``region`` (a name of :data:`~basrelief.variants.REGIONS`: the face, or room for hair and shoulders);
    z in the same pixel scale, larger = nearer the viewer."""
    w, h = _size(size)
    placed = _region(region)
    v, _ = canonical_mesh()
    k = placed.face_height * h / (v[FOREHEAD, 1] - v[CHIN, 1])
    mid_y = (v[FOREHEAD, 1] + v[CHIN, 1]) / 2
    col = w / 2 - 0.5 + k * v[:, 0]
    row = placed.face_centre_y * h - 0.5 - k * (v[:, 1] - mid_y)
    return np.column_stack([col, row, k * v[:, 2]]).astype(np.float32)


def _anchor_points(points: np.ndarray) -> np.ndarray:
    """The paper's alignment points: right eye centre, left eye centre, nose tip, (3, 2)."""
    p = np.asarray(points, np.float64)
    re, le = eye_centres(p)
    return np.stack([re, le, p[NOSE_TIP, :2]])


def fit_similarity(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Least-squares similarity (rotation, uniform scale, shift; no reflection) taking ``src`` (N, 2)
    to ``dst`` (N, 2), as a 2x3 affine. Solved in closed form with complex numbers: dst = a src + b."""
    s = np.asarray(src, np.float64)[:, :2] @ np.array([1, 1j])
    d = np.asarray(dst, np.float64)[:, :2] @ np.array([1, 1j])
    sc, dc = s - s.mean(), d - d.mean()
    den = float(np.sum(np.abs(sc) ** 2))
    if den < 1e-12:
        raise ValueError("the alignment points coincide; cannot fit a similarity")
    a = np.sum(dc * np.conj(sc)) / den
    b = d.mean() - a * s.mean()
    return np.array([[a.real, -a.imag, b.real], [a.imag, a.real, b.imag]])


def similarity_from_landmarks(points: np.ndarray, size: tuple[int, int] | None = None, *,
                              region: str = DEFAULT_REGION) -> np.ndarray:
    """2x3 affine from photo pixels to the canonical frame: the least-squares similarity taking the eye
    centres and the nose tip of ``points`` (468, 2 or 3) to their canonical positions (paper section 3.2)
    in the frame of ``size`` placed by ``region`` (see :func:`canonical_landmarks`)."""
    return fit_similarity(_anchor_points(points), _anchor_points(canonical_landmarks(size, region=region)))


def invert_affine(affine: np.ndarray) -> np.ndarray:
    """The inverse of a 2x3 affine."""
    return cv2.invertAffineTransform(np.asarray(affine, np.float64))


def affine_scale(affine: np.ndarray) -> float:
    """Linear scale factor of a 2x3 affine (square root of its area ratio)."""
    return float(np.sqrt(abs(np.linalg.det(np.asarray(affine, np.float64)[:, :2]))))


def transform_points(points: np.ndarray, affine: np.ndarray) -> np.ndarray:
    """Apply a 2x3 affine to points (N, 2) or (N, 3); a z column is scaled by the affine's scale."""
    p = np.asarray(points, np.float64)
    a = np.asarray(affine, np.float64)
    xy = p[:, :2] @ a[:, :2].T + a[:, 2]
    if p.shape[1] == 2:
        return xy
    return np.column_stack([xy, p[:, 2:] * affine_scale(a)])


def _shrink(img: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Shrink the source first when a warp would skip pixels (scale < 0.5), so that it averages
    instead of aliasing. Returns the source to sample and the 2x3 affine from ``img`` to it."""
    if scale >= 0.5:
        return img, np.array([[1.0, 0, 0], [0, 1.0, 0]])
    k = 1.5 * scale
    if round(img.shape[1] * k) >= 1 and round(img.shape[0] * k) >= 1:
        small = cv2.resize(img, None, fx=k, fy=k, interpolation=cv2.INTER_AREA)
    else:  # a sliver of a photo (3x2000) would shrink to nothing across
        dsize = (max(1, round(img.shape[1] * k)), max(1, round(img.shape[0] * k)))
        small = cv2.resize(img, dsize, interpolation=cv2.INTER_AREA)
    fx, fy = small.shape[1] / img.shape[1], small.shape[0] / img.shape[0]
    # centre convention: q = (p + 0.5) f - 0.5
    return small, np.array([[fx, 0, 0.5 * fx - 0.5], [0, fy, 0.5 * fy - 0.5]])


def compose_affine(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """The 2x3 affine of ``outer`` after ``inner``."""
    o = np.vstack([np.asarray(outer, np.float64), [0, 0, 1]])
    i = np.vstack([np.asarray(inner, np.float64), [0, 0, 1]])
    return (o @ i)[:2]


def _as_float(img: np.ndarray) -> np.ndarray:
    a = np.asarray(img)
    return a if a.dtype in (np.float32, np.uint8) else a.astype(np.float32)


def warp_image(img: np.ndarray, affine: np.ndarray, size: tuple[int, int] | None = None, *,
               border: str = "replicate") -> np.ndarray:
    """Resample ``img`` (H, W) or (H, W, C) into a frame of ``size = (W, H)`` (default: the paper's working
    frame) by the 2x3 ``affine`` (image -> frame), bilinear. Outside the photo: ``"replicate"`` its edge, or
    ``"zero"``."""
    w, h = _size(size)
    src, shrink = _shrink(_as_float(img), affine_scale(affine))
    a = compose_affine(affine, invert_affine(shrink))
    mode = cv2.BORDER_REPLICATE if border == "replicate" else cv2.BORDER_CONSTANT
    return cv2.warpAffine(src, a, (w, h), flags=cv2.INTER_LINEAR, borderMode=mode, borderValue=0)


# ----------------------------------------------------------------------------------- dense warp

def rasterise_triangles(vertices: np.ndarray, triangles: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Which triangle covers each pixel centre: (H, W) int32, -1 outside the mesh, for ``size = (W, H)``.

    The renderer's scan conversion (:func:`basrelief.heads.raster.triangle_index`). Where triangles
    overlap (folds near the silhouette) the later one wins."""
    from ..heads.raster import triangle_index

    w, h = size
    return triangle_index(vertices, triangles, (h, w))


@functools.lru_cache(maxsize=4)
def _layout(dst_bytes: bytes, tri_bytes: bytes, w: int, h: int) -> np.ndarray:
    """Rasterisation of the destination mesh: it depends on the destination only, which is nearly
    always the canonical layout, so it is computed once per frame size (pure, hence cacheable)."""
    dst = np.frombuffer(dst_bytes, np.float64).reshape(-1, 2)
    tri = np.frombuffer(tri_bytes, np.int64).reshape(-1, 3)
    index = rasterise_triangles(dst, tri, (w, h))
    index.setflags(write=False)
    return index


def triangle_affines(src: np.ndarray, dst: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Per triangle, the 2x3 affine taking its ``dst`` corners to its ``src`` corners: (T, 2, 3)."""
    t = np.asarray(triangles, np.int64)
    d = np.concatenate([dst[t], np.ones((len(t), 3, 1))], axis=2)  # (T, 3, 3): rows [x, y, 1]
    det = np.linalg.det(d)
    d[np.abs(det) < 1e-12] = np.eye(3)  # degenerate triangles cover no pixel; any finite map will do
    return np.swapaxes(np.linalg.solve(d, src[t]), 1, 2)  # solve d @ X = s, X (3, 2) -> (2, 3)


@functools.lru_cache(maxsize=4)
def _outside(inside_bytes: bytes, w: int, h: int, band: float):
    """Nearest mesh pixel (flat index) and blend weight of every pixel, from the coverage mask."""
    inside = np.frombuffer(inside_bytes, np.bool_).reshape(h, w)
    # Labels number the zero pixels (the mesh) in raster order.
    dist, labels = cv2.distanceTransformWithLabels((~inside).astype(np.uint8), cv2.DIST_L2, 5,
                                                   labelType=cv2.DIST_LABEL_PIXEL)
    nearest = np.flatnonzero(inside.ravel())[labels.ravel() - 1].reshape(h, w)
    u = np.clip(1.0 - dist / np.float32(band), 0.0, 1.0)
    return nearest, u * u * (3 - 2 * u)


def _smooth(field: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of a smooth field, done at a quarter of the resolution (it has no fine detail)."""
    h, w = field.shape[:2]
    f = max(1, int(sigma // 2))
    small = cv2.resize(field, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), sigma / f)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def _consistent_triangles(src: np.ndarray, dst: np.ndarray, triangles: np.ndarray, ids: bool = False) -> np.ndarray:
    """The triangles that keep the mesh's majority orientation in both point sets: a fold (a triangle
    flipped near the silhouette) would map pixels backwards; its area is filled from its neighbours."""
    tri = np.asarray(triangles, np.int64)

    def signed(p):
        a, b, c = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
        return np.sign((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))

    sd, ss = signed(dst), signed(src)
    major = 1.0 if sd.sum() >= 0 else -1.0
    ok = (sd == major) & (ss == major)
    return np.nonzero(ok)[0] if ids else tri[ok]


def dense_maps(src_points: np.ndarray, dst_points: np.ndarray, triangles: np.ndarray,
               size: tuple[int, int] | None = None, outer_affine: np.ndarray | None = None, *,
               blend_band: float = BLEND_BAND) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``cv2.remap`` maps (H, W) float32 x and y of the dense warp, and the mesh coverage (H, W) bool.

    Inside the mesh a pixel follows its triangle's affine map (piecewise affine through the landmarks).
    Outside, it follows ``outer_affine`` (photo -> frame; by default the least-squares similarity of
    all the points), and the dense displacement fades into it over ``blend_band * H`` pixels: the
    difference between the two maps is carried out from the nearest mesh pixel (continuous, the face
    oval being convex) and weighted by a smoothstep of the distance, so hair, neck and background
    still map without a seam. ``blend_band`` is a fraction of the frame height."""
    w, h = _size(size)
    src = np.asarray(src_points, np.float64)[:, :2]
    dst = np.asarray(dst_points, np.float64)[:, :2]
    if outer_affine is None:
        outer_affine = fit_similarity(src, dst)
    inv = invert_affine(outer_affine).astype(np.float32)
    cols = np.arange(w, dtype=np.float32)[None, :]
    rows = np.arange(h, dtype=np.float32)[:, None]
    map_x = inv[0, 0] * cols + inv[0, 1] * rows + inv[0, 2]
    map_y = inv[1, 0] * cols + inv[1, 1] * rows + inv[1, 2]
    tri = np.ascontiguousarray(triangles, np.int64)
    index = _layout(np.ascontiguousarray(dst).tobytes(), tri.tobytes(), w, h)
    # Per triangle, the dense map minus the outer map (an affine too); row -1: outside, zero.
    delta = np.zeros((len(tri) + 1, 6), np.float32)
    ok = _consistent_triangles(src, dst, tri, ids=True)
    delta[ok] = (triangle_affines(src, dst, tri[ok]) - inv[None].astype(np.float64)).reshape(-1, 6)
    bad = np.ones(len(tri) + 1, bool)
    bad[ok] = False
    inside = ~bad[index]
    if not inside.any():
        return map_x, map_y, inside
    # Work only where the dense map differs from the outer one: the mesh and its blend band.
    band = blend_band * h
    rr, cc = np.nonzero(inside.any(axis=1))[0], np.nonzero(inside.any(axis=0))[0]
    m = int(np.ceil(band)) + 2
    y0, y1 = max(0, rr[0] - m), min(h, rr[-1] + m + 1)
    x0, x1 = max(0, cc[0] - m), min(w, cc[-1] + m + 1)
    roi, sub = (slice(y0, y1), slice(x0, x1)), inside[y0:y1, x0:x1]
    dc = delta[index[roi]]  # (h', w', 6): one gather from a 899-row table
    cs, rs = cols[:, x0:x1], rows[y0:y1]
    d = np.stack([dc[..., 0] * cs + dc[..., 1] * rs + dc[..., 2],
                  dc[..., 3] * cs + dc[..., 4] * rs + dc[..., 5]], axis=-1)
    nearest, wgt = _outside(np.ascontiguousarray(sub).tobytes(), x1 - x0, y1 - y0, band)
    # The nearest-pixel extension is streaky (neighbours pick different boundary pixels): smooth it
    # outside the mesh, keep it exact inside.
    ext = _smooth(d.reshape(-1, 2)[nearest.ravel()].reshape(d.shape), max(1.0, band / 12))
    d = np.where(sub[..., None], d, ext) * wgt[..., None]
    map_x[roi] += d[..., 0]
    map_y[roi] += d[..., 1]
    return map_x, map_y, inside


def landmark_warp(src_points: np.ndarray, dst_points: np.ndarray, size: tuple[int, int]):
    """The dense alignment as a function: it warps an image of the frame ``size = (W, H)`` whose
    landmarks are at ``src_points`` so that they land on ``dst_points``, piecewise affinely inside the
    canonical face mesh and by their similarity outside (see :func:`dense_maps`). The maps are made
    once, so every image of a set (a bootstrap's planes, a template's depth) moves by the same warp.
    Pixels the warp brings from outside the frame are 0."""
    src = np.asarray(src_points, np.float64)[:, :2]
    dst = np.asarray(dst_points, np.float64)[:, :2]
    map_x, map_y, _ = dense_maps(src, dst, canonical_mesh()[1], size, outer_affine=fit_similarity(src, dst))

    def warp(image: np.ndarray) -> np.ndarray:
        return cv2.remap(np.ascontiguousarray(image, np.float32), map_x, map_y, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    return warp


def piecewise_affine_warp(img: np.ndarray, src_points: np.ndarray, dst_points: np.ndarray,
                          triangles: np.ndarray | None = None, size: tuple[int, int] | None = None, *,
                          outer_affine: np.ndarray | None = None, border: str = "replicate",
                          blend_band: float = BLEND_BAND) -> np.ndarray:
    """Warp ``img`` so that ``src_points`` (photo pixels) land on ``dst_points`` (frame pixels), affinely
    inside each triangle (default: the canonical face model's 898), blended into ``outer_affine``
    outside the mesh over ``blend_band`` of the frame height (see :func:`dense_maps`). Returns the frame of
    ``size = (W, H)``.

    For the canonical frame: ``dst_points = canonical_landmarks(size)`` and ``outer_affine =
    similarity_from_landmarks(points, size)``. Note that this normalises the face's proportions to the
    canonical model's; it is a correspondence, not a change the relief should keep."""
    if triangles is None:
        triangles = canonical_mesh()[1]
    size = _size(size)
    src = np.asarray(src_points, np.float64)[:, :2]
    if outer_affine is None:
        outer_affine = fit_similarity(src, np.asarray(dst_points, np.float64)[:, :2])
    a, shrink = _shrink(_as_float(img), affine_scale(outer_affine))
    map_x, map_y, _ = dense_maps(transform_points(src, shrink), dst_points, triangles, size,
                                 compose_affine(outer_affine, invert_affine(shrink)), blend_band=blend_band)
    mode = cv2.BORDER_REPLICATE if border == "replicate" else cv2.BORDER_CONSTANT
    return cv2.remap(a, map_x, map_y, interpolation=cv2.INTER_LINEAR, borderMode=mode, borderValue=0)


def align_face(img: np.ndarray, points: np.ndarray, size: tuple[int, int] | None = None, *,
               dense: bool = False, region: str = DEFAULT_REGION,
               blend_band: float = BLEND_BAND) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The photo in the canonical frame of ``size = (W, H)`` (default: the paper's working frame), the face
    placed by ``region`` (see :func:`canonical_landmarks`): ``(aligned image, 2x3 photo->frame similarity,
    landmarks in the frame)``. With ``dense`` the image is warped through all landmarks (then the returned
    landmarks are the canonical ones, where the warp put them), fading into the similarity over
    ``blend_band`` of the frame height outside the mesh (see :func:`dense_maps`)."""
    size = _size(size)
    affine = similarity_from_landmarks(points, size, region=region)
    if not dense:
        return warp_image(img, affine, size), affine, transform_points(points, affine).astype(np.float32)
    dst = canonical_landmarks(size, region=region)
    out = piecewise_affine_warp(img, points, dst, size=size, outer_affine=affine, blend_band=blend_band)
    return out, affine, dst
