"""Hair and beard as a medallist carves them (issue 26, step 3): strands that follow the hair's flow.

The masses (:mod:`.masses`) give hair and a beard their volume; smooth, they read as a bald head in a helmet or a
plastic chin. A sculptor cuts them into strands: parallel ridges and grooves, evenly spaced, running the way the
hair runs. Here the strands are grown, not copied:

* the *flow* is the hair's own, as the NPR reads every line (:func:`~basrelief.npr.flow.flow_and_coherence`, the
  structure tensor's tangent), smoothed over :data:`FLOW_SCALE` strand spacings so that it follows a lock's sweep
  rather than a single hair. Where the photo shows no such flow (a smooth, dark bob: the tensor's coherence low),
  the hair falls from the crown, :data:`CROWN` face heights above the eyes;
* the *strands* start from the photo's own fine texture at the strand's scale (and a faint grating where it has
  none), and :data:`PASSES` times each is drawn out along the flow (a Gaussian along its curves,
  :func:`~basrelief.npr.lines.along_curves`, the FDoG's second pass, the curves traced once), cut to the strand's
  band (a difference of Gaussians) and evened out (``tanh`` of the value over its local RMS); what the evening leaves
  coarser than a strand (its blur over :data:`UNDULATION` spacings) is taken off, so the strands cut the mass
  without reshaping it. What comes out is a ridge-and-groove pattern :data:`STRAND_SPACING` apart with unit swing,
  the same on every run: the photo decides where the strands lie, not how bright they are; no noise, no albedo;
* the *depth*: :data:`STRAND_SHARE` of the relief's depth from groove to ridge, faded in over :data:`EDGE_FADE`
  face heights from the part's edge, so the outline stays the mass's.

Sizes are in face heights (its forehead landmark to its chin), so they hold at any scale of the face in the frame.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..core.geometry import mask_box
from ..core.numerics import smoothstep

STRAND_SPACING = 0.032  # face heights from one strand's ridge to the next: 7 px on the astronaut in the 701-px frame
# Of the relief's depth, groove to ridge: 0.84 px at 50:1 (0.06 mm on a 50 mm medal 1 mm deep). Still cut clearly on
# the astronaut and the camera man; at 0.09 the strands' ridges raised the hair, most often the relief's highest part,
# and the relief scaled to its depth gave the face less of it; they also cost the hair's and the beard's regions
# their convexity and detail on the tuning heads (bench/README.md, "Tuning record": the strands).
STRAND_SHARE = 0.06
FLOW_SCALE = 0.9  # strand spacings: the structure tensor's smoothing (a lock's sweep, not a single hair)
STRAND_LENGTH = 1.2  # strand spacings: the Gaussian along the flow that draws the strands out at each pass
GRATING = 0.05  # the grating that starts strands where the photo shows no texture, against the texture's unit swing
STEP = 0.28  # strand spacings per step along the flow's curves (2 px on the astronaut)
PASSES = 4  # draw-out passes: 4 and 5 looked alike on the astronaut and the camera man, and 4 costs less
COHERENT = (0.2, 0.7)  # the tensor's coherence from which the photo's flow starts to count, and fully counts
CROWN = 0.9  # face heights above the eyes' mid-point: where hair falls from where the photo shows no flow
EDGE_FADE = 0.04  # face heights over which the strands fade in from the part's edge
UNDULATION = 0.2  # strand spacings: the Gaussian whose blur of the strands is taken off (their swells, not strands)


def hair_flow(grey: np.ndarray, crown: np.ndarray, spacing: float, origin: tuple[int, int] = (0, 0)):
    """The hair's flow over ``grey`` (a box of the frame whose top-left pixel is ``origin`` = (row, col)): the photo's
    flow where it runs one way, falling away from ``crown`` (x, y frame pixels) where it does not; two contiguous
    float32 planes (x, y) of unit tangents."""
    from ..npr.flow import flow_and_coherence

    tx, ty, coherence = flow_and_coherence(np.asarray(grey, np.float32), FLOW_SCALE * spacing)
    h, w = grey.shape
    ys, xs = np.mgrid[origin[0]:origin[0] + h, origin[1]:origin[1] + w].astype(np.float32)
    fx, fy = xs - np.float32(crown[0]), ys - np.float32(crown[1])
    r = np.sqrt(fx * fx + fy * fy) + np.float32(1e-6)
    fx /= r
    fy /= r
    # A tangent and its opposite are one flow: the photo's is turned to agree with the fall before the two are mixed.
    turn = np.where(tx * fx + ty * fy < 0, np.float32(-1.0), np.float32(1.0))
    c = np.clip((coherence - COHERENT[0]) / (COHERENT[1] - COHERENT[0]), 0.0, 1.0)
    mx, my = c * turn * tx + (1 - c) * fx, c * turn * ty + (1 - c) * fy
    n = np.sqrt(mx * mx + my * my) + np.float32(1e-6)
    return np.ascontiguousarray(mx / n, np.float32), np.ascontiguousarray(my / n, np.float32)


def strand_pattern(grey: np.ndarray, flow: tuple[np.ndarray, np.ndarray], spacing: float, where: np.ndarray,
                   passes: int = PASSES) -> np.ndarray:
    """Ridges (+1) and grooves (-1) ``spacing`` pixels apart along ``flow``, grown from ``grey``'s texture at that
    scale (see the module), over ``where`` (H, W bool; what is off it is drawn out no further): (H, W) float32 in
    [-1, 1]."""
    from ..npr.lines import along_curves, flow_curves, flow_weights

    # The band: a difference of Gaussians sigma and 2 sigma, whose strongest wavelength is 2 pi sqrt(3 / ln 16) sigma,
    # 6.5 sigma: the ridges come out ``spacing`` apart.
    sigma = spacing / 6.5
    window = 2 * int(round(1.2 * spacing)) + 1  # the RMS's box: a couple of strands either way
    idx = np.flatnonzero(where)
    step = STEP * spacing
    n_steps, weights = flow_weights(STRAND_LENGTH * spacing, step)
    curves = flow_curves(*flow, idx, n_steps, step)  # every pass draws out along the same curves: traced once

    def drawn_out(a):
        out = a.copy()
        out.ravel()[idx] = along_curves(a, curves, weights)
        return out

    def band(a):
        return cv2.GaussianBlur(a, (0, 0), sigma) - cv2.GaussianBlur(a, (0, 0), 2.0 * sigma)

    def evened(a):
        rms = np.sqrt(cv2.blur(a * a, (window, window))) + np.float32(1e-4)
        return np.tanh(np.float32(1.5) * a / rms)

    # The photo's own texture at the strand's scale decides where the strands lie; a faint grating both ways starts
    # them where the photo has none (a smooth, dark bob; a flat render), so no part of the hair is left bare.
    h, w = grey.shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32) * np.float32(2.0 * np.pi / spacing)
    start = evened(band(np.asarray(grey, np.float32))) + np.float32(GRATING) * (np.sin(xs) + np.sin(ys))
    s = evened(band(start))
    for _ in range(passes):
        s = evened(band(drawn_out(s)))
    # What the evening leaves coarser than a strand (swells a few strands wide, brighter rims along the part's edge)
    # is no strand: it would reshape the mass under them, and the photo's hair shows no such form (measured: the
    # swells' smoothed Laplacian correlated -0.3 with the true hair's). Taken off, and the strands' own swing restored.
    u = UNDULATION * spacing
    keep = np.float32(1.0 - np.exp(-2.0 * (np.pi * u / spacing) ** 2))  # the blur's loss at the strand's spacing
    return np.clip((s - cv2.GaussianBlur(s, (0, 0), u)) / keep, -1.0, 1.0).astype(np.float32)


def carved_strands(grey: np.ndarray, region: np.ndarray, eyes: np.ndarray, up: np.ndarray, unit: float,
                   relief_depth: float) -> np.ndarray:
    """Strands to add to a relief over ``region`` (H, W bool: the hair and the beard), from the grey photo in the
    frame ``grey``, for a face whose eyes' mid-point is ``eyes`` (x, y pixels), whose ``up`` (a unit vector, image
    coordinates) points to the forehead and whose height is ``unit`` pixels, on a relief ``relief_depth`` pixels
    deep: (H, W) float32 heights, 0 off the region."""
    region = np.asarray(region, bool)
    out = np.zeros(region.shape, np.float32)
    spacing = STRAND_SPACING * unit
    if region.sum() < 16 or spacing < 4.0:  # no hair, or strands finer than the frame's pixels can carve
        return out
    box = mask_box(region, int(np.ceil(3 * spacing)) + 8)  # what the blurs and the flow's curves read round it
    g, m = np.asarray(grey, np.float32)[box], region[box]
    crown = np.asarray(eyes, np.float64) + CROWN * unit * np.asarray(up, np.float64)
    flow = hair_flow(g, crown, spacing, (box[0].start, box[1].start))
    # The strands are drawn out only on the part and a strand spacing round it: the rest of the box feeds the blurs.
    near = cv2.dilate(m.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=int(np.ceil(spacing))).astype(bool)
    pattern = strand_pattern(g, flow, spacing, near)
    inside = cv2.distanceTransform(np.pad(m, 1).astype(np.uint8), cv2.DIST_L2, 3)[1:-1, 1:-1]
    fade = smoothstep(inside / (EDGE_FADE * unit))  # 0 at the part's edge
    out[box] = np.float32(0.5 * STRAND_SHARE * relief_depth) * fade * pattern
    return out
