"""Rasteriser timings: the Lee Perry-Smith head at 1024x1024 and at the paper's 701x841 (W x H).

Run: ``.venv/bin/python bench/bench_raster.py [--runs N] [--json PATH]``. Prints the median and minimum wall
time (and the CPU time, which is steadier on a shared machine) of ``rasterize`` with and without the normal
map, and of a Lambert picture with cast shadows. ``--json PATH`` also writes the rows (bench/stagejson.py)
for run_all.py's stage table.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from basrelief.heads import models as head
from basrelief.heads import raster

import stagejson  # bench/: the --json rows

SIZES = ((1024, 1024), (841, 701))  # (H, W)


def _time(fn, repeats: int) -> tuple[list[float], float, float, float]:
    fn()  # warm caches (textures, vertex normals, tangent frames)
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, float(np.median(wall)), float(np.min(wall)), float(np.median(cpu))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", "--repeats", dest="repeats", type=int, default=7,
                    help="timed runs per case (median reported; 5 or more for a published figure)")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    repeats = max(1, args.repeats)
    rows = []
    mesh = head.lee_perry_smith()
    print(f"{'case':<34} {'size (WxH)':>11} {'median s':>9} {'min s':>7} {'cpu s':>7} {'pixels':>8}")
    for h, w in SIZES:
        maps = raster.rasterize(mesh, shape=(h, w))
        cases = [
            ("rasterize (normal map)", lambda: raster.rasterize(mesh, shape=(h, w))),
            ("rasterize (no normal map)", lambda: raster.rasterize(mesh, shape=(h, w), normal_map=False)),
            ("lambert_image, cast shadows", lambda: raster.lambert_image(maps, (1, 1, 1), cast_shadows=True)),
        ]
        for name, fn in cases:
            wall, med, best, cpu = _time(fn, repeats)
            print(f"{name:<34} {f'{w}x{h}':>11} {med:9.3f} {best:7.3f} {cpu:7.3f} {int(maps.mask.sum()):8d}")
            rows.append(stagejson.row(name, wall, f"{w}x{h}", f"cpu {cpu:.3f} s, {int(maps.mask.sum())} pixels"))
    stagejson.write(args.json, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
