"""The two bundled 3D heads, brought into the head frame of :mod:`.mesh` (x to the image's right, y up,
z out of the face), so that the rasteriser never needs to know where a mesh came from.

* :func:`lee_perry_smith` -- the "Infinite" head scan by Lee Perry-Smith (CC BY 3.0, based on a work
  at triplegangers.com), with its colour map and tangent-space normal map.
* :func:`ict_face` -- the ICT Face Model (MIT, USC ICT): 100 identity modes and 57 ARKit-style
  expression blend shapes over one topology, in centimetres, with a constant albedo.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from ..core.errors import ConfigError
from .mesh import Mesh
from .obj import load_obj

ASSETS = Path(__file__).resolve().parent.parent / "assets" / "heads"
LPS_DIR = ASSETS / "lee-perry-smith"
ICT_NPZ = ASSETS / "ict-facekit" / "ict_face_model.npz"


def _signed_volume(vertices: np.ndarray, triangles: np.ndarray) -> float:
    c = vertices.mean(axis=0)
    p = vertices[triangles] - c
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def _outward(vertices: np.ndarray, triangles: np.ndarray, tri_uv: np.ndarray | None):
    """Triangles (and their uv corners) wound counter-clockwise seen from outside: a positive
    volume about the centroid, so that backface culling keeps the side facing the viewer."""
    if _signed_volume(vertices, triangles) >= 0:
        return triangles, tri_uv
    return triangles[:, ::-1].copy(), (None if tri_uv is None else tri_uv[:, ::-1].copy())


# (chin, crown) vertices, found on frontal renders: the chin is the midline point where the depth
# falls away to the neck, the crown the highest vertex.
_LPS_FRAME = (5346, 4639)
_ICT_FRAME = (965, 10527)


@functools.lru_cache(maxsize=1)
def lee_perry_smith() -> Mesh:
    """The Lee Perry-Smith head scan with its colour and tangent-space normal maps (cached).

    Vertices are in the file's units (about 0.55 units from chin to crown) re-centred on the
    bounding-box centre; the file's own axes already are x to the head's left, y up, z out of
    the face, which was checked by rendering (the nose is the nearest point, the forehead on top,
    and the colour map's eyes and lips land on the geometry's).
    """
    from ..core.imageio import read_image

    m = load_obj(LPS_DIR / "LeePerrySmith.obj", name="lee-perry-smith")
    v = m.vertices - 0.5 * (m.vertices.min(axis=0) + m.vertices.max(axis=0))
    tris, tri_uv = _outward(v, m.triangles, m.tri_uv)
    albedo = read_image(LPS_DIR / "Map-COL.jpg", colour=True)
    nmap = read_image(LPS_DIR / "Infinite-Level_02_Tangent_SmoothUV.jpg", colour=True) * 2.0 - 1.0
    mesh = Mesh(v, tris, m.uv, tri_uv, albedo, nmap, name="lee-perry-smith", frame=_LPS_FRAME)
    for a in (mesh.vertices, mesh.triangles, mesh.uv, mesh.tri_uv, mesh.albedo, mesh.normal_map):
        a.flags.writeable = False  # one cached head is shared by every caller
    return mesh


@functools.lru_cache(maxsize=1)
def ict_model() -> dict:
    """The ICT Face Model's arrays (cached, shared: do not modify): ``neutral``, ``identity_modes``,
    ``expression_modes``, the triangulated ``tris``/``tris_uv``, expression ``names``, ..."""
    with np.load(ICT_NPZ) as d:
        data = {k: d[k] for k in d.files}
    faces = data["faces"].astype(np.int64)
    fuv = data["faces_uv"].astype(np.int64)
    # A quad (a, b, c, d) is the triangles (a, b, c) and (a, c, d); a triangle stored as (a, b, c, c)
    # makes the second one degenerate, which is dropped.
    tris = np.concatenate([faces[:, [0, 1, 2]], faces[:, [0, 2, 3]]])
    tuv = np.concatenate([fuv[:, [0, 1, 2]], fuv[:, [0, 2, 3]]])
    keep = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 2] != tris[:, 0])
    data["tris"], data["tris_uv"] = tris[keep], tuv[keep]
    data["names"] = [str(s) for s in data["expression_names"]]
    return data


@functools.lru_cache(maxsize=2)
def _modes_f64(name: str) -> np.ndarray:
    """The model's ``identity_modes`` or ``expression_modes`` in float64, made once: they are stored in float16,
    and converting all of them for every fitted head cost more than the sum it feeds (55 MB of fresh pages)."""
    modes = ict_model()[name].astype(np.float64)
    modes.flags.writeable = False
    return modes


def ict_expression_names() -> list[str]:
    """The 57 ARKit-style expression names of the ICT model, in blend-shape order."""
    return list(ict_model()["names"])


def ict_face(identity=None, expression=None, *, eyeballs: bool = True) -> Mesh:
    """A face of the ICT Face Model: ``neutral + sum w_i identity_i + sum e_j expression_j``.

    Parameters
    ----------
    identity : sequence of up to 100 floats, optional
        Identity weights (the model's modes are scaled so that ``w ~ N(0, 1)`` gives plausible faces).
    expression : dict name -> weight, or a sequence of up to 57 floats, optional
        Expression blend-shape weights in [0, 1] (names from :func:`ict_expression_names`).
    eyeballs : bool
        Keep the eyeball meshes (the default). Without them the eye openings are holes one sees
        through to the background, which no face photograph shows.

    The mesh is in centimetres, y up, z out of the face, re-centred on the neutral's bounding-box
    centre, with the constant albedo ``DEFAULT_ALBEDO``.
    """
    d = ict_model()
    v = d["neutral"].astype(np.float64)
    if identity is not None:
        w = np.asarray(identity, dtype=np.float64).ravel()
        if len(w) > len(d["identity_modes"]) or not np.all(np.isfinite(w)):
            raise ConfigError(f"identity takes at most {len(d['identity_modes'])} finite weights, got {len(w)}")
        if len(w):
            v = v + np.tensordot(w, _modes_f64("identity_modes")[: len(w)], axes=1)
    if expression is not None:
        names = d["names"]
        if isinstance(expression, dict):
            e = np.zeros(len(names))
            for k, val in expression.items():
                if k not in names:
                    raise ConfigError(f"unknown ICT expression {k!r}; known: {', '.join(names)}")
                e[names.index(k)] = float(val)
        else:
            e = np.asarray(expression, dtype=np.float64).ravel()
            if len(e) > len(names):
                raise ConfigError(f"expression takes at most {len(names)} weights, got {len(e)}")
        if not np.all(np.isfinite(e)):
            raise ConfigError("expression weights must be finite")
        nz = np.flatnonzero(e)
        if len(nz):
            v = v + np.tensordot(e[nz], _modes_f64("expression_modes")[nz], axes=1)
    tris, tuv = d["tris"], d["tris_uv"]
    if not eyeballs:
        first = int(d["eyeball_first_vertex"])
        keep = np.all(tris < first, axis=1)
        tris, tuv = tris[keep], tuv[keep]
        v = v[:first]
    neutral = d["neutral"][: len(v)].astype(np.float64)
    v = v - 0.5 * (neutral.min(axis=0) + neutral.max(axis=0))
    tris, tuv = _outward(v, tris, tuv)
    return Mesh(v, tris, d["uv"].astype(np.float64), tuv, name="ict-face", frame=_ICT_FRAME)
