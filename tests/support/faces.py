"""Faces with known shape and albedo for the relighting tests and benchmarks: a half ellipsoid with a
nose and brows, and skin-like albedos whose features sit where every face has them (the class assumption
the quotient image rests on).
"""

from __future__ import annotations

import numpy as np

from basrelief.config import FRAME_SIZE
from basrelief.relight.bootstrap import smooth_random_albedo


def synthetic_face_height(size: tuple[int, int] = FRAME_SIZE, *, width: float = 0.36, height: float = 0.44,
                          depth: float = 0.8, nose: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """A face-like height field for tests and benchmarks: a half ellipsoid with a nose and brow ridge.

    ``width``/``height`` are the semi-axes as fractions of the frame width/height, ``depth`` the ellipsoid's
    depth relative to its half width, ``nose`` the nose's height relative to the same. Returns the height
    (H, W) float32 in pixels and the mask (H, W) bool. The nose casts shadows under grazing light.
    """
    w, h = (int(v) for v in size)
    col, row = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    u = (col - (w - 1) / 2) / (width * w)
    v = (row - (h - 1) / 2) / (height * h)
    r2 = u * u + v * v
    mask = r2 < 0.98
    a = width * w
    z = depth * a * np.sqrt(np.clip(1.0 - r2, 0.0, None))
    z += nose * a * np.exp(-((u / 0.09) ** 2 + ((v - 0.05) / 0.22) ** 2))
    z += 0.06 * a * np.exp(-((np.abs(u) - 0.35) / 0.2) ** 2 - ((v + 0.3) / 0.06) ** 2)  # brows
    return np.where(mask, z, 0.0).astype(np.float32), mask


def synthetic_face_albedo(size: tuple[int, int], rng: np.random.Generator, *, width: float = 0.36,
                          height: float = 0.44) -> np.ndarray:
    """A face-like albedo (H, W) float32 for :func:`synthetic_face_height`'s frame: a skin level with a few
    percent of smooth variation, darker brows, eyes and lips whose strength and place vary per draw.

    Faces share where their albedo features are; that is the class assumption the quotient image rests on.
    """
    w, h = (int(v) for v in size)
    col, row = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    u = (col - (w - 1) / 2) / (width * w)
    v = (row - (h - 1) / 2) / (height * h)
    j = lambda s=0.02: rng.uniform(-s, s)
    skin = rng.uniform(0.5, 0.8) * (1.0 + 0.05 * smooth_random_albedo((h, w), rng, mean=0.0, spread=1.0, scale=0.2))
    dark = np.ones_like(u)
    for side in (-1, 1):
        brow = np.exp(-(((u - side * (0.35 + j())) / 0.17) ** 4) - ((v + 0.33 + j()) / 0.045) ** 2)
        eye = np.exp(-((u - side * (0.35 + j())) / 0.1) ** 2 - ((v + 0.17 + j()) / 0.04) ** 2)
        dark *= 1.0 - rng.uniform(0.3, 0.7) * brow
        dark *= 1.0 - rng.uniform(0.5, 0.8) * eye
    lips = np.exp(-((u + j()) / 0.25) ** 4 - ((v - 0.5 + j()) / 0.05) ** 2)
    dark *= 1.0 - rng.uniform(0.15, 0.4) * lips
    return np.clip(skin * dark, 0.02, 1.0).astype(np.float32)
