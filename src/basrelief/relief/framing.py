"""Framing: which part of the working frame a relief's files hold (the ``crop`` option).

The method always works in its canonical frame (the face placed by the region's table). To move or
size the subject on the plaque, the method runs on a frame scaled so that the box asked is exactly the
working size (:func:`framed_config`: a box of 0.8 of the frame runs a frame 1/0.8 as large, with the
width : depth ratio of the box, not of the larger frame), and the height field, its normals, its mask
and the stage pictures are then cut to that box in whole pixels (no resampling, so the heights are the
recovered ones). A box reaching past the frame continues the field there (height 0, outside the mask):
a box larger than the frame makes the subject smaller on the same plaque.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..config import FRAME_SIDE_LIMITS, replace


def framed_config(cfg, box: tuple[float, float, float, float] | None):
    """The pipeline's config (a :class:`~basrelief.config.PipelineConfig`) for a relief framed to ``box``:
    its frame scaled so the box holds ``cfg``'s working size, its ratio that of the box's width; the
    box's size in pixels; and the warning to give when the frame would pass the largest working side and
    is held there (the relief is then smaller than the working size)."""
    if box is None:
        return cfg, None, None
    w, h = cfg.size
    side = max(w / box[2], h / box[3])
    hold = min(1.0, FRAME_SIDE_LIMITS[1] / side)
    width, height = max(16, round(w / box[2] * hold)), max(16, round(h / box[3] * hold))
    warning = None
    if hold < 1.0:
        warning = (f"crop {','.join(f'{v:g}' for v in box)} would need a {math.ceil(w / box[2])}x"
                   f"{math.ceil(h / box[3])} working frame; made at {width}x{height}, so the relief is "
                   f"{round(box[2] * width)}x{round(box[3] * height)}, not {w}x{h}")
    size = (w, h) if hold == 1.0 else (round(box[2] * width), round(box[3] * height))
    ratio = cfg.width_to_depth * width / size[0]  # depth is the box's width / the ratio asked
    return replace(cfg, size=(width, height), width_to_depth=ratio), size, warning


def crop_pixels(box: tuple[float, float, float, float], shape: tuple[int, int],
                size: tuple[int, int] | None = None) -> tuple[int, int, int, int]:
    """The box (x, y, w, h fractions of the frame) as whole pixels (col, row, cols, rows), at least 2x2;
    ``size`` (cols, rows) when the frame was made for the box to hold exactly that (:func:`framed_config`)."""
    h, w = shape
    x, y, bw, bh = box
    cols, rows = size or (max(2, round(bw * w)), max(2, round(bh * h)))
    return round(x * w), round(y * h), cols, rows


def crop_array(a: np.ndarray, px: tuple[int, int, int, int], fill=0, *, stack: bool = False) -> np.ndarray:
    """``a`` (H, W, ...), or a stack (k, H, W) of them, cut to the pixel box, ``fill`` where the box leaves
    the frame."""
    if stack:
        return np.stack([crop_array(s, px, fill) for s in a])
    col, row, cols, rows = px
    h, w = a.shape[:2]
    out = np.full((rows, cols) + a.shape[2:], fill, dtype=a.dtype)
    r0, r1, c0, c1 = max(row, 0), min(row + rows, h), max(col, 0), min(col + cols, w)
    if r1 > r0 and c1 > c0:
        out[r0 - row:r1 - row, c0 - col:c1 - col] = a[r0:r1, c0:c1]
    return out


def crop_relief(relief, box: tuple[float, float, float, float] | None, ratio: float | None = None,
                size: tuple[int, int] | None = None, warning: str | None = None):
    """The relief (a :class:`~basrelief.relief.pipeline.Relief`) with its frame cut to ``box``; itself when None.
    ``ratio``, ``size`` and ``warning`` are :func:`framed_config`'s: the width : depth asked of the cut
    relief (its config then says so), its size in pixels, and a warning to join its warnings.

    The photo-to-height affine and the landmarks move with the frame, so report.json stays true.
    """
    if box is None:
        return relief
    h, w = relief.heights.shape
    px = crop_pixels(box, (h, w), size)
    col, row = px[0], px[1]
    flat = np.zeros(3, np.float32)
    flat[2] = 1.0  # the field outside the frame faces the viewer
    normals = crop_array(relief.normals, px, 0)
    outside = ~crop_array(np.ones((h, w), bool), px, False)
    normals[outside] = flat
    images = {}
    for name, img in relief.images.items():  # the frame's pictures are cut with it; others stay as they are
        img = np.asarray(img)
        stack = img.ndim == 3 and img.shape[1:] == (h, w)
        framed = stack or img.shape[:2] == (h, w)
        images[name] = crop_array(img, px, False if img.dtype == bool else 0, stack=stack) if framed else img
    affine = np.asarray(relief.affine, np.float64).copy()
    affine[:, 2] -= (col, row)  # photo pixels -> the cut frame's pixels (landmarks stay in photo pixels)
    config = relief.config if ratio is None else replace(relief.config, width_to_depth=ratio)
    parts = relief.parts
    if parts is not None:  # the parts' map is the frame's too; outside it is background
        from ..face.parts import BACKGROUND

        parts = dataclasses.replace(parts, labels=crop_array(parts.labels, px, BACKGROUND))
    cut = dataclasses.replace(relief, heights=crop_array(relief.heights, px, 0),
                              mask=crop_array(relief.mask, px, False), images=images, affine=affine, config=config,
                              warnings=[*relief.warnings, *([warning] if warning else [])], parts=parts)
    cut.normals = normals  # the frame's own, cut: at the cut's edge they are not those of the cut heights
    return cut
