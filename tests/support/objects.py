"""Sculpted objects with exact truth, photographed: subjects with no face (a pet, a cup, a carving) for the
benchmarks that score what the pipeline makes of a photo without one.

Each seed gives its own object (:func:`sculpted_object`): a rounded silhouette of overlapping ellipses, a cushion
over it, and bumps, dents, ridges and grooves from 3 to 40 px across. :func:`object_photo` lights it from the upper
left with ambient fill and cast shadows, with a smooth albedo and darker markings, in front of a textured wall, and
encodes it as a camera would (sRGB, noise).
"""

from __future__ import annotations

import cv2
import numpy as np

from .groundtruth import TruthPhoto

PHOTO = (640, 560)  # W, H
LIGHT = (-0.35, 0.45, 1.0)  # camera frame: from the upper left, in front
AMBIENT = 0.3
STAND_OFF = 25.0  # px: how far in front of the wall the object's outline stands


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], sigma: float) -> np.ndarray:
    """Gaussian noise blurred at ``sigma`` px, scaled to unit standard deviation."""
    n = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), sigma)
    return n / max(float(n.std()), 1e-6)


def _silhouette(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """A union of 2-4 rotated ellipses round the photo's centre, its outline rounded."""
    m = np.zeros((h, w), np.uint8)
    for _ in range(int(rng.integers(2, 5))):
        centre = (int(w * (0.5 + rng.uniform(-0.1, 0.1))), int(h * (0.52 + rng.uniform(-0.1, 0.1))))
        axes = (int(w * rng.uniform(0.12, 0.28)), int(w * rng.uniform(0.12, 0.28)))
        cv2.ellipse(m, centre, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
    return cv2.GaussianBlur(m.astype(np.float32), (0, 0), 6.0) > 0.5


def _strokes(rng: np.random.Generator, mask: np.ndarray, count: int) -> np.ndarray:
    """``count`` ridges and grooves: smooth random curves inside ``mask``, each a blurred line of its own width and
    height (px), raised or sunk."""
    h, w = mask.shape
    ys, xs = np.nonzero(mask)
    out = np.zeros((h, w), np.float32)
    t = np.linspace(0.0, 1.0, 40)[:, None]
    for _ in range(count):
        p = np.stack([[xs[i], ys[i]] for i in rng.integers(0, len(xs), 3)]).astype(np.float64)
        curve = (1 - t) ** 2 * p[0] + 2 * t * (1 - t) * p[1] + t ** 2 * p[2]  # a quadratic Bezier through the mask
        line = np.zeros((h, w), np.float32)
        cv2.polylines(line, [np.round(curve).astype(np.int32)], False, 1.0, 1, cv2.LINE_AA)
        line = cv2.GaussianBlur(line, (0, 0), float(rng.uniform(1.5, 3.0)))
        line /= max(float(line.max()), 1e-6)
        out += np.float32(rng.choice([-1.0, 1.0]) * rng.uniform(1.5, 4.0)) * line
    return out


def sculpted_object(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``(depth, mask)`` of seed ``seed``'s object: (H, W) float32 pixel units (larger = nearer), 0 off ``mask``."""
    rng = np.random.default_rng(seed)
    w, h = PHOTO
    mask = _silhouette(rng, w, h)
    d = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    d = np.minimum(d, cv2.GaussianBlur(d, (0, 0), 12.0))  # no crease along the distance's medial axis
    top = float(d.max())
    depth = 0.6 * np.sqrt(np.maximum(top ** 2 - (top - np.minimum(d, top)) ** 2, 0.0))  # a cushion, round at its edge
    fade = np.clip(d / 15.0, 0.0, 1.0) ** 2  # the features fade out toward the outline
    ys, xs = np.nonzero(mask)
    yy, xx = np.mgrid[:h, :w].astype(np.float32)
    bumps = np.zeros((h, w), np.float32)
    for _ in range(int(rng.integers(8, 15))):
        i = int(rng.integers(len(xs)))
        sigma = float(np.exp(rng.uniform(np.log(4.0), np.log(30.0))))
        height = (1.0 if rng.uniform() < 0.6 else -1.0) * rng.uniform(0.6, 1.5) * sigma
        bumps += np.float32(height) * np.exp(-((xx - xs[i]) ** 2 + (yy - ys[i]) ** 2) / np.float32(2 * sigma ** 2))
    depth = depth + fade * (bumps + _strokes(rng, mask, int(rng.integers(6, 13))))
    depth = np.where(mask, depth - min(0.0, float(depth[mask].min())), 0.0).astype(np.float32)
    return depth, mask


def object_photo(seed: int) -> TruthPhoto:
    """Seed ``seed``'s object photographed (see the module's docstring), with its truth in the photo's pixels (the
    relief: its depth through Sun et al.'s AHE)."""
    from basrelief.compress import compress
    from basrelief.core import geometry
    from basrelief.core.imageio import srgb_encode
    from basrelief.render.metal import cast_shadow

    depth, mask = sculpted_object(seed)
    rng = np.random.default_rng(seed + 10_000)
    h, w = mask.shape
    scene = np.where(mask, depth + np.float32(STAND_OFF), 0.0).astype(np.float32)  # the wall at 0 behind it
    scene = cv2.GaussianBlur(scene, (0, 0), 0.7)  # the outline's pixels part object, part wall
    light = geometry.unit(LIGHT)
    normals = geometry.height_to_normals(scene)
    direct = np.clip(normals @ light.astype(np.float32), 0.0, None) * cast_shadow(scene, light)
    albedo = 0.62 + 0.06 * _smooth_noise(rng, (h, w), 40.0)
    markings = cv2.GaussianBlur((_smooth_noise(rng, (h, w), 25.0) > 1.2).astype(np.float32), (0, 0), 3.0)
    albedo = np.where(mask, albedo * (1.0 - 0.45 * markings), 0.45 + 0.05 * _smooth_noise(rng, (h, w), 15.0))
    grey = albedo * (AMBIENT + (1.0 - AMBIENT) * direct)
    tint = np.where(mask[..., None], np.float32([1.0, 0.86, 0.72]), np.float32([0.82, 0.86, 0.9]))
    linear = np.clip(grey[..., None] * tint, 0.0, 1.0)
    photo = np.clip(srgb_encode(linear) + rng.normal(0.0, 0.01, linear.shape), 0.0, 1.0).astype(np.float32)
    return TruthPhoto(photo, compress(depth, mask), mask, depth)
