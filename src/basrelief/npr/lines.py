"""Flow-based difference of Gaussians (FDoG) line extraction (paper section 4.1, after Kang et al.).

Kang, Lee & Chui (Coherent Line Drawing, NPAR 2007) filter in two 1D passes shaped by the edge
tangent flow: a DoG across the flow (along the gradient) finds the dark side of every edge, and a
Gaussian along the flow's integral curves joins the responses into long coherent lines. Both
passes are vectorised: each sample offset is one ``cv2.remap`` of the whole image, so the cost is
a fixed number of remaps whatever the picture.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

# The DoG's surround is 1.6 times its centre: Marr and Hildreth's ratio, which Kang et al. keep.
SURROUND_RATIO = 1.6


def _gauss(x: np.ndarray, sigma: float) -> np.ndarray:
    g = np.exp(-0.5 * (x / sigma) ** 2)
    return g / g.sum()


def _grid(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    h, w = shape
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    return xs, ys


def _sample(img: np.ndarray, x: np.ndarray, y: np.ndarray, interpolation=cv2.INTER_LINEAR) -> np.ndarray:
    return cv2.remap(img, x, y, interpolation, borderMode=cv2.BORDER_REPLICATE)


def dog_across_flow(image: np.ndarray, flow: np.ndarray, sigma_c: float = 1.0, rho: float = 0.99) -> np.ndarray:
    """Kang's F: the 1D DoG ``G_c - rho G_s`` sampled along the gradient (across the flow).

    Negative on the dark side of an edge, ``(1 - rho) * I`` in flat regions.
    """
    img = np.asarray(image, dtype=np.float32)
    xs, ys = _grid(img.shape)
    nx, ny = flow[..., 1], -flow[..., 0]  # the gradient direction: the tangent turned by 90 degrees
    sigma_s = SURROUND_RATIO * sigma_c
    half = int(math.ceil(3.0 * sigma_s))
    taps = np.arange(-half, half + 1, dtype=np.float64)
    f = _gauss(taps, sigma_c) - rho * _gauss(taps, sigma_s)
    out = np.zeros_like(img)
    for d, weight in zip(taps, f):
        if d == 0:
            out += np.float32(weight) * img
        else:
            out += np.float32(weight) * _sample(img, xs + np.float32(d) * nx, ys + np.float32(d) * ny)
    return out


def smooth_along_flow(response: np.ndarray, flow: np.ndarray, sigma_m: float = 3.0, step: float = 1.0) -> np.ndarray:
    """Kang's H: a 1D Gaussian of ``response`` along the integral curves of ``flow``.

    From every pixel the curve is followed both ways in ``step``-pixel Euler steps, all pixels at
    once; the tangent is re-read at each point (nearest pixel, because a tangent and its opposite
    would average to nothing) and its sign aligned with the direction travelled so far.
    """
    resp = np.asarray(response, dtype=np.float32)
    xs, ys = _grid(resp.shape)
    n_steps = max(1, int(math.ceil(3.0 * sigma_m / step)))
    weights = _gauss(np.arange(-n_steps, n_steps + 1) * step, sigma_m)
    out = np.float32(weights[n_steps]) * resp
    flow = np.ascontiguousarray(flow, dtype=np.float32)
    fx, fy = cv2.split(flow)  # the tangent's planes apart: arithmetic on contiguous planes, not strided channels
    step = np.float32(step)
    for sign in (1.0, -1.0):
        x, y = xs.copy(), ys.copy()
        dx, dy = fx * np.float32(sign), fy * np.float32(sign)
        for s in range(1, n_steps + 1):
            # Positions may leave the frame; remap's replicated border then stands in for outside.
            x += step * dx
            y += step * dy
            out += np.float32(weights[n_steps + s]) * _sample(resp, x, y)
            if s < n_steps:
                tx, ty = cv2.split(_sample(flow, x, y, cv2.INTER_NEAREST))
                back = tx * dx + ty * dy < 0
                dx = np.negative(tx, out=tx, where=back)
                dy = np.negative(ty, out=ty, where=back)
    return out


def threshold_lines(h: np.ndarray, tau: float) -> np.ndarray:
    """Kang's binarisation: 0 (line) where ``H < 0`` and ``1 + tanh(H) < tau``, else 1."""
    return np.where((h < 0) & (1.0 + np.tanh(h) < tau), np.float32(0), np.float32(1)).astype(np.float32)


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
