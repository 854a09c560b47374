"""The depth of a whole subject, for the portrait regions: the face template's head where it reaches, a dome
of the silhouette where it does not (hair, ears, neck, shoulders, a collar, an animal), joined without a seam.

The dome is :func:`~basrelief.prior.inflate.inflate` of the subject's silhouette. The two are joined in the
gradient domain (Perez, Gangnet & Blake, "Poisson image editing", SIGGRAPH 2003): the depth's gradient is
the template's where the template is known (no steeper than ``max_slope``: a silhouette's jump stays a steep
flank, not a cliff), blended into the dome's where the template is cut inside the subject, the template's skull
grown out to their outline under hair and headwear and its jaw under a beard (its ball dilation: the surface a mass
of even thickness makes over it), the dome's everywhere else, and the depth is the least-squares surface with
those gradients that is 0 (the flat field) outside the silhouette. So the head stands on the bust at the height the
dome reaches around it, and its own shape - forehead, nose, chin, the steps of the jaw - is the template's. The
Poisson equation is solved on a coarse grid (the low frequencies are what a prior is for) and the template's finer
detail is added back at full resolution where it is known.

Depths are pixel units, larger = nearer the viewer, 0 outside the subject; the prior relief is made from
them by the paper's compression (:func:`basrelief.compress.compress`) like every other prior.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..core.errors import ConfigError
from ..core.geometry import mask_box
from ..core.numerics import blur_reach, forward_gradient, gradient_adjoint, poisson_dirichlet
from .inflate import inflate
from .masked import MaskedLowpass, zero_outside

SOLVE_SIDE = 192  # longer side, pixels, of the grid the Poisson equation is solved on
# Its relative residual (conjugate gradients): the coarse depth within 1e-5 of its peak of the direct solve's, in a
# third of its time (bench/README.md, "Speed (issue 30), stop 46").
SOLVE_RTOL = 1e-4
BLEND_BAND = 6.0  # coarse pixels inside the template's cut over which its gradient gives way to the dome's
EDGE_SLOPE = 1.5  # the dome's largest slope where it meets the field: no gentler than the template head it meets
CUT_DEPTH = 3.0  # coarse pixels: the subject this far inside its silhouette, beyond the template, makes its edge a cut
# The largest reach, a share of the frame's longer side, by which the skull is grown out under hair or headwear
# (:func:`_grown_out`): 67 px at 701x841, more than the bench's heads' 25-40 px, and the ball's cost grows as its
# square (a part's map that takes the background for hair would otherwise grow the skull without end).
SCALP_REACH = 0.08


def poisson_from_gradients(region: np.ndarray, gx: np.ndarray, gy: np.ndarray, rtol: float | None = None
                           ) -> np.ndarray:
    """``h`` on ``region`` whose forward differences best match ``gx`` (``h[r, c+1] - h[r, c]``) and ``gy``
    (``h[r+1, c] - h[r, c]``), with ``h = 0`` on every pixel outside ``region`` (Dirichlet): the 5-point
    Poisson equation ``Laplacian(h) = div(g)`` over ``region``'s pixels, solved directly or, with ``rtol``, by
    conjugate gradients to that residual (:func:`~basrelief.core.numerics.poisson_dirichlet`). (H, W) float64."""
    # G^T g: the negative divergence, backward differences of the forward-difference field
    return poisson_dirichlet(gradient_adjoint(gx[:, :-1], gy[:-1, :]), region, rtol=rtol)


def _forward(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    gx = np.zeros_like(a)
    gy = np.zeros_like(a)
    gx[:, :-1], gy[:-1, :] = forward_gradient(a)
    return gx, gy


def ball_dilation(depth: np.ndarray, known: np.ndarray, radius: float, scale: float = 1.0) -> np.ndarray:
    """The surface ``radius`` away from ``depth`` (H, W, known on ``known``) on its viewer's side: its grey-level
    dilation by a ball (Serra's morphology with a spherical structuring function), less ``radius``, so that a flat
    surface keeps its level. ``radius`` is in grid pixels; depths are in units of ``1 / scale`` grid pixels (a coarse
    grid of a frame's depth, ``scale`` its reduction). It reaches ``radius`` past ``known``'s edge, where it falls
    as the ball's rim; -inf beyond. (H, W) float64."""
    base = np.where(np.asarray(known, bool), np.asarray(depth, np.float64), -np.inf)
    r = int(np.floor(radius))
    if r < 1:
        return base
    h, w = base.shape
    padded = np.pad(base, r, constant_values=-np.inf)
    full = radius / scale  # the ball's radius in the depth's units
    out = base.copy()
    for dy in range(-r, r + 1):  # one shifted copy per offset of the disc: (2r + 1)^2 whole-array maxima, no pixel loop
        for dx in range(-r, r + 1):
            d2 = float(dx * dx + dy * dy)
            if d2 == 0.0 or d2 > radius * radius:
                continue
            lift = np.sqrt(max(radius * radius - d2, 0.0)) / scale - full
            np.maximum(out, padded[r + dy:r + dy + h, r + dx:r + dx + w] + lift, out=out)
    return out


def _grown_out(gx: np.ndarray, gy: np.ndarray, template: np.ndarray, known: np.ndarray, subject: np.ndarray,
               over: np.ndarray, scale: float, limit: float) -> tuple[np.ndarray, np.ndarray]:
    """The join's gradients ``gx``, ``gy`` with the head grown out under what stands on it (``over``: hair and
    headwear on the skull, or a beard on the jaw), on the coarse grid: there they are the template's ball
    dilation's (no steeper than ``limit``), its ball as wide as the median gap between the part's outline (where it
    meets the field) and the template's edge.

    A head under hair is seldom as wide as the hair: the fitted skull's outline lies 25-40 px inside the hair's on
    the bench's heads. The template's steep edge then met the dome's shallow slope inside the hair, and the scalp
    stood as a terrace across it, concave where the hair is convex. Hair and a cap stand off the scalp by about the
    same amount all round, so the surface they make is the skull's offset surface: its dilation by a ball. So does a
    beard on the jaw: without it the jaw turned away inside the beard, sloping down to the beard's outline where the
    beard holds the surface up to it and ends in a steep flank (bench/README.md, "Accessories as geometry")."""
    outline = over & cv2.dilate((~subject).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    if not outline.any() or not known.any():
        return gx, gy
    gap = cv2.distanceTransform((~known).astype(np.uint8), cv2.DIST_L2, 5)[outline]
    radius = min(float(np.median(gap)), SCALP_REACH * max(known.shape))
    if radius < 1.0:
        return gx, gy
    # Only the part's box, grown by the ball, reads or is read: the rest of the grid keeps its gradients.
    box = mask_box(over, int(np.ceil(radius)) + 1)
    grown = ball_dilation(template[box], known[box], radius, scale)
    reach = np.isfinite(grown)
    grown = np.where(reach, grown, 0.0)
    ox, oy = _forward(grown)
    o = over[box]
    use_x = reach & np.roll(reach, -1, axis=1) & (o | np.roll(o, -1, axis=1))
    use_y = reach & np.roll(reach, -1, axis=0) & (o | np.roll(o, -1, axis=0))
    use_x[:, -1] = use_y[-1, :] = False  # np.roll wraps: the box's last column and row have no forward neighbour
    gx, gy = gx.copy(), gy.copy()
    gx[box] = np.where(use_x, np.clip(ox, -limit, limit), gx[box])
    gy[box] = np.where(use_y, np.clip(oy, -limit, limit), gy[box])
    return gx, gy


def _cut_blend(known: np.ndarray, subject: np.ndarray, steep: np.ndarray, band: float) -> np.ndarray:
    """Per coarse pixel, 0-1: how far (over ``band`` pixels) it lies inside the template's coverage ``known`` from
    a *cut* of it: an edge the subject goes on beyond (deeper than :data:`CUT_DEPTH` pixels inside its own
    silhouette) where the template is not ``steep``. A steep edge is the template's own silhouette, its head
    curving away (a mask around a skull may be wider than the template's skull): there it is kept whole."""
    beyond = subject & ~known & (_inside(subject) > CUT_DEPTH)
    near_steep = cv2.dilate(steep.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    cut = known & ~near_steep & cv2.dilate(beyond.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    if not cut.any():
        return np.ones(known.shape, np.float64)
    from_cut = cv2.distanceTransform((~cut).astype(np.uint8), cv2.DIST_L2, 3)
    return np.clip(from_cut / band, 0.0, 1.0)


def _inside(mask: np.ndarray) -> np.ndarray:
    return cv2.distanceTransform(np.pad(mask.astype(np.uint8), 1), cv2.DIST_L2, 3)[1:-1, 1:-1]


def subject_dome(subject: np.ndarray, dome_height: float, edge_slope: float = EDGE_SLOPE) -> np.ndarray:
    """The dome of a subject's silhouette that :func:`portrait_depth` stands the template's head on: its
    :func:`~basrelief.prior.inflate.inflate`, ``dome_height`` at the widest part, meeting the field no steeper than
    ``edge_slope``. (H, W) float32."""
    return inflate(np.asarray(subject, bool), height=dome_height, edge_slope=edge_slope)


def portrait_depth(subject: np.ndarray, template_depth: np.ndarray | None = None,
                   template_mask: np.ndarray | None = None, *, dome_height: float, max_slope: float = 1.5,
                   edge_slope: float = EDGE_SLOPE, mass: np.ndarray | None = None, dome: np.ndarray | None = None,
                   drape: np.ndarray | None = None, scalp: np.ndarray | None = None) -> np.ndarray:
    """The subject's depth (H, W) float32, pixel units, 0 outside ``subject``.

    Parameters
    ----------
    subject : (H, W) bool silhouette of everything the relief holds.
    template_depth, template_mask : the face template's depth (pixel units, larger = nearer) and where it is
        known, in the same frame; None for a subject without a face (then the depth is the dome alone).
    dome_height : the dome's peak (pixel units) at the silhouette's widest part.
    max_slope : the template's slopes (depth per pixel) are clamped to this: steeper is its own silhouette (the
        sides of the head, under the chin). Clamped, not replaced by the dome's slope: the dome is shallow there,
        and a band of it around the head would stand as a concave shoulder inside a convex skull (bench/README.md,
        "Tuning record": ``portrait_depth``).
    edge_slope : the dome's largest slope where it meets the field: as steep as the template's may be, so the
        dome's rim is no gentler than the head it meets.
    mass : (H, W) depth (pixel units) of what stands on the head that the template lacks (hair, headwear, a
        beard: :func:`~basrelief.prior.masses.part_masses`), added to the template's or the dome's; None for none.
    dome : ``subject_dome(subject, dome_height, edge_slope)`` when the caller has made it (beside other work).
    drape : (H, W) bool, a beard's pixels (:func:`~basrelief.prior.masses.beard_region`): there the depth is the
        template's jaw grown out under it to its outline (:func:`_grown_out`, a ball of its own), then hangs from the
        face above (:func:`~basrelief.prior.masses.draped`) before the mass is added; None for none.
    scalp : (H, W) bool, what stands on the scalp (hair, headwear): there the depth is the template's skull grown
        out under it to the part's outline (:func:`_grown_out`); None for none.
    """
    s = np.asarray(subject, bool)
    if s.ndim != 2 or not s.any():
        raise ConfigError("the portrait depth needs a subject silhouette with some pixels in it")
    dome = subject_dome(s, dome_height, edge_slope) if dome is None else dome
    known = None if template_mask is None else np.asarray(template_mask, bool) & s
    if template_depth is None or known is None or not known.any():
        return _with_mass(dome, s, mass)
    template = zero_outside(template_depth, known)

    h, w = s.shape
    k = min(1.0, SOLVE_SIDE / max(h, w))
    small = (max(2, round(w * k)), max(2, round(h * k)))

    # The four fields area-averaged onto the coarse grid in one pass (as channels: half the time of four).
    planes = cv2.resize(cv2.merge([s.astype(np.float32), known.astype(np.float32), template,
                                   np.asarray(dome, np.float32)]), small, interpolation=cv2.INTER_AREA)
    s_down, cover, t_down, dome_down = (planes[..., i].astype(np.float64) for i in range(4))
    s_small = s_down >= 0.5
    # Trust the template a little inside its coverage: where it ends (the cut of the neck) its level is
    # no better than the dome's, and a step there would stand as a shelf. One coarse pixel (4-5 px at 701x841):
    # more would leave a band of dome inside the scalp.
    known_small = cv2.erode((cover >= 0.999).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    t_small = t_down / np.maximum(cover, 1e-6)  # the template's mean depth per coarse pixel
    dx, dy = _forward(dome_down)
    tx, ty = _forward(t_small)
    limit = max_slope / k  # a full-resolution slope, per coarse pixel
    both_x = known_small & np.roll(known_small, -1, axis=1)
    both_y = known_small & np.roll(known_small, -1, axis=0)
    # Where the template ends inside the subject (its cut neck on a bust's chest, its skull under hair or a cap)
    # its level and the dome's differ, and a hard switch of gradients there would stand as a shelf along the cut:
    # its gradient gives way to the dome's over a band inside that edge. Where it ends at its own silhouette (a
    # skull, the cheeks: steep there) it is kept whole up to its edge; blended there, the dome's shallow slope
    # would stand as a concave shoulder inside the skull (bench/README.md, "Tuning record": ``portrait_depth``).
    steep = (both_x & (np.abs(tx) > 0.5 * limit)) | (both_y & (np.abs(ty) > 0.5 * limit))
    w_edge = _cut_blend(known_small, s_small, steep, BLEND_BAND)
    wx, wy = np.minimum(w_edge, np.roll(w_edge, -1, axis=1)), np.minimum(w_edge, np.roll(w_edge, -1, axis=0))
    gx = np.where(both_x, wx * np.clip(tx, -limit, limit) + (1 - wx) * dx, dx)
    gy = np.where(both_y, wy * np.clip(ty, -limit, limit) + (1 - wy) * dy, dy)
    # The head grown out under what stands on it, each with its own ball: hair and headwear over the skull, a beard
    # over the jaw (a beard's outline lies about its thickness outside the fitted jaw's, a hair mass's 25-40 px
    # outside the skull's: one ball for both would be the hair's).
    for over_part in (scalp, drape):
        if over_part is not None and np.any(over_part):
            over = s_small & (cv2.resize(np.asarray(over_part, np.float32), small, interpolation=cv2.INTER_AREA) >= 0.5)
            gx, gy = _grown_out(gx, gy, t_small, known_small, s_small, over, k, limit)
    coarse = poisson_from_gradients(s_small, gx, gy, rtol=SOLVE_RTOL).astype(np.float32)
    depth = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR)
    # The coarse grid's facets would show as terraces: blurred, where the subject is (its box and the blur's reach
    # is all that blur reads, and the frame's edges stay its edges).
    terraces = 0.5 / k
    box = mask_box(s, blur_reach(terraces))
    depth[box] = cv2.GaussianBlur(depth[box], (0, 0), terraces)
    # The template's detail finer than the grid, where it is known: its depth minus its own low-pass; on the known
    # part's box, as far as its blurs reach.
    sigma = 1.0 / k
    box = mask_box(known, blur_reach(sigma))
    kb, tb = known[box], template[box]
    low = MaskedLowpass(kb)(tb, sigma)
    # Faded out over the blur's own reach of the template's edge: there "detail" is the head curving away from
    # its low-pass (up to -max_slope * sigma), and kept it would cut a groove along the scalp inside the hair.
    reach = 2 * int(np.ceil(2 * sigma)) + 1
    inside = cv2.GaussianBlur(cv2.erode(kb.astype(np.uint8), np.ones((reach, reach), np.uint8)).astype(np.float32),
                              (0, 0), sigma)
    detail = np.clip(tb - low, -max_slope * sigma, max_slope * sigma)  # no silhouette jump comes back
    depth[box] += zero_outside(inside * detail, kb)
    depth = zero_outside(np.maximum(depth, np.float32(0.0)), s)
    if drape is not None:
        from .masses import draped

        depth = zero_outside(draped(depth, np.asarray(drape, bool) & s), s)
    return _with_mass(depth, s, mass)


def _with_mass(depth: np.ndarray, subject: np.ndarray, mass: np.ndarray | None) -> np.ndarray:
    """``depth`` with ``mass`` added over ``subject`` (0 off it), float32."""
    if mass is None:
        return np.asarray(depth, np.float32)
    return zero_outside(depth + np.maximum(np.asarray(mass, np.float32), np.float32(0.0)), subject)
