"""Reading Wavefront OBJ meshes (vertices, texture coordinates, polygon faces fanned into triangles)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from .mesh import Mesh

_NUMBER = re.compile(r"^[-+0-9.eE]+$")


def _floats(lines: list[str], width: int, path, what: str) -> np.ndarray:
    """Parse ``width`` numbers per line (extra numbers, e.g. a vertex's w or colour, are ignored)."""
    if not lines:
        return np.zeros((0, width))
    rows = [ln.split()[1:1 + width] for ln in lines]
    lens = np.fromiter((len(r) for r in rows), dtype=np.int64, count=len(rows))
    if np.any(lens < width):
        k = int(np.argmax(lens < width))
        raise InputError(f"{path}: a '{what}' line needs {width} numbers, got {lines[k].strip()!r}")
    try:
        a = np.array(" ".join(" ".join(r) for r in rows).split(), dtype=np.float64)
    except ValueError:
        bad = next(ln for ln in lines if not all(_NUMBER.match(s) for s in ln.split()[1:1 + width]))
        raise InputError(f"{path}: a '{what}' line holds something that is not a number: {bad.strip()!r}") from None
    a = a.reshape(-1, width)
    if not np.all(np.isfinite(a)):
        raise InputError(f"{path}: '{what}' values hold NaN or infinite numbers")
    return a


def _resolve(idx: np.ndarray, count_before: np.ndarray, total: int, path, what: str) -> np.ndarray:
    """OBJ indices (1-based; negative = relative to the elements defined so far) to 0-based."""
    if np.any(idx == 0):
        raise InputError(f"{path}: a face uses {what} index 0 (OBJ indices start at 1)")
    out = np.where(idx > 0, idx - 1, count_before + idx)
    if out.size and (out.min() < 0 or out.max() >= total):
        raise InputError(f"{path}: a face refers to a {what} that does not exist (there are {total})")
    return out


def _parse_faces(face_lines: list[str], path):
    """The corners of every face as (v, vt) index arrays plus corner counts per face."""
    tokens = [ln.split()[1:] for ln in face_lines]
    counts = np.fromiter((len(t) for t in tokens), dtype=np.int64, count=len(tokens))
    if np.any(counts < 3):
        k = int(np.argmax(counts < 3))
        raise InputError(f"{path}: a face needs at least 3 corners, got {face_lines[k].strip()!r}")
    flat = [c for t in tokens for c in t]
    joined = " ".join(flat)
    per = np.fromiter((c.count("/") for c in flat), dtype=np.int64, count=len(flat))
    s = int(per[0])
    empty_vt = joined.count("//")
    if np.any(per != s) or s > 2 or empty_vt not in (0, len(flat)):
        raise InputError(f"{path}: faces mix corner forms (v, v/vt, v//vn, v/vt/vn); use one form per file")
    try:
        nums = joined.replace("//", "/0/").replace("/", " ").split()
        a = np.array(nums, dtype=np.int64).reshape(len(flat), s + 1)
    except ValueError:
        raise InputError(f"{path}: a face corner is not an index like 3, 3/7 or 3/7/2") from None
    v = a[:, 0]
    vt = a[:, 1] if s >= 1 and "//" not in joined else None
    return v, vt, counts


def _fan(counts: np.ndarray) -> np.ndarray:
    """Corner indices (T, 3) fanning each n-gon (corners listed face after face) into n - 2 triangles."""
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ntri = counts - 2
    first = np.repeat(start, ntri)
    k = np.arange(int(ntri.sum())) - np.repeat(np.cumsum(ntri) - ntri, ntri) + 1
    return np.stack([first, first + k, first + k + 1], axis=1)


def load_obj(path: str | os.PathLike, *, name: str | None = None) -> Mesh:
    """Read a Wavefront OBJ (``v``, ``vt``, ``f``) into a :class:`Mesh` in the file's own axes.

    Faces may be triangles, quads or n-gons (fanned into triangles) written as ``v``, ``v/vt``,
    ``v//vn`` or ``v/vt/vn`` corners; negative (relative) indices are honoured. Normals, groups,
    materials and other statements are ignored. Anything malformed is an :class:`InputError`
    naming the file.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        text = path.read_bytes().replace(b"\0", b"").decode("utf-8", errors="strict")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text OBJ file (it holds bytes that are not UTF-8 text)") from None
    lines = text.splitlines()
    kind = np.array([ln.split(None, 1)[0] if ln.strip() else "" for ln in lines] or [""], dtype="<U3")[: len(lines)]
    is_v, is_vt, is_f = kind == "v", kind == "vt", kind == "f"
    v_lines = [lines[i] for i in np.flatnonzero(is_v)]
    vt_lines = [lines[i] for i in np.flatnonzero(is_vt)]
    f_idx = np.flatnonzero(is_f)
    f_lines = [lines[i] for i in f_idx]
    if not v_lines or not f_lines:
        raise InputError(f"{path}: not an OBJ mesh (found {len(v_lines)} vertices and {len(f_lines)} faces)")
    verts = _floats(v_lines, 3, path, "v")
    uvs = _floats(vt_lines, 2, path, "vt") if vt_lines else None
    vi, ti, counts = _parse_faces(f_lines, path)
    # Elements defined before each face line, for relative (negative) indices.
    v_before = np.repeat(np.cumsum(is_v)[f_idx], counts)
    vi = _resolve(vi, v_before, len(verts), path, "vertex")
    corners = _fan(counts)
    tris = vi[corners]
    tri_uv = None
    if ti is not None and uvs is not None:
        t_before = np.repeat(np.cumsum(is_vt)[f_idx], counts)
        tri_uv = _resolve(ti, t_before, len(uvs), path, "texture coordinate")[corners]
    elif ti is not None:
        raise InputError(f"{path}: faces refer to texture coordinates but the file has no 'vt' lines")
    else:
        uvs = None
    return Mesh(verts, tris, uvs, tri_uv, name=name or path.stem)
