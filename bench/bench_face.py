"""Face stage timings: detection, landmarks, similarity and dense warps into the 701x841 frame.

Run: ``.venv/bin/python bench/bench_face.py [--runs N] [--json PATH]``. Prints the median of N runs (default 7)
of each step on the bundled astronaut photo (512x512), single-threaded LiteRT. ``--json PATH`` also writes
the rows (bench/stagejson.py) for run_all.py's stage table.
"""

from __future__ import annotations

import argparse
import statistics
from importlib import resources
from pathlib import Path

from basrelief.config import FRAME_SIZE
from basrelief.face import (canonical_landmarks, canonical_mesh, detect_faces, eye_regions, face_mask,
                            landmarks_for_detection, piecewise_affine_warp, similarity_from_landmarks,
                            transform_points, warp_image)
from basrelief.face.landmarks import _run_landmarks
from basrelief.core.imageio import read_image

import stagejson  # bench/: the --json rows




def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    rgb = read_image(resources.files("basrelief") / "assets" / "photos" / "astronaut.png", colour=True)
    det = detect_faces(rgb)[0]
    lm = landmarks_for_detection(rgb, det)
    size = FRAME_SIZE
    affine = similarity_from_landmarks(lm.points, size)
    canon = canonical_landmarks(size)
    pts = transform_points(lm.points, affine)
    _, tri = canonical_mesh()
    w = det.box[2] - det.box[0]
    rows = [
        ("detect_faces (512x512)", lambda: detect_faces(rgb)),
        ("landmark model, one pass", lambda: _run_landmarks(rgb, det.centre, 1.5 * float(w), det.roll_deg)),
        ("landmarks, two passes", lambda: landmarks_for_detection(rgb, det)),
        ("similarity warp to 701x841", lambda: warp_image(rgb, affine, size)),
        ("dense warp to 701x841", lambda: piecewise_affine_warp(rgb, lm.points, canon, tri, size, outer_affine=affine)),
        ("face_mask + eye_regions", lambda: (face_mask(pts, size), eye_regions(pts, size))),
    ]
    photo, frame = f"{rgb.shape[1]}x{rgb.shape[0]}", f"{size[0]}x{size[1]}"
    print(f"median of {args.runs} runs")
    out = []
    for name, fn in rows:
        times = stagejson.timed(fn, args.runs)
        print(f"  {name:30s} {1000 * statistics.median(times):8.2f} ms")
        out.append(stagejson.row(name, times, frame if "warp" in name or "mask" in name else photo))
    stagejson.write(args.json, out)


if __name__ == "__main__":
    main()
