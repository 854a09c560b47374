"""A capped, uniformed bust against ground truth (issue 14: "a cap and shoulders in a frontal portrait rise with
the rest"): held-out ICT heads (identities never in training) dressed in a peaked cap and a uniform's shoulders
and collar (render.props.dressed_bust), rendered as portrait photos, made into reliefs with ``--region bust``,
and scored per part and over the whole bust against the AHE relief of the true depth (as render_photo makes it).

    .venv/bin/python bench/bench_capped_bust.py [--seeds 5101,5102,5103] [--size 701x841] [--json OUT.json]

Per photo (frontal and yaw 15), per part (face, scalp: the head's bare skin and ears, neck, cap with its peak,
collar, shoulders: the torso), over the part's pixels (3 px inside it, in the relief's frame):
  raised   the fraction standing above the field (height > 5% of the relief's depth), as bench_portrait's;
  convex   where the truth is clearly convex (smoothed Laplacian, sigma 4 px, below -0.25 of its standard
           deviation there), the share where the relief is convex too (support.groundtruth.convex_share);
  convex off the rim  the same more than 5% of the frame width inside the bust's silhouette, off the band where
           the strikeable edge ramps down to the field by design (nan for a part wholly in that band);
  curv     the curvature check of both signs (support.groundtruth.curvature_agreement): bench_fidelity's
           "convexity";
  detail r Pearson's r of the band-passed heights (2-6 px) with the truth's over the part (as bust_detail_r).
Over the whole bust: bust_curvature, bust_off_rim_curvature (more than 5% of the frame width inside the
silhouette, off the strikeable edge's ramp), bust_detail_r (band-passed heights, 2-6 px), and seconds.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

RIM = 0.05  # of the frame width: the band along the silhouette where the strikeable edge ramps down
SHOWN = ("cap", "face", "scalp", "neck", "collar", "shoulders")


def score(heights, mask, truth, parts, affine, size) -> dict:
    from support.props import PARTS
    from support.groundtruth import (_interior, convex_share, curvature_agreement, detail_correlation,
                                                mask_in_frame, truth_in_frame)

    t, tm = truth_in_frame(truth, affine, size)
    top = heights.max()
    off_rim = _interior(tm, round(RIM * size[0])) & mask
    out = {}
    for name in SHOWN:
        region = _interior(mask_in_frame(parts == PARTS.index(name), affine, size), 3)
        held = region & mask
        out[f"{name}_raised"] = float(np.mean(heights[region] > 0.05 * top)) if region.any() else float("nan")
        out[f"{name}_convex"] = convex_share(heights, mask, t, tm, held)
        out[f"{name}_convex_off_rim"] = convex_share(heights, mask, t, tm, region & off_rim)
        out[f"{name}_curv"] = curvature_agreement(heights, mask, t, tm, held)
        out[f"{name}_detail_r"] = detail_correlation(heights, mask, t, tm, held)
    bust = _interior(tm, 3) & mask
    out["bust_curvature"] = curvature_agreement(heights, mask, t, tm, bust)
    out["bust_off_rim_curvature"] = curvature_agreement(heights, mask, t, tm, off_rim)
    out["bust_detail_r"] = detail_correlation(heights, mask, t, tm, bust)
    return out


def run(seeds, size, yaws=(0.0, 15.0)) -> list[dict]:
    from basrelief.config import PipelineConfig
    from basrelief.relief.pipeline import make_relief
    from support.props import dressed_bust
    from support.groundtruth import render_bust_photo

    rows = []
    cfg = PipelineConfig(size=tuple(size), region="bust")
    for seed in seeds:
        bust = dressed_bust(np.random.default_rng(seed).standard_normal(100))
        for yaw in yaws:
            truth, parts = render_bust_photo(bust, yaw=yaw)
            t0 = time.perf_counter()
            r = make_relief(truth.photo, cfg)
            secs = time.perf_counter() - t0
            row = {"seed": seed, "yaw": yaw, "seconds": round(secs, 2),
                   **score(r.heights, r.mask, truth, parts, r.affine, size)}
            rows.append(row)
            print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}),
                  file=sys.stderr, flush=True)
    return rows


def summary(rows: list[dict]) -> dict:
    keys = [k for k in rows[0] if k not in ("seed", "yaw")]
    return {k: float(np.nanmedian([r[k] for r in rows])) for k in keys} | {"n": len(rows)}


def markdown(summ: dict) -> str:
    lines = ["| part | raised | convex | convex off the rim | curvature | detail r |", "|---|---|---|---|---|---|"]
    for name in SHOWN:
        lines.append(f"| {name} | {summ[f'{name}_raised']:.3f} | {summ[f'{name}_convex']:.3f} | "
                     f"{summ[f'{name}_convex_off_rim']:.3f} | {summ[f'{name}_curv']:.3f} | "
                     f"{summ[f'{name}_detail_r']:.3f} |")
    lines.append("")
    lines.append(f"Whole bust (median of {summ['n']} photos): curvature {summ['bust_curvature']:.3f}, off the rim "
                 f"{summ['bust_off_rim_curvature']:.3f}, detail r {summ['bust_detail_r']:.3f}, "
                 f"{summ['seconds']:.2f} s per relief.")
    return "\n".join(lines)


def main(argv=None) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_portrait import seeded_main

    return seeded_main(argv, __doc__, "5101,5102,5103", run, summary, markdown)


if __name__ == "__main__":
    sys.exit(main())
