"""One face, one relief (issue 31's protocol): held-out ICT identities photographed under the paper's six Fig. 11
lights, at Fig. 9's poses, under a hard side light with little fill, and with oily skin, made into reliefs and
compared.

    .venv/bin/python bench/bench_light.py [--seeds 7001,7002,7003] [--methods fused] [--linear]
        [--kinds light,pose,hard,oily,soft] [--json OUT.json]

The photos are as a camera writes them: sRGB-encoded (``--linear`` leaves them linear, as earlier benchmarks
did), with a smooth random skin tone, cast shadows and ambient light (0.35 of the key; the hard light 0.08). Oily
skin adds a white Blinn-Phong highlight (:data:`OILY`) to the face lit by the raised side lights of Fig. 11: the
nose's tip, the forehead and the cheekbones shine. A soft box is nine lamps round one direction, each with its
shadows. The identities (7001-7003) are in no training, fitting or tuning set (tuning: 6104-6109).

Measures, over the inner face (bench_fidelity.py's region and measures):
  convexity  the sign of the smoothed Laplacian against the raw true depth's;
  detail     Pearson's r of band-passed heights with the true depth's;
  stability  the six lights' reliefs of one face, brought back into the photo's pixels (one camera), their RMS
             spread (the standard deviation across the lights, RMS over the face) as a share of the range of their
             mean (1st to 99th percentile over the face): 0 when the light changes nothing.
The ideal relief (the true depth through Sun et al.'s AHE) is its own row: the ceiling.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_fidelity import face_region, scores  # noqa: E402
from experiments import FIG11_LIGHTS, SKIN  # noqa: E402

SEEDS = (7001, 7002, 7003)
POSES = ((24, 0), (-24, 0), (12, 0), (-12, 0), (0, -12), (0, 12))  # (yaw, pitch) degrees, frontal light
HARD = (40, 10)  # a window to the side, little fill
OILY = dict(strength=0.35, shininess=24.0)  # the highlight of oily skin: its peak share of the key light, its spread
OILY_LIGHTS = ((-15, 20), (15, 20))
SOFT = (-20, 15)  # a soft box to the side and above: nine lamps 20 degrees apart round this direction, summed
SOFT_SPREAD = 20
HARD_AMBIENT = 0.08
AMBIENT = 0.35
SIZE = (701, 841)


def srgb(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1's encoding, as a camera writes a photo."""
    from basrelief.core.imageio import srgb_encode

    return srgb_encode(linear)


def photo(seed: int, light, yaw=0.0, pitch=0.0, ambient=AMBIENT, framing=None, linear=False, oily=False,
          soft=False):
    """The identity's neutral face as a TruthPhoto: linear render, skin tone, a highlight if ``oily``, then sRGB
    unless ``linear``. ``soft``: the light is a soft box round ``light``, nine lamps :data:`SOFT_SPREAD` degrees
    apart in azimuth and elevation, each casting its shadows, their mean the photo's light."""
    from basrelief.core import geometry
    from basrelief.relight.bootstrap import smooth_random_albedo
    from basrelief.heads.models import ict_face
    from support.groundtruth import TruthPhoto, render_photo

    mesh = ict_face(np.random.default_rng(seed).standard_normal(100))
    lamps = [(light[0] + da, light[1] + de) for da in (-SOFT_SPREAD, 0, SOFT_SPREAD)
             for de in (-SOFT_SPREAD, 0, SOFT_SPREAD)] if soft else [light]
    renders = [render_photo(mesh, yaw=yaw, pitch=pitch, light=geometry.yale_light(*lamp), ambient=ambient,
                            shape=(SIZE[1], SIZE[0]), framing=framing) for lamp in lamps]
    t = TruthPhoto(np.mean([r.photo for r in renders], axis=0), renders[0].relief, renders[0].mask, renders[0].depth)
    tone = smooth_random_albedo(t.mask.shape, np.random.default_rng(seed + 7919), mean=1.0, spread=0.12)
    rgb = t.photo * np.where(t.mask[..., None], tone[..., None] * SKIN, 1.0)
    if oily:
        rgb = rgb + highlight(t.depth, t.mask, geometry.yale_light(*light))[..., None]
    rgb = np.clip(rgb, 0.0, 1.0)
    return TruthPhoto(rgb if linear else srgb(rgb), t.relief, t.mask, t.depth)


def highlight(depth: np.ndarray, mask: np.ndarray, light: np.ndarray) -> np.ndarray:
    """Blinn-Phong's white highlight (H, W) of a surface of ``depth`` (pixel units) under ``light``, seen from the
    front: ``OILY["strength"] * max(0, n . h) ** OILY["shininess"]``, ``h`` halfway between the light and the view;
    where the light reaches (n . l > 0) inside ``mask``."""
    from basrelief.core import geometry

    import cv2

    # the raster's depth is flat on each triangle: smoothed over 3 px, as the render's own normals are interpolated
    n = geometry.height_to_normals(cv2.GaussianBlur(np.where(mask, depth, 0.0).astype(np.float32), (0, 0), 3.0))
    half = geometry.unit(np.asarray(light, float) + np.array([0.0, 0.0, 1.0]))
    lit = (n @ np.asarray(light, float)) > 0
    return np.where(mask & lit, OILY["strength"] * np.clip(n @ half, 0.0, None) ** OILY["shininess"], 0.0
                    ).astype(np.float32)


def conditions(seed: int, linear: bool, kinds=("light", "pose", "hard", "oily", "soft")):
    """(kind, name, TruthPhoto) of one identity: the six lights (one camera), the poses, the hard light, oily skin;
    only the ``kinds`` asked for."""
    from basrelief.core import geometry
    from basrelief.heads.models import ict_face
    from basrelief.heads.raster import default_framing

    mesh = ict_face(np.random.default_rng(seed).standard_normal(100))
    framing = default_framing(mesh, geometry.head_rotation(0.0), (SIZE[1], SIZE[0]), fill=0.75)
    lights = FIG11_LIGHTS if "light" in kinds else ()
    poses = POSES if "pose" in kinds else ()
    for a, e in lights:
        yield "light", f"az{a:+d} el{e:+d}", photo(seed, (a, e), framing=framing, linear=linear)
    for y, p in poses:
        yield "pose", f"yaw{y:+d} pitch{p:+d}", photo(seed, (0, 0), y, p, linear=linear)
    if "hard" in kinds:
        yield "hard", f"az{HARD[0]:+d} el{HARD[1]:+d} ambient {HARD_AMBIENT}", \
            photo(seed, HARD, ambient=HARD_AMBIENT, framing=framing, linear=linear)
    for a, e in OILY_LIGHTS if "oily" in kinds else ():
        yield "oily", f"az{a:+d} el{e:+d}, oily skin", photo(seed, (a, e), framing=framing, linear=linear, oily=True)
    if "soft" in kinds:
        yield "soft", f"a soft box round az{SOFT[0]:+d} el{SOFT[1]:+d}", photo(seed, SOFT, framing=framing,
                                                                              linear=linear, soft=True)


def relief(picture: np.ndarray, method: str):
    from basrelief.config import PipelineConfig
    from basrelief.relief.pipeline import make_relief

    return make_relief(picture, PipelineConfig(method=method, size=SIZE))


def stability(stack: list[np.ndarray], masks: list[np.ndarray]) -> float:
    """RMS spread across the lights' reliefs over the pixels all of them hold, as a share of their mean's range."""
    m = np.logical_and.reduce(masks)
    if m.sum() < 100:
        return float("nan")
    h = np.stack([s[m] for s in stack])
    h = h - np.median(h, axis=1, keepdims=True)  # a relief's level is free (the field): only its shape counts
    mean = h.mean(axis=0)
    span = float(np.percentile(mean, 99) - np.percentile(mean, 1))
    return float(np.sqrt(np.mean(h.var(axis=0))) / span) if span > 0 else float("nan")


def measure(seeds, methods, linear: bool, kinds=("light", "pose", "hard", "oily", "soft")) -> list[dict]:
    from support.groundtruth import heights_in_frame, mask_in_frame, truth_in_frame

    rows = []
    for seed in seeds:
        back: dict[str, list] = {m: [] for m in (*methods, "ideal")}
        masks: list[np.ndarray] = []
        for kind, name, truth in conditions(seed, linear, kinds):
            runs = {m: relief(truth.photo, m) for m in methods}
            run = runs[methods[0]]
            t_relief, t_mask = truth_in_frame(truth, run.affine, SIZE)
            t_depth = heights_in_frame(truth.depth, run.affine, SIZE)
            region = face_region(run, t_mask, SIZE)
            photo_size = truth.depth.shape[::-1]
            for m, h, valid in [("ideal", t_relief, t_mask), *[(m, r.heights, r.mask) for m, r in runs.items()]]:
                row = {"seed": seed, "kind": kind, "condition": name, "row": m,
                       **scores(h, valid, t_depth, t_mask, t_relief, region)}
                rows.append(row)
                print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}),
                      file=sys.stderr, flush=True)
                if kind == "light":
                    back[m].append(heights_in_frame(h, run.affine, photo_size, inverse=True))
            if kind == "light":
                masks.append(mask_in_frame(region, run.affine, photo_size, inverse=True))
        for m, stack in back.items() if "light" in kinds else ():
            rows.append({"seed": seed, "kind": "stability", "condition": "six lights", "row": m,
                         "stability": stability(stack, masks)})
    return rows


def summary(rows: list[dict]) -> dict:
    """Medians over the identities: each condition's convexity and detail, and each row's stability."""
    out: dict = {}
    for r in rows:
        key = (r["row"], r["kind"], r["condition"])
        out.setdefault(key, []).append(r)
    med = {}
    for (row, kind, cond), rs in out.items():
        vals = {k: float(np.nanmedian([x[k] for x in rs])) for k in ("convexity", "detail", "stability") if k in rs[0]}
        med.setdefault(row, {})[f"{kind}: {cond}"] = vals
    return med


def markdown(med: dict) -> str:
    rows = list(med)
    conds = list(med[rows[0]])
    lines = ["| condition | " + " | ".join(rows) + " |", "|---" * (len(rows) + 1) + "|"]
    for c in conds:
        cells = []
        for r in rows:
            v = med[r].get(c, {})
            cells.append(f"{v['stability']:.2%}" if "stability" in v else f"{v['convexity']:.1%} / {v['detail']:.2f}")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    ap.add_argument("--methods", default="fused")
    ap.add_argument("--linear", action="store_true", help="photos in linear light (no sRGB encoding)")
    ap.add_argument("--kinds", default="light,pose,hard,oily,soft", help="which conditions: light, pose, hard, oily, soft")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",") if s]
    rows = measure(seeds, tuple(args.methods.split(",")), args.linear, tuple(args.kinds.split(",")))
    med = summary(rows)
    print("\nMedians over identities " + ", ".join(map(str, seeds)) + " (convexity / detail r; stability):\n")
    print(markdown(med))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": rows, "summary": med}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
