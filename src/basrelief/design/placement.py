"""The portrait in the coin: the circle of the height field that becomes the portrait's disc.

A subject inside the frame (a head, a cat's face, nothing touching the frame's edge) is fitted whole
inside the disc. A bust that runs off the frame (shoulders cut by its bottom or sides) is placed so
that the frame's edges it touches fall outside the disc: the disc's circle then ends the bust in a
curve, the truncation a medallist cuts, instead of the frame's straight edge with a bare strip below it.
"""

from __future__ import annotations

import numpy as np

HEAD_ROOM = 0.01  # the disc's top above the subject's top, as a share of its radius
HEAD_SHARE = 0.35  # the top share of the subject's height whose columns centre the disc (the head)


def portrait_circle(mask: np.ndarray) -> tuple[tuple[float, float], float]:
    """The disc's centre (row, col) and radius, in height-field pixels, for the subject ``mask``."""
    h, w = mask.shape
    rows, cols = np.nonzero(mask)
    edges = {"top": rows.min() == 0, "bottom": rows.max() == h - 1,
             "left": cols.min() == 0, "right": cols.max() == w - 1}
    if not any(edges.values()):  # the whole subject fits: one pixel past its farthest point (bilinear reach)
        rc, cc = (rows.min() + rows.max()) / 2.0, (cols.min() + cols.max()) / 2.0
        return (rc, cc), float(np.sqrt(np.max((rows - rc) ** 2 + (cols - cc) ** 2))) + 1.0
    top = rows.min()
    head = cols[rows <= top + HEAD_SHARE * (rows.max() - top)]
    cc = (head.min() + head.max()) / 2.0
    # the disc stays inside every side the subject touches, and reaches past the others
    limits = [np.inf]
    if edges["left"]:
        limits.append(cc)
    if edges["right"]:
        limits.append(w - 1 - cc)
    if not (edges["left"] or edges["right"]):
        limits.append(max(cc - cols.min(), cols.max() - cc) + 1.0)
    if edges["top"] and edges["bottom"]:
        limits.append((h - 1) / 2)
        rc = (h - 1) / 2
    elif edges["top"]:
        rc = None
    else:
        limits.append((h - 1 - top) / (2 - HEAD_ROOM) if edges["bottom"] else np.inf)
        rc = None
    radius = float(min(limits))
    if not np.isfinite(radius):  # touches only the top: as tall as the subject
        radius = (rows.max() + 1) / 2
    if rc is None:
        rc = radius if edges["top"] else top - HEAD_ROOM * radius + radius
    return (float(rc), float(cc)), radius


def disc(shape: tuple[int, int], centre: tuple[float, float], radius: float) -> np.ndarray:
    """The pixels whose centres lie inside the circle."""
    rr, cc = np.ogrid[: shape[0], : shape[1]]
    return (rr - centre[0]) ** 2 + (cc - centre[1]) ** 2 <= radius ** 2
