"""The first relief, as a user gets it: a cold ``basrelief make --example`` in a fresh process, beside the
warm ``make_relief`` of the same photo in one process, and ``basrelief --help``.

    .venv/bin/python bench/bench_coldstart.py [--runs 3] [--src SRC] [--json PATH]

Cold: ``python -m basrelief.cli make --example -o TMP -q`` as a subprocess, every output written (heights,
render, STL, sheet, report), timed from the outside (wall clock, interpreter start-up included), the median
of ``--runs`` runs, each into a fresh folder; the report's own stage timings of the median run are printed
too. Warm: :func:`basrelief.relief.pipeline.make_relief` of the same photo in this process after one warm-up run
(models loaded, caches filled), median of ``--runs``. The issue's target: cold <= 2x warm. ``--help``: the
median of 5 fresh processes (target <= 0.3 s). The 1-min load average is printed: the machine is shared.
``--src SRC`` times another checkout's sources (e.g. the main branch's, for a before/after on one machine).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import stagejson  # bench/: the --json rows

SRC = [str(Path(__file__).resolve().parent.parent / "src")]  # the sources timed (--src)


def _env() -> dict:
    src = SRC[0]
    return {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", ""), "PYTHONWARNINGS": "ignore"}


def fresh(args: list[str], cwd) -> float:
    """Wall seconds of ``python -m basrelief.cli ARGS`` in a new process."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "basrelief.cli", *args], cwd=cwd, env=_env(), check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return time.perf_counter() - t0


def warm(runs: int) -> list[float]:
    from basrelief.commands.make import EXAMPLE_PHOTO
    from basrelief.core.concurrency import parts_own_the_cores
    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.relief.pipeline import make_relief

    image = read_image(EXAMPLE_PHOTO, colour=True)
    make_relief(image, PipelineConfig())  # warm-up
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        with parts_own_the_cores():  # BLAS at one thread, as `basrelief make` runs it
            make_relief(image, PipelineConfig())
        times.append(time.perf_counter() - t0)
    return times


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--src", default=SRC[0], help="the package sources to time (default: this checkout's)")
    a = ap.parse_args(argv)
    SRC[0] = str(Path(a.src).resolve())
    sys.path.insert(0, SRC[0])  # the warm runs import the same sources
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench-cold-") as tmp:
        helps = [fresh(["--help"], tmp) for _ in range(5)]
        colds, reports = [], []
        for k in range(a.runs):
            colds.append(fresh(["make", "--example", "-o", f"out{k}", "-q"], tmp))
            reports.append(json.loads((Path(tmp) / f"out{k}" / "report.json").read_text()))
            reports[-1]["stl_bytes"] = (Path(tmp) / f"out{k}" / "relief.stl").stat().st_size
        warms = warm(a.runs)
    cold, hot, help_s = statistics.median(colds), statistics.median(warms), statistics.median(helps)
    median_report = reports[colds.index(sorted(colds)[len(colds) // 2])]
    mesh = median_report["mesh"]
    import basrelief

    print(f"sources {Path(basrelief.__file__).parent}")
    print(f"the bundled astronaut at 701x841, {os.cpu_count()} cores, load average {load0:.1f} at the start, "
          f"{os.getloadavg()[0]:.1f} at the end")
    print(f"cold `basrelief make --example` (fresh process, all outputs): median {cold:.2f} s of {a.runs} "
          f"({', '.join(f'{t:.2f}' for t in colds)})")
    print(f"warm make_relief (same photo, one process):                 median {hot:.2f} s of {a.runs} "
          f"({', '.join(f'{t:.2f}' for t in warms)})")
    print(f"cold / warm = {cold / hot:.2f} (target <= 2)")
    print(f"`basrelief --help`: median {help_s:.3f} s of 5 (target <= 0.3)")
    print("the median cold run's report.json: " + ", ".join(f"{k} {v:.2f}" for k, v in median_report["timings_s"].items())
          + f" = {median_report['total_s']:.2f} s")
    dev = mesh.get("deviation") or {"max_mm": 0.0}
    print("  outputs: " + ", ".join(f"{k} {v:.2f}" for k, v in median_report.get("outputs_s", {}).items())
          + f"; relief.stl {mesh['triangles']:,} triangles, {median_report['stl_bytes'] / 1e6:.1f} MB, "
          f"deviation {dev['max_mm']:.4f} mm")
    stagejson.write(a.json, [
        stagejson.row("cold make --example", colds, "701x841", f"fresh process, all outputs; {cold / hot:.2f}x warm"),
        stagejson.row("warm make_relief", warms, "701x841", "same photo, one process, after a warm-up"),
        stagejson.row("--help", helps, "-", "fresh process"),
    ])
    return 0


if __name__ == "__main__":
    sys.exit(main())
