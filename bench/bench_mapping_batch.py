"""The mapping stage of the default relief at 701x841, A/B in one process: the lights' networks evaluated together
(``map_images``: boxes of whole rows, one batched matmul per box, the mask's features read once) against one by
one side by side (each network's features gathered at the foreground's indices, then its own matmuls: the stage as
it was before issue 30). Interleaved runs, median of each; BLAS at one thread, as the doors run it.

    .venv/bin/python bench/bench_mapping_batch.py [--runs 9]

The input is the astronaut photo's relit images and mask as the default pipeline makes them, so the pixel count
(about 300k) is the pipeline's. Prints both medians and the largest difference between their outputs.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def one_by_one(networks, images, mask, chunk=65536):
    """Each network on its own image as before: features gathered at the foreground's indices, chunk by chunk."""
    from basrelief.core.concurrency import together
    from basrelief.mapping.features import features_at, prepare

    def one(net, image):
        out = image.copy()
        rows, cols = np.nonzero(mask)
        planes = prepare(image, mask, net.spec)
        values = np.empty(rows.size, np.float32)
        for start in range(0, rows.size, chunk):
            sl = slice(start, start + chunk)
            values[sl] = net.predict_features(features_at(planes, rows[sl], cols[sl], net.spec))
        out[rows, cols] = np.clip(values, 0.0, 1.0)
        return out

    return np.stack(together(*[(lambda n=n, i=i: one(n, i)) for n, i in zip(networks, images)]))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=9)
    args = ap.parse_args(argv)

    from basrelief.commands.make import EXAMPLE_PHOTO
    from basrelief.config import PipelineConfig
    from basrelief.core.concurrency import parts_own_the_cores
    from basrelief.core.imageio import read_image
    from basrelief.mapping import load_default, map_images
    from basrelief.relief.pipeline import make_relief
    from basrelief.variants import shape_method

    cfg = PipelineConfig()
    relief = make_relief(read_image(EXAMPLE_PHOTO, colour=True), cfg)
    images, mask = list(relief.images["relit"]), relief.mask
    names = shape_method(cfg.method).networks
    networks = [load_default(n) for n in names]
    calls = {"one by one": lambda: one_by_one(networks, images, mask), "together": lambda: map_images(images, mask, names)}
    times: dict[str, list[float]] = {k: [] for k in calls}
    with parts_own_the_cores():
        outs = {k: c() for k, c in calls.items()}  # warm-up
        for _ in range(args.runs):
            for k, c in calls.items():
                t0 = time.perf_counter()
                c()
                times[k].append(time.perf_counter() - t0)
    print(f"mapping of {len(names)} networks over {int(mask.sum())} pixels ({mask.shape[1]}x{mask.shape[0]}), "
          f"median of {args.runs} interleaved runs")
    for k, v in times.items():
        print(f"  {k:10}: {statistics.median(v) * 1000:7.1f} ms  (min {min(v) * 1000:.1f}, max {max(v) * 1000:.1f})")
    print(f"  largest difference between the two: {float(np.abs(outs['together'] - outs['one by one']).max()):.2e}")


if __name__ == "__main__":
    main()
