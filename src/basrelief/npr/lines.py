"""Flow-based difference of Gaussians (FDoG) line extraction (paper section 4.1, after Kang et al.).

Kang, Lee & Chui (Coherent Line Drawing, NPAR 2007) filter in two 1D passes shaped by the edge
tangent flow: a DoG across the flow (along the gradient) finds the dark side of every edge, and a
Gaussian along the flow's integral curves joins the responses into long coherent lines. Both
passes are vectorised: each sample offset is one ``cv2.remap`` per block of pixels, the blocks
sized to stay in cache. :func:`fdog_line_pair`, which the abstraction draws with, follows the
curves only from the pixels where bounds on H leave a line possible, so its cost follows the
picture's edges; its lines equal those thresholded from :func:`fdog_response` pixel for pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

# The DoG's surround is 1.6 times its centre: Marr and Hildreth's ratio, which Kang et al. keep.
SURROUND_RATIO = 1.6

# Pixels per block of the filters. A remap reads the image near its block's pixels only, so a
# block's working set (a dozen buffers and a band of rows around it) stays in the caches, where
# whole-frame passes would stream every buffer from memory: the DoG and the line integral ran
# 2-3x faster so at 701x841 on a loaded machine. Smaller blocks cost more with OpenCV's threads on
# (each call is shared out), larger ones spill: 64k pixels measured best of 16k-128k.
_BLOCK = 1 << 16
_BLOCK_WIDTH = 1024  # a block's layout for remap, which takes images under 32767 pixels a side


def _gauss(x: np.ndarray, sigma: float) -> np.ndarray:
    g = np.exp(-0.5 * (x / sigma) ** 2)
    return g / g.sum()


@lru_cache(maxsize=8)
def _grid(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (x, y) of a frame, made once per shape (read-only: shared between calls)."""
    h, w = shape
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    xs.flags.writeable = ys.flags.writeable = False
    return xs, ys


def _sample(img: np.ndarray, x: np.ndarray, y: np.ndarray, interpolation=cv2.INTER_LINEAR,
            out: np.ndarray | None = None) -> np.ndarray:
    res = cv2.remap(img, x, y, interpolation, dst=out, borderMode=cv2.BORDER_REPLICATE)
    if out is not None and res is not out:  # OpenCV wrote elsewhere (a view it could not take)
        out[...] = res
    return out if out is not None else res


def _planes(flow: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # Contiguous planes: arithmetic on them is faster than on strided channels, and OpenCV remaps a
    # one-channel float image several times faster than a two-channel one.
    flow = np.asarray(flow, dtype=np.float32)
    return np.ascontiguousarray(flow[..., 0]), np.ascontiguousarray(flow[..., 1])


def _dog_taps(sigma_c: float, rho: float) -> tuple[np.ndarray, np.ndarray]:
    sigma_s = SURROUND_RATIO * sigma_c
    half = int(math.ceil(3.0 * sigma_s))
    taps = np.arange(-half, half + 1, dtype=np.float64)
    return taps, _gauss(taps, sigma_c) - rho * _gauss(taps, sigma_s)


def _bands(shape: tuple[int, int]) -> list[slice]:
    """Row bands of about :data:`_BLOCK` pixels: the whole-frame filters run band by band, so that
    each band's buffers and the rows its remaps read stay in cache."""
    h, w = shape
    rows = max(1, _BLOCK // max(w, 1))
    return [slice(r, min(r + rows, h)) for r in range(0, h, rows)]


def _dog_band(img: np.ndarray, xs: np.ndarray, ys: np.ndarray, nx: np.ndarray, ny: np.ndarray, centre: np.ndarray,
              taps: np.ndarray, f: np.ndarray, out: np.ndarray, work: np.ndarray) -> None:
    """One band of :func:`dog_across_flow` into ``out``; ``work`` holds (len(taps) + 3, *band) floats of scratch."""
    # The taps at -d and +d share their offsets d * n (negation is exact in floating point), so
    # both are sampled from one product; they are summed in the taps' order all the same.
    half = len(taps) // 2
    samples, (off_x, off_y, map_y) = work[:len(taps)], work[len(taps):]
    map_x = out  # the band's output is free until the sum: a map meanwhile
    for d in range(1, half + 1):
        np.multiply(nx, np.float32(d), out=off_x)
        np.multiply(ny, np.float32(d), out=off_y)
        for sign, combine in ((-1, np.subtract), (1, np.add)):
            combine(xs, off_x, out=map_x)
            combine(ys, off_y, out=map_y)
            _sample(img, map_x, map_y, out=samples[half + sign * d])
    samples[half] = centre
    out[...] = 0
    for tap, weight in zip(samples, f):
        out += np.multiply(tap, np.float32(weight), out=tap)


def dog_across_flow(image: np.ndarray, flow: np.ndarray, sigma_c: float = 1.0, rho: float = 0.99) -> np.ndarray:
    """Kang's F: the 1D DoG ``G_c - rho G_s`` sampled along the gradient (across the flow).

    Negative on the dark side of an edge, ``(1 - rho) * I`` in flat regions.
    """
    img = np.ascontiguousarray(image, dtype=np.float32)
    return _dog(img, *_planes(flow), sigma_c, rho)


def _dog(img: np.ndarray, fx: np.ndarray, fy: np.ndarray, sigma_c: float, rho: float) -> np.ndarray:
    xs, ys = _grid(img.shape)
    taps, f = _dog_taps(sigma_c, rho)
    out = np.empty_like(img)
    bands = _bands(img.shape)
    if not bands or img.size == 0:
        return out
    work = np.empty((len(taps) + 3, bands[0].stop - bands[0].start, img.shape[1]), dtype=np.float32)
    for band in bands:
        rows = band.stop - band.start
        # The gradient direction (nx, ny): the tangent turned by 90 degrees.
        _dog_band(img, xs[band], ys[band], fy[band], np.negative(fx[band]), img[band], taps, f, out[band],
                  work[:, :rows])
    return out


def flow_weights(sigma_m: float, step: float) -> tuple[int, np.ndarray]:
    """``(n, weights)``: the steps each way and the 2 n + 1 Gaussian weights of a line integral of ``sigma_m``
    pixels taken in ``step``-pixel steps (to 3 sigma)."""
    n_steps = max(1, int(math.ceil(3.0 * sigma_m / step)))
    return n_steps, _gauss(np.arange(-n_steps, n_steps + 1) * step, sigma_m)


def _curve_points(fx: np.ndarray, fy: np.ndarray, x0: np.ndarray, y0: np.ndarray, t0x: np.ndarray,
                  t0y: np.ndarray, n_steps: int, step: float):
    """The points of the flow's curves through (x0, y0) (any 2-D layout of points; ``t0x, t0y`` their tangents),
    followed ``n_steps`` steps of ``step`` pixels forward, then as many backward: yields ``(s, x, y)`` at each,
    ``s`` the step's number from 1, the buffers ``x, y`` rewritten in place by the next step (copy to keep them).
    The tangent is re-read at each point (nearest pixel: a tangent and its opposite would average to nothing) and
    its sign aligned with the way travelled."""
    step = np.float32(step)
    x, y = np.empty_like(x0), np.empty_like(y0)
    dx, dy, tx, ty = (np.empty_like(x0) for _ in range(4))
    dot, tmp, flip = (np.empty_like(x0) for _ in range(3))
    back = np.empty(x0.shape, dtype=bool)
    for sign in (1.0, -1.0):
        x[...], y[...] = x0, y0
        np.multiply(t0x, np.float32(sign), out=dx)
        np.multiply(t0y, np.float32(sign), out=dy)
        for s in range(1, n_steps + 1):
            # Positions may leave the frame; remap's replicated border then stands in for outside.
            if step == 1:  # 1 * d is d: the product would change nothing
                x += dx
                y += dy
            else:
                x += np.multiply(dx, step, out=tmp)
                y += np.multiply(dy, step, out=tmp)
            yield s, x, y
            if s < n_steps:
                _sample(fx, x, y, cv2.INTER_NEAREST, out=tx)
                _sample(fy, x, y, cv2.INTER_NEAREST, out=ty)
                np.multiply(tx, dx, out=dot)
                dot += np.multiply(ty, dy, out=tmp)
                # Turned back where the tangent points against the way travelled: times -1 there and 1
                # elsewhere, which is exact negation or nothing, and far cheaper than a masked negative.
                np.less(dot, 0, out=back)
                np.multiply(back, np.float32(-2), out=flip)
                flip += np.float32(1)
                tx *= flip
                ty *= flip
                dx, tx, dy, ty = tx, dx, ty, dy  # the re-read tangent is the new direction


def _line_integral(resp: np.ndarray, fx: np.ndarray, fy: np.ndarray, x0: np.ndarray, y0: np.ndarray,
                   t0x: np.ndarray, t0y: np.ndarray, centre: np.ndarray, weights: np.ndarray,
                   step: float) -> np.ndarray:
    """Kang's H at the points (x0, y0), any 2-D layout: the curves through them followed both ways
    (:func:`_curve_points`).

    ``t0x, t0y`` are the tangents and ``centre`` the response at the points themselves. Every
    buffer is made once and rewritten in place, so a step costs its three remaps and a few
    passes of arithmetic.
    """
    n_steps = len(weights) // 2
    out = np.float32(weights[n_steps]) * centre
    sample = np.empty_like(out)
    for s, x, y in _curve_points(fx, fy, x0, y0, t0x, t0y, n_steps, step):
        _sample(resp, x, y, out=sample)
        out += np.multiply(sample, np.float32(weights[n_steps + s]), out=sample)
    return out


def _blocks_of(arrays, idx: np.ndarray):
    """``idx``'s pixels block after block: ``(start, count, pix, taken)``, ``pix`` the block's flat indices and
    ``taken`` each of ``arrays`` (frame planes) at them, both in the block's 2-D layout for remap (padded with
    pixel 0)."""
    for start in range(0, idx.size, _BLOCK):
        part = idx[start:start + _BLOCK]
        layout = (-(-part.size // _BLOCK_WIDTH), _BLOCK_WIDTH)
        pix = np.zeros(layout[0] * layout[1], dtype=np.intp)  # the padding repeats pixel 0
        pix[:part.size] = part
        yield start, part.size, pix.reshape(layout), [np.take(a.ravel(), pix).reshape(layout) for a in arrays]


def along_flow_at(resp: np.ndarray, fx: np.ndarray, fy: np.ndarray, idx: np.ndarray, weights: np.ndarray,
                 step: float) -> np.ndarray:
    """Kang's H at the pixels of flat indices ``idx`` (ascending), block after block: (len(idx),) float32."""
    xs, ys = _grid(resp.shape)  # the pixels' coordinates read off the frame's grid: no division per pixel
    out = np.empty(idx.size, dtype=np.float32)
    for start, count, _, (x0, y0, t0x, t0y, centre) in _blocks_of((xs, ys, fx, fy, resp), idx):
        out[start:start + count] = _line_integral(resp, fx, fy, x0, y0, t0x, t0y, centre, weights,
                                                  step).ravel()[:count]
    return out


@dataclass(frozen=True)
class FlowCurves:
    """The flow's curves through some pixels, traced once (:func:`flow_curves`), for a line integral of several
    images along the same flow (:func:`along_curves`): per block of pixels its start, its count, the pixels' own
    flat indices in the block's layout, and the points of each step, ``(2 n_steps, 2, *layout)`` float32 (x, y;
    the steps forward, then backward)."""

    blocks: tuple
    size: int
    n_steps: int


def flow_curves(fx: np.ndarray, fy: np.ndarray, idx: np.ndarray, n_steps: int, step: float) -> FlowCurves:
    """The curves of the flow (``fx, fy`` planes) through the pixels of flat indices ``idx``, ``n_steps`` steps of
    ``step`` pixels each way, as :func:`along_flow_at` follows them. Memory: 16 n_steps bytes a pixel."""
    xs, ys = _grid(fx.shape)
    blocks = []
    for start, count, pix, (x0, y0, t0x, t0y) in _blocks_of((xs, ys, fx, fy), idx):
        points = np.empty((2 * n_steps, 2, *x0.shape), np.float32)
        for k, (_, x, y) in enumerate(_curve_points(fx, fy, x0, y0, t0x, t0y, n_steps, step)):
            points[k, 0], points[k, 1] = x, y
        blocks.append((start, count, pix, points))
    return FlowCurves(tuple(blocks), int(idx.size), int(n_steps))


def along_curves(resp: np.ndarray, curves: FlowCurves, weights: np.ndarray) -> np.ndarray:
    """Kang's H of ``resp`` along ``curves`` (:func:`flow_curves`, ``len(weights) == 2 n_steps + 1``): what
    :func:`along_flow_at` gives for the same flow, pixels and steps, bit for bit, each curve's points traced once
    for every image integrated along them: (curves.size,) float32."""
    n_steps = curves.n_steps
    if len(weights) != 2 * n_steps + 1:
        raise ValueError(f"{len(weights)} weights for curves of {n_steps} steps each way")
    resp = np.ascontiguousarray(resp, dtype=np.float32)
    out = np.empty(curves.size, dtype=np.float32)
    for start, count, pix, points in curves.blocks:
        acc = np.float32(weights[n_steps]) * np.take(resp.ravel(), pix)
        sample = np.empty_like(acc)
        for k in range(2 * n_steps):
            _sample(resp, points[k, 0], points[k, 1], out=sample)
            acc += np.multiply(sample, np.float32(weights[n_steps + k % n_steps + 1]), out=sample)
        out[start:start + count] = acc.ravel()[:count]
    return out


def smooth_along_flow(response: np.ndarray, flow: np.ndarray, sigma_m: float = 3.0, step: float = 1.0) -> np.ndarray:
    """Kang's H: a 1D Gaussian of ``response`` along the integral curves of ``flow``.

    From every pixel the curve is followed both ways in ``step``-pixel Euler steps, all the pixels
    of a block at once; the tangent is re-read at each point (nearest pixel, because a tangent and its opposite
    would average to nothing) and its sign aligned with the direction travelled so far.
    """
    resp = np.ascontiguousarray(response, dtype=np.float32)
    fx, fy = _planes(flow)
    _, weights = flow_weights(sigma_m, step)
    return along_flow_at(resp, fx, fy, np.arange(resp.size), weights, step).reshape(resp.shape)


def _bounds_along_flow(resp: np.ndarray, weights: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of :func:`smooth_along_flow`'s result, whatever the flow, up to
    :func:`_bounds_slack`.

    After ``s`` steps a curve is at most ``r = ceil(s * step)`` pixels away in x and in y, and a
    bilinear sample at such a point weighs only pixels at most ``r`` away (the next one out would
    weigh ``1 - frac = 0``); a sample is a convex mix of those pixels, so it lies between their
    minimum and maximum, which growing box erosions and dilations give. The weights are
    positive, so the weighted sums of those bounds bound H.
    """
    n_steps = len(weights) // 2
    grows, radius = [], 0
    for s in range(1, n_steps + 1):
        grows.append(int(math.ceil(s * step)) - radius)
        radius += max(grows[-1], 0)
    lo, hi = np.empty_like(resp), np.empty_like(resp)
    h = resp.shape[0]
    for band in _bands(resp.shape):
        # Each band with ``radius`` rows about it: rows that far from a cut are all its erosions need.
        top, bottom = max(band.start - radius, 0), min(band.stop + radius, h)
        part = resp[top:bottom]
        keep = slice(band.start - top, band.stop - top)
        lo_b = np.float32(weights[n_steps]) * part[keep]
        hi_b = lo_b.copy()
        mn, mx = part, part
        tmp = np.empty_like(lo_b)
        spare = [np.empty_like(part) for _ in range(4)]  # the erosions' outputs, taken in turn
        for s, grow in enumerate(grows, start=1):
            if grow > 0:
                kernel = _square(2 * grow + 1)
                dst_mn, dst_mx = (spare[0], spare[1]) if mn is not spare[0] else (spare[2], spare[3])
                mn = cv2.erode(mn, kernel, dst=dst_mn)  # border pixels outside ignored
                mx = cv2.dilate(mx, kernel, dst=dst_mx)
            weight = np.float32(weights[n_steps + s] + weights[n_steps - s])
            lo_b += np.multiply(mn[keep], weight, out=tmp)
            hi_b += np.multiply(mx[keep], weight, out=tmp)
        lo[band], hi[band] = lo_b, hi_b
    return lo, hi


@lru_cache(maxsize=8)
def _square(size: int) -> np.ndarray:
    return np.ones((size, size), np.uint8)


def _bounds_slack(shape: tuple[int, int], n_steps: int, step: float, resp: np.ndarray) -> float:
    """How far H may fall outside :func:`_bounds_along_flow`'s bounds through float32 rounding.

    The curves' positions are sums of ``n_steps`` float32 steps, each rounded by at most one unit
    in the last place of the coordinates (and the unit tangents' lengths are 1 within 1e-6), so a
    point may lie ``delta`` beyond the box of its step: then pixels one further out weigh at most
    ``delta`` in x and ``delta`` in y, which moves a sample by at most ``2 delta`` times the
    response's range. The samples' weights sum to under 1.
    """
    if resp.size == 0:
        return 0.0
    far = np.float32(max(shape) + n_steps * step + 1)
    delta = n_steps * (float(np.spacing(far)) + 1e-6 * step)
    return 2.0 * delta * float(np.max(resp) - np.min(resp))


def threshold_lines(h: np.ndarray, tau: float) -> np.ndarray:
    """Kang's binarisation: 0 (line) where ``H < 0`` and ``1 + tanh(H) < tau``, else 1."""
    return np.where((h < 0) & (1.0 + np.tanh(h) < tau), np.float32(0), np.float32(1)).astype(np.float32, copy=False)


def fdog_line_pair(image: np.ndarray, flow: np.ndarray, *, tau: float = 0.995, sigma_c: float = 1.0,
                   rho: float = 0.99, sigma_m: float = 3.0, flow_step: float = 1.0,
                   planes: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The dark and the light line drawings of ``image`` (0 on lines, 1 elsewhere), as Rosin & Lai draw them:
    ``threshold_lines(H, tau)`` and ``threshold_lines((1 - rho) - H, tau)`` with H :func:`fdog_response`'s,
    equal to those pixel for pixel.

    H is computed only where it may pass either threshold: most of a face is smooth, and there
    the bounds of :func:`_bounds_along_flow` (with a margin above their slack, :func:`_bounds_slack`,
    and far above float32's rounding) show that no curve through the pixel can gather enough
    response to draw a line. The parameters
    are :func:`fdog_lines`'; ``planes``, if given, are the flow's two planes as contiguous arrays
    (:func:`~basrelief.npr.flow.edge_tangent_flow_planes`), which spares splitting it.
    """
    image = np.asarray(image, dtype=np.float32)
    if image.ndim != 2 or flow.shape != image.shape + (2,):
        raise ValueError(f"FDoG needs an (H, W) image and an (H, W, 2) flow, got {image.shape} and {flow.shape}")
    fx, fy = _planes(flow) if planes is None else planes
    response = _dog(np.ascontiguousarray(image), fx, fy, sigma_c, rho)
    n_steps, weights = flow_weights(sigma_m, flow_step)
    lo, hi = _bounds_along_flow(response, weights, flow_step)
    # threshold_lines draws where H < min(0, atanh(tau - 1)); light lines where (1 - rho) - H is.
    dark_below = min(0.0, math.atanh(tau - 1.0))
    ground = np.float32(1.0 - rho)
    light_above = float(ground) - dark_below
    margin = 1e-4 * (1.0 + abs(dark_below)) + _bounds_slack(image.shape, n_steps, flow_step, response)
    quiet = (lo > dark_below + margin) & (hi < light_above - margin)  # NaN: not quiet, so computed
    dark = np.ones(image.shape, dtype=np.float32)
    light = np.ones(image.shape, dtype=np.float32)
    idx = np.flatnonzero(~quiet)
    if idx.size:
        h = along_flow_at(response, fx, fy, idx, weights, flow_step)
        dark.ravel()[idx] = threshold_lines(h, tau)
        light.ravel()[idx] = threshold_lines(ground - h, tau)
    return dark, light


def fdog_response(image: np.ndarray, flow: np.ndarray, *, sigma_c: float = 1.0, rho: float = 0.99,
                  sigma_m: float = 3.0, flow_step: float = 1.0) -> np.ndarray:
    """Kang's H before thresholding: negative on the dark side of edges, ``(1 - rho) * I`` when flat.

    Both passes are linear, so the response of the inverted image ``1 - image`` (whose dark side
    is this image's bright side, where Rosin & Lai draw white lines) is ``(1 - rho) - H``. The
    parameters are :func:`fdog_lines`'.
    """
    image = np.asarray(image, dtype=np.float32)
    if image.ndim != 2 or flow.shape != image.shape + (2,):
        raise ValueError(f"FDoG needs an (H, W) image and an (H, W, 2) flow, got {image.shape} and {flow.shape}")
    response = dog_across_flow(image, flow, sigma_c, rho)
    return smooth_along_flow(response, flow, sigma_m, flow_step)


def fdog_lines(image: np.ndarray, flow: np.ndarray, *, tau: float = 0.995, **response) -> np.ndarray:
    """Line drawing of ``image`` along ``flow``: (H, W) float32, 0 on lines and 1 elsewhere.

    Parameters
    ----------
    image : (H, W) float array in [0, 1]
    flow : (H, W, 2) unit tangents from :func:`~basrelief.npr.flow.edge_tangent_flow`
    tau : Kang's threshold on ``1 + tanh(H)``, for images in [0, 1].
    **response
        :func:`fdog_response`'s ``sigma_c`` (the DoG's centre scale across the flow: the line width; Kang: 1.0),
        ``rho`` (its surround weight: noise rejection; Kang: 0.99), ``sigma_m`` (the smoothing along the flow:
        line coherence; Kang: 3.0) and ``flow_step`` (the Euler step, pixels, along the flow curves).

    References
    ----------
    .. [1] Kang, H., Lee, S., & Chui, C. K. (2007). Coherent line drawing. NPAR, 43-50.
    """
    return threshold_lines(fdog_response(image, flow, **response), tau)
