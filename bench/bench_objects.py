"""Photos with no face (a pet, a cup, a carving): sculpted objects with exact truth, made into the default relief and
scored against it, as the face benchmarks score a face.

    PYTHONPATH=src:tests:bench .venv/bin/python bench/bench_objects.py [--seeds 101,...,106] [--methods fused,sfs]
        [--json OUT.json] [--figure OUT.png]

Each object is its own random shape (support.objects.sculpted_object): a rounded silhouette of overlapping
ellipses, a cushion over it, and bumps, dents, ridges and grooves from 3 to 40 px across; a smooth albedo with darker
markings; photographed under a key light from the upper left with ambient fill and cast shadows, sRGB-encoded with a
camera's noise, in front of a textured wall. Seeds 1-3 are for tuning; 101-106 are held out.

Measures, over the object's pixels 3 px inside its outline and the relief's, against the raw true depth (a
compression keeps them, as bench_light's):
  convexity  the sign of the smoothed Laplacian (support.groundtruth.curvature_agreement);
  detail r   Pearson's r of band-passed heights, 2-6 px (support.groundtruth.detail_correlation);
  form r     the same, 6-24 px: the bumps and dents a pet's head or a carving is made of.
The ideal relief (the true depth through Sun et al.'s AHE) is its own row: the ceiling.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

SEEDS = (101, 102, 103, 104, 105, 106)
SIZE = (701, 841)
FORM_BAND = (6.0, 24.0)


def relief(photo: np.ndarray, method: str):
    from basrelief.config import PipelineConfig
    from basrelief.relief.pipeline import make_relief

    return make_relief(photo, PipelineConfig(method=method, size=SIZE))


def scores(h, valid, t_depth, t_mask, region) -> dict:
    from support.groundtruth import curvature_agreement, detail_correlation

    return {"convexity": curvature_agreement(h, valid, t_depth, t_mask, region),
            "detail": detail_correlation(h, valid, t_depth, t_mask, region),
            "form": detail_correlation(h, valid, t_depth, t_mask, region, band=FORM_BAND)}


def measure(seeds, methods) -> tuple[list[dict], dict]:
    import cv2

    from basrelief.compress import compress
    from support.groundtruth import _interior, heights_in_frame, mask_in_frame
    from support.objects import object_photo

    rows, pictures = [], {}
    for seed in seeds:
        truth = object_photo(seed)
        runs = {m: relief(truth.photo, m) for m in methods}
        run = runs[methods[0]]
        if len(run.landmarks):
            print(f"seed {seed}: a face was found in the object's photo; left out", file=sys.stderr)
            continue
        t_depth = heights_in_frame(truth.depth, run.affine, SIZE)
        t_mask = mask_in_frame(truth.mask, run.affine, SIZE)
        t_relief = compress(t_depth, t_mask)
        region = _interior(t_mask, 3) & run.mask
        for name, h, valid in [("ideal", t_relief, t_mask), *[(m, r.heights, r.mask) for m, r in runs.items()]]:
            row = {"seed": seed, "row": name, **scores(h, valid, t_depth, t_mask, region)}
            rows.append(row)
            print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}),
                  file=sys.stderr, flush=True)
        framed = cv2.warpAffine(truth.photo, run.affine, SIZE, flags=cv2.INTER_LINEAR)  # the photo in the frame
        pictures[seed] = framed, t_relief, {m: r.heights for m, r in runs.items()}
    return rows, pictures


def summary(rows: list[dict]) -> dict:
    """Each row's medians over the objects."""
    names = list(dict.fromkeys(r["row"] for r in rows))
    return {n: {k: float(np.nanmedian([r[k] for r in rows if r["row"] == n])) for k in ("convexity", "detail", "form")}
            for n in names}


def markdown(med: dict) -> str:
    lines = ["| relief | convexity | detail r (2-6 px) | form r (6-24 px) |", "|---|---|---|---|"]
    lines += [f"| {n} | {v['convexity']:.1%} | {v['detail']:.2f} | {v['form']:.2f} |" for n, v in med.items()]
    return "\n".join(lines)


def figure(pictures: dict, path: Path) -> None:
    """The first object: its photo as the relief's frame holds it, the ideal relief and each method's relief, in
    gold."""
    import cv2

    from basrelief.render.shade import render_relief

    seed = next(iter(pictures))
    photo, ideal, reliefs = pictures[seed]
    tiles = [np.clip(photo, 0, 1)]
    tiles += [render_relief(h) for h in (ideal, *reliefs.values())]
    row = np.hstack([(np.clip(t, 0, 1) * 255).astype(np.uint8) for t in tiles])
    cv2.imwrite(str(path), cv2.cvtColor(cv2.resize(row, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA),
                                        cv2.COLOR_RGB2BGR))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    ap.add_argument("--methods", default="fused,sfs")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--figure", type=Path, help="a PNG: the first object's photo, ideal relief and reliefs")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    rows, pictures = measure(seeds, args.methods.split(","))
    med = summary(rows)
    print(f"\nMedians over objects {', '.join(map(str, seeds))} (convexity, detail r, form r):\n")
    print(markdown(med))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": rows, "medians": med}, indent=1))
    if args.figure and pictures:
        figure(pictures, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
