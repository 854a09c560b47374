"""Keeping a relief's mesh small: quadric decimation to a triangle budget or to a measured deviation,
and the deviation measurement every reduced mesh gets.

The default mesh is not decimated here: :func:`basrelief.export.mesh.simplified` (an RTIN) keeps the
top within a bound in a fraction of a second, where the bisection below takes ~5 s at 1024^2; quadric
decimation serves a triangle budget the bound's mesh does not fit.

The deviation is measured, not estimated: both the original and the decimated solid's top surfaces
are rasterised onto the original lattice (the height field's grid: exact at every lattice vertex)
and compared point by point along z, which is the direction a die, a cutter or a nozzle sees.
Decimation uses ``fast_simplification`` (Garland & Heckbert 1997 quadrics, after Forstmann's
Fast-Quadric-Mesh-Simplification); for a deviation bound the triangle count is searched by
bisection in log space. A result that is no longer watertight is repaired or, failing that, refused
in favour of a gentler reduction.
"""

from __future__ import annotations

import time
import typing

import numpy as np

from ..core.errors import ConfigError
from .mesh import Lattice, ReliefSolid, as_trimesh, solid_checks

if typing.TYPE_CHECKING:  # trimesh is imported where it is used; the annotations only name it
    import trimesh

RASTER_CHUNK = 4_000_000  # (triangle, lattice point) pairs per vectorised pass: ~0.2 GB peak
_EPS = 1e-9  # barycentric tolerance, so lattice points on shared edges count for both triangles
# fast_simplification's threshold growth per pass (its default 7): a slower growth keeps the decimated top
# closer to the original in the same time, and below 3 it stops short of the triangle target
# (bench/README.md, "Tuning record": AGGRESSION).
AGGRESSION = 3.0
MAX_TRIALS = 9  # deviation search: mesh sizes tried (each a decimation and a rasterisation)


def rasterize_top(vertices: np.ndarray, faces: np.ndarray, lattice: Lattice, floor: float | None = None) -> np.ndarray:
    """The solid's top surface z at every lattice point, (rows, cols) float64, NaN where nothing is above.

    Top triangles are the upward-facing ones with every corner above ``floor`` (default: just above the
    lowest vertex). That leaves out the walls, which reach down to the bottom: a decimated wall leans a
    little and would otherwise "cover" the outline's lattice points at any height between bottom and
    top, while a steep flank of the relief itself still counts. The highest top triangle over each
    point gives its height.

    A vectorised scanline: every (triangle, lattice row) pair gets the exact span of columns the row
    crosses, and only those points are evaluated, on the triangle's plane. Work is proportional to the
    points covered, not to bounding boxes (a decimated field's long slivers have huge ones).
    """
    v = np.asarray(vertices, np.float64)
    tri = v[np.asarray(faces)]
    u = (tri[:, :, 0] - lattice.x0) / lattice.spacing  # lattice columns
    w = (lattice.y0 - tri[:, :, 1]) / lattice.spacing  # lattice rows
    z = tri[:, :, 2]
    # the (u, w) frame is mirrored, so an upward (counter-clockwise from +z) triangle has negative area here
    det = (u[:, 1] - u[:, 0]) * (w[:, 2] - w[:, 0]) - (u[:, 2] - u[:, 0]) * (w[:, 1] - w[:, 0])
    if floor is None:
        floor = v[:, 2].min() + 1e-6 * max(np.ptp(v[:, 2]), 1e-12)
    up = (det < -1e-12) & np.all(z > floor, axis=1)
    u, w, z, det = u[up], w[up], z[up], det[up]
    # the plane z = z0 + a (u - u0) + b (w - w0), relative to a corner so slivers stay accurate
    a = ((z[:, 1] - z[:, 0]) * (w[:, 2] - w[:, 0]) - (z[:, 2] - z[:, 0]) * (w[:, 1] - w[:, 0])) / det
    b = ((u[:, 1] - u[:, 0]) * (z[:, 2] - z[:, 0]) - (u[:, 2] - u[:, 0]) * (z[:, 1] - z[:, 0])) / det
    r0 = np.clip(np.ceil(w.min(1) - _EPS), 0, lattice.rows).astype(np.int64)
    r1 = np.clip(np.floor(w.max(1) + _EPS), -1, lattice.rows - 1).astype(np.int64)
    nrows = np.maximum(r1 - r0 + 1, 0)
    out = np.full(lattice.rows * lattice.cols, -np.inf)
    # (triangle, row) pairs, then each row's span of columns from the edges it crosses
    t = np.repeat(np.arange(len(u)), nrows)
    row = (np.arange(len(t)) - np.repeat(np.cumsum(nrows) - nrows, nrows) + r0[t]).astype(np.float64)
    lo = np.full(len(t), np.inf)
    hi = np.full(len(t), -np.inf)
    for e0, e1 in ((0, 1), (1, 2), (2, 0)):
        ua, wa, ub, wb = u[t, e0], w[t, e0], u[t, e1], w[t, e1]
        crosses = (np.minimum(wa, wb) <= row + _EPS) & (np.maximum(wa, wb) >= row - _EPS)
        flat = np.abs(wb - wa) < 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            ux = np.where(flat, ua, ua + (np.clip(row, np.minimum(wa, wb), np.maximum(wa, wb)) - wa) * (ub - ua) / (wb - wa))
        lo = np.where(crosses, np.minimum(lo, np.minimum(ux, np.where(flat, ub, ux))), lo)
        hi = np.where(crosses, np.maximum(hi, np.maximum(ux, np.where(flat, ub, ux))), hi)
    c0 = np.clip(np.ceil(lo - _EPS), 0, lattice.cols).astype(np.int64)
    c1 = np.clip(np.floor(hi + _EPS), -1, lattice.cols - 1).astype(np.int64)
    ncols = np.maximum(c1 - c0 + 1, 0)
    ends = np.cumsum(ncols)
    start = 0
    while start < len(ncols):  # in chunks of about RASTER_CHUNK points
        base = ends[start - 1] if start else 0
        stop = max(int(np.searchsorted(ends, base + RASTER_CHUNK, side="right")), start + 1)
        sl = slice(start, stop)
        k = np.repeat(np.arange(start, stop), ncols[sl])
        col = np.arange(len(k)) - np.repeat(ends[sl] - ncols[sl] - base, ncols[sl]) + c0[k]
        tk, rk = t[k], row[k]
        zk = z[tk, 0] + a[tk] * (col - u[tk, 0]) + b[tk] * (rk - w[tk, 0])
        np.maximum.at(out, rk.astype(np.int64) * lattice.cols + col, zk)
        start = stop
    out[np.isneginf(out)] = np.nan
    return out.reshape(lattice.rows, lattice.cols)


def reference_top(solid: ReliefSolid) -> np.ndarray:
    """:func:`rasterize_top` of the undecimated solid, cheaply: its lattice vertices are known exactly,
    so only the triangles off the lattice (the band to a curved outline, a rim) are rasterised."""
    rest = rasterize_top(solid.vertices, solid.faces[solid.grid_faces:], solid.lattice, solid.base_mm / 2)
    return np.fmax(solid.grid_top, rest)


def deviation(reference: np.ndarray, vertices: np.ndarray, faces: np.ndarray, lattice: Lattice,
              floor: float | None = None) -> dict:
    """Vertical distance (mm) of a mesh's top from a rasterised reference top on the same lattice.

    ``max_mm`` and ``rms_mm`` over lattice points both cover; ``uncovered`` counts reference points
    the mesh no longer covers (its outline moved inwards), ``uncovered_mm`` how far in at most.
    """
    top = rasterize_top(vertices, faces, lattice, floor)
    ref_in = np.isfinite(reference)
    both = ref_in & np.isfinite(top)
    d = np.abs(top[both] - reference[both])
    lost = ref_in & ~both
    inward = 0.0
    if lost.any():  # distance from each lost point to the nearest still-covered lattice point, in mm
        from scipy import ndimage

        inward = float(ndimage.distance_transform_edt(~both)[lost].max() * lattice.spacing)
    return {"max_mm": float(d.max()) if d.size else 0.0, "rms_mm": float(np.sqrt(np.mean(d * d))) if d.size else 0.0,
            "points": int(both.sum()), "uncovered": int(lost.sum()), "uncovered_mm": inward}


def is_solid(mesh: trimesh.Trimesh) -> bool:
    """Watertight, consistently wound, and enclosing positive volume (outward normals)."""
    c = solid_checks(mesh.vertices, mesh.faces)
    return c["watertight"] and c["volume_mm3"] > 0


def drop_fins(faces: np.ndarray) -> np.ndarray:
    """Faces without the coincident pairs quadric collapses leave on flat ground.

    On a flat field, collapses can fold a sliver onto its neighbour, leaving two copies of one triangle
    wound opposite ways: a zero-volume fin whose three edges are each used four times. Removing both
    copies restores the surface around them.
    """
    key = np.sort(faces, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return faces[counts[inverse.ravel()] == 1]


def _simplify(mesh: trimesh.Trimesh, target: int) -> trimesh.Trimesh | None:
    """Quadric decimation to about ``target`` triangles; repaired if it left fins, None if beyond repair."""
    import fast_simplification

    v, f = fast_simplification.simplify(mesh.vertices, mesh.faces, target_count=int(target), agg=AGGRESSION)
    # Quadric placement can overshoot a corner by a micron or so; the part must stay the size ordered.
    v = np.clip(v, *mesh.bounds)
    out = as_trimesh(v, f)
    if is_solid(out):
        return out
    out = as_trimesh(v, drop_fins(f))
    out.remove_unreferenced_vertices()
    return out if is_solid(out) else None


def _at_most(mesh: trimesh.Trimesh, target: int) -> tuple[trimesh.Trimesh, int]:
    """Decimate towards ``target``, backing off 25 % at a time while the result is not a closed solid."""
    n = len(mesh.faces)
    while target < n:
        out = _simplify(mesh, target)
        if out is not None:
            return out, target
        target = int(target * 1.25) + 1
    return mesh, n


def decimate(solid: ReliefSolid, *, triangles: int | None = None, max_error_mm: float | None = None,
             reference: np.ndarray | None = None) -> tuple[trimesh.Trimesh, dict]:
    """Decimate ``solid.mesh`` to ``triangles``, or to the fewest triangles keeping the top within
    ``max_error_mm`` of the original (both: the error bound, but never above the budget). The search
    tries at most :data:`MAX_TRIALS` sizes and stops within 10 % of the smallest good size.

    Returns the mesh and stats: ``triangles``, ``deviation`` (max/RMS mm, see :func:`deviation`),
    ``trials`` (the sizes tried and their deviations), ``seconds``, and ``warning`` when the budget
    could not meet the bound. ``reference`` is the original's rasterised top, if already at hand.
    """
    if triangles is None and max_error_mm is None:
        raise ConfigError("decimation needs a triangle budget or a maximum deviation")
    if triangles is not None and int(triangles) < 100:
        raise ConfigError(f"triangles must be at least 100, got {triangles}")
    if max_error_mm is not None and not max_error_mm > 0:
        raise ConfigError(f"max_error_mm must be positive, got {max_error_mm}")
    t0 = time.perf_counter()
    mesh, lat = solid.mesh, solid.lattice
    n = len(mesh.faces)
    if reference is None:
        reference = reference_top(solid)
    cap = min(n, int(triangles)) if triangles is not None else n
    trials: list[dict] = []

    def trial(source: trimesh.Trimesh, target: int):
        out, used = _at_most(source, target)
        dev = deviation(reference, out.vertices, out.faces, lat, solid.base_mm / 2)
        trials.append({"target": used, "triangles": len(out.faces), "max_mm": dev["max_mm"]})
        return out, dev

    stats: dict = {}
    if max_error_mm is None or cap < n:
        best, dev = trial(mesh, cap)
    else:
        best, dev = mesh, {"max_mm": 0.0, "rms_mm": 0.0, "points": int(np.isfinite(reference).sum()),
                           "uncovered": 0, "uncovered_mm": 0.0}
    if max_error_mm is not None and dev["max_mm"] > max_error_mm:
        # fewer triangles only deviate more: the budget wins, and says so
        stats["warning"] = (f"{triangles} triangles keep the top within {dev['max_mm']:.4f} mm, "
                            f"not the {max_error_mm} mm asked")
    elif max_error_mm is not None:
        # Bisection in log space between a tiny mesh and the smallest good one so far. Each trial starts
        # from that good mesh rather than the original, so after the first success trials are cheap; the
        # deviation is always measured against the original grid, so the bound still holds.
        lo, hi = max(100, n // 1000), len(best.faces)
        while len(trials) < MAX_TRIALS and hi / lo > 1.1:
            mid = int(np.sqrt(lo * hi))
            out, d = trial(best, mid)
            if d["max_mm"] <= max_error_mm:
                best, dev, hi = out, d, mid
            else:
                lo = mid
    stats.update(triangles=len(best.faces), vertices=len(best.vertices), original_triangles=n,
                 deviation=dev, trials=trials, seconds=time.perf_counter() - t0)
    best.units = "mm"
    return best, stats
