"""Time the relief pictures at the paper's 701 x 841: ``python bench/bench_render.py [--repeat N]``.

Prints the median and spread of N runs (default 5) for the frontal render (with and without cast
shadows), an oblique view, the colormap and an 8-panel stage sheet, on a synthetic face-like relief
(ellipsoid, nose, eye sockets) of depth width/50, the paper's ratio.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
from scipy import ndimage

from basrelief.render.colormap import height_colormap
from basrelief.render.shade import render_relief
from basrelief.render.sheet import contact_sheet
from basrelief.render.views import oblique_view

import stagejson  # bench/: the shared timing


def synthetic_face(h: int = 841, w: int = 701) -> tuple[np.ndarray, np.ndarray]:
    r, c = np.mgrid[0:h, 0:w].astype(np.float64)
    e = 1 - ((c - w / 2) / (0.36 * w)) ** 2 - ((r - h / 2) / (0.40 * h)) ** 2
    mask = e > 0
    g = lambda cx, cy, sx, sy: np.exp(-(((c - cx * w) / (sx * w)) ** 2 + ((r - cy * h) / (sy * h)) ** 2) / 2)
    z = np.sqrt(np.clip(e, 0, None)) + 0.35 * g(0.5, 0.52, 0.045, 0.10) \
        - 0.3 * g(0.35, 0.40, 0.07, 0.035) - 0.3 * g(0.65, 0.40, 0.07, 0.035)
    z = ndimage.gaussian_filter(np.where(mask, z, 0.0), 1.5)
    z = np.clip(z - z[mask].min(), 0, None) * mask
    return (z * (w / 50) / z.max()).astype(np.float32), mask




def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    h, m = synthetic_face()
    pics = [render_relief(h, m)] * 8
    cases = {
        "render_relief gold (0,0.5,1), shadows": lambda: render_relief(h, m, material="gold"),
        "render_relief gold, no shadows": lambda: render_relief(h, m, material="gold", shadows=False),
        "render_relief gold light (1/2,1/2,1)": lambda: render_relief(h, m, light=(0.5, 0.5, 1)),
        "oblique_view gold yaw 30 pitch 20": lambda: oblique_view(h, m, 30, 20, material="gold"),
        "height_colormap with contours": lambda: height_colormap(h, m, contour_step=2.0),
        "contact_sheet 8 panels, 300 px cells": lambda: contact_sheet([(f"panel {i}", p) for i, p in enumerate(pics)], 4, 300),
    }
    print(f"{h.shape[1]}x{h.shape[0]} (W x H), depth {h.max():.1f} px, median of {args.repeat} runs")
    for name, fn in cases.items():
        t = stagejson.timed(fn, args.repeat)
        print(f"  {name:40s} {1000 * statistics.median(t):8.1f} ms   (min {1000 * min(t):.1f}, max {1000 * max(t):.1f})")


if __name__ == "__main__":
    main()
