"""CPU time of the fused method's prior stage, function by function, on the bundled astronaut (and the camera man).

    PYTHONPATH=src .venv/bin/python bench/bench_prior_cpu.py [--reps 7] [--photos astronaut,camera] [--save F.npz]

One ``fused`` relief is made per photo with the stage's functions wrapped, so that each one's inputs are those
the pipeline gives it; then each function runs ``--reps`` times on them, on one thread (cores shared as for a
profile), and the median CPU time (``time.process_time``) is printed: ``subject_prior`` (the portrait depth's
compression; ``adaptive_equalize`` is its AHE), ``shading_refined_depth``, ``fuse``, ``portrait_depth`` (its
``inflate`` included) and ``part_masses``. ``--save`` keeps each function's output, and a second run with
``--compare`` an earlier ``--save`` prints the largest and RMS differences of the outputs (as % of their range):
run it on two trees to compare their numbers and times.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time

import numpy as np

KEYS = ("subject_prior", "adaptive_equalize", "shading_refined_depth", "fuse", "portrait_depth", "part_masses",
        "inflate")


def _photos(names):
    import skimage.data

    from basrelief.commands.make import EXAMPLE_PHOTO
    from basrelief.core.imageio import read_image

    for name in names:
        if name == "astronaut":
            yield name, read_image(EXAMPLE_PHOTO, colour=True)
        elif name == "camera":
            yield name, np.asarray(skimage.data.camera(), np.float32) / 255.0
        else:
            raise SystemExit(f"unknown photo {name!r}: astronaut or camera")


def _captured(image) -> dict:
    """The first inputs each of :data:`KEYS` gets in one fused relief of ``image``."""
    import basrelief.compress as compress_pkg
    import basrelief.compress.ahe as ahe
    import basrelief.prior.masses as masses
    import basrelief.prior.portrait as portrait
    import basrelief.prior.relief as relief
    import basrelief.prior.shading as shading
    from basrelief.config import PipelineConfig
    from basrelief.relief.pipeline import make_relief

    inflate_mod = sys.modules["basrelief.prior.inflate"]
    seen: dict = {}
    saved = []

    def wrap(mod, name, also=()):
        f = getattr(mod, name)

        @functools.wraps(f)
        def g(*a, **k):
            seen.setdefault(name, (f, a, k))
            return f(*a, **k)

        for m in (mod,) + tuple(also):
            saved.append((m, name, getattr(m, name)))
            setattr(m, name, g)

    wrap(relief, "subject_prior")
    wrap(ahe, "adaptive_equalize", also=(compress_pkg,))
    wrap(shading, "shading_refined_depth")
    wrap(relief, "fuse")
    wrap(portrait, "portrait_depth")
    wrap(masses, "part_masses")
    wrap(inflate_mod, "inflate", also=(portrait, masses))
    try:
        make_relief(image, PipelineConfig(method="fused"))
    finally:
        for m, name, f in saved:
            setattr(m, name, f)
    return seen


def _first_array(out):
    return np.asarray(out[0] if isinstance(out, tuple) else out, np.float64)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--photos", default="astronaut,camera")
    ap.add_argument("--save", help="keep the functions' outputs here (.npz)")
    ap.add_argument("--compare", help="an earlier --save to compare the outputs with")
    args = ap.parse_args(argv)

    import cv2

    from basrelief.core import concurrency

    concurrency.share_cores(1)
    cv2.setNumThreads(1)
    outputs, earlier = {}, (np.load(args.compare) if args.compare else None)
    for photo, image in _photos(args.photos.split(",")):
        seen = _captured(image)
        total = 0.0
        for key in KEYS:
            if key not in seen:
                print(f"{photo:10s} {key:22s} not called")
                continue
            f, a, k = seen[key]
            out = f(*a, **k)
            times = []
            for _ in range(args.reps):
                t = time.process_time()
                f(*a, **k)
                times.append(time.process_time() - t)
            ms = float(np.median(times)) * 1e3
            if key not in ("adaptive_equalize", "inflate"):  # inside subject_prior and portrait_depth
                total += ms
            line = f"{photo:10s} {key:22s} {ms:7.1f} ms CPU"
            arr = _first_array(out)
            outputs[f"{photo}_{key}"] = arr
            if earlier is not None and f"{photo}_{key}" in earlier.files:
                ref = earlier[f"{photo}_{key}"]
                d = arr - ref
                rng = float(np.ptp(ref)) or 1.0
                line += (f"   vs earlier: max {np.abs(d).max() / rng * 100:.4f} %, "
                         f"RMS {np.sqrt(np.mean(d * d)) / rng * 100:.5f} % of its range")
            print(line, flush=True)
        print(f"{photo:10s} {'stage total':22s} {total:7.1f} ms CPU")
    if args.save:
        np.savez_compressed(args.save, **outputs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
