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

from ..config import WIDTH_TO_DEPTH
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


def base_layer(image: np.ndarray, *, sigma: float, range_sigma: float, passes: int) -> np.ndarray:
    """The edge-preserving smoothing of the rubbing: ``passes`` bilateral passes at a spatial sigma of ``sigma``
    of the width and a range sigma of ``range_sigma`` grey levels."""
    sigma = max(sigma * image.shape[1], 0.5)
    d = 2 * int(round(1.5 * sigma)) + 1  # the kernel's diameter: +-1.5 sigma holds 87% of the Gaussian's mass
    out = np.ascontiguousarray(image, np.float32)
    for _ in range(passes):
        out = cv2.bilateralFilter(out, d, float(range_sigma), float(sigma), borderType=cv2.BORDER_REFLECT)
    return out


def rubbing_layers(image: np.ndarray, mask: np.ndarray | None = None, *, raised: str = "bright",
                   base_sigma: float = 0.015, base_range: float = 0.1, base_passes: int = 2,
                   detail_compress: float = 20.0, detail_weight: float = 0.5) -> RubbingLayers:
    """Split ``image`` (grey (H, W) in [0, 1]) into its base and detail layers and rebuild each one's heights
    over ``mask`` (None: the whole image).

    Parameters
    ----------
    raised : which tone is nearer: "bright" (a photo) or "dark" (a rubbing's ink on the raised stone).
    base_sigma : the bilateral smoothing's spatial sigma / frame width: the base layer's scale.
    base_range : the bilateral range sigma (grey levels): edges stronger than this stay in the base.
    base_passes : bilateral passes (each smooths the last).
    detail_compress : the detail's gradients compressed ``sign(g) log(1 + a|g|) / a`` with this ``a`` before
        integration, so that a stray dark spot does not become a pit.
    detail_weight : the detail relief's depth / the base relief's depth.
    """
    if raised not in ("bright", "dark"):
        raise ConfigError(f"raised must be 'bright' or 'dark', got {raised!r}")
    if not (0 < base_sigma <= 0.2 and base_range > 0 and detail_compress >= 0 and 0 <= detail_weight <= 10):
        raise ConfigError(f"a rubbing needs base_sigma in (0, 0.2], base_range > 0, detail_compress >= 0 and "
                          f"detail_weight in [0, 10], got {base_sigma}, {base_range}, {detail_compress} and "
                          f"{detail_weight}")
    if not (isinstance(base_passes, int) and 1 <= base_passes <= 8):
        raise ConfigError(f"base_passes must be 1 to 8, got {base_passes!r}")
    g = np.asarray(image, np.float64)
    if g.ndim != 2 or min(g.shape) < 4:
        raise ConfigError(f"a rubbing is a grey (H, W) image of at least 4x4 pixels, got shape {g.shape}")
    if not np.all(np.isfinite(g)):
        raise ConfigError("the rubbing holds NaN or infinite values")
    m = np.ones(g.shape, bool) if mask is None else np.asarray(mask, bool)
    if m.shape != g.shape or not m.any():
        raise ConfigError("the rubbing's mask must have the image's shape and some foreground")
    g = g if raised == "bright" else 1.0 - g
    base = base_layer(g, sigma=base_sigma, range_sigma=base_range, passes=base_passes).astype(np.float64)
    detail = g - base
    span = _span(base[m])
    base_h = np.where(m, (base - base[m].min()) / (span if span > 1e-9 else 1.0), 0.0)
    # The detail's heights from its gradients: forward differences, compressed, integrated in least squares.
    p = np.zeros_like(detail)
    q = np.zeros_like(detail)
    p[:, :-1] = compress_gradients(np.diff(detail, axis=1), detail_compress)
    q[:-1, :] = -compress_gradients(np.diff(detail, axis=0), detail_compress)  # q = dh/dy = -dh/drow
    detail_h = integrate_gradients(p, q, m, sampling="forward").astype(np.float64)
    d_span = _span(detail_h[m])
    detail_h = np.where(m, detail_h * (detail_weight / d_span if d_span > 1e-9 else 0.0), 0.0)
    return RubbingLayers(base.astype(np.float32), detail.astype(np.float32), base_h.astype(np.float32),
                         detail_h.astype(np.float32))


def rubbing_relief(image: np.ndarray, mask: np.ndarray | None = None, *, width_to_depth: float = WIDTH_TO_DEPTH,
                   **params) -> np.ndarray:
    """The relief (H, W) float32 restored from a rubbing (or a photo treated as one): base plus detail
    heights, scaled to ``W / width_to_depth`` over ``mask``, 0 outside; ``params``: :func:`rubbing_layers`'
    keywords, with its defaults."""
    layers = rubbing_layers(image, mask, **params)
    return scale_to_ratio(layers.base_height + layers.detail_height, mask, width_to_depth)
