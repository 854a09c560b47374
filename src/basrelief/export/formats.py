"""Writing what a slicer, a mint or a CNC router takes: meshes, and height maps in millimetres.

The one module of :mod:`basrelief.export` that touches files; every write is atomic
(:func:`basrelief.core.imageio.atomic_path`). Meshes: binary STL (written here with numpy: trimesh's is
~5x slower on a 2M-triangle relief), OBJ, binary PLY, GLB and 3MF through trimesh. 3MF needs the
``lxml`` package. STL, OBJ, PLY and 3MF are in millimetres, as slicers expect; GLB is in metres, glTF's
unit, and keeps the export frame, which is glTF's own: +Y up the picture, the relief facing +Z.
Height maps: a 16-bit grey PNG or a float32 TIFF of the top surface above the base in
mm (0 outside the outline), with a sidecar ``<name>.json`` giving the scale.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from ..config import WIDTH_TO_DEPTH, ExportConfig
from ..core.errors import ConfigError, OutputError
from ..core.files import atomic_path, write_json
from ..core.imageio import write_height_png16, write_height_tiff
from ..core import extras
from .decimate import deviation, reference_top
from .mesh import ReliefSolid, as_trimesh, relief_solid, simplified, solid_checks

MESH_FORMATS = {".stl": "stl", ".obj": "obj", ".ply": "ply", ".glb": "glb", ".3mf": "3mf"}
HEIGHTMAP_FORMATS = (".png", ".tif", ".tiff")
_STL_DTYPE = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])


def output_kind(path: str | os.PathLike) -> str:
    """``"mesh"`` or ``"heightmap"`` from the file's extension; refuses anything else, and 3MF without lxml."""
    ext = Path(path).suffix.lower()
    if ext == ".3mf" and extras.missing("formats"):
        raise OutputError(extras.message("formats", f"{path}: writing 3MF") + "; or write .stl, which every slicer reads")
    if ext in MESH_FORMATS:
        return "mesh"
    if ext in HEIGHTMAP_FORMATS:
        return "heightmap"
    known = ", ".join(list(MESH_FORMATS) + list(HEIGHTMAP_FORMATS))
    raise ConfigError(f"{path}: cannot tell the format from {ext or 'no extension'!r}; use one of {known}")


def write_stl(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """Binary STL: an 80-byte header, the triangle count, then per triangle its unit normal and corners.

    The whole file is one numpy buffer (header and count in the first record's place), written once.
    """
    tri = np.asarray(vertices, np.float64)[np.asarray(faces)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    buf = np.empty(84 + len(tri) * _STL_DTYPE.itemsize, np.uint8)
    buf[:80] = np.frombuffer(b"basrelief binary STL, millimetres".ljust(80, b" "), np.uint8)
    buf[80:84] = np.frombuffer(np.uint32(len(tri)).astype("<u4").tobytes(), np.uint8)
    rec = buf[84:].view(_STL_DTYPE)
    rec["normal"] = n
    rec["vertices"] = tri
    rec["attr"] = 0
    with atomic_path(path) as tmp:
        buf.tofile(tmp)
    return Path(path)


def read_binary_stl(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A binary STL as an indexed mesh: (n, 3) float32 vertices, (m, 3) int64 faces.

    STL repeats each vertex in every triangle that uses it; corners with the same bits are one vertex
    (the writer wrote them from one vertex array), found by one sort of their bit patterns, about 7x
    faster than trimesh's merge at a million triangles (the web app converts downloads from it).
    """
    records = np.fromfile(path, dtype=_STL_DTYPE, offset=84)
    corners = np.ascontiguousarray(records["vertices"].reshape(-1, 3))
    bits = corners.view(np.uint32)
    xy = (bits[:, 0].astype(np.uint64) << np.uint64(32)) | bits[:, 1].astype(np.uint64)
    order = np.lexsort((bits[:, 2], xy))
    xs, zs = xy[order], bits[order, 2]
    first = np.ones(len(order), bool)
    first[1:] = (xs[1:] != xs[:-1]) | (zs[1:] != zs[:-1])
    index = np.empty(len(order), np.int64)
    index[order] = np.cumsum(first) - 1
    return corners[order[first]], index.reshape(-1, 3)


def write_mesh(mesh, path: str | os.PathLike) -> Path:
    """Write ``mesh`` (in mm: a ``trimesh.Trimesh``, or ``(vertices, faces)``) in the format its extension names."""
    output_kind(path)
    ext = Path(path).suffix.lower()
    if ext not in MESH_FORMATS:
        raise ConfigError(f"{path}: not a mesh format ({', '.join(MESH_FORMATS)})")
    vertices, faces = mesh if isinstance(mesh, tuple) else (mesh.vertices, mesh.faces)
    if ext == ".stl":
        return write_stl(path, vertices, faces)
    if ext == ".glb":  # glTF's unit is the metre: a 60 mm plaque must not arrive 60 m wide in a viewer or in AR
        mesh = as_trimesh(np.asarray(vertices, np.float64) * 1e-3, faces)
        mesh.units = "m"
    elif isinstance(mesh, tuple):
        mesh = as_trimesh(vertices, faces)
    try:
        with atomic_path(path) as tmp:
            mesh.export(tmp, file_type=MESH_FORMATS[ext])
    except ImportError as exc:
        raise OutputError(f"{path}: trimesh cannot write {ext} here ({exc})") from None
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return Path(path)


def heightmap_mm(solid: ReliefSolid) -> np.ndarray:
    """The top surface above the base (mm) on the solid's lattice, 0 outside its outline."""
    z = reference_top(solid) - solid.base_mm
    return np.where(np.isfinite(z), np.clip(z, 0.0, None), 0.0)


def ordered_top(solid: ReliefSolid) -> tuple[np.ndarray, np.ndarray]:
    """The solid's top as a height field in its lattice's pixel units (what a render shades), and where
    the solid is: the plaque, the coin with its rim and legends, or the die, as ordered."""
    top = reference_top(solid)
    inside = np.isfinite(top)
    z = np.where(inside, top - solid.base_mm, 0.0) / solid.lattice.spacing
    return z.astype(np.float32), inside


def heightmap_scale(solid: ReliefSolid, z: np.ndarray) -> dict:
    """The sidecar: ``min``/``max``/``per_level`` (what :func:`basrelief.core.imageio.read_height` maps
    16-bit levels back through) and the physical scale a CNC package asks for."""
    lo, hi = float(z.min()), float(z.max())
    w, h = solid.lattice.extent_mm
    return {"min": lo, "max": hi, "per_level": (hi - lo) / 65535.0, "units": "mm",
            "mm_per_pixel": solid.lattice.spacing, "mm_per_level": (hi - lo) / 65535.0,
            "width_mm": w, "height_mm": h, "depth_mm": hi - lo, "relief_depth_mm": solid.depth_mm,
            "base_mm": solid.base_mm, "rim_height_mm": solid.rim_height_mm, "shape": solid.shape, "die": solid.die,
            "layout": "row 0 is the top of the picture (+y); value = height above the base, mm"}


def write_heightmap(solid: ReliefSolid, path: str | os.PathLike) -> dict:
    """16-bit PNG or float32 TIFF of :func:`heightmap_mm`, with its ``.json`` sidecar; returns the scale."""
    z = heightmap_mm(solid)
    scale = heightmap_scale(solid, z)
    if Path(path).suffix.lower() == ".png":
        write_height_png16(path, z, sidecar=False)
    else:
        write_height_tiff(path, z)
    write_json(Path(path).with_suffix(".json"), scale)
    return scale


def reduce(solid: ReliefSolid, cfg: ExportConfig) -> tuple[tuple[np.ndarray, np.ndarray], dict]:
    """The mesh ``cfg`` asks for from the full ``solid``: ``((vertices, faces), stats)``.

    ``max_error_mm`` > 0 alone: the top simplified within that bound (:func:`~basrelief.export.mesh.simplified`,
    an RTIN: a fraction of a second), its deviation then measured on the full grid. ``triangles`` is a
    limit: that bound's mesh if it has no more triangles, else quadric decimation to the budget
    (:func:`~basrelief.export.decimate.decimate`, seconds) if it keeps a closed solid within it, else
    :func:`within_budget`. ``max_error_mm`` 0 (or None) without ``triangles``: every lattice triangle.
    """
    full = (solid.vertices, solid.faces)
    if not cfg.max_error_mm and cfg.triangles is None:
        return full, {}
    reference = reference_top(solid)
    if cfg.max_error_mm:
        v, f = simplified(solid, cfg.max_error_mm)
        if cfg.triangles is None or len(f) <= cfg.triangles:
            dev = deviation(reference, v, f, solid.lattice, solid.base_mm / 2)
            stats = {"deviation": dev, "original_triangles": int(len(solid.faces)), "method": "rtin"}
            if dev["max_mm"] > cfg.max_error_mm + 1e-9 or dev["uncovered"]:  # the bound is proven: this would be a bug
                raise RuntimeError(f"the simplified top deviates {dev['max_mm']:.4g} mm ({dev['uncovered']} points "
                                   f"uncovered), over the {cfg.max_error_mm} mm bound")
            return (v, f), stats
    from .decimate import decimate

    mesh, dec = decimate(solid, triangles=cfg.triangles, max_error_mm=cfg.max_error_mm or None, reference=reference)
    if len(mesh.faces) > cfg.triangles:  # quadric collapses could not stay closed that small: a coarser RTIN can
        (v, f), stats = within_budget(solid, cfg.triangles, reference)
    else:
        (v, f) = (np.asarray(mesh.vertices), np.asarray(mesh.faces))
        stats = {"deviation": dec["deviation"], "original_triangles": dec["original_triangles"],
                 "trials": dec["trials"], "method": "quadric"}
    if cfg.max_error_mm and stats["deviation"]["max_mm"] > cfg.max_error_mm:
        stats["warning"] = (f"{len(f):,} triangles (at most {cfg.triangles:,} asked) keep the top within "
                            f"{stats['deviation']['max_mm']:.4f} mm, not the {cfg.max_error_mm} mm asked")
    return (v, f), stats


COARSER = 1.4  # each try of within_budget spaces the grid this much wider
TRIES = 16


def within_budget(solid: ReliefSolid, triangles: int, reference: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], dict]:
    """A closed solid of at most ``triangles``: the RTIN top at the finest grid whose walls and outline
    leave room for it, with the smallest bound that fits (bisection), its deviation measured on the full
    grid. Every candidate is watertight by construction (:func:`~basrelief.export.mesh.simplified`)."""
    from dataclasses import replace

    heights, mask, cfg, keywords = solid.source
    current, spacing = solid, solid.lattice.spacing
    for _ in range(TRIES):
        top = solid.grid_top[np.isfinite(solid.grid_top)]
        coarsest = simplified(current, float(np.ptp(top)) + 1.0)
        if len(coarsest[1]) <= triangles:
            lo, hi, best = 0.0, float(np.ptp(top)) + 1.0, coarsest
            for _ in range(12):
                mid = (lo + hi) / 2
                v, f = simplified(current, mid)
                if len(f) <= triangles:
                    hi, best = mid, (v, f)
                else:
                    lo = mid
            v, f = best
            dev = deviation(reference, v, f, solid.lattice, solid.base_mm / 2)
            return best, {"deviation": dev, "original_triangles": int(len(solid.faces)), "method": "rtin",
                          "grid_mm": current.lattice.spacing, "bound_mm": hi}
        spacing *= COARSER
        current = relief_solid(heights, mask, replace(cfg, max_error_mm=None, triangles=None), grid_mm=spacing,
                               **keywords)
    raise ConfigError(f"{triangles:,} triangles cannot hold a closed {cfg.shape}: ask for more (--triangles)")


def export_relief(heights: np.ndarray, mask: np.ndarray | None, path: str | os.PathLike,
                  cfg: ExportConfig = ExportConfig(), *, width_to_depth: float = WIDTH_TO_DEPTH) -> dict:
    """Build the solid of ``cfg`` (:func:`~basrelief.export.mesh.relief_solid`, its depth ``width_to_depth``
    unless ``cfg.depth_mm`` says) and write it (:func:`export_solid`); returns the stats."""
    output_kind(path)
    t = time.perf_counter()
    solid = relief_solid(heights, mask, cfg, width_to_depth=width_to_depth)
    return export_solid(solid, path, cfg, build_s=time.perf_counter() - t)


def export_solid(solid: ReliefSolid, path: str | os.PathLike, cfg: ExportConfig, build_s: float = 0.0) -> dict:
    """Simplify or decimate ``solid`` as ``cfg`` asks (:func:`reduce`), and write it to ``path`` (format
    from the extension).

    Returns the stats: path, format, triangles, vertices, size_mm (bounding box), volume_mm3,
    watertight, mm_per_pixel, depth_mm, a coin's clearance under its rim, and for a reduced mesh its
    measured deviation (max and RMS mm on the height field's grid). A height map is written from the
    full-resolution surface.
    """
    kind = output_kind(path)
    times: dict[str, float] = {"build_s": build_s}
    stats: dict = {"path": str(path), "format": Path(path).suffix.lower().lstrip("."), "shape": cfg.shape,
                   "die": cfg.die, "mm_per_pixel": solid.lattice.spacing, "depth_mm": solid.depth_mm,
                   "base_mm": solid.base_mm, "top_mm": solid.top_mm, "rim_height_mm": solid.rim_height_mm,
                   "clearance_mm": solid.clearance_mm, "deviation": None, "max_error_mm": cfg.max_error_mm}
    vertices, faces = solid.vertices, solid.faces
    if kind == "heightmap":
        t = time.perf_counter()
        stats["heightmap"] = write_heightmap(solid, path)
        times["write_s"] = time.perf_counter() - t
    else:
        t = time.perf_counter()
        (vertices, faces), reduced = reduce(solid, cfg)
        if reduced:
            times["decimate_s"] = time.perf_counter() - t
            stats.update(reduced)
        t = time.perf_counter()
        write_mesh((vertices, faces), path)
        times["write_s"] = time.perf_counter() - t
    checks = solid_checks(vertices, faces)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    stats.update(triangles=int(len(faces)), vertices=int(len(vertices)),
                 size_mm=[float(v) for v in hi - lo], **checks, seconds=times)
    return stats
