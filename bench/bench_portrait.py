"""The portrait regions against ground truth: held-out ICT heads (head, scalp and neck, their identities never in
training) rendered as photos, made into reliefs with ``--region bust`` and ``--region face``, and scored over
the whole head and over the inner face against the paper's target, the AHE relief of the true depth.

    .venv/bin/python bench/bench_portrait.py [--seeds 5001,5002,5003] [--size 701x841] [--json OUT.json]

Per photo and region:
  raised    fraction of the head's pixels (the render's coverage: face, scalp, ears, neck) standing above the
            field (height > 5% of the relief's depth);
  convexity the five landmark checks of support.groundtruth, and the curvature check: how often the sign of
            the smoothed Laplacian (sigma 4 px) agrees with the truth's where the truth's is clearly non-zero
            (support.groundtruth.curvature_agreement; masked blurs, so the field's 0 does not leak in);
            (head_off_rim_curvature: the same over the head more than 5 % of the frame width inside its
            silhouette, off the band where the relief's bounded edge ramps down to the field by design);
  detail    Pearson's r of the band-passed heights (difference of masked Gaussians, 2 and 6 px) with the truth's;
  normal    median normal error (degrees) against the truth, both at the same depth (compare()).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

EXPRESSIONS = {"neutral": {}, "happy": {"mouthSmile_L": 0.8, "mouthSmile_R": 0.8}}
RIM = 0.05  # of the frame width: the band along the silhouette where the strikeable edge ramps down


def score(heights, mask, points, truth, affine, size) -> dict:
    from basrelief.face.mask import face_mask
    from support.groundtruth import (_interior, compare, convexity, curvature_agreement, detail_correlation,
                                                truth_in_frame)

    t, tm = truth_in_frame(truth, affine, size)
    head = _interior(tm, 3)
    out = {"raised": float(np.mean(heights[head] > 0.05 * heights.max())) if head.any() else float("nan")}
    checks = convexity(heights, points)
    out["landmark_convexity"] = float(np.mean(list(checks.values())))
    for name, m in (("head", head & mask), ("face", _interior(face_mask(points, size), 3) & head & mask)):
        c = compare(heights, t, m)
        out[f"{name}_normal_deg"] = c["median_normal_error_deg"]
        out[f"{name}_curvature"] = curvature_agreement(heights, mask, t, tm, m)
        out[f"{name}_detail_r"] = detail_correlation(heights, mask, t, tm, m)
    # Off the rim: the relief meets the field with a bounded slope (a die must strike it) where the truth
    # falls off a cliff, so the band along the silhouette differs from the truth by design.
    off_rim = _interior(tm, round(RIM * size[0])) & mask
    out["head_off_rim_curvature"] = curvature_agreement(heights, mask, t, tm, off_rim)
    return out


def run(seeds, size, regions=("bust", "face"), yaws=(0.0, 15.0)) -> list[dict]:
    from basrelief.config import PipelineConfig
    from basrelief.face.align import transform_points
    from basrelief.relief.pipeline import make_relief
    from basrelief.heads.models import ict_face
    from support.groundtruth import render_photo

    rows = []
    for seed in seeds:
        identity = np.random.default_rng(seed).standard_normal(100)
        for expr, weights in EXPRESSIONS.items():
            for yaw in yaws:
                truth = render_photo(ict_face(identity, weights), yaw=yaw, light=(0.25, 0.35, 1.0), shape=(512, 512))
                for region in regions:
                    cfg = PipelineConfig(size=tuple(size), region=region)
                    t0 = time.perf_counter()
                    r = make_relief(truth.photo, cfg)
                    secs = time.perf_counter() - t0
                    pts = transform_points(r.landmarks, r.affine)
                    row = {"seed": seed, "expression": expr, "yaw": yaw, "region": region, "seconds": round(secs, 2),
                           **score(r.heights, r.mask, pts, truth, r.affine, size)}
                    rows.append(row)
                    print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}),
                          file=sys.stderr, flush=True)
    return rows


def summary(rows: list[dict]) -> dict:
    keys = [k for k in rows[0] if k not in ("seed", "expression", "yaw", "region")]
    out = {}
    for region in sorted({r["region"] for r in rows}):
        sel = [r for r in rows if r["region"] == region]
        out[region] = {k: float(np.nanmedian([r[k] for r in sel])) for k in keys} | {"n": len(sel)}
    return out


def markdown(summ: dict) -> str:
    cols = ["raised", "landmark_convexity", "head_curvature", "head_off_rim_curvature", "head_detail_r", "head_normal_deg",
            "face_curvature", "face_detail_r", "face_normal_deg", "seconds"]
    lines = ["| region | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for region, s in summ.items():
        lines.append(f"| {region} | " + " | ".join(f"{s[c]:.3f}" for c in cols) + " |")
    return "\n".join(lines)


def seeded_main(argv, doc: str, seeds: str, run, summary, markdown) -> int:
    """The command line of a ground-truth bench over seeded ICT heads: ``--seeds``, ``--size``, ``--json``; ``run``
    makes the rows, ``summary`` their medians, ``markdown`` the table printed."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--seeds", default=seeds)
    ap.add_argument("--size", default="701x841")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    size = tuple(int(v) for v in a.size.split("x"))
    rows = run([int(s) for s in a.seeds.split(",")], size)
    summ = summary(rows)
    print(markdown(summ))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "summary": summ, "size": a.size}, f, indent=1)
    return 0


def main(argv=None) -> int:
    return seeded_main(argv, __doc__, "5001,5002,5003", run, summary, markdown)


if __name__ == "__main__":
    sys.exit(main())
