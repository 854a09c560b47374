"""The fused method with and without the face prior as the start of shape from shading (issue 15),
on held-out ICT faces with known relief, through the pipeline's own pieces.

    .venv/bin/python bench/bench_sfs_prior.py [--seeds 5001,5002,5003] [--lights 0:0,25:0] [--pictures DIR]

For each photo (bench/experiments.py's ``ict_photo``: the seed's ICT identity, neutral, a smooth skin
albedo, lit from (azimuth, elevation)) the pipeline runs once with method ``fused``; its relief
images, mask and lights then go through three shape routes:

- ``fused``: the pipeline's own result (Worthington-Hancock SFS -> fuse with the prior);
- ``fused+init``: the same with SFS started from the prior (``recover(..., init=prior at 50:1)``,
  the variational refinement of shape/variational.py, one surface for both images), then the same ``fuse``;
- ``init``: that refined SFS relief alone, not fused;
- ``init/light``, ``fused+init/light``: the same with one refined surface per image, then their mean
  (``refine_joint=False``, the paper's averaging).

Each is scored against the true relief in the frame (tests/support/groundtruth.py ``compare`` and
``convexity``, as bench/experiments.py scores its methods) and by the correlation of the band-passed
heights (difference of two mask-aware Gaussians, ``--band``, pixels), the detail a relief is made
for. Also the seconds of the SFS step alone, with and without the start.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/: experiments.ict_photo


def band_pass(h: np.ndarray, mask: np.ndarray, fine: float, coarse: float) -> np.ndarray:
    """The heights between two scales: mask-aware Gaussian at ``fine`` minus the one at ``coarse``."""
    from basrelief.prior.relief import masked_lowpass

    return masked_lowpass(h, mask, fine) - masked_lowpass(h, mask, coarse)


def detail_correlation(h: np.ndarray, truth: np.ndarray, mask: np.ndarray, band: tuple[float, float]) -> float:
    """Pearson r of the band-passed heights of a relief and of the truth over the mask's interior."""
    from support.groundtruth import _interior

    m = _interior(mask, 6)
    a, b = band_pass(h, mask, *band)[m], band_pass(truth, mask, *band)[m]
    return float(np.corrcoef(a, b)[0, 1])


def unknown_outside(prior: np.ndarray, known: np.ndarray) -> np.ndarray:
    return np.where(known, prior, np.nan).astype(np.float32)


def shape_routes(r, cfg) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """The three reliefs of the module docstring from one pipeline run ``r``, and SFS seconds."""
    from basrelief.config import WIDTH_TO_DEPTH
    from basrelief.face.align import transform_points
    from basrelief.shape import recover
    from basrelief.prior.relief import fuse, prior_relief
    from basrelief.variants import SHAPE_METHODS

    mapped, mask, lights = list(r.images["relief_images"]), r.mask, [tuple(l) for l in r.lights]
    points = transform_points(r.landmarks, r.affine)
    ratio = cfg.width_to_depth
    prior, known = prior_relief(points, mask, width_to_depth=ratio)
    assert np.allclose(prior, r.images["prior"], atol=1e-3), "the prior differs from the pipeline's"
    # The relief images stand for a 50:1 relief (the mapping's training targets): the start at that depth.
    start, _ = prior_relief(points, mask, width_to_depth=WIDTH_TO_DEPTH)
    t0 = time.perf_counter()
    plain = recover(mapped, lights, mask, "sfs", width_to_depth=ratio, **SHAPE_METHODS["fused"].recovery_params)
    t1 = time.perf_counter()
    refined = recover(mapped, lights, mask, "sfs", width_to_depth=ratio, init=unknown_outside(start, known))
    t2 = time.perf_counter()
    per_light = recover(mapped, lights, mask, "sfs", width_to_depth=ratio, init=unknown_outside(start, known),
                        refine_joint=False)
    fused_plain, _ = fuse(plain, prior, mask, prior_mask=known, width_to_depth=ratio)
    assert np.allclose(fused_plain, r.heights, atol=1e-3), "the fused branch differs from the pipeline's"
    fused_init, _ = fuse(refined, prior, mask, prior_mask=known, width_to_depth=ratio)
    fused_light, _ = fuse(per_light, prior, mask, prior_mask=known, width_to_depth=ratio)
    return ({"sfs": plain, "fused": fused_plain, "init": refined, "fused+init": fused_init,
             "init/light": per_light, "fused+init/light": fused_light},
            {"sfs": t1 - t0, "init": t2 - t1})


def main(argv=None) -> int:
    from basrelief.config import PipelineConfig
    from basrelief.face.align import transform_points
    from basrelief.relief.pipeline import make_relief
    from support.groundtruth import compare, convexity, truth_in_frame

    import experiments

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="5001,5002,5003")
    ap.add_argument("--lights", default="0:0,25:0", help="photo lights, azimuth:elevation degrees")
    ap.add_argument("--band", default="1.5,6", help="band-pass scales (pixels) of the detail correlation")
    ap.add_argument("--pictures", type=Path, help="write renders of each route here")
    a = ap.parse_args(argv)
    band = tuple(float(v) for v in a.band.split(","))
    cfg = PipelineConfig(method="fused")
    size = cfg.size
    rows, secs = [], {"sfs": [], "init": []}
    print(f"held-out ICT faces at {size[0]}x{size[1]}, method fused; normal error: median degrees (lower better); "
          f"r: height correlation; detail r: band {band[0]:g}-{band[1]:g} px; convex: of 5 landmark checks")
    print(f"{'photo':>16s} {'route':>16s} {'normal°':>8s} {'r':>6s} {'detail r':>8s} {'convex':>6s}")
    for seed in (int(s) for s in a.seeds.split(",")):
        for light in a.lights.split(","):
            az, el = (float(v) for v in light.split(":"))
            photo = experiments.ict_photo(seed, "neutral", (az, el), size)
            r = make_relief(photo.photo, cfg)
            routes, t = shape_routes(r, cfg)
            for k in secs:
                secs[k].append(t[k])
            truth, tm = truth_in_frame(photo, r.affine, size)
            m = r.mask & tm
            points = transform_points(r.landmarks, r.affine)
            for name, h in routes.items():
                s = compare(h, truth, m)
                row = {"photo": f"{seed} az{az:+.0f} el{el:+.0f}", "route": name, **s,
                       "detail_r": detail_correlation(h, truth, m, band),
                       "convex": sum(convexity(h, points).values())}
                rows.append(row)
                print(f"{row['photo']:>16s} {name:>16s} {s['median_normal_error_deg']:8.2f} {s['height_correlation']:6.3f} "
                      f"{row['detail_r']:8.3f} {row['convex']:6d}", flush=True)
            if a.pictures is not None:
                save_pictures(a.pictures / f"{seed}_az{az:+.0f}", routes, truth, m)
    print("\nmeans over photos:")
    for name in routes:
        sel = [x for x in rows if x["route"] == name]
        print(f"{name:>16s} normal {np.mean([x['median_normal_error_deg'] for x in sel]):.2f}°  "
              f"r {np.mean([x['height_correlation'] for x in sel]):.3f}  detail r {np.mean([x['detail_r'] for x in sel]):.3f}  "
              f"convex {np.mean([x['convex'] for x in sel]) / 5:.0%}")
    print(f"SFS step alone (two lights, median of {len(secs['sfs'])}): without start {np.median(secs['sfs']):.2f} s, "
          f"from the prior {np.median(secs['init']):.2f} s")
    return 0


def save_pictures(stem: Path, routes: dict, truth: np.ndarray, mask: np.ndarray) -> None:
    """Renders of each route and of the truth side by side, one PNG."""
    from basrelief.core.imageio import write_png
    from basrelief.render.shade import render_relief

    tiles = [render_relief(np.where(mask, h, 0.0).astype(np.float32), mask) for h in [*routes.values(), truth]]
    stem.parent.mkdir(parents=True, exist_ok=True)
    write_png(stem.with_suffix(".png"), np.concatenate(tiles, axis=1))


if __name__ == "__main__":
    raise SystemExit(main())
