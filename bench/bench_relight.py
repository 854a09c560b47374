"""Time quotient-image relighting at the paper's 701 x 841: one fit, then the 2 SFS lights and the 3 PS lights.

Run: ``.venv/bin/python bench/bench_relight.py [--runs 7] [--objects 8] [--json PATH]``. Uses a synthetic
Lambertian bootstrap (the timing depends on the frame and N only, not on what the objects look like).
``--json PATH`` also writes the rows (bench/stagejson.py) for run_all.py's stage table.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from basrelief.core import geometry
from basrelief.config import FRAME_SIZE as CANONICAL_FRAME
from basrelief.relight import basis_from_normals, fit_quotient, relight
from support.faces import synthetic_face_albedo, synthetic_face_height

import stagejson  # bench/: the --json rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", "--repeats", dest="repeats", type=int, default=7, help="timed runs per case")
    ap.add_argument("--objects", type=int, default=8)
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    rows = []
    h, mask = synthetic_face_height(CANONICAL_FRAME)
    normals = geometry.height_to_normals(h)
    rng = np.random.default_rng(0)
    albedos = np.stack([synthetic_face_albedo(CANONICAL_FRAME, rng) for _ in range(args.objects)])
    bootstrap = basis_from_normals(normals, albedos, mask)
    image = geometry.lambert(normals, geometry.yale_light(-25, 10), synthetic_face_albedo(CANONICAL_FRAME, rng)) * mask

    def run(lights):
        fit = fit_quotient(image, bootstrap)
        return [relight(fit, bootstrap, l) for l in lights]

    for name, lights in (("fit + 2 SFS lights", geometry.sfs_lights()), ("fit + 3 PS lights", geometry.ps_lights()),
                         ("fit only", [])):
        run(lights)  # warm-up
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            run(lights)
            times.append(time.perf_counter() - t)
        print(f"{name:20s} {CANONICAL_FRAME[0]}x{CANONICAL_FRAME[1]} N={args.objects}: "
              f"median {1e3 * statistics.median(times):6.1f} ms  (min {1e3 * min(times):.1f}, {args.repeats} runs)")
        rows.append(stagejson.row(name, times, f"{CANONICAL_FRAME[0]}x{CANONICAL_FRAME[1]}", f"N={args.objects}"))
    stagejson.write(args.json, rows)


if __name__ == "__main__":
    main()
