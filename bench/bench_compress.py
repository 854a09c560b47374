"""Depth -> bas-relief at the paper's 701x841: time (median of runs) and what each method keeps.

    .venv/bin/python bench/bench_compress.py [--runs 5] [--synthetic-only] [--json PATH]

Inputs: compress.synthetic_head, and the Lee Perry-Smith head rasterised frontally when
basrelief.render is available. Columns:

* ``median ms`` / ``min ms``: wall time of ``compress`` over the runs; ``cpu ms``: median process
  CPU time (all threads), which a shared, loaded machine disturbs less;
* ``rank``: Spearman correlation of relief and depth on the foreground (global order kept);
* ``detail``: band-pass (Gaussian 2 px minus 8 px) energy of the relief over the input's, both
  normalised to a unit foreground range, on the foreground away from the rim and the input's
  jumps (16 px clear of any slope >= 5): > 1 means detail grew relative to
  the relief's depth, as a bas-relief needs;
* ``shape``: the same for the low band (Gaussian 32 px, mean removed): < 1 means the overall
  shape was flattened.

``--json PATH`` also writes the rows (bench/stagejson.py) for run_all.py's stage table.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.stats import spearmanr

from basrelief.compress import compress, synthetic_head

import stagejson  # bench/: the --json rows

CONFIGS = {  # compress's keywords
    "ahe": {"method": "ahe"},
    "ahe mix=1": {"method": "ahe", "mix": 1.0},
    "gradient": {"method": "gradient"},
    "gradient boost=2": {"method": "gradient", "detail_boost": 2.0},
}


def _unit(h, m):
    h = np.where(m, h.astype(np.float64), 0.0)
    return (h - h[m].min()) / np.ptp(h[m])


def smooth_region(d, m, threshold=5.0):
    """The foreground away from its rim and from the input's jumps, where both bands mean shape."""
    steep = np.hypot(*np.gradient(np.where(m, d.astype(np.float64), 0.0))) >= threshold
    return ndimage.binary_erosion(m, iterations=8) & ~ndimage.binary_dilation(steep, iterations=16)


def bands(h, m, inner):
    """(band-pass std, low-pass std) of a unit-range height on ``inner``."""
    u = _unit(h, m)
    fine = ndimage.gaussian_filter(u, 2.0) - ndimage.gaussian_filter(u, 8.0)
    low = ndimage.gaussian_filter(u, 32.0)
    return float(np.std(fine[inner])), float(np.std(low[inner]))


def inputs(synthetic_only: bool):
    d, m, _ = synthetic_head(841, 701)
    yield "synthetic head", d, m
    if synthetic_only:
        return
    try:
        from basrelief.heads.models import lee_perry_smith
        from basrelief.heads.raster import rasterize
    except ImportError:
        return
    maps = rasterize(lee_perry_smith(), np.eye(3), (841, 701))
    yield "Lee Perry-Smith", maps.depth, maps.mask


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="timed runs per case (median reported)")
    ap.add_argument("--synthetic-only", action="store_true")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    rows = []
    print(f"{'input':16s} {'method':18s} {'median ms':>9s} {'min ms':>7s} {'cpu ms':>7s} {'rank':>6s} {'detail':>7s} {'shape':>6s}")
    for name, d, m in inputs(args.synthetic_only):
        inner = smooth_region(d, m)
        fine0, low0 = bands(d, m, inner)
        for label, cfg in CONFIGS.items():
            times, cpu = [], []
            for _ in range(max(1, args.runs)):
                t, c = time.perf_counter(), time.process_time()
                r = compress(d, m, **cfg)
                times.append(time.perf_counter() - t)
                cpu.append(time.process_time() - c)
            fine, low = bands(r, m, inner)
            rho = spearmanr(r[m], d[m]).correlation
            print(f"{name:16s} {label:18s} {statistics.median(times) * 1e3:9.0f} {min(times) * 1e3:7.0f} {statistics.median(cpu) * 1e3:7.0f} "
                  f"{rho:6.3f} {fine / fine0:7.2f} {low / low0:6.2f}")
            rows.append(stagejson.row(f"{label} ({name})", times, f"{d.shape[1]}x{d.shape[0]}",
                                      f"rank {rho:.3f}, detail {fine / fine0:.2f}, shape {low / low0:.2f}"))
    stagejson.write(args.json, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
