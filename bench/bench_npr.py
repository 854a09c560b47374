"""NPR abstraction at the paper's 701x841 (W x H): whole-stage time and area opening+closing vs skimage.

    .venv/bin/python bench/bench_npr.py [--runs 5] [--skimage-runs 2] [--json PATH] [--against TREE]

Input: the bundled astronaut photo's face, cropped and resized to 701x841 so that the face fills
the frame as in the paper. Columns: ``median ms`` / ``min ms`` of wall time over the runs, and
``cpu ms``, the median process CPU time, which a shared, loaded machine disturbs less.
Rows:

* ``abstract_face``: the whole NPR (3 levels, both line polarities, filtering, 50:50 mix), with
  and without an eye mask; the paper's MATLAB took ~30 s;
* ``open+close lines``: ``area_opening`` then ``area_closing`` of the full-resolution binary FDoG line
  image, the stage's real input (thresholds of ``abstract_face_stages``' defaults, connectivity 2), ours and skimage's (ours
  takes binary images only).

Results are checked equal to skimage's before timing. ``--json PATH`` also writes the rows
(bench/stagejson.py) for run_all.py's stage table.

``--against TREE`` (a checkout or ``git archive`` of another commit) times instead this tree's
``abstract_face_stages`` and that tree's, alternately in this one process, with OpenCV on one
thread, and says whether their results are bit-identical: the comparison a loaded machine
disturbs least. Measured so (CPU ms, median of 9 alternations, this face and eye mask, load
about 3 on 2 cores): f1cde25 357 and 411 ms, the blocked FDoG of speed-npr 139 and 150 ms,
2.6-2.7x, bit-identical (on the pipeline's own astronaut and camera-man inputs 2.45-2.6x).
"""

from __future__ import annotations

import argparse
import inspect
import statistics
import time
from pathlib import Path

import cv2
import numpy as np
from skimage import morphology as skm

from basrelief.core.imageio import read_image
from basrelief.npr.abstract import abstract_face, abstract_face_stages
from basrelief.npr.setmorph import area_closing, area_opening

import stagejson  # bench/: the --json rows

PHOTO = Path(__file__).resolve().parents[1] / "src" / "basrelief" / "assets" / "photos" / "astronaut.png"


def _face() -> np.ndarray:
    img = read_image(PHOTO)
    return np.clip(cv2.resize(img[30:222, 145:307], (701, 841), interpolation=cv2.INTER_CUBIC), 0, 1)


def _time(fn, runs: int) -> tuple[float, float, float, list[float]]:
    wall, cpu = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall) * 1e3, min(wall) * 1e3, statistics.median(cpu) * 1e3, wall


def _other_tree(tree: Path):
    """``abstract_face_stages`` of another tree's ``basrelief.npr``, loaded beside this one's (its package's
    relative imports of the rest of basrelief resolve to this tree's)."""
    import importlib.util
    import sys

    import basrelief

    pkg = tree / "src" / "basrelief" / "npr"
    spec = importlib.util.spec_from_file_location("basrelief._npr_against", pkg / "__init__.py",
                                                  submodule_search_locations=[str(pkg)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    basrelief._npr_against = module
    return module.abstract_face_stages


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in ("final", "npr", "eye_lines")) \
        and all(np.array_equal(x, y) for k in ("lines", "light_lines", "filtered", "flows")
                for x, y in zip(getattr(a, k), getattr(b, k)))


def against(tree: Path, face: np.ndarray, eyes: np.ndarray, runs: int) -> None:
    cv2.setNumThreads(1)
    theirs = _other_tree(tree)
    same = _same(abstract_face_stages(face, eyes), theirs(face, eyes))
    cpu = {"this tree": [], str(tree): []}
    for _ in range(runs):
        for name, fn in (("this tree", abstract_face_stages), (str(tree), theirs)):
            c0 = time.process_time()
            fn(face, eyes)
            cpu[name].append(time.process_time() - c0)
    print(f"abstract_face_stages + eye mask at {face.shape[1]}x{face.shape[0]}, {runs} alternations, one thread")
    for name, times in cpu.items():
        print(f"{name:40s} cpu ms min {min(times) * 1e3:7.1f} median {statistics.median(times) * 1e3:7.1f}")
    ratio = statistics.median(cpu[str(tree)]) / statistics.median(cpu["this tree"])
    print(f"speed-up (medians) {ratio:.2f}x; results bit-identical: {same}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--skimage-runs", type=int, default=2)
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    ap.add_argument("--against", type=Path, help="time this tree's NPR against that tree's, alternately")
    args = ap.parse_args(argv)

    face = _face()
    npr = {name: p.default for name, p in inspect.signature(abstract_face_stages).parameters.items()}
    close_area, connectivity = npr["close_area"], npr["connectivity"]
    eyes = np.zeros(face.shape, bool)
    s = 701 / 162
    eyes[int(70 * s):int(92 * s), int(35 * s):int(117 * s)] = True
    if args.against is not None:
        return against(args.against, face, eyes, max(args.runs, 3))
    lines = (abstract_face_stages(face).lines[0] > 0.5).astype(np.uint8)

    def ours(img, area, conn):
        return lambda: area_closing(area_opening(img, area, conn), area, conn)

    def theirs(img, area, conn):
        return lambda: skm.area_closing(skm.area_opening(img, area, conn), area, conn)

    img, area, conn = lines, close_area, connectivity
    assert np.array_equal(ours(img, area, conn)(), theirs(img, area, conn)()), "differs from skimage"

    rows = [
        ("abstract_face", _time(lambda: abstract_face(face), args.runs)),
        ("abstract_face + eye mask", _time(lambda: abstract_face(face, eyes), args.runs)),
        ("open+close lines, ours", _time(ours(lines, close_area, connectivity), args.runs)),
        ("open+close lines, skimage", _time(theirs(lines, close_area, connectivity), args.skimage_runs)),
    ]
    print(f"NPR at {face.shape[1]}x{face.shape[0]} (W x H), {args.runs} runs (skimage {args.skimage_runs})")
    print(f"{'stage':32s} {'median ms':>10s} {'min ms':>10s} {'cpu ms':>10s}")
    for name, (med, mn, cpu, _) in rows:
        print(f"{name:32s} {med:10.1f} {mn:10.1f} {cpu:10.1f}")
    size = f"{face.shape[1]}x{face.shape[0]}"
    stagejson.write(args.json, [stagejson.row(name, wall, size, f"cpu {cpu / 1e3:.3f} s")
                                for name, (_, _, cpu, wall) in rows])


if __name__ == "__main__":
    main()
