"""Depth map to bas-relief by gradient-weighted, contrast-limited, multi-window adaptive histogram
equalisation.

After X. Sun, P. L. Rosin, R. R. Martin and F. C. Langbein, "Bas-relief generation using adaptive
histogram equalization", IEEE TVCG 15(4):642-653, 2009, the compression Wu et al. use:

* the height field is equalised like an image, over the foreground only;
* each pixel adds its gradient magnitude, not 1, to its histogram bin, so that flat regions do not
  claim most of the output range and sloping, shape-bearing regions do; gradients steeper than a
  threshold are silhouette or occlusion jumps and add nothing, so the height ranges they span are
  squeezed out of the relief;
* the slope of each local mapping (the paper's height-dependent scaling factor) is limited, as in
  contrast-limited AHE: histogram mass above the limit is spread evenly, here over the bins the
  window occupies;
* the result of several window sizes is averaged, so that shape at several scales survives.

How it is computed (not how the paper phrases it, which is per pixel): the weighted histograms of
small square cells are found with one ``bincount``; the histogram of any window is a box sum of cell
histograms; the clipped CDF of a window centred on each cell is interpolated bilinearly between cell
centres (as CLAHE does between tiles) and linearly inside a bin, so the mapping is continuous in both
position and height and the output has no quantisation steps. All of it runs on the foreground's bounding box
(nothing outside it weighs anything); the clip's cut level is solved for exactly by Newton's method
(:func:`_cut_level`).

Deviations from the paper: the paper refines heights by up-sampling the field before equalising;
interpolating inside bins serves the same purpose here at no cost. Windows near the silhouette are
regularised with a little of the global histogram (they hold few foreground pixels). The clip limit is
a multiple of the linear mapping's slope, which does not depend on the number of bins. The clipped
mass goes only to occupied bins (CLAHE spreads it over all), so clipping does not refill jumps.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from ..core.geometry import height_gradients

# Weight of the foreground's global histogram in every window, relative to a full window's weight:
# enough that a window of a few foreground pixels at the silhouette has a defined, smooth mapping,
# small enough not to matter inside the face.
_GLOBAL_SHARE = 0.05
# A floor on each valid pixel's weight, as a fraction of the mean gradient, so that a perfectly flat
# window (all weights zero) still maps by its heights rather than by the global histogram alone.
_WEIGHT_FLOOR = 0.02


def histogram_weights(depth: np.ndarray, mask: np.ndarray, gradient_threshold: float) -> np.ndarray:
    """Per-pixel histogram weights: gradient magnitude (pixel units), 0 at jumps and off the foreground.

    A pixel whose central differences reach across the silhouette (a background neighbour) is a jump
    too, whatever its depth says.
    """
    p, q = height_gradients(depth)
    g = np.hypot(p, q)
    inner = ndimage.binary_erosion(mask, structure=np.ones((3, 3), bool), border_value=1)
    valid = inner & (g < gradient_threshold)
    if not valid.any():  # e.g. a mask one pixel wide: fall back to plain (unweighted) equalisation
        return mask.astype(np.float64)
    floor = _WEIGHT_FLOOR * float(g[valid].mean()) + 1e-12
    return np.where(valid, g + floor, 0.0)


def _box_sum_cells(cells: np.ndarray, k: int) -> np.ndarray:
    """Sum of ``cells`` (gy, gx, B) over a k x k neighbourhood of each cell, truncated at the borders."""
    lo, hi = k // 2, k - k // 2  # window covers [i - lo, i + hi)
    out = cells
    for axis in (0, 1):
        n = out.shape[axis]
        c = np.cumsum(out, axis=axis)
        c = np.concatenate([np.zeros_like(np.take(c, [0], axis=axis)), c], axis=axis)
        idx = np.arange(n)
        top = np.clip(idx + hi, 0, n)
        bot = np.clip(idx - lo, 0, n)
        out = np.take(c, top, axis=axis) - np.take(c, bot, axis=axis)
    return out


def clip_histograms(p: np.ndarray, clip: float) -> np.ndarray:
    """Contrast-limit normalised histograms ``p`` (..., B) so that no bin exceeds ``clip / B``.

    The mass cut off is spread evenly over the bins the window occupies (not over all bins, as CLAHE
    does: an empty range of heights is a jump the window does not see, and refilling it would bring
    the jump back), and the cut level is the one at which, after spreading, the highest bin stands
    exactly at the limit (:func:`_cut_level`). A local mapping's slope is then at most ``clip`` times
    the linear mapping's. Where the occupied bins cannot hold the mass under the limit, the rest is
    spread over all bins.
    """
    B = p.shape[-1]
    limit = clip / B
    if clip >= B:  # one bin may hold everything: nothing to clip
        return p
    occ = p > 1e-9 / B
    n_occ = np.maximum(np.count_nonzero(occ, axis=-1)[..., None], 1)
    fits = n_occ * limit >= 1.0
    share = np.where(fits, 1.0 / n_occ, 1.0 / B)  # each receiving bin's part of what is spread
    cut = _cut_level(p.reshape(-1, B), share.reshape(-1), limit).reshape(p.shape[:-1] + (1,))
    c = np.minimum(p, cut)
    receives = occ | ~fits  # the occupied bins, or all where they cannot hold it
    return c + receives * ((1.0 - c.sum(axis=-1, keepdims=True)) * share)


def _cut_level(p: np.ndarray, share: np.ndarray, limit: float) -> np.ndarray:
    """Per row of ``p`` (N, B), summing to 1: the largest cut ``x <= limit`` at which the top bin after the
    cut-off mass is spread, ``f(x) = x + (1 - sum(min(p, x))) * share``, is no higher than ``limit``. (N,).

    ``f`` is piecewise linear, increasing and convex in ``x`` (its slope ``1 - share * #(p > x)`` grows with
    ``x`` and is never negative, since no more bins than ``1 / share`` hold mass), so Newton's method from
    ``x = limit`` moves down onto the root without overshooting and lands on it exactly once it reaches the
    root's linear piece: three steps on a face's histograms, where bisection to the same precision took 18
    passes. The rows still moving are the only ones read again.
    """
    x = np.full(len(p), limit)
    active = np.arange(len(p))
    pa, xa, sa = p, x, share
    for _ in range(p.shape[-1] + 1):  # one step per linear piece at the very most
        excess = xa + (1.0 - np.minimum(pa, xa[:, None]).sum(axis=-1)) * sa - limit
        moving = excess > 1e-12 * limit
        if not moving.any():
            break
        over = np.count_nonzero(pa > xa[:, None], axis=-1)
        slope = np.maximum(1.0 - over * sa, 1e-12)  # > 0 wherever the top bin is above the limit
        active, xa = active[moving], xa[moving] - excess[moving] / slope[moving]
        x[active] = xa
        pa, sa = p[active], share[active]
    return x


def _lookup(cdf: np.ndarray, rows: np.ndarray, cols: np.ndarray, v: np.ndarray, cell: int) -> np.ndarray:
    """Interpolate the per-cell CDFs (gy, gx, B+1) bilinearly in position and linearly in height."""
    gy, gx, nb = cdf.shape
    B = nb - 1
    fy = np.clip((rows + 0.5) / cell - 0.5, 0, gy - 1)
    fx = np.clip((cols + 0.5) / cell - 0.5, 0, gx - 1)
    y0 = np.minimum(fy.astype(np.int64), max(gy - 2, 0))
    x0 = np.minimum(fx.astype(np.int64), max(gx - 2, 0))
    y1 = np.minimum(y0 + 1, gy - 1)
    x1 = np.minimum(x0 + 1, gx - 1)
    wy, wx = fy - y0, fx - x0
    t = v * B
    b = np.minimum(t.astype(np.int64), B - 1)
    f = t - b
    flat = cdf.reshape(-1)
    out = np.zeros_like(v)
    for yy, xx, w in ((y0, x0, (1 - wy) * (1 - wx)), (y0, x1, (1 - wy) * wx), (y1, x0, wy * (1 - wx)), (y1, x1, wy * wx)):
        base = (yy * gx + xx) * nb + b
        out += w * (flat[base] * (1 - f) + flat[base + 1] * f)
    return out


def adaptive_equalize(
    depth: np.ndarray,
    mask: np.ndarray,
    *,
    windows: tuple[int, ...] = (16, 32, 64, 128),
    bins: int = 64,
    clip: float = 4.0,
    gradient_threshold: float = 5.0,
    smooth_windows: bool = True,
) -> np.ndarray:
    """Gradient-weighted, clipped, multi-window AHE of a depth map's foreground.

    Parameters
    ----------
    depth : (H, W) array, pixel units, larger = nearer the viewer.
    mask : (H, W) bool, the foreground; the background takes no part.
    windows : window sides in pixels; the equalised fields of all sizes are averaged.
    bins : histogram bins over the foreground's height range.
    clip : the largest slope of any local mapping, as a multiple of the linear mapping's (>= 1;
        1 gives back the linear scaling, large values give plain AHE).
    gradient_threshold : gradients at or above this (pixel units) are jumps and weigh nothing.

    Returns
    -------
    (H, W) float64, in [0, 1] on the foreground, 0 outside it.
    """
    depth = np.asarray(depth, dtype=np.float64)
    mask = np.asarray(mask, bool) & np.isfinite(depth)
    H, W = depth.shape
    out = np.zeros((H, W))
    if not mask.any():
        return out
    cell = max(2, min(windows) // 2)
    # All the work is on the mask's bounding box, on whole cells of the frame's grid, with a cell of background
    # around it: nothing outside it holds weight, the windows' zero border is the background's zeros, and every
    # pixel and cell read (a gradient, a window, a neighbouring cell's mapping) is inside it. Exact, not an
    # approximation; a bust's box is two thirds of the frame.
    box = _cell_box(mask, cell)
    d = np.where(mask, depth, 0.0)[box]
    m = mask[box]
    lo, hi = float(d[m].min()), float(d[m].max())
    if hi <= lo:
        return out
    weights = histogram_weights(d, m, gradient_threshold)

    h, w = m.shape
    gy, gx = -(-h // cell), -(-w // cell)
    rows, cols = np.nonzero(m)
    v = (d[rows, cols] - lo) / (hi - lo)
    b = np.minimum((v * bins).astype(np.int64), bins - 1)
    cell_id = (rows // cell) * gx + cols // cell
    cells = np.bincount(cell_id * bins + b, weights=weights[rows, cols], minlength=gy * gx * bins)
    cells = cells.reshape(gy, gx, bins)
    glob = cells.sum(axis=(0, 1))
    glob_p = glob / glob.sum() if glob.sum() > 0 else np.full(bins, 1.0 / bins)
    per_cell = glob.sum() / max(1, np.count_nonzero(cells.sum(axis=-1)))

    # The lookup is linear in the CDFs and every window size shares the cell grid, so the average of
    # the equalised fields is one lookup of the averaged CDFs. It reads only the cells next to a foreground
    # one: the CDFs are made for those alone (a bust's frame is a third background).
    used = ndimage.binary_dilation(cells.sum(axis=-1) > 0, np.ones((3, 3), bool))
    at = np.flatnonzero(used)
    cells32 = cells.astype(np.float32).reshape(gy, gx, bins) if smooth_windows else cells
    acc = np.zeros((len(at), bins + 1))
    for win in windows:
        k = win / cell
        if smooth_windows:
            # A Gaussian window of the box's spread: local mappings then vary smoothly across cells,
            # and the bilinear interpolation between them leaves no visible creases in shading. (Its weight,
            # the box's k * k, is taken off the global share instead: the histogram is normalised next.)
            blurred = _gaussian_cells(cells32, k / np.sqrt(12.0)).reshape(-1, bins)
            hist = blurred.take(at, axis=0).astype(np.float64)
            hist += (_GLOBAL_SHARE * per_cell) * glob_p
        else:
            hist = _box_sum_cells(cells, max(1, int(round(k))))[used]
            hist += (_GLOBAL_SHARE * per_cell * k * k) * glob_p
        acc[:, 1:] += clip_histograms(hist / hist.sum(axis=-1, keepdims=True), clip)
    np.cumsum(acc, axis=-1, out=acc)  # the sum of the windows' CDFs is the CDF of their summed histograms
    acc[:, -1] = len(windows)  # each CDF ends at exactly 1
    cdf = np.zeros((gy, gx, bins + 1))
    cdf[used] = acc / len(windows)
    out[box][rows, cols] = _lookup(cdf, rows, cols, v, cell)
    return out


def _cell_box(mask: np.ndarray, cell: int) -> tuple[slice, slice]:
    """The mask's bounding box grown to whole cells of ``cell`` pixels (the frame's grid, from its corner) and one
    cell more on each side, within the frame."""
    rows, cols = np.nonzero(np.any(mask, axis=1))[0], np.nonzero(np.any(mask, axis=0))[0]
    h, w = mask.shape
    r0, c0 = max(0, (rows[0] // cell - 1) * cell), max(0, (cols[0] // cell - 1) * cell)
    r1, c1 = min(h, (rows[-1] // cell + 2) * cell), min(w, (cols[-1] // cell + 2) * cell)
    return slice(r0, r1), slice(c0, c1)


_CV_CHANNELS = 128  # channels per array OpenCV's Python binding takes (CV_CN_MAX is 128 in OpenCV 5)


def _gaussian_cells(cells: np.ndarray, sigma: float) -> np.ndarray:
    """The cell histograms (gy, gx, B) float32 blurred over the cells by a Gaussian of ``sigma`` cells, truncated
    at 3 sigma, zero beyond the grid (the bins not mixed). OpenCV's separable filter on the bins as channels, 4x
    quicker than SciPy's in float64; the kernel is SciPy's ``gaussian_filter``'s."""
    radius = int(3.0 * sigma + 0.5)
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    kernel = np.exp(-0.5 * (x / sigma) ** 2)
    kernel = (kernel / kernel.sum()).astype(np.float32)
    parts = [cv2.sepFilter2D(np.ascontiguousarray(cells[..., i:i + _CV_CHANNELS]), -1, kernel, kernel,
                             borderType=cv2.BORDER_CONSTANT) for i in range(0, cells.shape[-1], _CV_CHANNELS)]
    return parts[0].reshape(cells.shape) if len(parts) == 1 else np.concatenate(
        [q.reshape(cells.shape[:2] + (-1,)) for q in parts], axis=-1)
