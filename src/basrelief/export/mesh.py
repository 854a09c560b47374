"""A height field to a closed, outward-wound solid in millimetres: relief on top, base, walls, flat bottom.

The frame is the camera frame of :mod:`basrelief.core.geometry` turned into a workpiece lying on a table:
x right, y up the picture (``y = -row``), z up out of the relief; the outline is centred on the
origin and the bottom is the plane ``z = 0``.

The top is a regular lattice, two triangles per cell (:func:`simplified` then replaces those with an
RTIN within a bound, :mod:`.rtin`, leaving the rest of the solid as it is). A curved outline (ellipse, coin) keeps only the
cells wholly inside it; every vertex of the staircase those cells leave is moved, along its ray from
the centre, onto the curve itself (a copy: the lattice stays regular), so the walls follow the curve
instead of the lattice. Rings around that outline (a coin's rim) are radially scaled copies, joined by
quad strips; the wall is a strip down to ``z = 0``; the bottom is a fan from the centre.

Why this cannot fold: the staircase of an axis-aligned ellipse's inner cells meets every ray from the
centre once, so its vertices in polar-angle order are its loop. A triangle (S[k+1], S[k], P[k]) with
P[k] on S[k]'s ray has S[k+1], at a larger angle, on its left; a fan from S[k+1] over consecutive curve
points is counter-clockwise because the convex curve is star-shaped about any point inside it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..config import GRID_CELLS, MARGIN_MM, WIDTH_TO_DEPTH, ExportConfig
from ..design import CoinLayout, design_heights, disc, layout_for, portrait_circle
from ..core.errors import ConfigError
from ..core.numerics import smoothstep
from . import shapes

# A cell is kept when its corners are this many lattice steps inside a curved outline, so the band
# zipped between the staircase and the curve never holds needle triangles thinner than that.
CURVE_CLEARANCE = 0.3
# A curved outline needs this many grid steps from its centre to its nearest point to be a curve at
# all (about 20 points round it); coarser, it is refused rather than built as a polygon of a few cells.
MIN_CURVE_STEPS = 3
DISC_SHARE = 0.9  # a plaque's inscription is set in the disc of this share of its shorter side


@dataclass(frozen=True)
class Lattice:
    """A regular grid of the top surface: vertex ``[i, j]`` at ``(x0 + j s, y0 - i s)`` (row i down the picture)."""

    x0: float
    y0: float
    spacing: float
    rows: int
    cols: int

    @classmethod
    def centred(cls, rows: int, cols: int, spacing: float) -> "Lattice":
        return cls(-(cols - 1) / 2 * spacing, (rows - 1) / 2 * spacing, spacing, rows, cols)

    @property
    def xs(self) -> np.ndarray:
        return self.x0 + self.spacing * np.arange(self.cols)

    @property
    def ys(self) -> np.ndarray:
        return self.y0 - self.spacing * np.arange(self.rows)

    @property
    def extent_mm(self) -> tuple[float, float]:
        return ((self.cols - 1) * self.spacing, (self.rows - 1) * self.spacing)


@dataclass(frozen=True)
class ReliefSolid:
    """The solid and what it was made to: its top lattice (for height maps and deviation), its levels in mm.

    ``vertices`` and ``faces`` are the mesh itself; :attr:`mesh` wraps them as a ``trimesh.Trimesh``
    on first use (importing trimesh costs a fifth of a second that writing an STL does not need).
    """

    vertices: np.ndarray  # (n, 3) mm
    faces: np.ndarray  # (m, 3) int64, outward (counter-clockwise seen from outside)
    lattice: Lattice
    shape: str
    die: bool
    base_mm: float  # the lowest level of the top surface (the field of a relief, the deepest cut of a die)
    top_mm: float  # the highest z: relief or rim top; a die's field
    depth_mm: float  # highest relief above the field
    rim_height_mm: float  # 0 without a rim
    grid_top: np.ndarray  # (rows, cols) top z at the lattice vertices that are mesh vertices, NaN elsewhere
    grid_faces: int  # the first ``grid_faces`` faces are the lattice cells' triangles
    cells: np.ndarray  # (rows - 1, cols - 1) the lattice cells the top covers
    clearance_mm: float | None = None  # a rim's height over the highest point inside it; None without a rim
    source: tuple | None = None  # (heights, mask, cfg, keywords) it was built from, to build it again on another grid

    @functools.cached_property
    def mesh(self):
        """The solid as a ``trimesh.Trimesh`` in mm (not processed: vertices and faces as they are)."""
        return as_trimesh(self.vertices, self.faces)


def as_trimesh(vertices: np.ndarray, faces: np.ndarray):
    """``trimesh.Trimesh`` of a solid in mm, as it is (no merging or reordering)."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    mesh.units = "mm"
    return mesh


# --------------------------------------------------------------------------------------------- topology

def grid_faces(cells: np.ndarray) -> np.ndarray:
    """Two counter-clockwise (seen from +z) triangles per True cell of a ``(rows-1, cols-1)`` array.

    Vertex ids are lattice ids ``i * cols + j``.
    """
    cols = cells.shape[1] + 1
    i, j = np.nonzero(cells)
    a = i * cols + j
    b, c = a + 1, a + cols
    d = c + 1
    return np.concatenate([np.stack([a, c, d], axis=1), np.stack([a, d, b], axis=1)])


def cell_counts(cells: np.ndarray) -> np.ndarray:
    """How many True cells touch each lattice vertex (0 to 4)."""
    count = np.zeros((cells.shape[0] + 1, cells.shape[1] + 1), np.int8)
    c = cells.astype(np.int8)
    count[:-1, :-1] += c
    count[1:, :-1] += c
    count[:-1, 1:] += c
    count[1:, 1:] += c
    return count


def by_angle(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Order of points counter-clockwise by polar angle from -pi, and the sorted angles."""
    ang = np.arctan2(xy[:, 1], xy[:, 0])
    order = np.argsort(ang, kind="stable")
    return order, ang[order]


def zipper(inner: np.ndarray, inner_ang: np.ndarray, outer: np.ndarray, outer_ang: np.ndarray) -> np.ndarray:
    """Triangulate the band between a loop and the curve outside it, both counter-clockwise by angle.

    Every inner vertex has a partner on the outer loop at exactly its angle (its radial projection);
    the outer loop may hold more points. Walking both loops by angle, an inner vertex advances as soon
    as its partner is reached (triangle ``(S[k+1], S[k], P[k])``), and the outer points up to the next
    partner fan from ``S[k+1]``. Vectorised as a sort of the advance angles, outer first at ties, with
    each loop's running count of advances giving each triangle's corners.
    """
    ni, no = len(inner), len(outer)
    key = np.concatenate([inner_ang, np.append(outer_ang[1:], outer_ang[0] + 2 * np.pi)])
    inner_flag = np.concatenate([np.ones(ni, bool), np.zeros(no, bool)])
    is_inner = inner_flag[np.lexsort((inner_flag, key))]
    i = np.cumsum(is_inner) - is_inner  # advances of each loop before this event
    j = np.cumsum(~is_inner) - ~is_inner
    tri_inner = np.stack([inner[(i + 1) % ni], inner[i % ni], outer[j % no]], axis=1)
    tri_outer = np.stack([inner[i % ni], outer[j % no], outer[(j + 1) % no]], axis=1)
    return np.where(is_inner[:, None], tri_inner, tri_outer)


def stitch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quad strip from loop ``a`` (already bounding surface on its left) to the equally long loop ``b``."""
    a1, b1 = np.roll(a, -1), np.roll(b, -1)
    return np.concatenate([np.stack([a1, a, b], axis=1), np.stack([a1, b, b1], axis=1)])


def fan(loop: np.ndarray, centre: int) -> np.ndarray:
    """Downward-facing fan closing a counter-clockwise loop in the bottom plane."""
    return np.stack([np.full(len(loop), centre), np.roll(loop, -1), loop], axis=1)


def staircase(cells: np.ndarray, lattice: Lattice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The lattice ids of the kept cells' boundary, counter-clockwise from angle -pi; their xy; their angles."""
    count = cell_counts(cells).ravel()
    edge = np.flatnonzero((count > 0) & (count < 4))
    xy = np.column_stack([lattice.xs[edge % lattice.cols], lattice.ys[edge // lattice.cols]])
    order, ang = by_angle(xy)
    return edge[order], xy[order], ang


def assemble(lattice: Lattice, z_grid: np.ndarray, cells: np.ndarray,
             outline: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
             rings: list[np.ndarray] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of the closed solid; the lattice cells' triangles come first.

    ``z_grid`` (rows, cols) is the top's height at the lattice vertices, ``cells`` the kept lattice
    cells. ``outline``: ``(xy (n, 2), z (n,), angle (n,))`` of the curve around the staircase, sorted
    by angle, holding each staircase vertex's radial projection at exactly its angle (see
    :func:`zipper`). ``rings``: further loops ``(n, 3)`` outside the outline, vertex for vertex along
    its rays, innermost first. The last loop (or the staircase itself) drops to ``z = 0``.
    """
    count = cell_counts(cells).ravel()
    used = np.flatnonzero(count > 0)
    compact = np.full(count.size, -1, np.int64)
    compact[used] = np.arange(len(used))
    gx, gy = np.meshgrid(lattice.xs, lattice.ys)
    verts = [np.column_stack([gx.ravel()[used], gy.ravel()[used], z_grid.ravel()[used]])]
    faces = [compact[grid_faces(cells)]]
    edge, loop_xy, loop_ang = staircase(cells, lattice)
    loop = compact[edge]
    n = len(used)
    if outline is not None:
        xy, z, ang = outline
        ids = n + np.arange(len(xy))
        verts.append(np.column_stack([xy, z]))
        faces.append(zipper(loop, loop_ang, ids, ang))
        loop, loop_xy, n = ids, xy, n + len(xy)
        for ring in rings:
            ids = n + np.arange(len(ring))
            verts.append(ring)
            faces.append(stitch(loop, ids))
            loop, loop_xy, n = ids, ring[:, :2], n + len(ring)
    bottom = n + np.arange(len(loop))
    verts.append(np.column_stack([loop_xy, np.zeros(len(loop))]))
    verts.append(np.zeros((1, 3)))
    faces += [stitch(loop, bottom), fan(bottom, n + len(loop))]
    return np.concatenate(verts), np.concatenate(faces).astype(np.int64)


def solid_checks(vertices: np.ndarray, faces: np.ndarray) -> dict:
    """Closed and consistently wound (every directed edge once, and its reverse once), and the volume.

    The same verdicts as trimesh's ``is_watertight`` and ``is_winding_consistent``, from one sort of
    the directed edges (trimesh builds a face-adjacency graph: ~10x slower on a 2M-triangle relief).
    """
    f = np.asarray(faces, np.int64)
    n = np.int64(len(vertices))
    a, b = f.ravel(), f[:, [1, 2, 0]].ravel()
    fwd = np.sort(a * n + b)
    once = not bool(np.any(fwd[1:] == fwd[:-1]))
    rev = b * n + a
    pos = np.minimum(np.searchsorted(fwd, rev), len(fwd) - 1)
    closed = once and bool(np.all(fwd[pos] == rev))
    v = np.asarray(vertices, np.float64)[f]
    volume = float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)
    return {"watertight": closed, "winding_consistent": closed, "volume_mm3": volume}


# --------------------------------------------------------------------------------------------- shapes

def _flat_lattice(h: np.ndarray, cfg: ExportConfig, grid_mm: float | None) -> tuple[Lattice, float, np.ndarray]:
    """Rectangle/ellipse lattice and its heights above the field: the height field's own pixels, or resampled."""
    H, W = h.shape
    s_img = cfg.across_mm / (W - 1)
    if grid_mm is None:
        return Lattice.centred(H, W, s_img), s_img, None
    cols = max(2, int(round(cfg.across_mm / grid_mm)) + 1)
    s = cfg.across_mm / (cols - 1)
    rows = max(2, int(round((H - 1) * s_img / s)) + 1)
    return Lattice.centred(rows, cols, s), s_img, s


def _image_coords(x: np.ndarray, y: np.ndarray, centre: tuple[float, float], s_img: float):
    """Fractional (row, col) in the height field of export-frame points (mm)."""
    return centre[0] - y / s_img, centre[1] + x / s_img


def _corner_cells(inside: np.ndarray) -> np.ndarray:
    return inside[:-1, :-1] & inside[1:, :-1] & inside[:-1, 1:] & inside[1:, 1:]


def _curve(cells: np.ndarray, lattice: Lattice, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """The outline on the ellipse: the staircase's radial projections (at the staircase's own angles)
    and the four extremes (so the bounding box is exact), sorted by angle."""
    _, xy, ang = staircase(cells, lattice)
    ext = shapes.ellipse_extremes(a, b)
    ext_ang = np.arctan2(ext[:, 1], ext[:, 0])
    new = np.abs(np.subtract.outer(ext_ang, ang)).min(axis=1) > 1e-12  # not already a projection
    pts = np.concatenate([shapes.onto_ellipse(xy, a, b), ext[new]])
    ang = np.concatenate([ang, ext_ang[new]])
    order = np.argsort(ang, kind="stable")
    return pts[order], ang[order]


def _inset(h: np.ndarray, mask: np.ndarray | None, cfg: ExportConfig) -> tuple[np.ndarray, np.ndarray]:
    """The field padded with bare field all round, so the relief stays inside a plaque's frame and its
    margin while the plaque keeps the width asked: ``p`` pixels a side, with ``p >= inset / spacing``
    once the padded field's spacing is ``width / (W + 2p - 1)``."""
    inset = cfg.rim_width_mm + MARGIN_MM
    if 2 * inset >= cfg.across_mm:
        raise ConfigError(f"a {cfg.rim_width_mm:g} mm frame and a {MARGIN_MM:g} mm margin leave no room on a "
                          f"{cfg.across_mm:g} mm {cfg.shape}")
    pad = int(np.ceil(inset * (h.shape[1] - 1) / (cfg.across_mm - 2 * inset)))
    mask = np.pad(np.ones(h.shape, bool) if mask is None else mask, pad)
    if cfg.shape == "ellipse":  # inside the frame's inner ellipse, not just its bounding box
        rows, cols = np.ogrid[: mask.shape[0], : mask.shape[1]]
        a, b = (mask.shape[1] - 1) / 2 - pad, (mask.shape[0] - 1) / 2 - pad
        mask &= ((cols - (mask.shape[1] - 1) / 2) / a) ** 2 + ((rows - (mask.shape[0] - 1) / 2) / b) ** 2 <= 1.0
    return np.pad(h, pad), mask


def frame_heights(x: np.ndarray, y: np.ndarray, a: float, b: float, shape: str, width: float,
                  height: float) -> np.ndarray:
    """A plaque's raised frame (mm): ``height`` within ``width`` of the outline (a rectangle or an ellipse
    of half sides ``a``, ``b``), its inner flank a smoothstep as a coin rim's."""
    if shape == "rectangle":
        d = np.minimum(a - np.abs(x), b - np.abs(y))
    else:  # distance to the ellipse to first order: its implicit function over its gradient's length
        rho = np.sqrt((x / a) ** 2 + (y / b) ** 2)
        grad = np.hypot(x / a ** 2, y / b ** 2) / np.maximum(rho, 1e-12)
        d = (1.0 - rho) / np.maximum(grad, 1e-12)
    flank = min(height, width / 2)
    return height * smoothstep((width - d) / flank)


def _surface(h: np.ndarray, mask: np.ndarray | None, cfg: ExportConfig, layout: CoinLayout | None,
             grid_mm: float | None):
    """Lattice, its heights above the field (unnormalised), kept cells, and the outline: ``(xy, heights,
    angles)`` or None for a rectangle. ``layout``: a coin's rings."""
    if cfg.shape in ("rectangle", "ellipse"):
        if cfg.rim_width_mm:
            h, mask = _inset(h, mask, cfg)
        H, W = h.shape
        lattice, s_img, s = _flat_lattice(h, cfg, grid_mm)
        rel_img = shapes.foreground_relief(h, mask, cfg.blend_mm / s_img)
        centre = ((H - 1) / 2, (W - 1) / 2)
        gx, gy = np.meshgrid(lattice.xs, lattice.ys)
        if s is None:
            rel = rel_img
        else:
            rel = shapes.sample(rel_img, *_image_coords(gx, gy, centre, s_img), outside="nearest")
        if cfg.shape == "rectangle":
            return lattice, rel, np.ones((lattice.rows - 1, lattice.cols - 1), bool), None
        a, b = (e / 2 for e in lattice.extent_mm)
        clear = CURVE_CLEARANCE * lattice.spacing
        cells = _corner_cells(shapes.inside_ellipse(gx, gy, a - clear, b - clear))
        if cells.sum() < 4:
            return lattice, rel, cells, None
        xy, ang = _curve(cells, lattice, a, b)
        rel_o = shapes.sample(rel_img, *_image_coords(xy[:, 0], xy[:, 1], centre, s_img), outside="nearest")
        return lattice, rel, cells, (xy, rel_o, ang)
    # coin: the portrait scaled into its disc inside the rim (and any legend), truncated by the disc's circle
    inner_r = layout.rim_inner
    if mask is None:
        mask = np.ones(h.shape, bool)
    centre, radius_px = portrait_circle(mask)
    s_img = layout.portrait / (radius_px + 1.0)  # bilinear sampling spreads the disc's edge one pixel further
    truncated = mask & disc(h.shape, centre, radius_px)
    rel_img = shapes.foreground_relief(h, truncated if truncated.any() else mask, cfg.blend_mm / s_img,
                                       border_is_edge=True)
    # The grid a plain coin gets, one height-field pixel per step, whatever the design: legends shrink the
    # portrait, but a grid as fine as its pixels would cost a fifth more points per ring of letters.
    s = grid_mm or (inner_r - MARGIN_MM) / (radius_px + 1.0)
    n = 2 * int(np.ceil(cfg.across_mm / 2 / s)) + 1
    lattice = Lattice.centred(n, n, s)
    gx, gy = np.meshgrid(lattice.xs, lattice.ys)
    rel = shapes.sample(rel_img, *_image_coords(gx, gy, centre, s_img))
    cells = _corner_cells(np.hypot(gx, gy) <= inner_r - CURVE_CLEARANCE * s)
    if cells.sum() < 4:
        return lattice, rel, cells, None
    xy, ang = _curve(cells, lattice, inner_r, inner_r)
    rel_o = shapes.sample(rel_img, *_image_coords(xy[:, 0], xy[:, 1], centre, s_img))
    return lattice, rel, cells, (xy, rel_o, ang)


def relief_solid(heights: np.ndarray, mask: np.ndarray | None = None, cfg: ExportConfig = ExportConfig(), *,
                 width_to_depth: float = WIDTH_TO_DEPTH, grid_mm: float | None = None,
                 inscription: tuple[str, ...] = (), inscription_at: float = 0.0) -> ReliefSolid:
    """Build the watertight solid of ``cfg.shape`` (see the module notes) from a height field.

    Parameters
    ----------
    heights : (H, W) heights in any units, larger = nearer the viewer (row 0 at the top of the picture).
    mask : (H, W) bool foreground, optional. Outside it the top is the flat field; inside it the heights
        fade in over ``cfg.blend_mm``. A coin places the mask (default: the whole field) in its
        portrait's disc (:func:`basrelief.design.portrait_circle`), and sets its design around it.
    cfg : sizes in mm. The relief is scaled so its highest point stands ``cfg.relief_depth_mm(width_to_depth)``
        above its lowest (on a coin, at most the rim's height).
    width_to_depth : the run's width : depth ratio, which gives the depth unless ``cfg.depth_mm`` does.
    grid_mm : the top lattice's step; None: one height-field pixel. Coarser: a preview, a triangle budget.
    inscription, inscription_at : a reverse's lines, set straight in the field (the portrait's disc on a coin),
        and where they are centred, in radii of that disc above its centre (below an emblem: negative).

    A die (``cfg.die``) is the same solid's negative, mirrored in x: its top is ``top_mm - relief(-x, y)``, the
    relief and any rim cut into a block of the same outline.
    """
    h, mask = shapes.check_height_field(heights, mask)
    inscription = tuple(t for t in inscription if t.strip())
    _check_keywords(cfg, grid_mm, inscription, inscription_at)
    source = (h, mask, cfg, dict(width_to_depth=width_to_depth, inscription=inscription, inscription_at=inscription_at))
    if cfg.die:  # the lattice is symmetric about x = 0, so mirroring the columns mirrors x
        h = h[:, ::-1]
        mask = None if mask is None else mask[:, ::-1]
    layout = layout_for(cfg) if cfg.shape == "coin" else None
    lattice, rel, cells, outline = _surface(h, mask, cfg, layout, grid_mm)
    semi_axis = layout.rim_inner if layout is not None else min(lattice.extent_mm) / 2
    if cells.sum() < 1 or (cfg.shape != "rectangle" and semi_axis < MIN_CURVE_STEPS * lattice.spacing):
        what = ("the foreground" if cfg.shape == "coin" and grid_mm is None
                else f"a {h.shape[1]}x{h.shape[0]} height field" if grid_mm is None else f"grid_mm={grid_mm}")
        raise ConfigError(f"{what} is too small for a {cfg.shape}'s outline: one grid step is "
                          f"{lattice.spacing:.3g} mm; give a larger height field or a finer grid_mm")
    used = cell_counts(cells) > 0
    values = rel[used] if outline is None else np.concatenate([rel[used], outline[1]])
    lo, hi = float(values.min()), float(values.max())
    depth_asked = cfg.relief_depth_mm(width_to_depth)
    rim_h = _rim_height(cfg, depth_asked)
    # nothing stands above the rim: a straight edge across it clears the coin, and coins stack
    asked = min(depth_asked, rim_h) if rim_h else depth_asked
    depth = asked if hi > lo else 0.0
    scale = depth / (hi - lo) if hi > lo else 0.0
    rel = (rel - lo) * scale
    rel_o = None if outline is None else np.clip((outline[1] - lo) * scale, 0.0, None)
    gx, gy = np.meshgrid(lattice.xs, lattice.ys)
    if cfg.shape != "coin" and rim_h:
        a, b = (e / 2 for e in lattice.extent_mm)
        rel = rel + frame_heights(gx, gy, a, b, cfg.shape, cfg.rim_width_mm, rim_h)
        if rel_o is not None:
            rel_o = rel_o + frame_heights(outline[0][:, 0], outline[0][:, 1], a, b, cfg.shape, cfg.rim_width_mm, rim_h)
    if cfg.design.coin_only or inscription:  # the design's heights follow the depth asked, even round a flat field
        disc_r, inside = min(lattice.extent_mm) / 2 * DISC_SHARE, used
        if layout is not None:
            disc_r, inside = layout.portrait, used & (np.hypot(gx, gy) < layout.rim_inner)
        rel[inside] += design_heights(np.column_stack([gx[inside], gy[inside]]), cfg.design, layout, disc_r,
                                      cfg.across_mm, asked, lattice.spacing, mirror=cfg.die,
                                      inscription=inscription, inscription_at=inscription_at)
    sunk = max(0.0, -float(rel[used].min()))  # incuse letters and a basin reach below the field
    top_rel = max(float(rel[used].max()), rim_h)

    def z_of(r):
        return cfg.base_mm + (top_rel - r if cfg.die else r + sunk)

    curve, rings = None, []
    if outline is not None:
        xy, _, ang = outline
        curve = (xy, z_of(rel_o), ang)
    if layout is not None:
        inner_r = layout.rim_inner
        for r, z in zip(*shapes.rim_rings(inner_r, cfg.across_mm / 2, rim_h)):
            rings.append(np.column_stack([xy * (r / inner_r), np.full(len(xy), z_of(z))]))
    z_grid = z_of(rel)
    verts, faces = assemble(lattice, z_grid, cells, curve, rings)
    return ReliefSolid(vertices=verts, faces=faces, lattice=lattice, shape=cfg.shape, die=cfg.die,
                       base_mm=cfg.base_mm, top_mm=cfg.base_mm + top_rel + sunk, depth_mm=depth,
                       rim_height_mm=rim_h, grid_top=np.where(used, z_grid, np.nan), grid_faces=2 * int(cells.sum()),
                       cells=cells, clearance_mm=(rim_h - float(rel[used].max())) if rim_h else None, source=source)


def _check_keywords(cfg: ExportConfig, grid_mm: float | None, inscription: tuple[str, ...],
                    inscription_at: float) -> None:
    if grid_mm is not None and not 0 < grid_mm < 1e6:
        raise ConfigError(f"grid_mm must be positive, got {grid_mm}")
    if grid_mm is not None and cfg.across_mm / grid_mm > GRID_CELLS:  # gigabytes of triangles, not a finer coin
        raise ConfigError(f"grid_mm {grid_mm} gives {cfg.across_mm / grid_mm:.0f} grid cells across {cfg.across_mm:g} mm; "
                          f"the finest allowed is {cfg.across_mm / GRID_CELLS:.4g} mm ({GRID_CELLS} cells)")
    for text in inscription:
        if not isinstance(text, str) or "\n" in text:
            raise ConfigError(f"an inscription's line must be one line of text, got {text!r}")
    if not -1 < inscription_at < 1:
        raise ConfigError(f"inscription_at must be within the disc (-1, 1), got {inscription_at}")


def _rim_height(cfg: ExportConfig, depth_mm: float) -> float:
    """The rim's or frame's height above the field (0 without one): as asked, else the relief's ``depth_mm``."""
    if not cfg.rim_width_mm:
        return 0.0
    return cfg.rim_height_mm if cfg.rim_height_mm is not None else depth_mm


def simplified(solid: ReliefSolid, max_error_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """The solid with its top lattice simplified (:func:`basrelief.export.rtin.simplify`: no lattice
    point of the top further than ``max_error_mm`` from its height), the rest (the band to a curved
    outline, a rim, the walls, the bottom) as it was: vertices and faces, unused vertices dropped.

    The outline's staircase stays whole in the simplified top, so the rest stitches on as before; the
    top's highest and lowest lattice points stay vertices, so the part keeps its ordered height.
    """
    from .rtin import simplify

    lat = solid.lattice
    # the part keeps its exact height and deepest cut (grid_top is NaN off the top)
    extremes = [int(np.nanargmax(solid.grid_top)), int(np.nanargmin(solid.grid_top))]
    top = simplify(solid.grid_top, solid.cells, max_error_mm, keep=extremes)
    used = np.flatnonzero(cell_counts(solid.cells).ravel() > 0)  # lattice id -> vertex id, as assemble numbers them
    compact = np.full(lat.rows * lat.cols, -1, np.int64)
    compact[used] = np.arange(len(used))
    faces = np.concatenate([compact[top], solid.faces[solid.grid_faces:]])
    keep = np.zeros(len(solid.vertices), bool)
    keep[faces.ravel()] = True
    renumber = np.cumsum(keep) - 1
    return solid.vertices[keep], renumber[faces]
