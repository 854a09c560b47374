"""Relighting with the fitted template (:func:`basrelief.relight.template.fitted_template_maps`) against
the mean template warped onto the landmarks (the pipeline's dense alignment), on held-out faces with
expressions, measured against the true render under the target light (as bench/relight_accuracy.py).

    .venv/bin/python bench/bench_fitted_template.py [--seeds 5000,5001] [--json bench/out/fitted_template.json]

Heads: held-out ICT identities (seeds >= 5000; nothing here was tuned on them) wearing the paper's
Fig. 10 expressions, with smooth random albedo, at yaw 0 and 12, rendered on the canonical frame
and lit from three of Fig. 11's lights. Landmarks: MediaPipe on the render (not the true vertices).
Error: relative RMS after the best gain over the face mask both templates cover
(:func:`relight_accuracy.rel_rms`); light B the SFS lights (1,1,1) and (-1,1,1).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from relight_accuracy import rel_rms  # noqa: E402

SIZE = (701, 841)
LIGHTS_A = ((0, 20), (-25, 0), (25, 0))
YAWS = (0.0, 12.0)


def view(seed: int, expression: dict, yaw: float, light_a, albedo_seed: int):
    """A held-out face as a grey photo on the canonical frame: ``(photo, albedo, normals, mask)``."""
    from basrelief.core import geometry
    from basrelief.relight.bootstrap import smooth_random_albedo
    from basrelief.relight.template import canonical_placement, landmark_vertices
    from basrelief.heads.models import ict_face
    from basrelief.core.geometry import LUMA
    from basrelief.heads.raster import rasterize

    w, h = SIZE
    mesh = ict_face(np.random.default_rng(seed).standard_normal(100), expression or None)
    rot = geometry.head_rotation(yaw)
    s, centre = canonical_placement(mesh, landmark_vertices("ict"), rot, SIZE)
    maps = rasterize(mesh, rot, (h, w), scale=s, center=centre)
    grey = (maps.albedo @ LUMA).astype(np.float32)
    albedo = np.clip(grey * smooth_random_albedo((h, w), np.random.default_rng(albedo_seed), mean=1.0, spread=0.18,
                                                  scale=0.08), 0.02, 1.0)
    shade = 0.2 + 0.8 * geometry.lambert(maps.normals, geometry.yale_light(*light_a))
    photo = np.where(maps.mask, albedo * shade, 0.6).astype(np.float32)
    return photo, albedo, maps.normals, maps.mask


def frames(points: np.ndarray, cfg):
    """The mean template's frame (dense alignment) and the fitted template's, for the same landmarks."""
    from basrelief.face.mask import eye_regions, face_mask
    from basrelief.relief.frontend import Frame, face_frame
    from basrelief.prior.fit import fit_face
    from basrelief.relight.bootstrap import bootstrap_from_maps
    from basrelief.relight.template import fitted_template_maps

    mean = face_frame(points[:, :2], cfg, source="template")
    maps, _ = fitted_template_maps(fit_face(points), SIZE)
    bootstrap = bootstrap_from_maps(maps, seed=0)
    mask = face_mask(points[:, :2], SIZE) & bootstrap.mask
    return mean, Frame(bootstrap, mask, eye_regions(points[:, :2], SIZE), None)


def run(seeds) -> list[dict]:
    from basrelief.core import geometry
    from basrelief.config import PipelineConfig
    from basrelief.face.landmarks import find_landmarks
    from basrelief.relief.frontend import relight_to
    from basrelief.training.fit_observations import FIG10_EXPRESSIONS

    cfg = PipelineConfig(alignment="dense")
    rows = []
    for seed in seeds:
        for label, expression in FIG10_EXPRESSIONS.items():
            for yaw in YAWS:
                points = None
                for a, e in LIGHTS_A:
                    photo, albedo, normals, mask = view(seed, expression, yaw, (a, e), seed)
                    if points is None:  # the landmarks of the first lighting serve all (as one photo would)
                        points = find_landmarks(np.dstack([photo] * 3)).points.astype(np.float64)
                        mean, fitted = frames(points, cfg)
                        common = mask & mean.mask & fitted.mask
                    both = [relight_to(photo, fr, geometry.sfs_lights(), cfg) for fr in (mean, fitted)]
                    for k, light in enumerate(geometry.sfs_lights()):
                        truth = albedo * geometry.lambert(normals, light)
                        rows.append(dict(seed=seed, expression=label, yaw=yaw, light_A=[a, e], light_B=k + 1,
                                         mean=rel_rms(both[0][k], truth, common),
                                         fitted=rel_rms(both[1][k], truth, common)))
                r = [x for x in rows if x["seed"] == seed and x["expression"] == label and x["yaw"] == yaw]
                print(f"{seed} {label:9s} yaw {yaw:4.0f}  mean template {np.median([x['mean'] for x in r]):.3f}  "
                      f"fitted {np.median([x['fitted'] for x in r]):.3f}", flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="5000,5001")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    rows = run([int(s) for s in args.seeds.split(",")])
    print("\nmedian relative RMS of the relit image (lower is better):")
    print(f"{'expression':10s} {'mean tmpl':>9s} {'fitted':>7s}")
    for label in dict.fromkeys(r["expression"] for r in rows):
        r = [x for x in rows if x["expression"] == label]
        print(f"{label:10s} {statistics.median(x['mean'] for x in r):9.3f} {statistics.median(x['fitted'] for x in r):7.3f}")
    for yaw in YAWS:
        r = [x for x in rows if x["yaw"] == yaw]
        print(f"yaw {yaw:<6.0f} {statistics.median(x['mean'] for x in r):9.3f} {statistics.median(x['fitted'] for x in r):7.3f}")
    print(f"{'all':10s} {statistics.median(x['mean'] for x in rows):9.3f} {statistics.median(x['fitted'] for x in rows):7.3f}"
          f"  ({len(rows)} relightings; fitted better in {np.mean([x['fitted'] < x['mean'] for x in rows]):.0%})")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
