"""Relief restoration from a single rubbing (Li et al., IEEE TVCG 2012; ref. [6] of the paper, Fig. 13).

A rubbing is paper pressed onto a carved stone and inked: how much ink a spot takes follows how high the
stone stands there, so the image is, to a first approximation, a picture of the height. Its two scales
mean different things, and the method treats them apart:

- the **base layer**, the rubbing smoothed by an edge-preserving filter (bilateral), is the relief's
  overall form: its flat levels and the steps between them, whose edges the filter keeps sharp. Its
  height is the smoothed intensity itself.
- the **detail layer**, what the smoothing took away, is the carving on that form. Its height is
  rebuilt from its *gradients* by Poisson integration (least squares, :func:`integrate_gradients`),
  after compressing large ones (``sign(g) log(1 + a|g|) / a``) so that a stray dark spot does not
  become a pit; the detail is then added to the base at a chosen share of its depth.

A photograph is "treated as a rubbing" by taking its brighter tones as the nearer (``raised="bright"``);
a real rubbing's ink is on the raised stone (``raised="dark"``). Everything is a vectorised filter or one
sparse solve: no per-pixel Python.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..config import WIDTH_TO_DEPTH, RubbingConfig
from ..core.errors import ConfigError
from .image_match import compress_gradients
from .integrate import integrate_gradients
from .scale import scale_to_ratio


@dataclass(frozen=True)
class RubbingLayers:
    """The rubbing's two layers (grey, (H, W) float32) and the heights rebuilt from each (pixel units,
    the base's at depth 1, the detail's at its share of it)."""

    base: np.ndarray
    detail: np.ndarray
    base_height: np.ndarray
    detail_height: np.ndarray


def _span(values: np.ndarray) -> float:
    """The robust range (1st to 99th percentile) of ``values``: one outlier pixel does not set the scale."""
    lo, hi = np.percentile(values, [1.0, 99.0])
    return float(hi - lo)


def base_layer(image: np.ndarray, cfg: RubbingConfig) -> np.ndarray:
    """The edge-preserving smoothing of the rubbing: ``cfg.base_passes`` bilateral passes at a spatial
    sigma of ``cfg.base_sigma`` of the width and a range sigma of ``cfg.base_range`` grey levels."""
    sigma = max(cfg.base_sigma * image.shape[1], 0.5)
    d = 2 * int(round(1.5 * sigma)) + 1  # the kernel's diameter: +-1.5 sigma holds 87% of the Gaussian's mass
    out = np.ascontiguousarray(image, np.float32)
    for _ in range(cfg.base_passes):
        out = cv2.bilateralFilter(out, d, float(cfg.base_range), float(sigma), borderType=cv2.BORDER_REFLECT)
    return out


def rubbing_layers(image: np.ndarray, mask: np.ndarray | None = None, cfg: RubbingConfig | None = None) -> RubbingLayers:
    """Split ``image`` (grey (H, W) in [0, 1]) into its base and detail layers and rebuild each one's heights
    over ``mask`` (None: the whole image)."""
    cfg = cfg or RubbingConfig()
    g = np.asarray(image, np.float64)
    if g.ndim != 2 or min(g.shape) < 4:
        raise ConfigError(f"a rubbing is a grey (H, W) image of at least 4x4 pixels, got shape {g.shape}")
    if not np.all(np.isfinite(g)):
        raise ConfigError("the rubbing holds NaN or infinite values")
    m = np.ones(g.shape, bool) if mask is None else np.asarray(mask, bool)
    if m.shape != g.shape or not m.any():
        raise ConfigError("the rubbing's mask must have the image's shape and some foreground")
    g = g if cfg.raised == "bright" else 1.0 - g
    base = base_layer(g, cfg).astype(np.float64)
    detail = g - base
    span = _span(base[m])
    base_h = np.where(m, (base - base[m].min()) / (span if span > 1e-9 else 1.0), 0.0)
    # The detail's heights from its gradients: forward differences, compressed, integrated in least squares.
    p = np.zeros_like(detail)
    q = np.zeros_like(detail)
    p[:, :-1] = compress_gradients(np.diff(detail, axis=1), cfg.detail_compress)
    q[:-1, :] = -compress_gradients(np.diff(detail, axis=0), cfg.detail_compress)  # q = dh/dy = -dh/drow
    detail_h = integrate_gradients(p, q, m, sampling="forward").astype(np.float64)
    d_span = _span(detail_h[m])
    detail_h = np.where(m, detail_h * (cfg.detail_weight / d_span if d_span > 1e-9 else 0.0), 0.0)
    return RubbingLayers(base.astype(np.float32), detail.astype(np.float32), base_h.astype(np.float32),
                         detail_h.astype(np.float32))


def rubbing_relief(image: np.ndarray, mask: np.ndarray | None = None, cfg: RubbingConfig | None = None, *,
                   width_to_depth: float = WIDTH_TO_DEPTH) -> np.ndarray:
    """The relief (H, W) float32 restored from a rubbing (or a photo treated as one): base plus detail
    heights, scaled to ``W / width_to_depth`` over ``mask``, 0 outside."""
    layers = rubbing_layers(image, mask, cfg)
    return scale_to_ratio(layers.base_height + layers.detail_height, mask, width_to_depth)
