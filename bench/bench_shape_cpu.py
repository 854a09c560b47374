"""CPU time of the shape stage's parts on one thread: shape recovery and the two bounded edges of one relief.

    PYTHONPATH=src .venv/bin/python bench/bench_shape_cpu.py [--runs 7] [--methods fused,sfs,ps]

The inputs are the pipeline's own: the relief images, lights and mask that ``make_relief`` hands to
``shape.recover``, and the heights and masks it hands to ``shape.edge.bounded_edge`` (the subject's dome, then
the finished relief), for the bundled astronaut and skimage's camera man at 701x841, captured from one run of
each method. Each part is then timed alone (``time.process_time``, median of ``--runs``), with
``share_cores(1)`` so that nothing runs beside it: CPU seconds, which a machine shared by several users measures
better than wall time. The edges' distance transforms are kept from one edge to the next of a relief
(:func:`basrelief.shape.edge._distances`), so both edges of a relief are timed together, from a cold start.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _captured(methods):
    """{(method, photo): (recover's args and kwargs, [bounded_edge's args and kwargs, ...])} from real runs."""
    import skimage.data

    import basrelief.shape as shape
    from basrelief.commands.make import EXAMPLE_PHOTO
    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.relief.pipeline import make_relief
    from basrelief.shape import edge

    photos = {"astronaut": read_image(EXAMPLE_PHOTO, colour=True),
              "camera": np.asarray(skimage.data.camera(), np.float32) / 255.0}
    seen, key = {}, [None]
    recover, bounded_edge = shape.recover, edge.bounded_edge

    def recording_recover(*a, **k):  # the prior's dome may take its edge first: it is made beside
        seen.setdefault(key[0], [None, []])[0] = (a, k)
        return recover(*a, **k)

    def recording_edge(*a, **k):
        seen.setdefault(key[0], [None, []])[1].append((a, k))
        return bounded_edge(*a, **k)

    shape.recover, edge.bounded_edge = recording_recover, recording_edge
    try:
        for method in methods:
            for name, photo in photos.items():
                key[0] = (method, name)
                make_relief(photo, PipelineConfig(method=method))
    finally:
        shape.recover, edge.bounded_edge = recover, bounded_edge
    return seen


def _cpu_ms(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        start = time.process_time()
        fn()
        times.append(time.process_time() - start)
    return 1e3 * float(np.median(times))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--methods", default="fused,sfs,ps")
    args = ap.parse_args(argv)
    from basrelief.core import concurrency

    cases = _captured(args.methods.split(","))
    concurrency.share_cores(1)
    import basrelief.shape as shape
    from basrelief.shape import edge

    def edges(calls):
        if hasattr(edge, "_LAST_DISTANCES"):  # (a tree before the distances were kept has none)
            edge._LAST_DISTANCES[0] = None  # a new relief's silhouette
        for a, k in calls:
            edge.bounded_edge(*a, **k)

    print(f"{'method':8s} {'photo':10s} {'recover':>10s} {'edges':>10s} {'together':>10s}   (CPU ms, median of "
          f"{args.runs})")
    for (method, name), ((ra, rk), calls) in cases.items():
        rec = _cpu_ms(lambda: shape.recover(*ra, **rk), args.runs)
        edg = _cpu_ms(lambda: edges(calls), args.runs)
        print(f"{method:8s} {name:10s} {rec:10.1f} {edg:10.1f} {rec + edg:10.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
