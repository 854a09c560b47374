"""The two earlier single-image methods the paper compares with (Fig. 13), timed at the paper's 701x841:
median of N runs of each solver on the astronaut's aligned photo, and of the whole ``make_relief``.

    .venv/bin/python bench/bench_methods.py [--runs 5] [--json PATH]

- image-match: Alexa & Matusik 2010 (reliefs as images), design light (0, 0.5, 1); its likeness (Pearson r of
  its Lambertian render under the design light with the photo) and the render's contrast (standard deviation)
  are printed beside the time, with a side light's r for comparison.
- rubbing: Li et al. 2012 (restoration from a rubbing), over the subject's mask.

``--json PATH`` writes the rows (bench/stagejson.py) for run_all.py's stage table.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from basrelief.core import geometry
from basrelief.core.concurrency import parts_own_the_cores
from basrelief.config import PipelineConfig
from basrelief.core.imageio import read_image
from basrelief.relief.pipeline import make_relief
from basrelief.shape import image_match_relief, rubbing_relief

import stagejson  # bench/: the --json rows

ASTRONAUT = Path(geometry.__file__).resolve().parent / "assets" / "photos" / "astronaut.png"
INTERIOR = (slice(2, -2), slice(2, -2))


def timed(fn, runs: int):
    """Wall seconds of each of ``runs`` calls (after a warm-up), their median CPU seconds (all threads: on a
    shared, loaded machine the wall clock also counts other people's work), and the last result."""
    fn()  # warm-up: imports, FFT plans
    times, cpu, out = [], [], None
    for _ in range(runs):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return times, float(np.median(cpu)), out


def likeness(heights: np.ndarray, photo: np.ndarray, light) -> tuple[float, float]:
    shade = geometry.lambert(geometry.height_to_normals(heights), light)[INTERIOR]
    return float(np.corrcoef(shade.ravel(), photo[INTERIOR].ravel())[0, 1]), float(shade.std())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    photo = read_image(ASTRONAUT, colour=True)
    rows = []
    for method in ("image-match", "rubbing"):
        relief = make_relief(photo, PipelineConfig(method=method))  # the aligned photo and the subject's mask
        aligned, mask = relief.images["input"], relief.mask
        size = f"{aligned.shape[1]}x{aligned.shape[0]}"
        if method == "image-match":
            times, cpu, h = timed(lambda: image_match_relief([aligned], [geometry.RENDER_LIGHT]), a.runs)
            r, contrast = likeness(h, aligned, geometry.RENDER_LIGHT)
            side, _ = likeness(h, aligned, (-0.5, 0.5, 1.0))
            note = (f"solver; r with the photo under the design light {r:.3f} (render s.d. {contrast:.4f}), "
                    f"under (-0.5, 0.5, 1) {side:.3f}")
        else:
            times, cpu, h = timed(lambda: rubbing_relief(aligned, mask), a.runs)
            note = "solver: bilateral base, Poisson-integrated detail, over the subject"
        rows.append(stagejson.row(f"shape: {method}", times, size, note, cpu_median_s=cpu))
        with parts_own_the_cores():  # BLAS at one thread, as the doors run it
            whole, cpu, _ = timed(lambda: make_relief(photo, PipelineConfig(method=method)), max(1, a.runs // 2))
        rows.append(stagejson.row(f"make_relief: {method}", whole, size, "whole pipeline from the photo",
                                  cpu_median_s=cpu))
    for r in rows:
        print(f"{r['stage']:26} {r['size']}  median {r['median_s']:.3f} s (min {r['min_s']:.3f}, max {r['max_s']:.3f}, "
              f"{r['runs']} runs, CPU {r['cpu_median_s']:.3f} s, load {r['load']})  {r.get('note', '')}")
    stagejson.write(a.json, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
