"""This person's face, not the template's (issue 15's protocol): held-out ICT identities under the paper's six
Fig. 10 expressions, rendered as photos, made into reliefs, and scored over the inner face.

    .venv/bin/python bench/bench_fidelity.py [--seeds 7001,7002,7003] [--region bust] [--methods fused,sfs,ps]
                                             [--json OUT.json] [--figure OUT.png]

The identities (seeds 7001-7003) are in no training, validation or fitting set: the mapping networks train on
seeds 0-23 and validate on 1000-1007, the fit's landmark response learns from 0-23 and 1000-1007, and the other
benchmarks use 1004-1006 and 5001-5003. Each identity's six expressions share one camera, so that their pixels
correspond and the change an expression makes can be measured.

Rows:
  ideal      the paper's target itself: the true depth through Sun et al.'s AHE at 50:1 (the ceiling);
  integrable the ideal relief's own normals integrated again: the ceiling of any method that recovers normals
             (shading, photometric stereo), since no field of normals holds a step;
  landmarks  prior source "landmarks": MediaPipe's 468 landmark depths, interpolated and compressed, where the relief
             ends at the face; in the bust and head regions the frame's portrait depth is the mean template
             warped onto the landmarks, grown out of the silhouette's dome, and that is the prior;
  fitted     the ICT head fitted to the landmarks, compressed, alone (the prior without the photo's shading);
  refined    the default prior: that head refined by the photo's shading (prior/shading.py), compressed, alone;
  fused/sfs/ps  the pipeline's methods.

Measures (inner face oval, 3 px inside the render's silhouette):
  convexity    share of pixels where the sign of the smoothed Laplacian (Gaussian sigma 4 px) agrees with the raw
               true depth's, where the truth's is clearly non-zero (> 0.25 of its standard deviation);
  detail       Pearson's r of band-passed heights (difference of Gaussians, 2 and 6 px) with the raw true depth's;
  change       Pearson's r of the band-passed *change* an expression makes (expression minus the same identity's
               neutral, both brought back into the photo's pixels) with the true change: does the relief show the
               expression, not only a face? (non-neutral expressions only);
  normal       median normal error (degrees) against the AHE relief of the truth, both at the same depth.
Blurs are masked (normalised convolution), so a field's 0 off its mask does not leak in.
The region is the tool's default, ``bust``: the relief holds the whole head, and the inner face is scored inside
it. With ``--region face`` the relief ends at the face oval, and every band-pass within a few pixels of that cut
(a third of the inner face) sees its edge: there even the ideal relief's own normals, integrated again, score
0.45 on detail, against 0.83 in the bust.
Convexity and detail do not change under compression, so they are measured against the raw depth; the normal
error is against the ideal relief, as a relief is not the depth map.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from experiments import EXPRESSIONS, PHOTO_LIGHT, ict_photo  # noqa: E402

SEEDS = (7001, 7002, 7003)
POSES = ((15, 0), (-15, 0), (30, 0), (0, 12), (0, -12))  # (yaw, pitch) degrees, the neutral face; Fig. 9's kind
ROWS = ("ideal", "integrable", "landmarks", "fitted", "refined", "fused", "sfs", "ps")


def photos(seed: int, size: tuple[int, int], poses=()):
    """The identity's six expressions as TruthPhotos (one camera, one skin), ``size = (W, H)``, and its neutral
    face turned to each (yaw, pitch) of ``poses`` (named like "yaw+15 pitch+0")."""
    from basrelief.core import geometry
    from basrelief.heads.models import ict_face
    from basrelief.heads.raster import default_framing

    identity = np.random.default_rng(seed).standard_normal(100)
    framing = default_framing(ict_face(identity), geometry.head_rotation(0.0), (size[1], size[0]), fill=0.75)
    out = {name: ict_photo(seed, name, PHOTO_LIGHT, size, framing=framing) for name in EXPRESSIONS}
    for yaw, pitch in poses:
        out[pose_name(yaw, pitch)] = ict_photo(seed, "neutral", PHOTO_LIGHT, size, yaw=yaw, pitch=pitch)
    return out


def pose_name(yaw: float, pitch: float) -> str:
    return f"yaw{yaw:+.0f} pitch{pitch:+.0f}"


@contextlib.contextmanager
def fused_prior(shading: bool, source: str | None = None):
    """The pipeline's fused method with its prior made otherwise while in the block: the preset's ``shading``, and
    with a ``source`` ("landmarks", "template") the frame built on the mean template, that prior in the face region."""
    from dataclasses import replace
    from functools import partial
    from unittest import mock

    from basrelief.prior import relief as prior
    from basrelief.relief import frontend
    from basrelief.variants import SHAPE_METHODS

    fused = SHAPE_METHODS["fused"]
    with contextlib.ExitStack() as stack:
        stack.enter_context(mock.patch.dict(SHAPE_METHODS, {
            "fused": replace(fused, prior_params={**fused.prior_params, "shading": shading})}))
        if source is not None:
            stack.enter_context(mock.patch.object(frontend, "face_frame", partial(frontend.face_frame, source="template")))
            stack.enter_context(mock.patch.object(prior, "prior_relief", partial(prior.prior_relief, source=source)))
        yield


def reliefs(photo: np.ndarray, size, region: str, methods) -> tuple[dict, dict]:
    """Each row's height field in the pipeline's frame, and the fused run (for its affine and landmarks)."""
    from dataclasses import replace

    from basrelief.config import PipelineConfig
    from basrelief.relief.pipeline import make_relief

    base = PipelineConfig(size=tuple(size), region=region)
    out, seconds, runs = {}, {}, {}
    for method in methods:
        t0 = time.perf_counter()
        runs[method] = make_relief(photo, replace(base, method=method))
        seconds[method] = time.perf_counter() - t0
        out[method] = runs[method].heights
    ref = runs[methods[0]]
    if "prior" in ref.images:
        out["refined"] = np.where(ref.mask, ref.images["prior"], 0.0)
        with fused_prior(shading=False):
            fit_only = make_relief(photo, replace(base, method="fused"))
        if np.allclose(fit_only.affine, ref.affine):
            out["fitted"] = np.where(fit_only.mask, fit_only.images["prior"], 0.0)
    with fused_prior(shading=False, source="landmarks"):
        lm = make_relief(photo, replace(base, method="fused"))
    if np.allclose(lm.affine, ref.affine):
        out["landmarks"] = np.where(lm.mask, lm.images["prior"], 0.0)
    return out, {"run": ref, "seconds": seconds}


def face_region(run, truth_mask: np.ndarray, size) -> np.ndarray:
    from basrelief.face.align import transform_points
    from basrelief.face.mask import face_mask
    from support.groundtruth import _interior

    pts = transform_points(run.landmarks, run.affine)
    return _interior(face_mask(pts, size), 3) & _interior(truth_mask, 3) & run.mask


def corr(a: np.ndarray, b: np.ndarray, m: np.ndarray) -> float:
    return float(np.corrcoef(a[m], b[m])[0, 1]) if m.sum() > 10 else float("nan")


def scores(h, valid, t_depth, t_mask, t_relief, region) -> dict:
    """A height field's convexity and detail against the raw true depth, and its normal error against the ideal
    relief, over ``region`` (the module docstring's measures)."""
    from support.groundtruth import compare, curvature_agreement, detail_correlation

    return {"convexity": curvature_agreement(h, valid, t_depth, t_mask, region),
            "detail": detail_correlation(h, valid, t_depth, t_mask, region),
            "normal_deg": compare(h, t_relief, region)["median_normal_error_deg"]}


def measure(seeds, size, region: str, methods, poses=POSES) -> tuple[list[dict], dict]:
    from basrelief.core import geometry
    from basrelief.shape.integrate import integrate_normals
    from support.groundtruth import band_pass, heights_in_frame, mask_in_frame, truth_in_frame

    rows, pictures = [], {}
    for seed in seeds:
        faces = photos(seed, size, poses)
        back = {}  # (expression, row) -> band-passed heights in the photo's pixels; (expression, "mask") the face
        for expr, truth in faces.items():
            hs, info = reliefs(truth.photo, size, region, methods)
            run = info["run"]
            t_relief, t_mask = truth_in_frame(truth, run.affine, size)
            t_depth = heights_in_frame(truth.depth, run.affine, size)
            m = face_region(run, t_mask, size)
            both = run.mask & t_mask
            hs = {"ideal": t_relief, "integrable": integrate_normals(geometry.height_to_normals(t_relief), both), **hs}
            valid = {"ideal": t_mask, "integrable": both}
            photo_size = truth.depth.shape[::-1]
            back[expr, "mask"] = mask_in_frame(m, run.affine, photo_size, inverse=True)
            for name, h in hs.items():
                v = valid.get(name, run.mask)
                row = {"seed": seed, "expression": expr, "row": name, **scores(h, v, t_depth, t_mask, t_relief, m),
                       "seconds": info["seconds"].get(name, float("nan"))}
                rows.append(row)
                back[expr, name] = heights_in_frame(h, run.affine, photo_size, inverse=True), \
                    mask_in_frame(v, run.affine, photo_size, inverse=True)
                print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}),
                      file=sys.stderr, flush=True)
            pictures[seed, expr] = hs, m
        neutral = faces["neutral"]
        for expr, truth in faces.items():
            if expr == "neutral" or expr not in EXPRESSIONS:
                continue
            m = back[expr, "mask"] & back["neutral", "mask"]
            valid_truth = truth.mask & neutral.mask
            true_change = band_pass(truth.depth - neutral.depth, valid_truth)
            for row in rows:
                if row["seed"] == seed and row["expression"] == expr:
                    # Each row's change is against its own neutral relief.
                    (he, ve), (hn, vn) = back[expr, row["row"]], back["neutral", row["row"]]
                    row["change"] = corr(band_pass(he - hn, ve & vn), true_change, m & ve & vn)
    return rows, pictures


def measure_lps(size, region: str, methods=("fused",)) -> list[dict]:
    """The Lee Perry-Smith scan, a real head with its own skin, brows and lips, under the paper's six Fig. 11 lights
    (neutral, frontal pose): each row's :func:`scores`."""
    from experiments import FIG11_LIGHTS, lps_photo

    from support.groundtruth import heights_in_frame, truth_in_frame

    rows = []
    for a, e in FIG11_LIGHTS:
        truth = lps_photo(0, 0, (a, e), size)
        hs, info = reliefs(truth.photo, size, region, list(methods))
        run = info["run"]
        t_relief, t_mask = truth_in_frame(truth, run.affine, size)
        t_depth = heights_in_frame(truth.depth, run.affine, size)
        m = face_region(run, t_mask, size)
        for name, h in {"ideal": t_relief, **hs}.items():
            v = t_mask if name == "ideal" else run.mask
            rows.append({"light": f"az{a:+d} el{e:+d}", "row": name, **scores(h, v, t_depth, t_mask, t_relief, m)})
            print(json.dumps({k: (round(x, 3) if isinstance(x, float) else x) for k, x in rows[-1].items()}),
                  file=sys.stderr, flush=True)
    return rows


def lps_markdown(rows: list[dict]) -> str:
    """Convexity / detail r per light, one line per row, and their medians."""
    lights = list(dict.fromkeys(r["light"] for r in rows))
    lines = ["| row | median | " + " | ".join(lights) + " |", "|---" * (len(lights) + 2) + "|"]
    for name in ROWS:
        sel = {r["light"]: r for r in rows if r["row"] == name}
        if not sel:
            continue
        med = f"{np.median([r['convexity'] for r in sel.values()]):.1%} / {np.median([r['detail'] for r in sel.values()]):.3f}"
        lines.append(f"| {LABEL[name]} | {med} | " + " | ".join(
            f"{sel[k]['convexity']:.1%} / {sel[k]['detail']:.2f}" for k in lights) + " |")
    return "\n".join(lines)


def summary(rows: list[dict]) -> dict:
    out = {}
    for name in ROWS:
        sel = [r for r in rows if r["row"] == name]
        if not sel:
            continue
        neutral = [r for r in sel if r["expression"] == "neutral"]
        expr = [r for r in sel if r["expression"] in EXPRESSIONS and r["expression"] != "neutral"]
        med = lambda rs, k: float(np.nanmedian([r.get(k, np.nan) for r in rs])) if rs else float("nan")  # noqa: E731
        out[name] = {"neutral_convexity": med(neutral, "convexity"), "neutral_detail": med(neutral, "detail"),
                     "neutral_normal_deg": med(neutral, "normal_deg"),
                     "expressions_convexity": med(expr, "convexity"), "expressions_detail": med(expr, "detail"),
                     "expressions_change": med(expr, "change"), "expressions_normal_deg": med(expr, "normal_deg"),
                     "n": len(sel)}
        out[name]["per_expression"] = {e: {k: med([r for r in sel if r["expression"] == e], k)
                                           for k in ("convexity", "detail", "change", "normal_deg")}
                                       for e in dict.fromkeys(r["expression"] for r in sel)}
    return out


LABEL = {"ideal": "ideal relief of the true face (AHE)", "integrable": "its normals, integrated (normals' ceiling)", "landmarks": "prior source 'landmarks' (in the bust: the mean template warped onto them)",
         "fitted": "ICT head fitted to the landmarks, alone", "refined": "that head refined by the photo's shading, alone (prior)", "fused": "`fused` (default)", "sfs": "`sfs`", "ps": "`ps`"}


def markdown(summ: dict) -> str:
    cols = [("neutral_convexity", "neutral: convexity", "{:.1%}"), ("neutral_detail", "neutral: detail r", "{:.3f}"),
            ("neutral_normal_deg", "neutral: normal °", "{:.2f}"),
            ("expressions_convexity", "expressions: convexity", "{:.1%}"),
            ("expressions_detail", "expressions: detail r", "{:.3f}"),
            ("expressions_change", "expressions: change r", "{:.3f}"),
            ("expressions_normal_deg", "expressions: normal °", "{:.2f}")]
    lines = ["| row | " + " | ".join(c[1] for c in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for name, s in summ.items():
        lines.append(f"| {LABEL[name]} | " + " | ".join(f.format(s[k]) for k, _, f in cols) + " |")
    lines += ["", "Per expression, detail r / change r (medians over the identities):", "",
              "| row | " + " | ".join(EXPRESSIONS) + " |", "|---" * (len(EXPRESSIONS) + 1) + "|"]
    for name, s in summ.items():
        cells = []
        for e in EXPRESSIONS:
            p = s["per_expression"][e]
            cells.append(f"{p['detail']:.2f}" + ("" if e == "neutral" else f" / {p['change']:.2f}"))
        lines.append(f"| {LABEL[name]} | " + " | ".join(cells) + " |")
    poses = [p for p in next(iter(summ.values()))["per_expression"] if p not in EXPRESSIONS]
    if poses:
        lines += ["", "Per pose (the neutral face turned), convexity / detail r / normal °:", "",
                  "| row | yaw+0 pitch+0 | " + " | ".join(poses) + " |", "|---" * (len(poses) + 2) + "|"]
        for name, s in summ.items():
            cells = [s["per_expression"][p] for p in ["neutral", *poses]]
            lines.append(f"| {LABEL[name]} | " + " | ".join(
                f"{c['convexity']:.1%} / {c['detail']:.2f} / {c['normal_deg']:.2f}" for c in cells) + " |")
    return "\n".join(lines)


def figure(pictures: dict, seed: int, path: str, rows=("ideal", "refined", "fused")) -> None:
    """The six expressions side by side (columns), one relief row each, shaded under the paper's light."""
    from basrelief.core import geometry

    light = np.array((0.0, 0.5, 1.0)) / np.linalg.norm((0.0, 0.5, 1.0))
    tiles = []
    for name in rows:
        strip = []
        for expr in EXPRESSIONS:
            hs, m = pictures[seed, expr]
            h = hs.get(name)
            if h is None:
                continue
            h = h * (25.0 / max(float(h.max()), 1e-6))  # exaggerated to a face's depth, to be seen
            shade = np.where(m, np.clip(geometry.height_to_normals(h) @ light, 0, 1), 1.0)
            ys, xs = np.nonzero(m)
            crop = shade[ys.min():ys.max() + 1, xs.min():xs.max() + 1]
            strip.append(cv2.resize(crop, (240, int(240 * crop.shape[0] / crop.shape[1]))))
        hmax = max(s.shape[0] for s in strip)
        tiles.append(np.hstack([np.pad(s, ((0, hmax - s.shape[0]), (2, 2)), constant_values=1.0) for s in strip]))
    wmax = max(t.shape[1] for t in tiles)
    img = np.vstack([np.pad(t, ((2, 2), (0, wmax - t.shape[1])), constant_values=1.0) for t in tiles])
    cv2.imwrite(path, (img * 255).astype(np.uint8))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    ap.add_argument("--size", default="701x841")
    ap.add_argument("--region", default="bust", choices=("face", "head", "bust"))
    ap.add_argument("--methods", default="fused,sfs,ps")
    ap.add_argument("--poses", default=";".join(f"{y},{p}" for y, p in POSES),
                    help="yaw,pitch pairs of the neutral face, ';'-separated ('' for none)")
    ap.add_argument("--lps", action="store_true", help="also the Lee Perry-Smith scan under the six Fig. 11 lights")
    ap.add_argument("--json", default=None)
    ap.add_argument("--figure", default=None, help="PNG of the first seed's six expressions side by side")
    a = ap.parse_args(argv)
    size = tuple(int(v) for v in a.size.split("x"))
    seeds = [int(s) for s in a.seeds.split(",")]
    poses = [tuple(float(v) for v in p.split(",")) for p in a.poses.split(";") if p]
    rows, pictures = measure(seeds, size, a.region, a.methods.split(","), poses)
    summ = summary(rows)
    print(markdown(summ))
    lps = measure_lps(size, a.region) if a.lps else []
    if lps:
        print("\nThe Lee Perry-Smith scan under the six Fig. 11 lights, convexity / detail r:\n")
        print(lps_markdown(lps))
    if a.figure:
        figure(pictures, seeds[0], a.figure)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "summary": summ, "size": a.size, "region": a.region, "lps": lps}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
