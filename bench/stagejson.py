"""The rows a stage benchmark writes with ``--json PATH``, which ``run_all.py`` turns into its stage table.

Each row: ``{"stage", "median_s", "min_s", "max_s", "runs", "size", "note", "load"}`` (``note`` only when
there is one), times in seconds over the timed runs (warm-ups excluded), ``size`` the frame it measured, WxH,
``load`` the 1-min load average when the row was measured (the machine is shared).
"""

from __future__ import annotations

import json
import os
import statistics
import time
from pathlib import Path


def timed(fn, runs: int) -> list[float]:
    """Wall seconds of each of ``runs`` calls of ``fn``, after one warm-up call (imports, models, the allocator)."""
    fn()
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return times


def row(stage: str, times, size: str, note: str = "", **extra) -> dict:
    """One measured stage from its timed runs (seconds)."""
    times = [float(t) for t in times]
    out = {"stage": stage, "median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
           "runs": len(times), "size": size}
    if note:
        out["note"] = note
    out["load"] = round(os.getloadavg()[0], 2)
    out.update(extra)
    return out


def write(path, rows: list[dict]) -> None:
    """Write ``rows`` as JSON to ``path`` (its folder made); None: nothing."""
    if path is None:
        return
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(rows, indent=1) + "\n")
