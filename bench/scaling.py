"""How the whole pipeline grows with the working frame: 0.25, 0.5, 1, 2 and 4 megapixels at the paper's
701:841 aspect; time per relief and peak memory per size, each size in a fresh subprocess.

    .venv/bin/python bench/scaling.py [--runs 1] [--methods sfs,ps] [--json bench/out/scaling.json]

Speed is the point: the mapping networks were trained at 701x841, so reliefs at other sizes are not
judged here. Each subprocess makes one untimed relief first (the "cold" time: model loading and the
template rendered at that size) and then ``--runs`` timed ones; peak memory is its peak RSS.
The input is the bundled astronaut photo (512x512).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

MEGAPIXELS = (0.25, 0.5, 1.0, 2.0, 4.0)
ASPECT = 701 / 841  # width / height


def frame(megapixels: float) -> tuple[int, int]:
    """(width, height) of ``megapixels`` at the paper's aspect."""
    h = math.sqrt(megapixels * 1e6 / ASPECT)
    return int(round(h * ASPECT)), int(round(h))


def _one(method: str, width: int, height: int, runs: int) -> dict:
    import resource

    from basrelief.commands.make import EXAMPLE_PHOTO
    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.relief.pipeline import make_relief

    image = read_image(EXAMPLE_PHOTO, colour=True)
    cfg = PipelineConfig(method=method, size=(width, height))
    t0 = time.perf_counter()
    make_relief(image, cfg)
    cold = time.perf_counter() - t0
    totals, stages = [], {}
    for _ in range(runs):
        t0 = time.perf_counter()
        r = make_relief(image, cfg)
        totals.append(time.perf_counter() - t0)
        for k, v in r.timings.items():
            stages.setdefault(k, []).append(v)
    return {"method": method, "width": width, "height": height, "megapixels": width * height / 1e6,
            "cold_s": cold, "total_s": statistics.median(totals),
            "stages_s": {k: statistics.median(v) for k, v in stages.items()},
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def markdown(rows: list[dict]) -> str:
    base = {}
    for r in rows:  # each method's smallest frame is the reference for the cost per megapixel
        if r["method"] not in base or r["megapixels"] < base[r["method"]]["megapixels"]:
            base[r["method"]] = r
    lines = ["| method | frame | MP | s/relief | s per MP vs the smallest | cold s | slowest stage | peak RSS MB |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        b = base.get(r["method"])
        per_mp = (r["total_s"] / r["megapixels"]) / (b["total_s"] / b["megapixels"]) if b else float("nan")
        slow = max(r["stages_s"], key=r["stages_s"].get)
        lines.append(f"| {r['method']} | {r['width']}x{r['height']} | {r['megapixels']:.2f} | {r['total_s']:.2f} | "
                     f"{per_mp:.2f} | {r['cold_s']:.1f} | {slow} {r['stages_s'][slow]:.2f} s | {r['peak_rss_mb']:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--methods", default="sfs,ps")
    ap.add_argument("--megapixels", default=",".join(str(m) for m in MEGAPIXELS))
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--one", nargs=3, metavar=("METHOD", "W", "H"), help=argparse.SUPPRESS)  # the subprocess
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(_one(a.one[0], int(a.one[1]), int(a.one[2]), a.runs)))
        return 0
    rows = []
    for method in a.methods.split(","):
        for mp in (float(v) for v in a.megapixels.split(",")):
            w, h = frame(mp)
            out = subprocess.run([sys.executable, __file__, "--one", method, str(w), str(h), "--runs", str(a.runs)],
                                 check=True, capture_output=True, text=True,
                                 env={**os.environ, "PYTHONWARNINGS": "ignore"})
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
            print(f"  {method} {w}x{h}: {rows[-1]['total_s']:.2f} s, {rows[-1]['peak_rss_mb']:.0f} MB", file=sys.stderr, flush=True)
    print(f"whole pipeline by working-frame size (median of {a.runs} timed run(s) after one cold run)\n")
    print(markdown(rows))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
