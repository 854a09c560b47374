"""The whole pipeline at the paper's 701x841 (the canonical frame), per stage: median and spread of
N runs, peak memory, for fused, sfs and ps; the paper's MATLAB timings beside ours as ratios.

    .venv/bin/python bench/bench_pipeline.py [--runs 5] [--json bench/out/pipeline.json]

The input is the bundled astronaut photo (512x512), aligned into the 701x841 frame. Peak memory is the
process's peak RSS (``resource.getrusage``) after the runs of each method, measured in a fresh
subprocess per method so one does not inherit the other's peak.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

# The paper's figures (section 6.5; MATLAB 7.9 on a 2.13 GHz Xeon, 701x841): seconds.
PAPER = {"sfs": {"total": 300.0, "shape": 240.0, "npr": 30.0}, "ps": {"total": 60.0, "shape": 6.0, "npr": 30.0}}
PAPER["fused"] = PAPER["sfs"]  # fused runs the paper's SFS and adds the prior: compared with its SFS figures


def _one_method(method: str, runs: int) -> dict:
    import resource

    import numpy as np

    from basrelief.commands.make import EXAMPLE_PHOTO
    from basrelief.core.concurrency import parts_own_the_cores
    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.relief.pipeline import make_relief

    image = read_image(EXAMPLE_PHOTO, colour=True)
    cfg = PipelineConfig(method=method)
    make_relief(image, cfg)  # warm-up: model loading, template rendering, caches
    per_stage: dict[str, list[float]] = {}
    totals = []
    for _ in range(runs):
        t0 = time.perf_counter()
        with parts_own_the_cores():  # BLAS at one thread, as the doors run it (basrelief make, batch, web)
            r = make_relief(image, cfg)
        totals.append(time.perf_counter() - t0)
        for k, v in r.timings.items():
            per_stage.setdefault(k, []).append(v)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    stats = {k: {"median": statistics.median(v), "min": min(v), "max": max(v)} for k, v in per_stage.items()}
    stats["total"] = {"median": statistics.median(totals), "min": min(totals), "max": max(totals)}
    return {"method": method, "runs": runs, "size": "701x841", "stages": stats, "peak_rss_mb": peak_mb,
            "depth_px": float(np.ptp(r.heights[r.mask]))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--method", choices=("fused", "sfs", "ps"), default=None, help=argparse.SUPPRESS)  # the subprocess
    a = ap.parse_args(argv)
    if a.method:
        print(json.dumps(_one_method(a.method, a.runs)))
        return 0
    results = []
    for method in ("fused", "sfs", "ps"):
        out = subprocess.run([sys.executable, __file__, "--method", method, "--runs", str(a.runs)],
                             check=True, capture_output=True, text=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
        results.append(json.loads(out.stdout.strip().splitlines()[-1]))
    print(f"whole pipeline at 701x841, median of {a.runs} runs (min-max), this machine vs the paper's MATLAB")
    print(f"{'method':6} {'stage':8} {'median s':>9} {'min-max s':>14} {'paper s':>8} {'speed-up':>9}")
    for res in results:
        paper = PAPER[res["method"]]
        for stage, s in res["stages"].items():
            p = paper.get(stage)
            ratio = f"{p / s['median']:.0f}x" if p else ""
            print(f"{res['method']:6} {stage:8} {s['median']:9.3f} {s['min']:6.3f}-{s['max']:<7.3f} "
                  f"{p if p else '':>8} {ratio:>9}")
        print(f"{res['method']:6} peak RSS {res['peak_rss_mb']:.0f} MB")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
