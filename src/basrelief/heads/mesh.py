"""A small triangle-mesh type for rendering heads, with its vertex normals and tangent frames.

The head frame is the camera frame of :mod:`basrelief.core.geometry` for a frontal head: x to the head's
left (the image's right), y up, z out of the face (towards the viewer).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.errors import ConfigError

# Skin-like grey-pink, so a constant-albedo head renders like a plaster cast with a hint of colour.
DEFAULT_ALBEDO = (0.80, 0.74, 0.70)


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh in the head frame (x to the image's right, y up, z out of the face).

    ``uv``/``tri_uv`` are optional texture coordinates (OBJ convention: v = 0 is the image's bottom
    row); ``albedo`` is an optional (H, W, 3) float32 texture in [0, 1]; ``normal_map`` an optional
    tangent-space normal map (H, W, 3) float32 in [-1, 1] (x along +u, y along +v, z out of the
    surface). ``colour`` is the albedo used where there is no texture. ``frame`` optionally names
    the (chin, crown) vertices: renderers frame the part of the head between their heights.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    uv: np.ndarray | None = None
    tri_uv: np.ndarray | None = None
    albedo: np.ndarray | None = None
    normal_map: np.ndarray | None = None
    colour: tuple[float, float, float] = DEFAULT_ALBEDO
    name: str = "mesh"
    frame: tuple[int, int] | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        v = np.ascontiguousarray(self.vertices, dtype=np.float64)
        t = np.ascontiguousarray(self.triangles, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
            raise ConfigError(f"{self.name}: vertices must be a non-empty (N, 3) array, got {v.shape}")
        if t.ndim != 2 or t.shape[1] != 3 or len(t) == 0:
            raise ConfigError(f"{self.name}: triangles must be a non-empty (M, 3) array, got {t.shape}")
        if not np.all(np.isfinite(v)):
            raise ConfigError(f"{self.name}: vertices hold NaN or infinite values")
        if t.min() < 0 or t.max() >= len(v):
            raise ConfigError(f"{self.name}: triangle indices must lie in [0, {len(v)}), got [{t.min()}, {t.max()}]")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "triangles", t)
        if (self.uv is None) != (self.tri_uv is None):
            raise ConfigError(f"{self.name}: uv and tri_uv come together")
        if self.uv is not None:
            uv = np.ascontiguousarray(self.uv, dtype=np.float64)
            tuv = np.ascontiguousarray(self.tri_uv, dtype=np.int64)
            if uv.ndim != 2 or uv.shape[1] != 2 or tuv.shape != t.shape:
                raise ConfigError(f"{self.name}: uv must be (K, 2) and tri_uv (M, 3), got {uv.shape}, {tuv.shape}")
            if tuv.min() < 0 or tuv.max() >= len(uv):
                raise ConfigError(f"{self.name}: tri_uv indices must lie in [0, {len(uv)})")
            object.__setattr__(self, "uv", uv)
            object.__setattr__(self, "tri_uv", tuv)
        for name in ("albedo", "normal_map"):
            img = getattr(self, name)
            if img is not None:
                img = np.ascontiguousarray(img, dtype=np.float32)
                if img.ndim != 3 or img.shape[2] != 3:
                    raise ConfigError(f"{self.name}: {name} must be an (H, W, 3) image, got {img.shape}")
                if self.uv is None:
                    raise ConfigError(f"{self.name}: a {name} texture needs uv coordinates")
                object.__setattr__(self, name, img)
        if self.frame is not None:
            if len(self.frame) != 2 or not all(0 <= int(i) < len(v) for i in self.frame):
                raise ConfigError(f"{self.name}: frame must be two vertex indices (chin, crown), got {self.frame}")
            object.__setattr__(self, "frame", (int(self.frame[0]), int(self.frame[1])))

    @property
    def vertex_normals(self) -> np.ndarray:
        """Area-weighted unit vertex normals (N, 3), computed once."""
        if "vn" not in self._cache:
            self._cache["vn"] = vertex_normals(self.vertices, self.triangles)
        return self._cache["vn"]

    @property
    def tangent_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-vertex unit tangents (N, 3) along +u and handedness signs (N,), computed once."""
        if "tan" not in self._cache:
            if self.uv is None:
                raise ConfigError(f"{self.name}: tangent frames need uv coordinates")
            self._cache["tan"] = tangent_frames(self.vertices, self.triangles, self.uv, self.tri_uv, self.vertex_normals)
        return self._cache["tan"]

    def with_vertices(self, vertices: np.ndarray, name: str | None = None) -> "Mesh":
        """The same topology, uvs and textures over new vertex positions."""
        return Mesh(vertices, self.triangles, self.uv, self.tri_uv, self.albedo, self.normal_map,
                    self.colour, name or self.name, self.frame)


# --------------------------------------------------------------------------------------------- normals

def face_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Un-normalised triangle normals (M, 3): their length is twice the triangle's area."""
    p = vertices[triangles]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def _accumulate(triangles: np.ndarray, per_face: np.ndarray, n_vertices: int) -> np.ndarray:
    """Sum a per-face (M, 3) quantity onto each face's three vertices, with bincount per axis."""
    idx = triangles.ravel()
    rep = np.repeat(per_face, 3, axis=0)
    return np.stack([np.bincount(idx, rep[:, k], minlength=n_vertices) for k in range(3)], axis=1)


def _normalise(a: np.ndarray, fallback=(0.0, 0.0, 1.0)) -> np.ndarray:
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    out = np.where(n > 1e-20, a / np.maximum(n, 1e-300), np.asarray(fallback, dtype=a.dtype))
    return out


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (N, 3) float64 (unused vertices get +z)."""
    return _normalise(_accumulate(triangles, face_normals(vertices, triangles), len(vertices)))


def tangent_frames(vertices: np.ndarray, triangles: np.ndarray, uv: np.ndarray, tri_uv: np.ndarray,
                   normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex tangent frames for tangent-space normal mapping.

    Returns unit tangents ``T`` (N, 3) along +u, orthogonalised against the vertex normal ``N``
    (Gram-Schmidt), and a handedness sign ``s`` (N,) so that the bitangent along +v is
    ``B = s * (N x T)``. Per-triangle tangents come from the uv derivatives (Lengyel's method)
    and are summed area-weighted onto the vertices.
    """
    if normals is None:
        normals = vertex_normals(vertices, triangles)
    p = vertices[triangles]
    t = uv[tri_uv]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    # Scaling by 1/|det| instead of 1/det keeps each face's tangent weighted by its 3D size;
    # the sign of det (mirrored uv charts) is re-applied to the direction.
    sgn = np.where(det < 0, -1.0, 1.0)[:, None]
    tu = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * sgn
    tv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * sgn
    n = len(vertices)
    T = _accumulate(triangles, tu, n)
    Bacc = _accumulate(triangles, tv, n)
    T = T - normals * np.sum(T * normals, axis=1, keepdims=True)
    # Where the uvs give no tangent (degenerate uv), any direction perpendicular to N will do.
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    alt = np.cross(normals, helper)
    bad = np.linalg.norm(T, axis=1) < 1e-12 * (1 + np.linalg.norm(vertices, axis=1).max())
    T = _normalise(np.where(bad[:, None], alt, T))
    s = np.where(np.sum(np.cross(normals, T) * Bacc, axis=1) < 0, -1.0, 1.0)
    return T, s
