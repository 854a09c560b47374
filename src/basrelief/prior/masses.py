"""Shapes for the portrait's parts the head template lacks (issue 26, step 2): hair and headwear stand on the
scalp as masses with their own outline, a beard or moustache on the jaw and the lip.

The template head is bald: without these, hair and a cap become the skull (or the dome of the silhouette beyond
it) and the likeness is lost. Each mass is added to the portrait depth (:func:`~basrelief.prior.portrait.
portrait_depth`) where the parts map (:mod:`basrelief.face.parts`) says so; all sizes are fractions of the face's
height (its forehead landmark to its chin, :class:`~basrelief.face.parts.FaceAxes`'s ``unit``), so they hold at
any scale:

* the *shell*: hair and headwear together are an even layer over the skull, :data:`HAIR_SHELL` (hair) or
  :data:`SHELL` (headwear: cloth on the scalp) face heights thick well inside the part's outline, rising to it
  over :data:`SHELL_RAMP` from its boundary with skin (the temples, above the ears) and falling to the field no
  steeper than :data:`EDGE_SLOPE` at the silhouette. Even, not a dome: an
  inflation of the part's own mask (:func:`~basrelief.prior.inflate.inflate`) is thickest along the middle of a
  cap's crescent and stands as a ridge where a peak meets the crown, which is a crease (bench_capped_bust.py on
  identities 6104-6109: the cap's curvature agreement 0.82 with the dome, 0.83 with the even shell, its convex
  share 0.89 and 0.93);
* the *lip*: where the part lies over the face (the skin is just below it along the face's own up axis: a fringe
  over the brow, a cap's band or its peak over the eyes) its edge is a step, not a slope: the mass stands
  :data:`LIP` (headwear) or :data:`FRINGE` (hair) face heights out there and gives way to the shell over
  :data:`LIP_WIDTH` face heights above the edge (``1 - smoothstep``: convex at the edge, concave where it meets the
  shell, as a peak meets a cap's crown). The band under a peak in the photo is its shadow, not a groove: the peak
  stands out over it. Where the photo shows the line along which a peak meets its crown (:func:`visor_width`), the
  headwear's lip gives way over :data:`VISOR_LIP` times that height instead;
* the *beard*: an even layer over the beard's and moustache's mask, :data:`BEARD_MASS` face heights thick, rising
  to it over :data:`BEARD_RAMP` from the skin round it (the cheeks, the lips: a beard stands out round the mouth),
  on a depth that hangs from the chin (:func:`draped`, which :func:`~basrelief.prior.portrait.portrait_depth`
  applies): under the chin the head turns back to the neck, a beard does not.

Depths are pixel units, larger = nearer, as the portrait depth's; the masses are (H, W) float32, 0 off their parts.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..core.geometry import mask_box
from ..core.numerics import blur_reach, smoothstep
from ..face.parts import BACKGROUND, BEARD, FACE, GLASSES, HAIR, HEADWEAR, face_axes
from .masked import zero_outside

# Face heights: headwear's thickness, well inside its outline (0.6 cm: a cap's cloth). The skull grown out under it
# (prior.portrait) already reaches the cap's outline; at 0.05 (stop 42) the two stood the crown too high.
SHELL = 0.035
HAIR_SHELL = 0.08  # face heights: hair's (1.4 cm on a face 17 cm from forehead to chin: hair stands off the scalp)
LIP = 0.12  # face heights: how far headwear stands out at its edge over the face (a cap's peak over the eyes)
FRINGE = 0.05  # face heights: how far hair stands out at its edge over the face (a fringe over the brow)
LIP_WIDTH = 0.10  # face heights above that edge over which the lip gives way to the shell
VISOR_SEARCH = (0.04, 0.25)  # face heights above headwear's edge where the photo may show its peak meet its crown
VISOR_STEP = 0.05  # the least change of log lightness between two rows that is such a line
VISOR_LIP = 1.25  # the peak's lip gives way to the crown over this many times the height the photo shows
BEARD_MASS = 0.025  # face heights: a beard's thickest
# Face heights over which a beard rises from the skin round it (its cheeks' edge, the lips): 0.06, with the masses'
# steeper rim (stop 43), where 0.04 was chosen on three tuning heads before (bench/README.md, "Tuning record").
BEARD_RAMP = 0.06
BEARD_FALL = 0.6  # depth per pixel: how fast a beard's front falls back below the chin it hangs from
# The masses' largest slope (depth per pixel) where a shell or a beard falls to the field at the silhouette: as steep
# as the portrait's dome and the template's clamp (prior.portrait), so a mass's outline stands as crisp as the head's;
# at 1.0 its rim was a soft foot, concave a few pixels inside the hair's outline where the truth is convex
# (bench/README.md, "Tuning record": the masses' edge slope).
EDGE_SLOPE = 1.5
OVER = 0.02  # face heights: skin this far below a part's pixel (along the face's up axis) puts it on the face's edge
SHELL_RAMP = 0.05  # face heights over which the shell rises from the skin it ends on to its full thickness
LIP_SOFT = 0.012  # face heights: the Gaussian that rounds the lip's step
# face heights: the same for headwear's lip, a cap's peak. Tuning faces 6104-6109 (both turns): the cap's region
# 0.878 / 0.49 to 0.880 / 0.50 and the face under the cap 0.877 / 0.50 to 0.888 / 0.53 against LIP_SOFT's; one
# sharper lip for hair too cost the face under a fringe 0.926 / 0.70 to 0.919 / 0.68 (bench/README.md, "Tuning
# record": the bust and the portrait prior).
PEAK_SOFT = 0.004
OUTLINE_SOFT = 0.04  # face heights: the Gaussian that smooths the parts' outlines first (a ragged hairline stood as a
# crack across the camera man's brow at 0.015)


def smoothed(mask: np.ndarray, sigma: float) -> np.ndarray:
    """``mask`` with its outline smoothed: its Gaussian blur (``sigma`` pixels) over one half. The blur runs on the
    mask's box grown by its reach (a part is a fraction of the frame): beyond that reach the blur is 0."""
    if not mask.any() or sigma < 0.5:
        return mask
    box = mask_box(mask, blur_reach(sigma))
    out = np.zeros(mask.shape, bool)
    out[box] = cv2.GaussianBlur(mask[box].astype(np.float32), (0, 0), sigma) > 0.5
    return out


def _shifted(mask: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """``mask`` moved by (``dx``, ``dy``) pixels (nearest; nothing comes in at the frame's edges)."""
    m = np.asarray(mask, np.uint8)
    shift = np.float32([[1, 0, dx], [0, 1, dy]])
    return cv2.warpAffine(m, shift, m.shape[::-1], flags=cv2.INTER_NEAREST, borderValue=0).astype(bool)


def over_face_edge(part: np.ndarray, skin: np.ndarray, up: np.ndarray, reach: float) -> np.ndarray:
    """The pixels of ``part`` with ``skin`` within ``reach`` pixels below them along the face's ``up`` (a unit
    vector in image coordinates, x right and y down): its edge over the face, (H, W) bool."""
    step = -np.asarray(up, np.float64) * reach  # from a part pixel towards the chin
    below = _shifted(skin, -step[0], -step[1])  # skin moved up by the reach: it lands on the part's edge over it
    # Half way as well, so a thin part is not skipped over.
    below |= _shifted(skin, -0.5 * step[0], -0.5 * step[1])
    return part & below


def shell_plateau(part: np.ndarray, background: np.ndarray, thickness: float | np.ndarray, ramp: float,
                  edge_slope: float) -> np.ndarray:
    """A cloth's or hair's even thickness over ``part``: ``thickness`` everywhere but within ``ramp`` pixels of
    its boundary with anything but the ``background`` (the skin it ends on), where it falls to 0 by a smoothstep,
    and along the background (the silhouette), where it falls to 0 no steeper than ``edge_slope``; (H, W)
    float32, smoothed over a quarter of ``ramp``. ``thickness``: one, or one per pixel (H, W)."""
    inside = np.pad(part, 1).astype(np.uint8)
    # Distance to the nearest pixel off the part that is not background (the frame's edge counts as background).
    ends = np.pad(~part & ~background, 1, constant_values=False)
    d_skin = cv2.distanceTransform((~ends).astype(np.uint8), cv2.DIST_L2, 3)[1:-1, 1:-1]
    d_any = cv2.distanceTransform(inside, cv2.DIST_L2, 3)[1:-1, 1:-1]
    thickness = np.asarray(thickness, np.float32)
    level = smoothstep(d_skin / max(ramp, 1e-6)) * np.minimum(1.0, d_any * edge_slope / np.maximum(thickness, 1e-6))
    out = np.where(part, thickness * level, 0.0).astype(np.float32)
    return cv2.GaussianBlur(out, (0, 0), max(0.25 * ramp, 0.5))


def lip_profile(part: np.ndarray, edge: np.ndarray, width: float) -> np.ndarray:
    """0-1 over ``part``: 1 at its ``edge`` pixels, giving way to 0 over ``width`` pixels from them
    (``1 - smoothstep`` of the distance), 0 elsewhere; (H, W) float32."""
    if not edge.any():
        return np.zeros(part.shape, np.float32)
    d = cv2.distanceTransform((~edge).astype(np.uint8), cv2.DIST_L2, 3)
    t = d / max(width, 1e-6)
    return np.where(part, 1.0 - smoothstep(t), 0.0).astype(np.float32)


def visor_width(grey: np.ndarray, hat: np.ndarray, edge: np.ndarray, unit: float) -> float | None:
    """How far above headwear's edge over the face the photo shows where its peak meets its crown (pixels), or None
    where it shows no such line: per column of the edge, the row above it (:data:`VISOR_SEARCH` face heights) where
    the photo's log lightness changes most along the column, the median over the columns. A peak and its crown differ in
    colour or turn from each other; a beanie's band shows no line at all, and a steady gradient no step."""
    # In log lightness: a navy crown over a black peak differs by little in a photo's linear values, by much as a ratio
    g = np.log(cv2.GaussianBlur(np.asarray(grey, np.float32), (0, 0), 1.5) + np.float32(0.02))
    step = np.abs(np.diff(g, axis=0))  # step[y] between rows y and y + 1
    h, _ = g.shape
    ys, xs = np.nonzero(edge)
    if len(xs) < 8:
        return None
    lowest = np.full(edge.shape[1], -1)
    np.maximum.at(lowest, xs, ys)
    cols = np.nonzero(lowest >= 0)[0]
    near, far = VISOR_SEARCH[0] * unit, VISOR_SEARCH[1] * unit
    offsets = np.arange(int(np.ceil(near)), int(far) + 1)
    rows = lowest[cols][None, :] - offsets[:, None]  # (offsets, columns)
    valid = (rows >= 0) & hat[np.clip(rows, 0, h - 1), cols[None, :]]
    profile = np.where(valid, step[np.clip(rows, 0, h - 2), cols[None, :]], 0.0)
    best = profile.max(axis=0)
    strong = best > VISOR_STEP
    if strong.sum() < max(8, 0.3 * len(cols)):
        return None
    return float(np.median(offsets[np.argmax(profile[:, strong], axis=0)]))


def part_masses(labels: np.ndarray, frame_points: np.ndarray, *, shell: float = SHELL, hair_shell: float = HAIR_SHELL,
                lip: float = LIP, fringe: float = FRINGE, lip_width: float = LIP_WIDTH, beard: float = BEARD_MASS,
                photo: np.ndarray | None = None) -> np.ndarray:
    """The masses of hair, headwear and a beard (see the module) for the parts' ``labels`` (H, W, indices of
    :data:`~basrelief.face.parts.PART_NAMES`) of a face whose landmarks are ``frame_points`` (468, 2+), both in
    the working frame: (H, W) float32 depth (pixel units) to add to the portrait's, 0 where no such part is.
    The sizes are in face heights.

    The shell and the lip are made on the parts' box, grown by as far as their blurs and distances reach
    (:func:`_reach`): the same numbers as over the whole frame, at a quarter of the cost on a bust."""
    lab = np.asarray(labels)
    out = np.zeros(lab.shape, np.float32)
    hair, hat, whiskers = lab == HAIR, lab == HEADWEAR, lab == BEARD
    if not (hair.any() or hat.any() or whiskers.any()):
        return out
    axes = face_axes(frame_points)
    unit = axes.unit
    box = mask_box(hair | hat | whiskers, _reach(unit, max(shell, hair_shell), lip_width, beard))
    lb = lab[box]
    hair, hat, whiskers = hair[box], hat[box], whiskers[box]
    # The parts' outlines smoothed: a ragged hairline would stand as a ragged cliff.
    hat = smoothed(hat, OUTLINE_SOFT * unit)
    top = smoothed(hair | hat, OUTLINE_SOFT * unit) & (lb != BACKGROUND)
    whiskers = smoothed(whiskers, OUTLINE_SOFT * unit)
    ob = out[box]
    if top.sum() >= 16:
        if max(shell, hair_shell) > 0:
            # Each part's own thickness, passing from one to the other where hair shows under a cap's edge.
            thick = cv2.GaussianBlur(np.where(hat, np.float32(shell * unit), np.float32(hair_shell * unit)), (0, 0),
                                     0.5 * SHELL_RAMP * unit)
            ob += shell_plateau(top, lb == BACKGROUND, thick, SHELL_RAMP * unit, EDGE_SLOPE)
        skin = (lb == FACE) | (lb == GLASSES)
        edge = over_face_edge(top, skin, axes.up, OVER * unit)
        if edge.any() and max(lip, fringe) > 0:
            # Each part's own lip: a cap's peak stands further out than a fringe.
            reach = lip_profile(top, edge, lip_width * unit)
            visor = None if photo is None or not hat.any() else visor_width(np.asarray(photo)[box], hat, edge & hat,
                                                                             unit)
            if visor is not None:  # a peak's lip reaches up to where the photo shows it meeting the crown
                reach = np.where(hat, lip_profile(top, edge, VISOR_LIP * visor), reach)
            level = np.where(hat, np.float32(lip * unit), np.float32(fringe * unit))
            step = reach * level
            # Only what stands out beyond the shell: the lip is the mass's edge, not a second layer over it.
            step = np.maximum(step - ob, np.float32(0.0))
            # A cap's peak is a thin, stiff edge, a fringe's is soft: each lip rounded by its own Gaussian, the two
            # blended by the headwear's share round the seam where hair shows under a cap.
            soft = cv2.GaussianBlur(step, (0, 0), LIP_SOFT * unit)
            if hat.any():
                peak = np.clip(cv2.GaussianBlur(hat.astype(np.float32), (0, 0), LIP_SOFT * unit), 0.0, 1.0)
                soft += peak * (cv2.GaussianBlur(step, (0, 0), PEAK_SOFT * unit) - soft)
            step = soft
            ob += zero_outside(step, top)
    if whiskers.sum() >= 16 and beard > 0:
        # An even layer, as hair is: a dome of the beard's mask was thinnest where it meets the lips, and the
        # template's lips stood out of it where a beard stands out round them.
        ob += shell_plateau(whiskers, lb == BACKGROUND, beard * unit, BEARD_RAMP * unit, EDGE_SLOPE)
    out[box] = zero_outside(ob, top | whiskers)  # the blurs kept to the parts' own pixels
    return out


def _reach(unit: float, shell: float, lip_width: float, beard: float = BEARD_MASS) -> int:
    """Pixels beyond the raw parts' box that :func:`part_masses` reads or writes: the outline's blur grows a part
    by at most its reach; beyond the grown part, the shell's and the lip's distances matter only up to where they
    saturate (the ramps, the shell's and the beard's rise at ``EDGE_SLOPE``, the lip's width, the step onto the
    face), and a blur of a field that is 0 off the part reads its mirror at the box's edge only if the part is
    within twice its reach of it."""
    outline = blur_reach(OUTLINE_SOFT * unit)
    far = max(SHELL_RAMP, BEARD_RAMP, max(shell, beard) / EDGE_SLOPE, lip_width, OVER) * unit
    blurs = max(blur_reach(max(0.25 * max(SHELL_RAMP, BEARD_RAMP) * unit, 0.5)), blur_reach(LIP_SOFT * unit))
    return outline + max(outline, 2 * blurs, int(np.ceil(far))) + 2


def beard_region(labels: np.ndarray, frame_points: np.ndarray) -> np.ndarray | None:
    """The beard's and moustache's pixels as :func:`part_masses` shapes them (their outline smoothed), or None
    where the parts map has none."""
    whiskers = np.asarray(labels) == BEARD
    if whiskers.sum() < 16:
        return None
    return smoothed(whiskers, OUTLINE_SOFT * face_axes(frame_points).unit)


def draped(depth: np.ndarray, part: np.ndarray, fall: float = BEARD_FALL) -> np.ndarray:
    """``depth`` where a beard hangs (``part``) no lower than the face above it carried down the frame's columns,
    falling back by ``fall`` per pixel: under the chin the template's head turns back to the neck, but a beard
    hangs on in front of it, and its lower outline is a ledge over the neck (on held-out renders the truth stays at
    the chin's height over the beard's last 15-20 px where the head alone fell to the neck's). The frame is upright
    (the alignment levels the eyes), so down the columns is down the face. A vector step per row of the part's
    box."""
    part = np.asarray(part, bool)
    if not part.any():
        return depth
    rows = np.nonzero(part.any(axis=1))[0]
    cols = np.nonzero(part.any(axis=0))[0]
    y0, y1, x0, x1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    out = np.array(depth, np.float32, copy=True)
    d, m = out[y0:y1, x0:x1], part[y0:y1, x0:x1]
    carried = np.where(m[0], d[0], -np.inf).astype(np.float32)
    for k in range(1, d.shape[0]):
        carried = np.where(m[k], np.maximum(d[k], carried - np.float32(fall)), -np.inf).astype(np.float32)
        d[k] = np.where(m[k], carried, d[k])
    return out
