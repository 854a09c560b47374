"""A dressed bust with known geometry: an ICT head with a peaked cap over its scalp and a uniformed torso below
its neck, merged into one :class:`~basrelief.heads.mesh.Mesh` so that it renders as one photo with true depth.

No bundled scan has a cap or shoulders, and a portrait photo usually has both (issue 14: "a cap and shoulders
in a frontal portrait rise with the rest"). The props are procedural and fitted to the head they dress:

* :func:`cap_mesh` -- a shell over the scalp: in spherical coordinates about the skull's centre, its radius is
  the scalp's own (the largest vertex radius per direction, smoothed) plus the cloth's thickness, from a band
  round the head (above the brows in front, above the ears at the sides, over the occiput behind) up to the
  crown; a peak (visor) sticks out forward from the band's front, tilted down, as a thin closed slab.
* :func:`torso_mesh` -- shoulders and upper chest: a superellipsoid (Barr 1981) as wide as a real person's
  shoulders (about 2.6 skull half-widths), its top sloping down from the neck to the shoulders (trapezius)
  and towards the chest, and a stand collar round the neck that hides where the head's neck is cut.
* :func:`dressed_bust` -- the three merged, each part in its own plain colour (a navy cap, a dark uniform)
  through a small palette texture, with the part of every triangle (:data:`PARTS`) so that a render's
  visible-triangle map gives the part of every pixel (:func:`part_map`).

Everything is in the head frame of :mod:`.mesh` (centimetres for the ICT head; x to the image's right, y up,
z out of the face). Sizes are taken from the head, so every identity gets a cap and shoulders that fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from basrelief.heads.mesh import DEFAULT_ALBEDO, Mesh

# The parts of a dressed bust, in label order (a part map holds their index, -1 off the bust).
PARTS = ("face", "scalp", "neck", "cap", "collar", "shoulders", "hair", "glasses", "beard")
# Plain colours, as a photo of a capped, uniformed person has them: skin, a navy cap with a black peak, a dark
# uniform whose collar is a shade lighter.
COLOURS = {"skin": DEFAULT_ALBEDO, "cap": (0.10, 0.12, 0.26), "peak": (0.05, 0.05, 0.06),
           "uniform": (0.17, 0.18, 0.16), "collar": (0.22, 0.23, 0.20),
           "hair": (0.24, 0.15, 0.08), "frame": (0.04, 0.04, 0.045), "beard": (0.15, 0.10, 0.06)}
CLOTH = 0.6  # cm: how far the cap stands off the scalp


@dataclass(frozen=True, eq=False)
class Part:
    """One prop: ``vertices`` (N, 3) and ``triangles`` (M, 3), wound outward (counter-clockwise seen from
    outside, as the rasteriser's culling wants), and the palette colour name of each triangle."""

    vertices: np.ndarray
    triangles: np.ndarray
    colours: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class DressedBust:
    """The merged ``mesh`` and the :data:`PARTS` index of each of its triangles (``part``, (M,) int8)."""

    mesh: Mesh
    part: np.ndarray


# ------------------------------------------------------------------------------------------ grids

def grid_triangles(rows: int, cols: int, wrap: bool = False) -> np.ndarray:
    """Two triangles per cell of a (rows, cols) vertex grid in row-major order; ``wrap`` joins the last column
    to the first (a closed loop). Wound (r, c) -> (r+1, c) -> (r+1, c+1): outward when rows run against the
    surface's "up" and columns along its "right" seen from outside, which :func:`_outward` checks anyway."""
    c_end = cols if wrap else cols - 1
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(c_end), indexing="ij")
    a = r * cols + c
    b = (r + 1) * cols + c
    cn = (c + 1) % cols
    a1, b1 = r * cols + cn, (r + 1) * cols + cn
    return np.concatenate([np.stack([a, b, b1], -1).reshape(-1, 3), np.stack([a, b1, a1], -1).reshape(-1, 3)])


def _outward(vertices: np.ndarray, triangles: np.ndarray, outward: np.ndarray) -> np.ndarray:
    """``triangles`` flipped if most of their normals point against ``outward`` (per-triangle unit directions
    that point out of the part): one grid is one consistent orientation, so this fixes it wholesale."""
    p = vertices[triangles]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return triangles if np.sum(np.einsum("ij,ij->i", n, outward)) >= 0 else triangles[:, ::-1].copy()


def _smooth_periodic(a: np.ndarray, sigma_rows: float, sigma_cols: float) -> np.ndarray:
    """Gaussian blur of a (rows, cols) map that wraps round its columns (azimuth) and clamps its rows."""
    import cv2

    pad = int(np.ceil(3 * sigma_cols)) + 1
    wide = np.concatenate([a[:, -pad:], a, a[:, :pad]], axis=1).astype(np.float32)
    out = cv2.GaussianBlur(wide, (0, 0), sigmaX=max(sigma_cols, 1e-3), sigmaY=max(sigma_rows, 1e-3),
                           borderType=cv2.BORDER_REPLICATE)
    return out[:, pad:-pad].astype(np.float64)


# ------------------------------------------------------------------------------------------ the head's measures

@dataclass(frozen=True)
class HeadMeasures:
    """What the props are fitted to: the chin and crown points, the skull's centre and half-width (x, without
    the ears), and the head's own vertices (no eyeballs)."""

    chin: np.ndarray
    crown: np.ndarray
    skull_centre: np.ndarray
    half_width: float
    vertices: np.ndarray


def head_measures(head: Mesh) -> HeadMeasures:
    """The measures of an ICT-like head (``head.frame`` names its chin and crown vertices)."""
    if head.frame is None:
        from basrelief.core.errors import ConfigError

        raise ConfigError(f"{head.name}: dressing a head needs its (chin, crown) frame vertices")
    v = head.vertices
    used = np.unique(head.triangles)
    chin, crown = v[head.frame[0]], v[head.frame[1]]
    tall = crown[1] - chin[1]
    # The skull: the top 45 % of chin-to-crown, where no ear, jaw or nose reaches out.
    skull = v[used][v[used, 1] > chin[1] + 0.55 * tall]
    lo, hi = skull.min(axis=0), skull.max(axis=0)
    centre = np.array([0.5 * (lo[0] + hi[0]), chin[1] + 0.5 * tall, 0.5 * (lo[2] + hi[2])])
    return HeadMeasures(chin, crown, centre, float(0.5 * (hi[0] - lo[0])), v[used])


# ------------------------------------------------------------------------------------------ the cap

CAP_AZIMUTHS, CAP_ROWS = 96, 28
BAND_FRONT, BAND_SIDE, BAND_BACK = 30.0, 12.0, -8.0  # deg of elevation about the skull's centre


def _band_elevation(azimuth: np.ndarray) -> np.ndarray:
    """The cap's lower edge, degrees of elevation about the skull centre, by azimuth (0 = the face's front,
    +z): above the brows in front, above the ears at the sides, low over the occiput behind."""
    c = np.cos(azimuth)
    front, back = np.clip(c, 0, None), np.clip(-c, 0, None)
    return np.radians(BAND_SIDE + (BAND_FRONT - BAND_SIDE) * front + (BAND_BACK - BAND_SIDE) * back)


def _direction(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Unit vectors (..., 3): azimuth about +y from +z (the front) towards +x, elevation up from horizontal."""
    ce = np.cos(elevation)
    return np.stack([ce * np.sin(azimuth), np.sin(elevation), ce * np.cos(azimuth)], axis=-1)


SCALP_EL = np.radians(np.linspace(-40.0, 90.0, 53))  # the scalp map's rows (2.5 deg) ...
SCALP_AZ = 96  # ... and columns (3.75 deg)


def scalp_radius(m: HeadMeasures, azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """The scalp's distance from the skull centre along each (``azimuth``, ``elevation``) (radians, any
    shape): on a regular map of directions, the largest vertex radius in each cell (the ears left out: they
    are not under a cap), empty cells filled along their row, smoothed over about two cells, and read
    bilinearly (wrapping round in azimuth)."""
    from scipy.ndimage import map_coordinates

    p = m.vertices - m.skull_centre
    p = p[np.abs(p[:, 0]) < 1.1 * m.half_width]
    r = np.linalg.norm(p, axis=1)
    az = np.arctan2(p[:, 0], p[:, 2])
    el = np.arcsin(np.clip(p[:, 1] / np.maximum(r, 1e-12), -1, 1))
    d_az, d_el = 2 * np.pi / SCALP_AZ, SCALP_EL[1] - SCALP_EL[0]
    ci = np.floor((az + np.pi) / d_az).astype(np.int64) % SCALP_AZ
    ri = np.round((el - SCALP_EL[0]) / d_el).astype(np.int64)
    inside = (ri >= 0) & (ri < len(SCALP_EL))
    grid = np.full((len(SCALP_EL), SCALP_AZ), -np.inf)
    np.maximum.at(grid, (ri[inside], ci[inside]), r[inside])
    for k in range(grid.shape[0]):  # a loop over the map's rows (tens); each row's fill is vectorised
        row = grid[k]
        ok = np.isfinite(row)
        if not ok.any():
            row[:] = grid[k - 1] if k else r.max()
            continue
        idx = np.flatnonzero(ok)
        row[~ok] = np.interp(np.flatnonzero(~ok), idx, row[idx], period=SCALP_AZ)
    grid = np.maximum(_smooth_periodic(grid, 1.0, 1.0), grid - 0.2)  # smoothed, never far inside a bump
    rows = (np.asarray(elevation) - SCALP_EL[0]) / d_el
    cols = (np.asarray(azimuth) + np.pi) / d_az - 0.5  # cell k's centre is at azimuth -pi + (k + 0.5) d_az
    wide = np.concatenate([grid, grid[:, :1]], axis=1)  # one wrapped column for the last cell's interpolation
    return map_coordinates(wide, [rows.ravel(), np.mod(cols, SCALP_AZ).ravel()], order=1,
                           mode="nearest").reshape(np.shape(azimuth))


def scalp_shell(m: HeadMeasures, radius: np.ndarray, azimuth: np.ndarray, elevation: np.ndarray):
    """``(shell, vertices, triangles)``: the closed shell over the scalp whose rows (edge to crown) and columns
    (round the head) lie at ``radius`` from the skull's centre in the directions ``(azimuth, elevation)``, all
    (rows, columns); ``shell`` (rows, columns, 3) its grid, the vertices the grid and a pole over the crown, the
    triangles wound outwards. A cap's or a hair mass's."""
    rows, cols = radius.shape
    shell = m.skull_centre + radius[..., None] * _direction(azimuth, elevation)
    pole = m.skull_centre + np.array([0.0, radius[-1].mean(), 0.0])
    verts = np.concatenate([shell.reshape(-1, 3), pole[None]])
    last = (rows - 1) * cols + np.arange(cols)
    tris = np.concatenate([grid_triangles(rows, cols, wrap=True),
                           np.stack([last, np.roll(last, -1), np.full(cols, len(verts) - 1)], 1)])
    return shell, verts, _outward(verts, tris, verts[tris].mean(axis=1) - m.skull_centre)


def cap_mesh(head: Mesh) -> Part:
    """A peaked cap fitted to ``head``: a shell :data:`CLOTH` off the scalp from the band to the crown, with a
    lip that tucks under its edge onto the scalp (no gap to see through), and a peak forward."""
    m = head_measures(head)
    az = np.linspace(-np.pi, np.pi, CAP_AZIMUTHS, endpoint=False) + np.pi / CAP_AZIMUTHS
    # Rows from the band (t = 0) to just short of the pole (t = 1): elevation interpolated per azimuth.
    t = np.linspace(0.0, 1.0, CAP_ROWS)[:, None]
    band = _band_elevation(az)[None, :]
    elev = band + (np.radians(88.0) - band) * t
    azg = np.broadcast_to(az[None, :], elev.shape)
    r_scalp = scalp_radius(m, azg, elev)
    # The cloth: a little fuller over the crown, as a cap's soft top is; the lip: its first row, on the scalp.
    r_cap = r_scalp + CLOTH * (1.0 + 0.8 * t)
    r_cap[0] = r_scalp[0] - 0.3
    shell, verts, tris = scalp_shell(m, r_cap, azg, elev)
    peak = peak_slab(m, az, shell[1])
    return _join([Part(verts, tris, ("cap",) * len(tris)), peak])


PEAK_LENGTH, PEAK_TILT, PEAK_THICKNESS, PEAK_HALF_ANGLE = 0.85, 22.0, 0.35, 62.0  # skull half-widths, deg, cm, deg


def peak_slab(m: HeadMeasures, az: np.ndarray, band_ring: np.ndarray) -> Part:
    """The cap's peak: a thin closed slab from the band's front (azimuths within :data:`PEAK_HALF_ANGLE`)
    outwards, longest at the middle (:data:`PEAK_LENGTH` skull half-widths), tilted down by
    :data:`PEAK_TILT` degrees and curved down at its sides, as a visor is."""
    half = np.radians(PEAK_HALF_ANGLE)
    a = np.linspace(-half, half, 33)
    # The band ring's points at these azimuths (the ring's own row, interpolated round it).
    order = np.argsort(az)
    inner = np.stack([np.interp(a, az[order], band_ring[order, k], period=2 * np.pi) for k in range(3)], -1)
    inner = inner - 0.4 * _direction(a, np.zeros_like(a))  # start a little inside the cap: no seam
    s = np.linspace(0.0, 1.0, 9)[:, None]
    length = PEAK_LENGTH * m.half_width * np.cos(0.5 * np.pi * a / half) ** 0.5 + 0.4
    out = _direction(a, np.zeros_like(a))
    tilt = np.radians(PEAK_TILT)
    droop = 0.12 * m.half_width * (a / half) ** 2  # the sides bend down
    top = (inner[None] + (s * length)[..., None] * np.cos(tilt) * out[None]
           - (s * length * np.sin(tilt) + s * droop)[..., None] * np.array([0.0, 1.0, 0.0]))
    bottom = top - np.array([0.0, PEAK_THICKNESS, 0.0])
    rows, cols = top.shape[:2]
    grid = grid_triangles(rows, cols)
    # The top faces up, the bottom down; the outer rim (last row of each) faces out.
    t_top = _outward(top.reshape(-1, 3), grid, np.broadcast_to([0.0, 1.0, 0.0], (len(grid), 3)))
    t_bot = _outward(bottom.reshape(-1, 3), grid, np.broadcast_to([0.0, -1.0, 0.0], (len(grid), 3))) + rows * cols
    rim_v = np.stack([top[-1], bottom[-1]])  # (2, cols, 3)
    rim = grid_triangles(2, cols) + 2 * rows * cols
    verts = np.concatenate([top.reshape(-1, 3), bottom.reshape(-1, 3), rim_v.reshape(-1, 3)])
    rim_dir = verts[rim].mean(axis=1) - m.skull_centre
    rim_dir[:, 1] = 0.0
    rim = _outward(verts, rim, rim_dir)
    tris = np.concatenate([t_top, t_bot, rim])
    return Part(verts, tris, ("peak",) * len(tris))


# ------------------------------------------------------------------------------------------ the hair

HAIR_ROWS = 34
HAIR_FRONT, HAIR_SIDE, HAIR_BACK = 25.0, -2.0, -30.0  # deg of elevation about the skull centre: the hairline
HAIR_THICKNESS = 1.8  # cm off the scalp at the hairline's front (the fringe) and over most of the head
HAIR_CROWN = 0.4  # cm more over the crown, where hair is fullest
HAIR_TAPER = 0.18  # of the rows: how far up from the hairline the sides and back thin down to it
HAIR_LOCKS, HAIR_LOCK_DEPTH = 32, 0.3  # locks combed back round the head; cm between a lock's ridge and its furrow


def hair_mesh(head: Mesh) -> Part:
    """A hair mass fitted to ``head``: a shell :data:`HAIR_THICKNESS` off the scalp (fuller over the crown)
    from its hairline to the crown, the hairline low over the occiput behind, at the ears' tops at the sides
    and, in front, a fringe that stands off the upper forehead at full thickness (an overhang, shadowing the
    brow); at the sides and behind it thins down towards its edge, as hair lies flatter there. Its edge tucks
    under onto the scalp (a lip, as the cap's), so no gap shows between the mass and the skin."""
    m = head_measures(head)
    az = np.linspace(-np.pi, np.pi, CAP_AZIMUTHS, endpoint=False) + np.pi / CAP_AZIMUTHS
    c = np.cos(az)
    front, back = np.clip(c, 0, None), np.clip(-c, 0, None)
    lock = 0.5 * (1 + np.cos(HAIR_LOCKS * az))  # 1 on a lock's ridge, 0 between two
    # The fringe's edge is scalloped, each lock reaching a little lower than the parting between it and the next.
    band = np.radians(HAIR_SIDE + (HAIR_FRONT - HAIR_SIDE) * front + (HAIR_BACK - HAIR_SIDE) * back
                      - 1.5 * lock * front)[None, :]
    # Row 0 is the lip (on the scalp) and row 1 the outer edge, both at the hairline: the edge's underside is
    # a ring facing down and in (the fringe's overhang in front).
    t = np.concatenate([[0.0], np.linspace(0.0, 1.0, HAIR_ROWS - 1)])[:, None]
    elev = band + (np.radians(88.0) - band) * t
    azg = np.broadcast_to(az[None, :], elev.shape)
    r_scalp = scalp_radius(m, azg, elev)
    fringe = front[None, :] ** 2  # 1 at the face's front, 0 from the temples round the back
    ramp = np.clip(t / HAIR_TAPER, 0, 1)
    thin = fringe + (1 - fringe) * (0.35 + 0.65 * ramp * ramp * (3 - 2 * ramp))
    # The locks run from the hairline back over the head, fading out towards the crown where they meet.
    r_hair = r_scalp + HAIR_THICKNESS * thin + HAIR_CROWN * t ** 2 + HAIR_LOCK_DEPTH * (lock[None, :] - 0.5) * (1 - t)
    r_hair[0] = r_scalp[0] - 0.3
    _, verts, tris = scalp_shell(m, r_hair, azg, elev)
    return Part(verts, tris, ("hair",) * len(tris))


# ------------------------------------------------------------------------------------------ the glasses

RIM_RADIUS = 0.2  # cm: the frame's wire (a tube's radius)
RIM_STANDOFF = 1.2  # cm the rims stand in front of the eye's surface
RIM_CLEARANCE = 0.45  # cm the frame keeps off the skin wherever the face comes forward (brow, cheek, nose)
LENS_HALF_WIDTH, LENS_HALF_HEIGHT = 0.9, 0.62  # eye widths (corner to corner)
LENS_EXPONENT = 2.0  # the lens's outline |x/a|^e + |y/b|^e = 1: 2 an ellipse, 4 and more a rounded rectangle
RIM_POINTS, TUBE_SIDES = 48, 10  # round a rim; round a tube's wire


def tube(curve: np.ndarray, radius: float, closed: bool, up=(0.0, 0.0, 1.0), sides: int = TUBE_SIDES) -> Part:
    """A tube of ``radius`` round a polyline ``curve`` (K, 3): round it ``sides`` vertices, each ring in the
    plane across the curve's tangent; ``closed`` joins the last ring to the first, else each end is closed by
    a fan to the end point. ``up`` is any direction off the tangent that orients the rings."""
    k = len(curve)
    tangent = np.roll(curve, -1, 0) - np.roll(curve, 1, 0)
    if not closed:
        tangent[0], tangent[-1] = curve[1] - curve[0], curve[-1] - curve[-2]
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    a = np.cross(tangent, np.asarray(up, np.float64))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(tangent, a)
    phi = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    ring = curve[:, None] + radius * (np.cos(phi)[None, :, None] * a[:, None] + np.sin(phi)[None, :, None] * b[:, None])
    verts = ring.reshape(-1, 3)
    tris = grid_triangles(k, sides, wrap=True)
    out = verts[tris].mean(axis=1) - np.repeat(curve, 1, 0)[tris.min(axis=1) // sides]
    if closed:  # the seam: the last ring's cells to the first's
        last = (k - 1) * sides + np.arange(sides)
        first = np.arange(sides)
        seam = np.concatenate([np.stack([last, first, np.roll(first, -1)], 1),
                               np.stack([last, np.roll(first, -1), np.roll(last, -1)], 1)])
        seam_out = verts[seam].mean(axis=1) - 0.5 * (curve[-1] + curve[0])
        tris = np.concatenate([_outward(verts, tris, out), _outward(verts, seam, seam_out)])
        return Part(verts, tris, ("frame",) * len(tris))
    ends = np.concatenate([verts, curve[[0, -1]]])
    body = _outward(verts, tris, out)
    caps = []
    for j, (row, tip, sign) in enumerate(((0, len(verts), -1.0), (k - 1, len(verts) + 1, 1.0))):
        r = row * sides + np.arange(sides)
        fan = np.stack([r, np.roll(r, -1), np.full(sides, tip)], 1)
        caps.append(_outward(ends, fan, np.broadcast_to(sign * tangent[row], (sides, 3))))
    tris = np.concatenate([body, *caps])
    return Part(ends, tris, ("frame",) * len(tris))


def _clear_of_face(points: np.ndarray, front: np.ndarray, reach: float = 0.6) -> np.ndarray:
    """``points`` (K, 3) pushed forward (+z) until each is :data:`RIM_CLEARANCE` in front of the face's
    vertices ``front`` (N, 3) within ``reach`` cm of it across (x, y)."""
    d = np.hypot(points[:, None, 0] - front[None, :, 0], points[:, None, 1] - front[None, :, 1])
    near = np.where(d < reach, front[None, :, 2], -np.inf).max(axis=1)
    out = points.copy()
    out[:, 2] = np.maximum(points[:, 2], near + RIM_CLEARANCE + RIM_RADIUS)
    return out


def _nearest_xy(points: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The one of ``points`` (K, 3) nearest ``target`` across (x, y) (city-block): where a bridge or temple
    leaves a rim."""
    return points[np.argmin(np.abs(points[:, 0] - target[0]) + np.abs(points[:, 1] - target[1]))]


def glasses_mesh(head: Mesh) -> Part:
    """Glasses fitted to ``head`` at its landmark vertices: round each eye (:data:`~basrelief.face.landmarks.
    RIGHT_EYE`, ``LEFT_EYE``) an elliptical rim (:data:`LENS_HALF_WIDTH` x :data:`LENS_HALF_HEIGHT` eye widths)
    :data:`RIM_STANDOFF` in front of the eye's surface, pushed further out wherever brow or cheek come close; a
    bridge arching over the nose between the rims; and a temple from each rim's outer side back along the
    head's side towards the ear. Tubes of wire (:data:`RIM_RADIUS`), no lenses (clear glass shows the eye). The
    vertices run: the right rim's, the left rim's (:data:`RIM_POINTS` x :data:`TUBE_SIDES` each), the bridge's,
    the temples'."""
    from basrelief.face.landmarks import LEFT_EYE, NOSE_BRIDGE, RIGHT_EYE
    from basrelief.relight.template import landmark_vertices

    m = head_measures(head)
    lv = landmark_vertices("ict")
    v = head.vertices
    front = m.vertices[m.vertices[:, 2] > m.skull_centre[2] + 0.3 * m.half_width]
    theta = np.linspace(0, 2 * np.pi, RIM_POINTS, endpoint=False)
    parts, inner_ends, outer_ends = [], [], []
    for eye, (outer, inner) in ((RIGHT_EYE, (33, 133)), (LEFT_EYE, (263, 362))):
        ring = v[lv[list(eye)]]
        centre = ring.mean(axis=0)
        width = float(np.linalg.norm(v[lv[outer]] - v[lv[inner]]))
        side = np.sign(v[lv[outer], 0] - v[lv[inner], 0])
        z = ring[:, 2].max() + RIM_STANDOFF
        c, s = np.cos(theta), np.sin(theta)
        c, s = np.sign(c) * np.abs(c) ** (2 / LENS_EXPONENT), np.sign(s) * np.abs(s) ** (2 / LENS_EXPONENT)
        rim = np.stack([centre[0] + LENS_HALF_WIDTH * width * c,
                        centre[1] + 0.1 * width + LENS_HALF_HEIGHT * width * s,
                        np.full_like(theta, z)], -1)
        rim = _clear_of_face(rim, front)
        parts.append(tube(rim, RIM_RADIUS, closed=True))
        inner_ends.append(_nearest_xy(rim, centre + np.array([-side * LENS_HALF_WIDTH * width, 0.3 * width, 0])))
        outer_ends.append(_nearest_xy(rim, centre + np.array([side * LENS_HALF_WIDTH * width, 0.35 * width, 0])))
    # The bridge: a shallow arch from rim to rim over the nose's bridge, clear of it.
    a, b = inner_ends
    s = np.linspace(0, 1, 16)[:, None]
    mid = np.array([v[lv[NOSE_BRIDGE], 0], max(a[1], b[1]) + 0.25, max(a[2], b[2])])
    bridge = (1 - s) ** 2 * a + 2 * s * (1 - s) * (2 * mid - 0.5 * (a + b)) + s ** 2 * b
    parts.append(tube(_clear_of_face(bridge, front), RIM_RADIUS, closed=False))
    # The temples: back along the side of the head at the rims' top, just outside the skin, to the ear.
    ear_z = 0.5 * (v[lv[234], 2] + v[lv[454], 2]) + 1.0
    for end in outer_ends:
        zs = np.linspace(end[2] - 0.3, ear_z, 14)
        band = m.vertices[np.abs(m.vertices[:, 1] - end[1]) < 0.8]
        same_side = band[np.sign(band[:, 0] - m.skull_centre[0]) == np.sign(end[0] - m.skull_centre[0])]
        dz = np.abs(same_side[None, :, 2] - zs[:, None]) < 0.8
        reach = np.where(dz, np.abs(same_side[None, :, 0] - m.skull_centre[0]), 0.0).max(axis=1)
        x = m.skull_centre[0] + np.sign(end[0] - m.skull_centre[0]) * np.maximum(
            reach + RIM_CLEARANCE + RIM_RADIUS, np.abs(end[0] - m.skull_centre[0]))
        temple = np.concatenate([end[None], np.stack([x, np.full_like(zs, end[1]), zs], -1)])
        parts.append(tube(temple, RIM_RADIUS, closed=False, up=(0.0, 1.0, 0.0)))
    return _join(parts)


# ------------------------------------------------------------------------------------------ the beard

BEARD_THICKNESS = 1.0  # cm along the skin's normals over the jaw and chin, at its fullest
MOUSTACHE_THICKNESS = 0.6  # cm over the upper lip
BEARD_FEATHER = 1.2  # cm from its edge in which the beard thins to nothing
BEARD_TUCK = 0.12  # cm its edge sinks under the skin (no coincident surfaces to z-fight)
MOUTH_MARGIN = 0.35  # cm the mouth's opening is left bare beyond the lips' outline


def beard_weight(head: Mesh, cell: float = 0.05) -> np.ndarray:
    """Per vertex of ``head``, 0 off the beard and rising to 1 :data:`BEARD_FEATHER` inside its edge: in the
    face's frontal projection (x, y), the lower face oval (its landmark vertices from ear to ear under the
    chin) closed above by a line from the sideburns under the cheekbones to the nose's wings and under the
    nose, less the lips' outline (:data:`MOUTH_MARGIN` more); only the skin facing forward or down counts
    (the back of the neck and the mouth's inside do not). Drawn on a ``cell``-cm raster and read per vertex."""
    import cv2

    from basrelief.face.landmarks import FACE_OVAL, LIPS
    from basrelief.relight.template import landmark_vertices

    lv = landmark_vertices("ict")
    v = head.vertices
    oval = list(FACE_OVAL)
    lower = oval[oval.index(454):oval.index(234) + 1]  # ear to ear, under the chin
    side_r, side_l = v[lv[234]], v[lv[454]]
    top = [side_r + np.array([0.3, -1.2, 0]), v[lv[98]] + np.array([-0.9, -0.5, 0]), v[lv[98]] + np.array([0, -0.2, 0]),
           v[lv[2]] + np.array([0, -0.15, 0]), v[lv[327]] + np.array([0, -0.2, 0]),
           v[lv[327]] + np.array([0.9, -0.5, 0]), side_l + np.array([-0.3, -1.2, 0])]
    poly = np.concatenate([v[lv[lower], :2], np.array(top)[:, :2]])
    lo = poly.min(axis=0) - 2.0
    shape = tuple(np.ceil((poly.max(axis=0) + 2.0 - lo) / cell).astype(int)[::-1])  # rows (y), cols (x)
    px = lambda q: np.round((np.asarray(q)[:, :2] - lo) / cell * 16).astype(np.int32)  # noqa: E731 (4 fraction bits)
    region = np.zeros(shape, np.uint8)
    cv2.fillPoly(region, [px(poly)], 1, cv2.LINE_8, 4)
    mouth = np.zeros(shape, np.uint8)
    cv2.fillPoly(mouth, [px(v[lv[list(LIPS)]])], 1, cv2.LINE_8, 4)
    mouth = cv2.dilate(mouth, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * int(MOUTH_MARGIN / cell) + 1,) * 2))
    region &= 1 - mouth
    inside = cv2.distanceTransform(region, cv2.DIST_L2, 5) * cell
    ij = np.clip(np.round((v[:, :2] - lo) / cell).astype(np.int64), 0, np.array(shape[::-1]) - 1)
    w = np.clip(inside[ij[:, 1], ij[:, 0]] / BEARD_FEATHER, 0, 1)
    n = head.vertex_normals
    # Only the skin in front of the ears and facing forward or down: not the nape, not the mouth's inside.
    skin = (v[:, 2] > 0.5 * (side_r[2] + side_l[2]) - 1.0) & ((n[:, 2] > -0.2) | (n[:, 1] < -0.3))
    skin &= np.isin(np.arange(len(v)), np.unique(head.triangles))
    return np.where(skin, w * w * (3 - 2 * w), 0.0)


def beard_mesh(head: Mesh) -> Part:
    """A beard and moustache on ``head``: its own skin in :func:`beard_weight`'s region, offset out along the
    skin's normals by up to :data:`BEARD_THICKNESS` (:data:`MOUSTACHE_THICKNESS` over the upper lip, above the
    mouth), thinning to nothing at the edge and sinking :data:`BEARD_TUCK` under the skin there, so that it
    grows out of the face with no seam; the mouth is left open."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from basrelief.relight.template import landmark_vertices

    w = beard_weight(head)
    v = head.vertices
    lv = landmark_vertices("ict")
    mouth_y = 0.5 * (v[lv[13], 1] + v[lv[14], 1])
    above = np.clip((v[:, 1] - mouth_y) / 0.6, 0, 1)  # 0 below the mouth's line, 1 well above it
    full = BEARD_THICKNESS + (MOUSTACHE_THICKNESS - BEARD_THICKNESS) * above
    offset = full * w - BEARD_TUCK
    keep = (w[head.triangles] > 0).all(axis=1) & (offset[head.triangles] > -BEARD_TUCK).any(axis=1)
    tris = head.triangles[keep]
    # One piece: a patch the region catches apart from the beard (under an ear, by the jaw's angle) is dropped.
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]]])
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(len(v), len(v)))
    _, label = connected_components(graph, directed=False)
    biggest = np.bincount(label[tris[:, 0]]).argmax()
    tris = tris[label[tris[:, 0]] == biggest]
    used = np.unique(tris)
    verts = v[used] + (offset[used])[:, None] * head.vertex_normals[used]
    remap = np.full(len(v), -1, np.int64)
    remap[used] = np.arange(len(used))
    return Part(verts, remap[tris], ("beard",) * len(tris))


# ------------------------------------------------------------------------------------------ the torso

TORSO_HALF_WIDTH, TORSO_HALF_DEPTH, TORSO_HALF_HEIGHT = 2.6, 1.5, 4.0  # skull half-widths
TORSO_TOP_BELOW_CHIN = 0.37  # skull half-widths from the chin down to the top of the shoulders at the neck
SQUARENESS_V, SQUARENESS_H = 1 / 3, 0.85  # superellipsoid exponents: 2 / (vertical, horizontal) power
SHOULDER_SLOPE, CHEST_SLOPE = 0.45, 0.6  # skull half-widths the top drops at the shoulder tips / chest front


def shoulder_top(m: HeadMeasures) -> float:
    """The height of the shoulders' top at the neck (the torso's highest point)."""
    return float(m.chin[1] - TORSO_TOP_BELOW_CHIN * m.half_width)


def _signed_power(c: np.ndarray, e: float) -> np.ndarray:
    return np.sign(c) * np.abs(c) ** e


def torso_mesh(head: Mesh, rows: int = 48, cols: int = 96) -> Part:
    """Shoulders and upper chest under ``head``'s neck, with a stand collar round the neck (see the module)."""
    m = head_measures(head)
    hw = m.half_width
    a, c, b = TORSO_HALF_WIDTH * hw, TORSO_HALF_DEPTH * hw, TORSO_HALF_HEIGHT * hw
    top = shoulder_top(m)
    neck = neck_ring(m, top)
    centre = np.array([neck["centre"][0], top - b, neck["centre"][1] - 0.1 * c])  # the chest a little forward
    eta = np.linspace(-np.pi / 2, np.pi / 2, rows)[:, None]  # latitude, bottom to top
    omega = np.linspace(-np.pi, np.pi, cols, endpoint=False)[None, :]  # longitude about +y
    ce, se = _signed_power(np.cos(eta), SQUARENESS_V), _signed_power(np.sin(eta), SQUARENESS_V)
    x = a * ce * _signed_power(np.sin(omega), SQUARENESS_H)
    z = c * ce * _signed_power(np.cos(omega), SQUARENESS_H)
    y = b * se + np.zeros_like(x)
    # The top is not flat: it drops from the neck to the shoulder tips (trapezius) and towards the chest's
    # front (down to the breastbone's notch), both only over the upper half so the sides stay vertical.
    upper = np.clip(se, 0, None)
    y = y - upper * (SHOULDER_SLOPE * hw * (x / a) ** 2 + CHEST_SLOPE * hw * np.clip(z / c, 0, None) ** 2)
    verts = np.stack([x, y, z], -1).reshape(-1, 3) + centre
    tris = grid_triangles(rows, cols, wrap=True)
    tris = _outward(verts, tris, verts[tris].mean(axis=1) - centre)
    body = Part(verts, tris, ("uniform",) * len(tris))
    return _join([body, collar_tube(m, top, neck)])


def neck_ring(m: HeadMeasures, y: float, bins: int = 64) -> dict:
    """The neck's axis (x, z) about height ``y`` (the middle of the head's vertices in a band above it, below
    the chin) and the head's vertices in cylinder coordinates about it: ``azimuth`` (0 = the front),
    ``radius``, ``height``, with the azimuth ``bins`` the collar is built on."""
    v = m.vertices
    hw = m.half_width
    below_chin = v[:, 1] < m.chin[1] - 0.2 * hw
    sel = v[below_chin & (v[:, 1] > y) & (v[:, 1] < y + 0.5 * hw) & (np.abs(v[:, 0]) < 1.2 * hw)]
    centre = np.array([0.5 * (sel[:, 0].min() + sel[:, 0].max()), 0.5 * (sel[:, 2].min() + sel[:, 2].max())])
    d = v[below_chin][:, [0, 2]] - centre
    return {"centre": centre, "bins": bins, "azimuth": np.arctan2(d[:, 0], d[:, 1]),
            "radius": np.hypot(d[:, 0], d[:, 1]),
            "height": v[below_chin][:, 1]}


def neck_radius(neck: dict, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Per azimuth bin of ``neck`` (``low``, ``high``: (bins,) heights), the neck's largest radius between those
    heights; bins no vertex fell in are interpolated round the ring, then lightly smoothed."""
    bins = neck["bins"]
    k = np.floor((neck["azimuth"] + np.pi) / (2 * np.pi) * bins).astype(np.int64) % bins
    y = neck["height"]
    sel = (y >= low[k]) & (y <= high[k])
    radius = np.zeros(bins)
    np.maximum.at(radius, k[sel], neck["radius"][sel])
    ok = radius > 0
    idx = np.flatnonzero(ok)
    radius[~ok] = np.interp(np.flatnonzero(~ok), idx, radius[idx], period=bins)
    return np.maximum(_smooth_periodic(radius[None, :], 0.0, 1.0)[0], radius - 0.2)


COLLAR_HEIGHT_FRONT, COLLAR_HEIGHT_BACK = 0.05, 0.3  # skull half-widths above the shoulders' top at the neck
COLLAR_DEPTH = 0.4  # skull half-widths the collar reaches down into the shoulders
COLLAR_GAP = 0.7  # cm the collar stands off the neck


def collar_tube(m: HeadMeasures, top: float, neck: dict) -> Part:
    """A stand collar: a wall :data:`COLLAR_GAP` outside the neck (its widest over the wall's height above the
    shoulders) from inside the torso up to its edge (lower in front, as a uniform's collar opens under the chin),
    and a ring from that edge in to just inside the neck at the edge's height (no gap to see through)."""
    hw = m.half_width
    cols = neck["bins"]
    az = -np.pi + (np.arange(cols) + 0.5) * 2 * np.pi / cols
    front = 0.5 * (1 + np.cos(az))
    edge = top + hw * (COLLAR_HEIGHT_BACK + (COLLAR_HEIGHT_FRONT - COLLAR_HEIGHT_BACK) * front)
    bottom = np.full(cols, top - COLLAR_DEPTH * hw)
    # Only over the wall's part above the shoulders: below, the neck's flare into the trapezius is in the torso.
    wall = neck_radius(neck, np.full(cols, top), edge) + COLLAR_GAP
    inner = np.minimum(neck_radius(neck, edge - 0.5, edge + 0.5) - 0.4, wall - 0.2)
    levels, radii = [edge, edge, bottom], [inner, wall, wall]  # rows top to bottom: inner edge, outer edge, bottom
    cx, cz = neck["centre"]
    verts = np.concatenate([np.stack([cx + r * np.sin(az), y, cz + r * np.cos(az)], -1) for y, r in zip(levels, radii)])
    tris = grid_triangles(3, cols, wrap=True)
    out = verts[tris].mean(axis=1) - np.array([cx, 0.0, cz])
    out[:, 1] = 0.0
    # The top ring faces up, the wall out from the neck: each row of cells is oriented on its own.
    row = tris.min(axis=1) // cols  # 0: the ring (inner -> outer edge), 1: the wall (edge -> bottom)
    up = np.broadcast_to([0.0, 1.0, 0.0], (int((row == 0).sum()), 3))
    tris = np.concatenate([_outward(verts, tris[row == 0], up), _outward(verts, tris[row == 1], out[row == 1])])
    return Part(verts, tris, ("collar",) * len(tris))


# ------------------------------------------------------------------------------------------ the bust

def _join(parts: list[Part]) -> Part:
    verts, tris, colours, base = [], [], [], 0
    for p in parts:
        verts.append(p.vertices)
        tris.append(p.triangles + base)
        colours.extend(p.colours)
        base += len(p.vertices)
    return Part(np.concatenate(verts), np.concatenate(tris), tuple(colours))


def _head_part(head: Mesh, m: HeadMeasures) -> np.ndarray:
    """The :data:`PARTS` index (face, scalp or neck) of each of the head's triangles, by where its centroid is:
    the neck below the jaw line (a plane from the chin rising backwards to the ears' lobes), the face in front
    of the ears and below the hairline, the scalp (with the ears) the rest."""
    p = head.vertices[head.triangles].mean(axis=1)
    hw, chin = m.half_width, m.chin
    tall = m.crown[1] - chin[1]
    jaw = chin[1] + 0.45 * (chin[2] - p[:, 2])  # rises 0.45 cm per cm backwards from the chin
    neck = p[:, 1] < jaw
    face = ~neck & (p[:, 2] > m.skull_centre[2] + 0.35 * hw) & (p[:, 1] < chin[1] + 0.72 * tall)
    return np.where(neck, PARTS.index("neck"), np.where(face, PARTS.index("face"), PARTS.index("scalp")))


def _palette(names: list[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A (4, 4 * n) texture of plain colour blocks, and the uv at each block's centre: bilinear sampling
    anywhere within a block's middle gives exactly its colour."""
    tex = np.concatenate([np.broadcast_to(np.asarray(COLOURS[k], np.float32), (4, 4, 3)) for k in names], axis=1)
    uv = {k: np.array([(4 * i + 2) / tex.shape[1], 0.5]) for i, k in enumerate(names)}
    return np.ascontiguousarray(tex), uv


ACCESSORIES = ("cap", "hair", "glasses", "beard")
PROP_PART = {"cap": "cap", "peak": "cap", "uniform": "shoulders", "collar": "collar", "hair": "hair",
             "frame": "glasses", "beard": "beard"}  # palette colour -> PARTS name


def dressed_bust(identity=None, expression=None) -> DressedBust:
    """An ICT head (:func:`~basrelief.heads.models.ict_face` of ``identity`` and ``expression``) in a peaked
    cap and a uniform's shoulders and collar: one mesh, its head's (chin, crown) frame kept, skin, navy cap,
    black peak, dark uniform in a palette texture, and the part of every triangle."""
    return dress(identity, expression, ("cap",))


def dress(identity=None, expression=None, wear=("cap",)) -> DressedBust:
    """An ICT head wearing any of :data:`ACCESSORIES` named in ``wear`` (the cap or the hair, not both: a cap
    is fitted to the scalp, not to hair) over a uniform's shoulders and collar (always): one mesh with the
    head's (chin, crown) frame, each prop in its own plain colour through a palette texture, and the
    :data:`PARTS` index of every triangle. ``wear=()`` is the clean head on its torso."""
    from basrelief.core.errors import ConfigError
    from basrelief.heads.models import ict_face

    wear = tuple(wear)
    unknown = set(wear) - set(ACCESSORIES)
    if unknown or ("cap" in wear and "hair" in wear):
        raise ConfigError(f"cannot dress a head in {wear!r}: any of {ACCESSORIES}, the cap and hair not together")
    head = ict_face(identity, expression)
    m = head_measures(head)
    # The head's neck below the shoulders' top is inside the collar and the torso; its cut base flares out into
    # the trapezius and would poke through the sloping shoulders beside the collar, so it is left out.
    keep = head.vertices[head.triangles].mean(axis=1)[:, 1] >= shoulder_top(m)
    head = Mesh(head.vertices, head.triangles[keep], head.uv, head.tri_uv[keep], name=head.name, frame=head.frame)
    makers = {"cap": cap_mesh, "hair": hair_mesh, "glasses": glasses_mesh, "beard": beard_mesh}
    props = _join([makers[k](head) for k in ACCESSORIES if k in wear] + [torso_mesh(head)])
    names = list(COLOURS)
    tex, block = _palette(names)
    # The head's own uvs (it has no texture, and they span several tiles) all become the skin block's centre.
    uv = np.stack([block[k] for k in names])
    tri_uv = np.repeat(np.array([names.index("skin")] * len(head.triangles) + [names.index(c) for c in props.colours]
                                )[:, None], 3, axis=1)
    nv = len(head.vertices)
    mesh = Mesh(np.concatenate([head.vertices, props.vertices]), np.concatenate([head.triangles, props.triangles + nv]),
                uv, tri_uv, albedo=tex, name="dressed-bust", frame=head.frame)
    part = np.concatenate([_head_part(head, m), [PARTS.index(PROP_PART[c]) for c in props.colours]]).astype(np.int8)
    return DressedBust(mesh, part)


def part_map(bust: DressedBust, face_index: np.ndarray) -> np.ndarray:
    """The :data:`PARTS` index of every pixel of a render (its visible-triangle map, ``Maps.face``), -1 off it."""
    f = np.asarray(face_index)
    return np.where(f >= 0, bust.part[np.clip(f, 0, None)], -1).astype(np.int8)


def bust_framing(bust: DressedBust, rotation: np.ndarray, shape: tuple[int, int], *, chest: float = 2.0,
                 fill: float = 0.96) -> tuple[float, np.ndarray]:
    """The camera of a bust portrait, as (scale, centre) of :func:`~basrelief.heads.raster.default_framing`:
    the part from the cap's top down to ``chest`` chin-to-crown heights below the chin fills ``fill`` of the
    frame's height, centred; the torso runs on out of the frame's bottom edge (and its sides, in a narrow
    frame), as in a photo."""
    v = bust.mesh.vertices
    chin, crown = v[bust.mesh.frame[0], 1], v[bust.mesh.frame[1], 1]
    cam = v[v[:, 1] >= chin - chest * (crown - chin)] @ np.asarray(rotation, np.float64).T
    lo, hi = cam.min(axis=0), cam.max(axis=0)
    scale = fill * shape[0] / max(hi[1] - lo[1], 1e-12)
    centre_cam = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0])
    return float(scale), centre_cam @ np.asarray(rotation, np.float64)  # back to the head frame


# ------------------------------------------------------------------------------------------ photo props
# No geometry yet wears glasses or a beard: these draw them on a photo at its landmarks, so that the parts'
# detectors (basrelief.face.parts) have something to find.

def draw_glasses(photo: np.ndarray, points: np.ndarray, *, rim: float = 0.012, colour=(0.05, 0.05, 0.05)) -> tuple:
    """``(photo with glasses, the frame's pixels)``: a dark elliptical rim round each eye (0.95 x 0.7 eye widths,
    ``rim`` face heights thick) and a bridge between the rims over the nose, drawn anti-aliased at the 468
    landmarks ``points`` (photo pixels)."""
    import cv2

    from basrelief.face.landmarks import LEFT_EYE, RIGHT_EYE

    p = np.asarray(points, np.float64)[:, :2]
    thick = max(1, int(round(rim * np.hypot(*(p[10] - p[152])))))
    drawn = np.zeros(photo.shape[:2], np.float32)
    ends = []
    for eye, (outer, inner), side in ((RIGHT_EYE, (33, 133), 1.0), (LEFT_EYE, (263, 362), -1.0)):
        centre, width = p[list(eye)].mean(axis=0), float(np.hypot(*(p[outer] - p[inner])))
        cv2.ellipse(drawn, (int(centre[0] * 16), int(centre[1] * 16)), (int(0.95 * width * 16), int(0.7 * width * 16)),
                    0, 0, 360, 1.0, thick, cv2.LINE_AA, 4)
        ends.append(centre + np.array([side * 0.95 * width, -0.1 * width]))
    (ax, ay), (bx, by) = ends
    cv2.line(drawn, (int(ax * 16), int(ay * 16)), (int(bx * 16), int(by * 16)), 1.0, thick, cv2.LINE_AA, 4)
    alpha = drawn[..., None]
    out = np.asarray(photo, np.float32) * (1 - alpha) + np.asarray(colour, np.float32) * alpha
    return out.astype(np.float32), drawn > 0.5


def paint_beard(photo: np.ndarray, points: np.ndarray, *, seed: int = 0, dark: float = 0.4) -> tuple:
    """``(photo with a beard, the beard's pixels)``: the face oval below the nose's base, the mouth left out,
    darkened to ``dark`` of its own brown and textured with vertical strands (blurred noise), its edge feathered,
    at the 468 landmarks ``points`` (photo pixels)."""
    import cv2

    from basrelief.face.parts import face_axes, face_oval, lips_region, lower_face

    img = np.asarray(photo, np.float32)
    shape = img.shape[:2]
    p = np.asarray(points, np.float64)[:, :2]
    axes = face_axes(p)
    _, v = axes.grid(shape)
    oval = face_oval(p, shape)
    zone = lower_face(p, axes, oval, v) & oval & ~lips_region(p, shape, 0.01 * axes.unit)
    noise = cv2.GaussianBlur(np.random.default_rng(seed).standard_normal(shape).astype(np.float32), (0, 0), 0.8)
    noise = cv2.GaussianBlur(noise, (1, 7), 0) * 2.5  # strands run down the chin
    soft = cv2.GaussianBlur(zone.astype(np.float32), (0, 0), 0.01 * axes.unit)[..., None]
    # The skin darkened to a brown (its shading kept, as a real beard keeps the jaw's) with the strands over it.
    tint = dark * np.array([1.0, 0.8, 0.65], np.float32)
    hair = np.clip(img * tint * (1 + 0.6 * noise[..., None]), 0, 1)
    return (img * (1 - soft) + hair * soft).astype(np.float32), zone


def lens_inside(parts: np.ndarray) -> np.ndarray:
    """The pixels inside the glasses' rims (photo pixels), the rims and 2 px round them left out."""
    import cv2
    from scipy.ndimage import binary_fill_holes

    frame = (parts == PARTS.index("glasses")).astype(np.uint8)
    filled = binary_fill_holes(cv2.morphologyEx(frame, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)))
    return filled & ~cv2.dilate(frame, np.ones((5, 5), np.uint8)).astype(bool)
