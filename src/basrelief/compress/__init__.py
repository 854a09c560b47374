"""3D depth map to bas-relief height field: the offline half of the training data (Sun et al. 2009,
the compression the paper uses).

Two interchangeable methods behind :func:`compress`, one file each:

* ``"ahe"`` (:mod:`.ahe`): Sun et al. 2009, gradient-weighted, contrast-limited, multi-window
  adaptive histogram equalisation of the heights;
* ``"gradient"`` (:mod:`.gradient`): gradient-domain attenuation and re-integration (Weyrich et al.
  2007, Kerber et al. 2009 style).

Both take a depth in pixel units (larger = nearer) and a foreground mask, and give a float32 relief
whose foreground spans exactly ``W / width_to_depth`` pixels from 0, with 0 on the background.
"""

from __future__ import annotations

import numpy as np

from ..config import WIDTH_TO_DEPTH
from ..core.errors import ConfigError
from ..shape.scale import scale_to_ratio
from .ahe import adaptive_equalize
from .gradient import gradient_compress

__all__ = ["compress", "adaptive_equalize", "gradient_compress", "linear_shape", "synthetic_head"]


def _checked(depth, mask) -> tuple[np.ndarray, np.ndarray]:
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ConfigError(f"a depth map is a 2-D array, got shape {depth.shape}")
    mask = np.isfinite(depth) if mask is None else np.asarray(mask, bool)
    if mask.shape != depth.shape:
        raise ConfigError(f"mask shape {mask.shape} does not match depth shape {depth.shape}")
    mask = mask & np.isfinite(depth)
    if not mask.any():
        raise ConfigError("the depth map has no foreground (empty mask)")
    return np.where(mask, depth, 0.0), mask


def _unit_range(h: np.ndarray, mask: np.ndarray) -> np.ndarray:
    lo, hi = float(h[mask].min()), float(h[mask].max())
    return np.where(mask, (h - lo) / (hi - lo if hi > lo else 1.0), 0.0)


def linear_shape(depth: np.ndarray, mask: np.ndarray, gradient_threshold: float = 5.0) -> np.ndarray:
    """The depth with its jumps closed up and nothing else changed: slopes at or above the threshold
    set to zero and the rest integrated back (unscaled). What a "linear" relief of a scene with
    occlusions has to be: the plain depth would keep every silhouette step at full, scaled height."""
    return gradient_compress(depth, mask, threshold=gradient_threshold, beta=1.0)


def compress(depth: np.ndarray, mask: np.ndarray | None = None, *, method: str = "ahe", bins: int = 64,
             windows: tuple[int, ...] = (16, 32, 64, 128), clip: float = 4.0, gradient_threshold: float = 5.0,
             mix: float = 0.5, attenuation_alpha: float = 0.1, attenuation_beta: float = 0.9, detail_boost: float = 0.0,
             detail_sigma: float = 4.0, width_to_depth: float = WIDTH_TO_DEPTH) -> np.ndarray:
    """Compress a depth map into a bas-relief by ``method``, scaled to ``W / width_to_depth``.

    For ``"ahe"`` the equalised heights (in [0, 1]) are blended by ``mix`` (1 = equalised only)
    with :func:`linear_shape` of the depth normalised to [0, 1]; the blend is then linearly scaled
    (paper: width:depth 50:1).

    Parameters
    ----------
    method : "ahe" (Sun et al. 2009, the paper's: :func:`~.ahe.adaptive_equalize`) or "gradient"
        (:func:`~.gradient.gradient_compress`).
    bins : AHE histogram bins over the foreground's height range (the mapping is linear inside a bin).
    windows : AHE window sizes in pixels, averaged (multi-window).
    clip : AHE clip limit: the largest local mapping slope as a multiple of the linear one (1 = linear).
    gradient_threshold : gradients steeper than this (pixel units) are silhouette jumps.
    mix : AHE: weight of the equalised heights against the linearly scaled heights.
    attenuation_alpha, attenuation_beta : gradient method: the Fattal-style attenuation's strength and exponent.
    detail_boost : gradient method: unsharp-mask gain on the slopes' detail finer than ``detail_sigma`` pixels
        (0 = off).
    """
    _check(method, bins, windows, clip, gradient_threshold, mix, attenuation_alpha, attenuation_beta, detail_boost,
           detail_sigma)
    depth, mask = _checked(depth, mask)
    if method == "ahe":
        eq = adaptive_equalize(depth, mask, windows=windows, bins=bins, clip=clip,
                               gradient_threshold=gradient_threshold)
        if mix < 1.0:
            eq = mix * eq + (1.0 - mix) * _unit_range(linear_shape(depth, mask, gradient_threshold), mask)
        return scale_to_ratio(eq, mask, width_to_depth)
    h = gradient_compress(depth, mask, threshold=gradient_threshold, alpha=attenuation_alpha, beta=attenuation_beta,
                          boost=detail_boost, sigma=detail_sigma)
    return scale_to_ratio(h, mask, width_to_depth)


def _check(method, bins, windows, clip, gradient_threshold, mix, alpha, beta, boost, sigma) -> None:
    if method not in ("ahe", "gradient"):
        raise ConfigError(f"compression method must be 'ahe' or 'gradient', got {method!r}")
    if not (bins > 0 and len(windows) > 0 and all(w >= 2 for w in windows)):
        raise ConfigError(f"bins must be positive and windows sizes >= 2, got {bins} and {windows}")
    if not clip >= 1:
        raise ConfigError(f"clip must be >= 1 (1 = linear scaling), got {clip}")
    if not (gradient_threshold > 0 and 0 <= mix <= 1):
        raise ConfigError(f"gradient_threshold must be positive and mix in [0, 1], got {gradient_threshold} and {mix}")
    if not (alpha > 0 and 0 < beta <= 1 and boost >= 0 and sigma > 0):
        raise ConfigError(f"attenuation_alpha must be positive, attenuation_beta in (0, 1], detail_boost >= 0 and "
                          f"detail_sigma positive, got {alpha}, {beta}, {boost} and {sigma}")


def synthetic_head(height: int = 841, width: int = 701) -> tuple[np.ndarray, np.ndarray, dict]:
    """A face-like depth map in pixel units, for tests and benchmarks when no rendered head is at hand.

    An ellipsoidal head (nose, eye sockets, brow, lips as Gaussians) stands 0.15 H in front of a
    torso block below the chin, which itself stands 0.1 H off the background (0): two silhouette
    jumps, one at the mask's edge and one inside it. Returns ``(depth, mask, points)`` where ``points``
    names (row, col) positions: nose tip, cheek, eye socket, brow, chin, torso.
    """
    s = height / 841.0
    r, c = np.mgrid[0:height, 0:width].astype(np.float64)
    cy, cx = 0.42 * height, 0.5 * width
    ay, ax, az = 0.34 * height, 0.3 * width, 210 * s
    u, w = (c - cx) / ax, (r - cy) / ay
    inside = u * u + w * w < 1
    head = az * np.sqrt(np.clip(1 - u * u - w * w, 0, None))

    def bump(row, col, sr, sc, amp):
        return amp * np.exp(-0.5 * (((r - row) / sr) ** 2 + ((c - col) / sc) ** 2))

    eye_r, eye_dc, nose_r = cy - 0.05 * height, 0.12 * width, cy + 0.05 * height
    face = (bump(nose_r, cx, 0.07 * height, 0.035 * width, 45 * s)  # nose
            - bump(eye_r, cx - eye_dc, 0.03 * height, 0.05 * width, 22 * s)  # eye sockets
            - bump(eye_r, cx + eye_dc, 0.03 * height, 0.05 * width, 22 * s)
            + bump(eye_r - 0.05 * height, cx, 0.015 * height, 0.16 * width, 8 * s)  # brow ridge
            + bump(cy + 0.16 * height, cx, 0.012 * height, 0.06 * width, 9 * s))  # lips
    torso_base = 0.1 * height
    head_base = torso_base + 0.15 * height
    depth = np.zeros((height, width))
    torso = (r > cy + 0.24 * height) & (np.abs(c - cx) < 0.45 * width)
    depth[torso] = torso_base + 30 * s * np.cos((c[torso] - cx) / (0.45 * width) * np.pi / 2)
    depth[inside] = head_base + head[inside] + face[inside]
    mask = depth > 0
    pts = {
        "nose": (int(nose_r), int(cx)),
        "cheek": (int(nose_r), int(cx + 0.17 * width)),
        "socket": (int(eye_r), int(cx - eye_dc)),
        "brow": (int(eye_r - 0.05 * height), int(cx - eye_dc)),
        "chin": (int(cy + 0.3 * height), int(cx)),
        "torso": (int(0.95 * height), int(cx + 0.3 * width)),
    }
    return depth.astype(np.float32), mask, pts
