"""What the person wears that the face template has not, given its own shape: glasses as raised frames in front of
the eyes, or left out (``PipelineConfig.glasses``).

The frames are traced on the photo (:func:`traced_frames`): the part finder (``face.parts``) says whether there are
glasses, but its pixels are the dark lines round the eyes, which hold the rims' cast shadows and miss the rims' tops
along the brows. Each rim is the ellipse round its eye along which the photo is darkest, its outline then moved onto
the dark line's middle point by point (a lens need not be an ellipse); the bridge and the temples are the darkest paths
from rim to rim and from each rim outward. On held-out renders of wire glasses as geometry this took the relief in the
wire's region from 0.61 / -0.04 (convexity / detail r) to 0.96 / 0.74 (bench/README.md, "Accessories as geometry").

``keep`` stands the frames on the relief (:func:`raised_frames`) as a medallist models them: rims, a bridge and
temples in front of the face round them, with rounded flanks. ``remove`` paints the traced frames out of the photo
(:func:`painted_out`) and locates the face again on it (:func:`basrelief.relief.locate.locate`): the landmark model,
the part finder, the fitted head and the shading then see no glasses. Made from the photo as it was, a rim's dark
line was read as shading and carved rings into the eyes behind it, worst on a turned face (the tuning faces' wire
glasses at yaw 15: detail r inside the lenses 0.38-0.59 where the clean face's relief has 0.78-0.83; now 0.69-0.82;
bench/README.md, "Accessories as geometry"). Painting the part finder's pixels out did no better (they hold the
rims' cast shadows and miss their tops), and painting the traced frames out of the frame's picture alone did not
either: the landmarks, the parts and the fitted head had already seen the glasses.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from ..face.parts import GLASSES, RIM_LINE, dark_lines

RIM_RISE = 0.15  # a rim stands this share of the relief's depth in front of the face round it (the ideal relief: 0.15)
RIM_REACH = 6.0  # px at 701 wide: "the face round it" is the highest within this of the rim (the brow, the nose)
RIM_SOFT = 1.2  # px at 701 wide: the flanks' roundness (a Gaussian's sigma)
RIM_SAMPLES = 72  # points along a candidate rim
RIM_DARK_SHARE = 30.0  # percentile: a rim is scored by the darkness that 70 % of its points reach at least
RIM_HELD = 0.5  # an ellipse is a rim when that score is this share of the found frame pixels' median darkness
RIM_WIDTH_LEVEL = 0.6  # a rim is as wide as its darkness across it holds this share of its peak
LINE_HELD = 0.45  # a bridge or a temple goes on while its darkness is this share of its rims' at least
# The ellipses searched round an eye, in eye widths (corner to corner): centre offsets across and up, semi-axes.
RIM_OFFSET = 0.35
RIM_ACROSS = (0.55, 1.45)
RIM_UP = (0.4, 1.2)


def glasses_frames(parts, frame_points: np.ndarray, grey: np.ndarray) -> np.ndarray | None:
    """The glasses' frames in the working frame, bool (H, W), or None when the part finder found none (``parts``, a
    :class:`~basrelief.face.parts.Parts` in the working frame, ``grey`` the frame's photo): traced on the photo
    (:func:`traced_frames`), since the finder's pixels hold the rims' cast shadows and miss the rims' tops along the
    brows."""
    if parts is None:
        return None
    found = np.asarray(parts.labels) == GLASSES
    if not found.any():
        return None
    return traced_frames(grey, frame_points, found)


def traced_frames(grey: np.ndarray, frame_points: np.ndarray, found: np.ndarray) -> np.ndarray:
    """The frames, bool (H, W), traced on ``grey`` (the photo in the frame of ``frame_points``): each rim the
    ellipse round its eye along which the photo is darkest (:func:`rim_ellipse`), the bridge and the two temples the
    darkest paths from rim to rim and from each rim outward (:func:`darkest_path`), all drawn as thick as the rims
    are. A rim's cast shadow (lighter, offset, and not all round) and the brow (dark along the rim's top only) score
    below the rim itself. Round an eye where no ellipse holds a dark line the part finder's pixels (``found``) are
    kept as they are, and no temple or bridge is traced from there."""
    from ..face.landmarks import FACE_OVAL
    from ..face.parts import face_axes

    p = np.asarray(frame_points, np.float64)[:, :2]
    axes = face_axes(p)
    # Glasses lie in a band round the eyes across the face: traced on that crop of the frame.
    oval_x = p[list(FACE_OVAL), 0]
    y0, y1 = (int(np.clip(axes.origin[1] + d * axes.unit, 0, grey.shape[0])) for d in (-0.3, 0.25))
    margin = 0.1 * axes.unit
    x0, x1 = (int(np.clip(x, 0, grey.shape[1])) for x in (oval_x.min() - margin, oval_x.max() + margin))
    whole = np.zeros(np.shape(grey), bool)
    if y1 - y0 < 8 or x1 - x0 < 8:
        return found.copy()
    whole[y0:y1, x0:x1] = _traced_in(np.asarray(grey, np.float32)[y0:y1, x0:x1], p - (x0, y0), found[y0:y1, x0:x1],
                                     axes.unit, axes.right, axes.up)
    return whole


def _traced_in(grey: np.ndarray, p: np.ndarray, found: np.ndarray, unit: float, right: np.ndarray,
               upward: np.ndarray) -> np.ndarray:
    """:func:`traced_frames` on a crop (``p`` the landmarks in its pixels, ``unit`` the face's height)."""
    from ..face.landmarks import FACE_OVAL, LEFT_EYE, LEFT_EYE_INNER, LEFT_EYE_OUTER, RIGHT_EYE, RIGHT_EYE_INNER, \
        RIGHT_EYE_OUTER

    if not found.any():
        return found.copy()
    dark = dark_lines(grey, RIM_LINE * unit)  # as the part finder looks for frames
    held = RIM_HELD * float(np.median(dark[found]))
    out = np.zeros(dark.shape, np.uint8)
    rims = []
    for eye, outer, inner in ((RIGHT_EYE, RIGHT_EYE_OUTER, RIGHT_EYE_INNER),
                              (LEFT_EYE, LEFT_EYE_OUTER, LEFT_EYE_INNER)):
        centre, span = p[list(eye)].mean(axis=0), float(np.hypot(*(p[outer] - p[inner])))
        rim = rim_ellipse(dark, centre, span, p[[outer, inner]], right, upward)
        if rim.score >= held:
            rims.append(rim)
        else:  # no rim round this eye holds a line: what was found round it, as it was
            near = np.hypot(*(np.argwhere(found)[:, ::-1] - centre).T) < RIM_ACROSS[1] * span
            out[tuple(np.argwhere(found)[near].T)] = 1
    if not rims:
        return out > 0
    thick = float(np.clip(np.median([r.thickness for r in rims]), 2.0, max(2.0, 0.04 * unit)))
    lines = np.zeros(dark.shape, np.uint8)  # the frames' centre lines, then as wide as the rims
    for r in rims:  # the ellipse is the rim's place; its outline is the line's own (lenses are seldom ellipses)
        _draw(lines, _snapped(dark, *_rim_outline(r), thick, closed=True), closed=True)
    oval_x = p[list(FACE_OVAL), 0]
    rims.sort(key=lambda r: r.centre[0])  # image left first
    middle = float(np.mean(oval_x))
    paths = [darkest_path(dark, r.x_extent[0], oval_x.min(), _rows([r], 1.1, 0.2)) if r.centre[0] < middle else
             darkest_path(dark, r.x_extent[1], oval_x.max(), _rows([r], 1.1, 0.2)) for r in rims]  # the temples
    if len(rims) == 2:
        paths.append(darkest_path(dark, rims[0].x_extent[1], rims[1].x_extent[0], _rows(rims, 1.0, 0.3)))
    score = float(np.mean([r.score for r in rims]))
    for path in paths:
        path = _outside_rims(path, rims, thick)
        kept = _held_from_start(dark, path, LINE_HELD * score, max(3, round(0.03 * unit)))
        if len(kept) > 2:
            _draw(lines, _snapped(dark, kept, _path_normals(kept), thick, closed=False), closed=False)
    # OpenCV draws odd widths only; a frame as wide as it is: within half its width of a centre line
    out[cv2.distanceTransform((lines == 0).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE) <= thick / 2] = 1
    return out > 0


class Rim(NamedTuple):
    centre: np.ndarray  # (x, y) pixels
    across: float  # semi-axis along the eye line, pixels
    up: float  # semi-axis across it
    right: np.ndarray  # the eye line's unit direction (image x right, y down)
    upward: np.ndarray  # across it, towards the forehead
    score: float  # the darkness 70 % of the rim's points reach
    thickness: float  # the dark line's width across the rim, pixels
    x_extent: tuple[float, float]  # the rim's leftmost and rightmost x


def _ellipse_points(centre, across, up, right, upward, theta) -> tuple[np.ndarray, np.ndarray]:
    """Points (..., len(theta)) of ellipses with centres (..., 2), semi-axes ``across`` and ``up`` (...) along the
    face's ``right`` and ``upward`` directions."""
    c, s = np.cos(theta), np.sin(theta)
    x = centre[..., :1] + across[..., None] * c * right[0] + up[..., None] * s * upward[0]
    y = centre[..., 1:] + across[..., None] * c * right[1] + up[..., None] * s * upward[1]
    return x, y


def _sampled(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``image`` at the points (x, y) (any equal shapes), bilinear, 0 off the image."""
    flat = lambda a: np.ascontiguousarray(a.reshape(-1, a.shape[-1]), np.float32)  # noqa: E731  (rows < 2**15)
    return cv2.remap(image, flat(x), flat(y), cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=0).reshape(x.shape)


def rim_ellipse(dark: np.ndarray, centre: np.ndarray, span: float, corners: np.ndarray, right: np.ndarray,
                upward: np.ndarray) -> Rim:
    """The rim round one eye (``centre``, ``span`` px corner to corner, ``corners`` (2, 2) its corners): of the
    ellipses with their axes along the face's (``right``, ``upward``) that hold the eye's corners well inside, the one
    whose darkest 70 % of points are darkest in ``dark`` (a coarse grid of centres and semi-axes, then four rounds of
    a finer one round the best)."""
    theta = np.linspace(0.0, 2 * np.pi, RIM_SAMPLES, endpoint=False)
    lo = np.array([-RIM_OFFSET, -RIM_OFFSET, RIM_ACROSS[0], RIM_UP[0]]) * span
    hi = np.array([RIM_OFFSET, RIM_OFFSET, RIM_ACROSS[1], RIM_UP[1]]) * span
    steps = np.array([7, 7, 9, 9])
    axes = [np.linspace(a, b, n) for a, b, n in zip(lo, hi, steps)]
    step = (hi - lo) / (steps - 1)
    cand = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 4)
    scores = _rim_scores(dark, cand, centre, corners, right, upward, theta)
    best, score = cand[int(np.argmax(scores))], float(scores.max())
    for _ in range(4):  # a grid of three a side round the best, at half the last step
        step = step / 2
        cand = np.clip(best + np.stack(np.meshgrid(*[[-s, 0.0, s] for s in step], indexing="ij"),
                                       axis=-1).reshape(-1, 4), lo, hi)
        scores = _rim_scores(dark, cand, centre, corners, right, upward, theta)
        best, score = cand[int(np.argmax(scores))], float(scores.max())
    c = centre + best[0] * right + best[1] * upward
    x, _ = _ellipse_points(c[None], best[None, 2], best[None, 3], right, upward, theta)
    return Rim(c, float(best[2]), float(best[3]), right, upward, score,
               _line_width(dark, c, best[2], best[3], right, upward, theta), (float(x.min()), float(x.max())))


def _rim_scores(dark, cand, centre, corners, right, upward, theta) -> np.ndarray:
    """Each candidate ellipse's (offset across, offset up, semi-axes) darkness percentile, -inf where it does not
    hold both eye corners within 0.85 of its radius."""
    c = centre + cand[:, :1] * right + cand[:, 1:2] * upward
    x, y = _ellipse_points(c, cand[:, 2], cand[:, 3], right, upward, theta)
    k = int(RIM_DARK_SHARE / 100 * (theta.size - 1))
    scores = np.partition(_sampled(dark, x, y), k, axis=1)[:, k]
    d = corners[None] - c[:, None]  # (N, 2 corners, 2)
    r2 = ((d @ right) / cand[:, 2:3]) ** 2 + ((d @ upward) / cand[:, 3:4]) ** 2
    return np.where(r2.max(axis=1) <= 0.85 ** 2, scores, -np.inf)


def _line_width(dark, c, across, up, right, upward, theta) -> float:
    """The width (px) over which the median darkness across the rim, along its normals, holds
    :data:`RIM_WIDTH_LEVEL` of its peak."""
    n = np.stack([np.cos(theta) / across, np.sin(theta) / up], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    nxy = n[:, :1] * right + n[:, 1:] * upward  # the outward normal in pixels
    x, y = _ellipse_points(c[None], np.array([across]), np.array([up]), right, upward, theta)
    offsets = np.arange(-8.0, 8.01, 0.5)
    px = x[0][None] + offsets[:, None] * nxy[:, 0]
    py = y[0][None] + offsets[:, None] * nxy[:, 1]
    profile = np.median(_sampled(dark, px, py), axis=1)
    return 0.5 * float(np.count_nonzero(profile >= RIM_WIDTH_LEVEL * profile.max()))


def _rim_outline(rim: Rim, n: int = 2 * RIM_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points (n, 2) round a rim's ellipse and their outward unit normals (n, 2)."""
    theta = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    x, y = _ellipse_points(rim.centre[None], np.array([rim.across]), np.array([rim.up]), rim.right, rim.upward, theta)
    n_local = np.stack([np.cos(theta) / rim.across, np.sin(theta) / rim.up], axis=-1)
    normals = n_local[:, :1] * rim.right + n_local[:, 1:] * rim.upward
    return np.column_stack([x[0], y[0]]), normals / np.linalg.norm(normals, axis=-1, keepdims=True)


def _path_normals(path: np.ndarray) -> np.ndarray:
    """Unit normals (N, 2) of an open path's points (its tangent turned a quarter)."""
    t = np.gradient(path, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-9)
    return np.column_stack([-t[:, 1], t[:, 0]])


def _snapped(dark: np.ndarray, points: np.ndarray, normals: np.ndarray, reach: float, closed: bool) -> np.ndarray:
    """``points`` moved along their ``normals`` onto the dark line's middle within ``reach`` px: the centroid of the
    darkness across it above :data:`RIM_WIDTH_LEVEL` of its peak (a cast shadow beside a rim is lighter), the moves
    then evened out along the line (a median of 5 points, then a Gaussian of 2), round it when ``closed``."""
    from scipy.ndimage import gaussian_filter1d, median_filter

    offsets = np.arange(-reach, reach + 1e-6, 0.5)
    px = points[:, :1] + offsets[None] * normals[:, :1]
    py = points[:, 1:] + offsets[None] * normals[:, 1:]
    profile = _sampled(dark, px, py)
    weight = np.maximum(profile - RIM_WIDTH_LEVEL * profile.max(axis=1, keepdims=True), 0.0)
    move = (weight * offsets).sum(axis=1) / np.maximum(weight.sum(axis=1), 1e-9)
    mode = "wrap" if closed else "nearest"
    move = gaussian_filter1d(median_filter(move, 5, mode=mode), 2.0, mode=mode)
    return points + move[:, None] * normals


def _draw(lines: np.ndarray, points: np.ndarray, closed: bool) -> None:
    """A one-pixel line through ``points`` (sub-pixel, OpenCV's 4 fractional bits) into ``lines``."""
    fixed = np.round(points * 16).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(lines, [fixed], closed, 1, 1, cv2.LINE_8, shift=4)


def _rows(rims, above: float, below: float) -> tuple[float, float]:
    """The rows a bridge or temple may take: from ``above`` of the rims' upper semi-axis over their centres to
    ``below`` of it under."""
    cy = float(np.mean([r.centre[1] for r in rims]))
    up = float(np.mean([r.up for r in rims]))
    return cy - above * up, cy + below * up


def darkest_path(dark: np.ndarray, x_from: float, x_to: float, rows: tuple[float, float]) -> np.ndarray:
    """The path (N, 2) of (x, y), one point a column from column ``x_from`` to ``x_to``, that is darkest in all
    (``dark`` summed) among those within ``rows`` that move at most one row a column (dynamic programming, each
    column one vector step)."""
    h, w = dark.shape
    r0, r1 = int(np.clip(np.floor(rows[0]), 0, h - 1)), int(np.clip(np.ceil(rows[1]), 0, h - 1))
    step = 1 if x_to >= x_from else -1
    cols = np.arange(int(round(x_from)), int(round(x_to)) + step, step)
    cols = cols[(cols >= 0) & (cols < w)]
    if len(cols) < 2 or r1 <= r0:
        return np.zeros((0, 2))
    window = dark[r0:r1 + 1][:, cols]  # (rows, columns)
    total = window[:, 0].copy()
    back = np.zeros(window.shape, np.int64)
    idx = np.arange(window.shape[0])
    for k in range(1, window.shape[1]):
        moves = np.stack([np.r_[-np.inf, total[:-1]], total, np.r_[total[1:], -np.inf]])
        choice = np.argmax(moves, axis=0)
        back[:, k] = idx + choice - 1
        total = moves[choice, idx] + window[:, k]
    row = int(np.argmax(total))
    path = np.empty(len(cols), np.int64)
    for k in range(len(cols) - 1, -1, -1):
        path[k] = row
        row = back[row, k]
    return np.column_stack([cols, path + r0]).astype(np.float64)


def _outside_rims(path: np.ndarray, rims, thick: float) -> np.ndarray:
    """The part of ``path`` outside every rim (by half the line's width), the rims' own pixels being the rims'."""
    if not len(path):
        return path
    keep = np.ones(len(path), bool)
    for r in rims:
        d = path - r.centre
        keep &= ((d @ r.right) / (r.across + thick / 2)) ** 2 + ((d @ r.upward) / (r.up + thick / 2)) ** 2 > 1.0
    if not keep.any():
        return path[:0]
    # from the first point outside on, for as long as it stays outside: a path that starts inside a rim leaves it once
    first = int(np.argmax(keep))
    return path[first:][np.cumprod(keep[first:]).astype(bool)]


def _held_from_start(dark: np.ndarray, path: np.ndarray, level: float, window: int) -> np.ndarray:
    """``path`` from its start for as long as its darkness, a running median over ``window`` points, holds
    ``level``: a temple ends where it goes back behind the head, a bridge that is not there is no bridge."""
    if len(path) < window:
        return path[:0]
    d = _sampled(dark, path[:, 0], path[:, 1])
    runs = np.lib.stride_tricks.sliding_window_view(d, window)
    ok = np.median(runs, axis=1) >= level
    if not ok[0]:
        return path[:0]
    end = int(np.argmin(ok)) if not ok.all() else len(ok)
    return path[:end + window - 1]


def raised_frames(heights: np.ndarray, glasses: np.ndarray, mask: np.ndarray, depth: float) -> np.ndarray:
    """The relief (pixel units) with the glasses' frames standing on it: each frame pixel :data:`RIM_RISE` of the
    relief's ``depth`` above the highest of the face within :data:`RIM_REACH` of it (and no higher than the relief's
    highest point), so the rims pass in front of the eye sockets and over the nose, their flanks rounded over
    :data:`RIM_SOFT`. Outside ``mask`` nothing moves."""
    width = heights.shape[1]
    h = np.asarray(heights, np.float32)
    on = glasses & mask
    if not on.any():
        return h
    r = max(1, int(round(RIM_REACH * width / 701)))
    around = cv2.dilate(h, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    # no higher than the relief's own highest point (the nose's tip): the frames do not set its depth
    target = np.maximum(h, np.minimum(around + np.float32(RIM_RISE * depth), h[mask].max()))
    sigma = RIM_SOFT * width / 701
    soft = np.clip(cv2.GaussianBlur(on.astype(np.float32), (0, 0), sigma) * 2.0, 0.0, 1.0)
    target = cv2.GaussianBlur(np.where(on, target, h).astype(np.float32), (0, 0), sigma)
    return np.where(mask, h + soft * np.maximum(target - h, 0.0), h).astype(np.float32)


# Frame pixels: the traced frames are grown by this much before they are painted out (``remove``). 1 against 2 and 3
# on the tuning faces (bench/README.md, "Tuning record": ``PAINT_OUT_GROW``).
PAINT_OUT_GROW = 1


def painted_out(rgb: np.ndarray, frames: np.ndarray, affine: np.ndarray, grow: int = PAINT_OUT_GROW) -> np.ndarray:
    """The photo ``rgb`` (H, W, 3 float in [0, 1]) with the glasses' ``frames`` (bool, in the working frame that the
    2x3 ``affine`` maps the photo onto) painted out: their pixels, grown by ``grow`` frame pixels, brought back into
    the photo and filled from round them (Telea's fast-marching inpainting, on the frames' box alone).

    ``remove`` makes the relief of this photo, landmarks to recovery: a rim's dark line read as shading carved rings
    into the eyes, and the landmark model and the fit saw the glasses (bench/README.md, "Accessories as geometry")."""
    h, w = rgb.shape[:2]
    grown = cv2.dilate(np.asarray(frames, np.uint8),
                       cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow + 1, 2 * grow + 1)))
    back = cv2.warpAffine(grown, cv2.invertAffineTransform(np.asarray(affine, np.float64)[:2]), (w, h),
                          flags=cv2.INTER_NEAREST)
    # A photo larger than the frame: the nearest sampling leaves one-pixel gaps in a thin line; closed here.
    hole = cv2.dilate(back, np.ones((3, 3), np.uint8))
    ys, xs = np.nonzero(hole)
    if not len(ys):
        return rgb
    reach = 8  # the inpainting's radius (3) and its fast march read this far round the hole
    y0, y1 = max(0, ys.min() - reach), min(h, ys.max() + reach + 1)
    x0, x1 = max(0, xs.min() - reach), min(w, xs.max() + reach + 1)
    out = np.array(rgb, np.float32, copy=True)
    box = hole[y0:y1, x0:x1]
    # 8-bit colour (OpenCV's inpainting fills a float image with speckle); only the hole's pixels are taken from it.
    u8 = (np.clip(out[y0:y1, x0:x1], 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    filled = cv2.inpaint(u8, box, 3, cv2.INPAINT_TELEA).astype(np.float32) / 255.0
    out[y0:y1, x0:x1] = np.where(box[..., None] > 0, filled, out[y0:y1, x0:x1])
    return out
