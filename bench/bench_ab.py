"""The relief's time on two source trees, alternated: a before and an after on the same stretch of a shared machine.

    .venv/bin/python bench/bench_ab.py BEFORE_TREE AFTER_TREE [--method fused] [--rounds 5] [--runs 5]

Each tree is a checkout's root (``git worktree add --detach /tmp/before <commit>`` makes one). Every round runs,
for each tree in turn, a fresh process on that tree's ``src`` that makes the bundled astronaut once to warm up and
then ``--runs`` times, BLAS at one thread as the doors run it, and reports its median wall and CPU seconds. The
rounds alternate the trees, so a machine whose speed drifts (other users, steal time) slows both alike; the ratios
of each round's pair, and their median, are the figures to compare. Works on trees from before the code's reshaping
(issue 29) too: the imports are tried in both layouts.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ONE_TREE = r'''
import json, statistics, sys, time
from basrelief.config import PipelineConfig
try:
    from basrelief.core.concurrency import parts_own_the_cores
    from basrelief.core.imageio import read_image
    from basrelief.relief.pipeline import make_relief
except ImportError:  # the layout before issue 29
    from basrelief.concurrency import parts_own_the_cores
    from basrelief.imageio import read_image
    from basrelief.pipeline import make_relief
from basrelief.commands.make import EXAMPLE_PHOTO

image = read_image(EXAMPLE_PHOTO, colour=True)
cfg = PipelineConfig(method=sys.argv[1])
make_relief(image, cfg)
walls, cpus = [], []
with parts_own_the_cores():
    for _ in range(int(sys.argv[2])):
        t, c = time.perf_counter(), time.process_time()
        make_relief(image, cfg)
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
print(json.dumps({"wall": statistics.median(walls), "cpu": statistics.median(cpus)}))
'''


def one(tree: Path, method: str, runs: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree / "src")}
    out = subprocess.run([sys.executable, "-c", ONE_TREE, method, str(runs)], env=env, capture_output=True,
                         text=True)
    if out.returncode:
        raise SystemExit(f"{tree}: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else 'failed'}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--method", default="fused")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--runs", type=int, default=5)
    a = ap.parse_args(argv)
    rows = {"before": [], "after": []}
    for k in range(a.rounds):
        for name, tree in (("before", a.before), ("after", a.after)):
            rows[name].append(one(tree.resolve(), a.method, a.runs))
        b, n = rows["before"][-1], rows["after"][-1]
        print(f"round {k + 1}: before {b['wall']:.3f} s ({b['cpu']:.3f} CPU), after {n['wall']:.3f} s "
              f"({n['cpu']:.3f} CPU)", flush=True)
    med = {name: {key: statistics.median(r[key] for r in rs) for key in ("wall", "cpu")} for name, rs in rows.items()}
    ratio = {key: statistics.median(n[key] / b[key] for b, n in zip(rows["before"], rows["after"]))
             for key in ("wall", "cpu")}
    print(f"{a.method}, 701x841, medians of {a.rounds} rounds of {a.runs}, 1-min load {os.getloadavg()[0]:.1f}:")
    print(f"  before {med['before']['wall']:.3f} s wall, {med['before']['cpu']:.3f} s CPU")
    print(f"  after  {med['after']['wall']:.3f} s wall, {med['after']['cpu']:.3f} s CPU")
    print(f"  after / before: wall {ratio['wall']:.3f}, CPU {ratio['cpu']:.3f} (the median of the rounds' ratios)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
