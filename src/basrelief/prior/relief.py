"""A landmark-fitted face prior for the low frequencies of the relief (the ``fused`` method).

Shape from shading from one image gets the fine detail right and drifts in the low frequencies: a
tilt from forehead to chin, a cheek that sags, a face too flat or bulging. Integration turns a tiny
bias in every slope into a large error in height. A face's coarse shape, on the other hand, is
known well once its 468 landmarks are: it is a face. The fused method takes each from where it is
reliable:

* the prior: the template head's depth (the ICT mean face by default, :func:`~basrelief.relight.template.template_maps`)
  compressed to a bas-relief like the training data (:func:`~basrelief.compress.compress`) and warped
  onto the photo's landmarks with the dense alignment's maps (the same piecewise-affine warp that
  moves the relighting template), or the landmarks' own z interpolated over the face;
* the detail: the recovered relief (SFS or PS) minus its own low-pass;
* fused = lowpass_sigma(prior) + gain * (recovered - lowpass_sigma(recovered)), the low-pass a
  mask-aware (normalised-convolution) Gaussian so the silhouette does not pull heights down,
  then scaled to the exact width:depth ratio.

All heights are pixel units, larger = nearer the viewer, 0 off the mask.
"""

from __future__ import annotations

import functools
import inspect

import cv2
import numpy as np

from ..config import WIDTH_TO_DEPTH
from ..core.errors import ConfigError
from ..core.geometry import mask_box
from ..core.numerics import blur_reach
from ..shape.scale import scale_to_ratio
from ..variants import DEFAULT_REGION
from .masked import MaskedLowpass, same_mask, zero_outside

_TINY = 1e-6


def masked_lowpass(h: np.ndarray, mask: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian low-pass of ``h`` over ``mask`` by normalised convolution: G*(h m) / G*(m)
    (:func:`~basrelief.core.numerics.masked_gaussian`'s, computed on the mask's box).

    Only foreground pixels contribute, each output is a weighted mean of foreground heights (so a
    plane stays a plane up to the silhouette and a constant stays that constant). Returns (H, W)
    float32, 0 off the mask.
    """
    h = np.asarray(h, np.float32)
    m = np.asarray(mask, bool)
    if h.shape != m.shape:
        raise ConfigError(f"heights {h.shape} and mask {m.shape} differ in shape")
    out = np.zeros(m.shape, np.float32)
    if not m.any():
        return out
    box = mask_box(m, blur_reach(sigma) if sigma > 0 else 0)
    mb = m[box]
    out[box] = zero_outside(MaskedLowpass(mb)(h[box], sigma) if sigma > 0 else h[box], mb)
    return out


def frequency_split(prior: np.ndarray, recovered: np.ndarray, mask: np.ndarray, sigma: float,
                    detail_gain: np.ndarray | float = 1.0, prior_mask: np.ndarray | None = None,
                    fine_sigma: float = 0.0, recovered_fine: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(fused, detail)``: ``lowpass(prior) + gain * detail`` with ``detail = recovered - lowpass(recovered)``.

    With ``fine_sigma`` (px, below ``sigma``) the band finer than it comes from the prior instead, where the prior
    is known: ``detail = lowpass_fine(recovered) - lowpass(recovered)`` and ``fused = lowpass(prior) +
    (prior - lowpass_fine(prior)) + gain * detail``. ``recovered_fine`` (a weight in [0, 1], (H, W) or one for all)
    gives that band back to the recovery where the prior holds none of its own (a dome's): there it is ``w`` times
    the recovery's and ``1 - w`` times the prior's. ``detail_gain``: one for all, or one per pixel (H, W).

    ``prior_mask`` (default ``mask``) is where the prior is known; its low-pass is taken over
    ``mask & prior_mask`` and so fills any hole of the prior inside ``mask`` smoothly (there the detail is the
    recovery's whole band). Unscaled (the caller scales to the width:depth ratio); both (H, W) float32, 0 off
    ``mask``; ``detail`` is what the recovery gave.

    The work is done on the mask's box grown by the blur's reach, each mask blurred once per sigma, and the
    blurs of 3 px and more at half resolution (:class:`~basrelief.prior.masked.MaskedLowpass`, ``coarse``): six
    blurs where ten were, each a sixth of the work, the fused relief within 0.003 % of its range of the full
    blurs' (the astronaut and the camera man).
    """
    m = np.asarray(mask, bool)
    pm = m if prior_mask is None else (m & np.asarray(prior_mask, bool))
    if not pm.any():
        raise ConfigError("the prior covers none of the mask")
    box = mask_box(m, blur_reach(sigma))  # fine_sigma < sigma reads less far
    mb, pmb = m[box], pm[box]
    holes = not same_mask(pmb, mb)
    on_m = MaskedLowpass(mb, coarse=True)
    on_pm = MaskedLowpass(pmb, coarse=True) if holes else on_m
    pr = np.asarray(prior, np.float32)[box]
    rec = np.asarray(recovered, np.float32)[box]
    low = zero_outside(on_pm(pr, sigma), pmb)
    if holes:  # prior holes inside the mask: their low-pass reached from the known part
        hole = mb & ~pmb
        # At full resolution: deep in a hole the weight is nearly 0, and where its blur falls below
        # TINY_WEIGHT (the fill fading to 0) must not move with the pyramid's tails.
        low[hole] = MaskedLowpass(pmb)(low, sigma)[hole]
    detail = zero_outside(rec - on_m(rec, sigma), mb)
    fine = np.zeros_like(detail)
    if 0 < fine_sigma < sigma:
        # the share of the finest band that is the prior's (1 - recovered_fine): 1 leaves the band as it was, exactly
        if np.ndim(recovered_fine):
            if np.shape(recovered_fine) != m.shape:
                raise ConfigError(f"recovered_fine is {np.shape(recovered_fine)}, the mask {m.shape}")
            keep = np.float32(1.0) - np.asarray(recovered_fine, np.float32)[box]
        else:
            keep = np.float32(1.0 - float(recovered_fine))
        if np.any(keep > 0):
            fine = keep * zero_outside(pr - on_pm(pr, fine_sigma), pmb)
            detail -= keep * zero_outside(rec - on_m(rec, fine_sigma), pmb)
    if np.ndim(detail_gain):
        if np.shape(detail_gain) != m.shape:
            raise ConfigError(f"detail_gain is {np.shape(detail_gain)}, the mask {m.shape}")
        gain = np.asarray(detail_gain, np.float32)[box]
    else:
        gain = np.float32(detail_gain)
    fused = zero_outside(low + fine + gain * detail, mb)
    out_fused, out_detail = np.zeros(m.shape, np.float32), np.zeros(m.shape, np.float32)
    out_fused[box], out_detail[box] = fused, detail
    return out_fused, out_detail


@functools.lru_cache(maxsize=2)
def _template_relief(size: tuple[int, int], region: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The template head's depth compressed (AHE, like the training data) to the 50:1 relief over the
    whole head, on the canonical frame of ``region`` (which places the head):
    ``(relief, mask, landmarks (468, 3))``; cached per size and placement."""
    from ..compress import compress
    from ..relight.template import template_maps

    maps, points = template_maps(tuple(size), region=region)
    relief = compress(maps.depth, maps.mask)
    relief.setflags(write=False)
    return relief, maps.mask, points


def template_prior(warp, size: tuple[int, int], region: str = DEFAULT_REGION) -> tuple[np.ndarray, np.ndarray]:
    """The template head's bas-relief moved onto a face by ``warp`` (the dense alignment's
    :func:`~basrelief.face.align.landmark_warp` from the template's landmarks to the face's, in the
    working frame of ``size = (W, H)`` placed by ``region``): ``(heights (H, W) float32, where it is known
    (H, W) bool)``."""
    relief, tmask, _ = _template_relief(tuple(int(v) for v in size), region)
    known = warp(tmask.astype(np.float32)) > 0.99
    return np.where(known, warp(relief), 0.0).astype(np.float32), known


def landmark_prior(frame_points: np.ndarray, mask: np.ndarray, step: int = 8, smoothing: float = 1.0) -> np.ndarray:
    """The landmarks' own z (larger = nearer, pixel scale) interpolated over ``mask`` by a thin-plate
    spline (evaluated every ``step`` pixels, resized): (H, W) float32, 0 off the mask. The spline
    extends the face's slopes linearly past the landmark mesh (forehead, jaw)."""
    from scipy.interpolate import RBFInterpolator

    p = np.asarray(frame_points, np.float64)
    if p.ndim != 2 or p.shape[1] < 3:
        raise ConfigError(f"the landmark prior needs landmarks with z, (N, 3), got shape {p.shape}")
    m = np.asarray(mask, bool)
    h, w = m.shape
    scale = float(np.ptp(p[:, 1])) or 1.0  # condition the spline: coordinates ~1
    rbf = RBFInterpolator(p[:, :2] / scale, p[:, 2], kernel="thin_plate_spline", smoothing=smoothing)
    gh, gw = -(-h // step) + 1, -(-w // step) + 1
    gr, gc = np.mgrid[0:gh, 0:gw] * float(step)
    coarse = rbf(np.column_stack([gc.ravel(), gr.ravel()]) / scale).reshape(gh, gw).astype(np.float32)
    full = cv2.resize(coarse, ((gw - 1) * step + 1, (gh - 1) * step + 1), interpolation=cv2.INTER_LINEAR)[:h, :w]
    return np.where(m, full, 0.0).astype(np.float32)


PRIOR_SCALE = 0.3  # the subject's prior is compressed at this fraction of the frame's resolution (see subject_prior)


def subject_prior(depth: np.ndarray, mask: np.ndarray, *, width_to_depth: float = WIDTH_TO_DEPTH,
                  scale: float = PRIOR_SCALE) -> np.ndarray:
    """The prior relief of a whole subject: its portrait depth (:func:`~basrelief.prior.portrait.portrait_depth`,
    the template head grown out of a dome of the silhouette) compressed by the paper's AHE like the
    training data, at ``width_to_depth``: (H, W) float32, 0 off ``mask``.

    The compression runs at ``scale`` of the frame's resolution (depth and AHE windows scaled with it, so every
    slope and window covers what it does at full size) and is brought back up. The fused relief keeps the prior's
    low-pass (:func:`fuse`'s ``sigma``, 7 px at 701 px), which a coarse field holds whole (a Gaussian of 7 px passes
    3e-10 at the Nyquist frequency of a 0.3 grid), and its band finer than 3 px, which the coarse field holds
    better than a full-resolution one: there the AHE's bins stand as kinks (bench/README.md, "Tuning record": the
    prior's ``scale``).
    """
    from ..compress import compress

    d = np.asarray(depth)
    m = np.asarray(mask, bool)
    if not 0 < scale <= 1:
        raise ConfigError(f"the prior's scale must be in (0, 1], got {scale}")
    h, w = m.shape
    small = (max(2, round(w * scale)), max(2, round(h * scale)))
    if scale == 1 or small == (w, h):
        return compress(d, m, width_to_depth=width_to_depth)
    cover = cv2.resize(m.astype(np.float32), small, interpolation=cv2.INTER_AREA)
    m_small = cover >= 0.5
    if not m_small.any():  # a subject thinner than two pixels: nothing to gain, compress it as it is
        return compress(d, m, width_to_depth=width_to_depth)
    d_small = cv2.resize(np.where(m, d.astype(np.float32), np.float32(0.0)), small, interpolation=cv2.INTER_AREA)
    d_small = d_small / np.maximum(cover, _TINY) * np.float32(small[0] / w)  # pixel units of the small grid
    windows = inspect.signature(compress).parameters["windows"].default  # the AHE's own, scaled with the grid
    coarse = compress(d_small, m_small, windows=tuple(max(2, round(win * small[0] / w)) for win in windows),
                      width_to_depth=width_to_depth).astype(np.float32)
    # Grow the coarse field two pixels past its mask, so the full mask's rim reads its own heights, not the
    # field's 0, when it is brought back up.
    grown = coarse
    for _ in range(2):
        grown = np.where(m_small | (grown > 0), grown, cv2.dilate(grown, np.ones((3, 3), np.uint8)))
    up = cv2.resize(grown, (w, h), interpolation=cv2.INTER_LINEAR)
    return scale_to_ratio(np.maximum(up, np.float32(0.0)), m, width_to_depth)



def prior_relief(frame_points: np.ndarray, mask: np.ndarray, *, source: str = "template", compress: bool = True,
                 warp=None, region: str = DEFAULT_REGION,
                 width_to_depth: float = WIDTH_TO_DEPTH) -> tuple[np.ndarray, np.ndarray]:
    """The prior relief for a face with ``frame_points`` on ``mask`` (H, W), where the frame holds no depth of its
    own (the fitted head's or the subject's): ``(heights scaled to W / width_to_depth over the known part of the
    mask, known (H, W) bool)``.

    Parameters
    ----------
    source : "template": the mean template head's relief warped onto the landmarks; "landmarks": the landmarks'
        own z, interpolated over the mask.
    compress : "landmarks" source: the interpolated z compressed like the training data (AHE).
    warp : the template-to-face warp the relighting already made (made here if not given).
    region : the name of :data:`~basrelief.variants.REGIONS` that placed the template.
    """
    from ..compress import compress as compress_depth

    m = np.asarray(mask, bool)
    h, w = m.shape
    if source == "template":
        if warp is None:
            from ..face.align import landmark_warp

            warp = landmark_warp(_template_relief((w, h), region)[2], frame_points, (w, h))
        heights, known = template_prior(warp, (w, h), region)
    elif source == "landmarks":
        heights, known = landmark_prior(frame_points, m), m
        if compress:
            heights = compress_depth(heights, m)
    else:
        raise ConfigError(f"prior source must be 'template' or 'landmarks', got {source!r}")
    known = known & m
    if not known.any():
        raise ConfigError("the face prior covers none of the face mask")
    return scale_to_ratio(heights, known, width_to_depth), known


def fuse(recovered: np.ndarray, prior: np.ndarray, mask: np.ndarray, *, sigma: float = 0.01,
         fine_sigma: float = 0.0071, detail_gain: np.ndarray | float = 1.0, prior_mask: np.ndarray | None = None,
         recovered_fine: np.ndarray | float = 0.0, width_to_depth: float = WIDTH_TO_DEPTH) -> tuple[np.ndarray, np.ndarray]:
    """The fused relief and the recovered detail: :func:`frequency_split` at ``sigma`` and ``fine_sigma``
    and ``detail_gain``, scaled to exactly ``W / width_to_depth`` over ``mask``.
    ``(fused heights, detail)``, (H, W) float32.

    Parameters
    ----------
    sigma : the low-pass sigma / frame width (7 px at 701): below it the prior gives the relief, above it the
        recovery (measured on ICT faces, bench_prior.py).
    fine_sigma : below this sigma / frame width (5 px at 701) the detail is the prior's again, not the recovery's:
        there the shaded relief images carry the mapping's blur, and the prior refined by the photo's shading lies
        closer to the truth. 0: the recovery's whole band. Below ``sigma``.
    recovered_fine : where (a weight in [0, 1], (H, W), or one for the whole mask) that finest band is the
        recovery's after all: where the prior is a dome, with no detail of its own (:func:`frequency_split`).
    detail_gain : weight of the recovered detail on the prior's low-pass: one for the whole mask, or one per pixel
        (H, W) (where the recovery reads texture as shape: the hair's strands of colour).
    """
    gains = np.asarray(detail_gain, np.float32)
    if not (0 < sigma <= 1 and 0 <= fine_sigma < sigma and gains.size and 0 <= gains.min() and gains.max() <= 10):
        shown = detail_gain if gains.ndim == 0 else f"{gains.min()}-{gains.max()}"
        raise ConfigError(f"fuse needs sigma in (0, 1], fine_sigma in [0, sigma) (fractions of the frame width) and "
                          f"detail_gain in [0, 10], got {sigma}, {fine_sigma} and {shown}")
    m = np.asarray(mask, bool)
    fused, detail = frequency_split(prior, recovered, m, sigma * m.shape[1], detail_gain, prior_mask,
                                    fine_sigma=fine_sigma * m.shape[1], recovered_fine=recovered_fine)
    return scale_to_ratio(fused, m, width_to_depth), detail


def relief_prior(frame, frame_points: np.ndarray | None, aligned: np.ndarray, *, size: tuple[int, int],
                 region: str = DEFAULT_REGION, width_to_depth: float = WIDTH_TO_DEPTH, shading: bool = True,
                 sfs_start: float | None = None, covered: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The prior relief of a working frame and where it is known (the fused method's low frequencies).

    ``frame`` (a :class:`~basrelief.relief.frontend.Frame`) carries the depth its relighting rendered: the subject's
    or the fitted head's. That depth is compressed (:func:`subject_prior`), the fitted head first refined by the
    ``aligned`` photo's own shading when a face was found (``frame_points``) and ``shading`` asks for it; a frame
    without one (similarity alignment, the mean template) gets the template's relief warped onto the landmarks
    (:func:`prior_relief`). ``sfs_start`` is the preset's key for the shape recovery's start, not used here.
    ``covered`` (H, W) bool: where something covers the skin (:meth:`~basrelief.face.parts.Parts.over_skin`); the
    refinement reads no shading there.
    """
    if frame.depth is None:
        return prior_relief(frame_points, frame.mask, warp=frame.warp, region=region, width_to_depth=width_to_depth)
    depth = frame.depth
    if shading and frame_points is not None:
        from ..face.mask import painted_regions
        from .shading import shading_refined_depth

        # The lips' and brows' pictures are colour more than shading: there the head's own forms stay.
        skin = frame.face & ~painted_regions(frame_points, size)
        if covered is not None:  # a fringe, a cap's peak, glasses or a beard over the face: not its shading
            skin &= ~np.asarray(covered, bool)
        depth = shading_refined_depth(depth, frame.depth_mask, aligned, skin)
    return (subject_prior(depth, frame.depth_mask, width_to_depth=width_to_depth), frame.mask & frame.depth_mask)
