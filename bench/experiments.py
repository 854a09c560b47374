"""Quality and robustness of the reliefs against ground truth (paper section 6), and the paper's
figures 7-12 regenerated, in one command.

    .venv/bin/python bench/experiments.py [--quick] [--out bench/out] [--figures bench/figures]
    .venv/bin/python bench/experiments.py --only-methods   # issue 17 alone: [5], [6], other lights, Fig. 13

The paper judged its results by eye. Here rendered heads give the truth: the head's depth compressed
to a bas-relief (Sun et al. AHE, as the training targets), moved into the pipeline's frame by the
pipeline's own photo-to-frame affine. Sets (each a photo per row of the paper's figures):

- ``lps_lights`` / ``lps_poses``: the Lee Perry-Smith head with its colour map under the lights of
  Fig. 11 and in the poses of Fig. 9. It is a training head and lends the relighting template its colour map, so its
  figures flatter us.
- ``ict_expressions`` / ``ict_lights``: ICT identities from held-out seeds (7004-7006: in no training,
  validation or fitting set - the mapping trains on 0-23 and validates on 1000-1003, the fit's landmark
  response learns from 0-23 and 1000-1007) under the six expressions of Fig. 10 and the lights of
  Fig. 11, with a smooth random skin albedo (the ICT model has none).
- ``yale_lights``: the Yale B person under the Fig. 11 lights when shared/data/yale-b is there; no
  truth, so only the spread across lights and the landmark convexity.

Methods, on the same photos: ``sfs`` and ``ps`` (the paper's two routes), ``no_npr`` (the previous
method, Wu et al. CAD 2013: SFS without NPR), ``fused`` when the pipeline has it, and ``naive``: the aligned grey
photo taken as height (what lithophane tools do), scaled to the same depth over the same mask.

Figures: median angle between the relief's and the truth's normals (both at the same depth);
Pearson r of the heights; the spread across lights (RMS deviation of each relief from the mean relief
of the same face under the set's lights, over the masks' intersection, / relief depth); and the share
of the landmark convexity checks (:data:`support.groundtruth.CONVEXITY_CHECKS`) a relief passes.
Writes ``OUT/quality.json`` and ``OUT/quality.md`` (printed too) and ``FIGURES/fig*.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
YALE = Path(os.environ.get("BASRELIEF_YALE", ROOT.parent / "shared" / "data" / "yale-b" / "yaleB01"))

FIG11_LIGHTS = ((0, 0), (0, 20), (-15, 20), (15, 20), (-25, 0), (25, 0))  # (azimuth, elevation) degrees
FIG9_POSES = ((0, 0), (12, 0), (-12, 0), (0, 12), (0, -12), (24, 0), (-24, 0), (0, 24), (0, -24))  # yaw, pitch
# Fig. 10's six expressions as ICT blend-shape weights (names from heads.models.ict_expression_names()).
EXPRESSIONS = {
    "neutral": {},
    "happy": {"mouthSmile_L": 0.8, "mouthSmile_R": 0.8, "cheekSquint_L": 0.4, "cheekSquint_R": 0.4,
              "eyeSquint_L": 0.2, "eyeSquint_R": 0.2},
    "surprise": {"browInnerUp_L": 0.9, "browInnerUp_R": 0.9, "browOuterUp_L": 0.8, "browOuterUp_R": 0.8,
                 "eyeWide_L": 0.6, "eyeWide_R": 0.6, "jawOpen": 0.4},
    "sad": {"browInnerUp_L": 0.7, "browInnerUp_R": 0.7, "mouthFrown_L": 0.7, "mouthFrown_R": 0.7,
            "mouthShrugLower": 0.3},
    "fear": {"browInnerUp_L": 0.8, "browInnerUp_R": 0.8, "eyeWide_L": 0.7, "eyeWide_R": 0.7,
             "mouthStretch_L": 0.6, "mouthStretch_R": 0.6, "jawOpen": 0.15},
    "anger": {"browDown_L": 0.9, "browDown_R": 0.9, "eyeSquint_L": 0.4, "eyeSquint_R": 0.4,
              "noseSneer_L": 0.4, "noseSneer_R": 0.4, "mouthPress_L": 0.5, "mouthPress_R": 0.5},
}
ICT_EXPRESSION_SEEDS = (7004, 7005)  # in no training, validation or fitting set (see the docstring)
ICT_LIGHT_SEED = 7006
SKIN = np.array([1.0, 0.84, 0.74], np.float32)  # multiplies the ICT render's constant grey albedo
PHOTO_LIGHT = (0, 0)  # poses and expressions are lit frontally, like the paper's Figs. 9 and 10
PAPER_LIGHT = (0.0, 0.5, 1.0)  # the paper's render light
METHOD_LABEL = {"sfs": "NPR+SFS (ours)", "ps": "NPR+PS (ours)", "fused": "fused (ours)",
                "no_npr": "no NPR (CAD 2013)", "naive": "intensity as height", "truth": "truth",
                "image_match": "[5] image-match (Alexa 2010)", "rubbing": "[6] rubbing (Li 2012)"}
# The earlier single-image methods of the paper's Fig. 13, by their names here and in the method table.
FIG13_METHODS = {"image_match": "image-match", "rubbing": "rubbing"}


# ------------------------------------------------------------------------------------------ photos

def lps_photo(yaw: float, pitch: float, light: tuple[float, float], size: tuple[int, int]):
    """The Lee Perry-Smith head with its colour map as a photo (``size = (W, H)``) with its true relief."""
    from basrelief.core import geometry
    from support.groundtruth import render_photo
    from basrelief.heads.models import lee_perry_smith

    return render_photo(lee_perry_smith(), yaw=yaw, pitch=pitch, light=geometry.yale_light(*light),
                        shape=(size[1], size[0]))


def ict_photo(seed: int, expression: str, light: tuple[float, float], size: tuple[int, int], yaw=0.0, pitch=0.0,
              framing=None):
    """An ICT identity (``default_rng(seed)`` weights, as training draws them) under a Fig. 10
    expression, its constant albedo replaced by a smooth random skin tone (exact: the render is albedo
    times shading, so multiplying the foreground by a field multiplies the albedo). ``framing``: see
    :func:`~support.groundtruth.render_photo`."""
    from basrelief.core import geometry
    from support.groundtruth import TruthPhoto, render_photo
    from basrelief.relight.bootstrap import smooth_random_albedo
    from basrelief.heads.models import ict_face

    mesh = ict_face(np.random.default_rng(seed).standard_normal(100), EXPRESSIONS[expression] or None)
    t = render_photo(mesh, yaw=yaw, pitch=pitch, light=geometry.yale_light(*light), shape=(size[1], size[0]),
                     framing=framing)
    field_ = smooth_random_albedo(t.mask.shape, np.random.default_rng(seed + 7919), mean=1.0, spread=0.12)
    tint = np.where(t.mask[..., None], field_[..., None] * SKIN, 1.0)
    return TruthPhoto(np.clip(t.photo * tint, 0.0, 1.0).astype(np.float32), t.relief, t.mask, t.depth)


def yale_photo(light: tuple[float, float]) -> np.ndarray | None:
    """The Yale B person's cropped 192x168 photo under ``light``, upscaled 2x and padded so the face
    detector sees some context around the tight crop (its landmarks then reach past the crop: forehead
and chin lie in the flat surround, as they do in every Yale crop); None when the file is not there."""
    import cv2

    from basrelief.core.imageio import read_image

    a, e = light
    f = YALE / f"yaleB01_P00A{a:+04d}E{e:+03d}.pgm"
    if not f.is_file():
        return None
    img = cv2.resize(read_image(f, colour=True), None, fx=2, fy=2, interpolation=cv2.INTER_CUBIC)
    p = int(0.3 * img.shape[0])  # a plain surround: replicated borders draw streaks the NPR turns into lines
    return cv2.copyMakeBorder(img, p, p, p, p, cv2.BORDER_CONSTANT, value=[float(np.median(img))] * 3)


# ------------------------------------------------------------------------------------------ runs

@dataclass
class Run:
    """One relief of one photo by one method, with what the figures need."""

    heights: np.ndarray
    mask: np.ndarray
    points: np.ndarray  # landmarks in the frame
    seconds: float
    scores: dict = field(default_factory=dict)
    convexity: dict = field(default_factory=dict)
    aligned: np.ndarray | None = None
    npr: np.ndarray | None = None


def method_configs(frame: dict, methods=None) -> dict:
    """PipelineConfigs by method name at the working frame ``frame`` (PipelineConfig's ``size`` and ``region``;
    ``naive`` needs none: it is
    made from the sfs run's aligned photo). ``fused`` only where the pipeline accepts it."""
    from basrelief.config import PipelineConfig
    from basrelief.core.errors import ConfigError

    wanted = methods or ("sfs", "ps", "no_npr", "fused", "naive", "image_match", "rubbing")
    out = {}
    for m in wanted:
        if m == "naive":
            continue
        try:
            out[m] = (PipelineConfig(**frame, method="sfs", use_npr=False) if m == "no_npr"
                      else PipelineConfig(**frame, method=FIG13_METHODS.get(m, m)))
        except ConfigError:
            pass
    return out


def naive_relief(aligned: np.ndarray, mask: np.ndarray, depth: float) -> np.ndarray:
    """Intensity as height: the aligned grey photo stretched to ``depth`` over ``mask``, 0 outside."""
    g = aligned.astype(np.float64)
    lo, hi = g[mask].min(), g[mask].max()
    return np.where(mask, (g - lo) / max(hi - lo, 1e-9) * depth, 0.0).astype(np.float32)


def _score(run: Run, truth, affine, size) -> Run:
    from support.groundtruth import compare, convexity, truth_in_frame

    run.convexity = convexity(run.heights, run.points) if len(run.points) else {}  # a subject without a face has no landmarks
    if truth is not None:
        t, tm = truth_in_frame(truth, affine, size)
        run.scores = compare(run.heights, t, run.mask & tm)
        run.scores["flat_normal_error_deg"] = flat_error(t, run.mask & tm)
    return run


def flat_error(truth: np.ndarray, mask: np.ndarray) -> float:
    """The normal error a flat relief would score: the median tilt of the truth's normals (the scale
    against which the small angles of a 50:1 relief are to be read)."""
    from basrelief.core import geometry
    from support.groundtruth import _interior

    n = geometry.height_to_normals(truth)
    m = _interior(mask)
    return float(np.median(np.degrees(np.arccos(np.clip(n[..., 2][m], -1.0, 1.0))))) if m.any() else float("nan")


def run_photo(image: np.ndarray, truth, cfgs: dict, naive: bool = True, keep_images: bool = False) -> dict[str, Run]:
    """Every method on one photo: ``{method: Run}``, plus ``naive`` (from the first run) and ``truth``
    (the true relief over the first run's mask, for the figures) when there is one."""
    from basrelief.face.align import transform_points
    from support.groundtruth import convexity, truth_in_frame
    from basrelief.relief.pipeline import make_relief

    runs: dict[str, Run] = {}
    first = None
    for name, cfg in list(cfgs.items()):
        t0 = time.perf_counter()
        try:
            r = make_relief(image, cfg)
        except Exception as exc:  # noqa: BLE001 - only the method still being built may drop out
            if name == "fused":
                print(f"  fused dropped: {type(exc).__name__}: {exc}", file=sys.stderr)
                cfgs.pop(name)
                continue
            raise
        secs = time.perf_counter() - t0
        pts = transform_points(r.landmarks, r.affine)
        run = Run(r.heights, r.mask, pts, secs)
        if keep_images:
            run.aligned, run.npr = r.images["input"], r.images["npr"]
        runs[name] = _score(run, truth, r.affine, cfg.size)
        if first is None:
            first = (r, cfg, pts)
    r, cfg, pts = first
    if naive:
        runs["naive"] = _score(Run(naive_relief(r.images["input"], r.mask, r.depth), r.mask, pts, 0.0),
                               truth, r.affine, cfg.size)
    if truth is not None:
        t, tm = truth_in_frame(truth, r.affine, cfg.size)
        m = r.mask & tm
        th = np.where(m, t - (t[m].min() if m.any() else 0.0), 0.0).astype(np.float32)
        runs["truth"] = Run(th, m, pts, 0.0, convexity=convexity(t, pts))
    return runs


def spread(runs: list[Run], depth: float) -> float:
    """RMS deviation of reliefs of one face from their mean, over their masks' intersection, / depth."""
    m = np.logical_and.reduce([r.mask for r in runs])
    if len(runs) < 2 or not m.any():
        return float("nan")
    h = np.stack([r.heights[m] for r in runs]).astype(np.float64)
    return float(np.sqrt(np.mean((h - h.mean(axis=0)) ** 2)) / depth)


# ------------------------------------------------------------------------------------------ figures

def _small(h: np.ndarray, mask: np.ndarray, width: int):
    """A height field at ``width`` pixels, heights scaled with it so slopes (and renders) keep."""
    import cv2

    f = width / h.shape[1]
    if f >= 1:
        return h, mask
    size = (width, int(round(h.shape[0] * f)))
    return (cv2.resize(h, size, interpolation=cv2.INTER_AREA) * f).astype(np.float32), \
        cv2.resize(mask.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST).astype(bool)


def _picture(img: np.ndarray, width: int) -> np.ndarray:
    import cv2

    f = width / img.shape[1]
    if f >= 1:
        return img.astype(np.float32)
    return cv2.resize(img.astype(np.float32), (width, int(round(img.shape[0] * f))), interpolation=cv2.INTER_AREA)


@dataclass
class Tile:
    """What a figure keeps of a run: a downscaled relief (and pictures), and its scores."""

    heights: np.ndarray
    mask: np.ndarray
    error: float | None = None
    aligned: np.ndarray | None = None
    npr: np.ndarray | None = None


def bbox(mask: np.ndarray, margin: float = 0.04) -> tuple[slice, slice]:
    """The mask's bounding box widened by ``margin`` of the frame width: the figures show the face."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not rows.size:
        return slice(None), slice(None)
    g = int(round(margin * mask.shape[1]))
    return (slice(max(rows[0] - g, 0), rows[-1] + g + 1), slice(max(cols[0] - g, 0), cols[-1] + g + 1))


def tile(run: Run, width: int, box=(slice(None), slice(None))) -> Tile:
    """The run cropped to ``box`` and downscaled to ``width`` pixels."""
    h, m = _small(run.heights[box], run.mask[box], width)
    err = run.scores.get("median_normal_error_deg")
    return Tile(h, m, err, None if run.aligned is None else _picture(run.aligned[box], width),
                None if run.npr is None else _picture(run.npr[box], width))


def render(t: Tile, material: str = "gold", light=PAPER_LIGHT) -> np.ndarray:
    from basrelief.render.shade import render_relief

    return render_relief(t.heights, t.mask, material=material, light=light)


def _caption(method: str, t: Tile) -> str:
    err = "" if t.error is None or not np.isfinite(t.error) else f", {t.error:.1f}°"
    return METHOD_LABEL.get(method, method) + err


def _blank(like: np.ndarray) -> np.ndarray:
    return np.full(like.shape[:2] + (3,), 0.93, np.float32)


def save_figure(path: Path, panels, columns: int, cell: int = 150) -> Path:
    """A contact sheet as an 8-bit PNG, halved until it is under 400 KB."""
    import cv2

    from basrelief.core.imageio import write_png
    from basrelief.render.sheet import contact_sheet

    sheet = contact_sheet(panels, columns=columns, cell_width=cell, label_size=12, padding=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    while True:
        write_png(path, sheet)
        if path.stat().st_size < 400_000 or sheet.shape[1] < 300:
            return path
        sheet = cv2.resize(sheet, None, fx=0.75, fy=0.75, interpolation=cv2.INTER_AREA)


def figures(store: dict, photos: dict, out: Path, methods: list[str]) -> list[Path]:
    """Figs. 7-12 of the paper from the kept tiles: ``store[(set, key)][method] -> Tile``,
    ``photos[(set, key)] -> picture``."""
    from basrelief.core import geometry
    from basrelief.render.colormap import height_colormap
    from basrelief.render.views import oblique_view

    written = []
    ours = [m for m in ("no_npr", "sfs", "ps", "fused") if m in methods]

    # Fig. 7: input, NPR, the previous method, NPR+SFS, NPR+PS (+ fused, the naive baseline, truth).
    rows = [k for k in (("lps_lights", "az+0 el+0"), ("ict_expressions", f"{ICT_EXPRESSION_SEEDS[0]} neutral"),
                        ("extra", "astronaut"), ("yale_lights", "az+0 el+0")) if k in store]
    panels = []
    for k in rows:
        t = store[k]
        panels += [(f"{k[1]}: aligned photo", t["sfs"].aligned), ("NPR", t["sfs"].npr)]
        panels += [(_caption(m, t[m]), render(t[m], "gold" if m != "ps" else "silver")) for m in ours]
        panels += [(_caption("naive", t["naive"]), render(t["naive"], "silver"))]
        panels += [("truth", render(t["truth"])) if "truth" in t else ("no ground truth", _blank(t["sfs"].npr))]
    if panels:
        written.append(save_figure(out / "fig07_npr_and_methods.png", panels, columns=len(ours) + 4))

    # Fig. 8: one relief's height field, the two lights, views from several directions.
    k = ("extra", "astronaut") if ("extra", "astronaut") in store else rows[0] if rows else None
    if k:
        t = store[k]["sfs"]
        panels = [("aligned photo", t.aligned), ("(a) height field", height_colormap(t.heights, t.mask))]
        panels += [(f"(b) light ({l[0]:g}, {l[1]:g}, {l[2]:g})", render(t, "gold", l)) for l in geometry.FIG8_LIGHTS]
        panels += [(f"(c) view yaw {y:+d} pitch {p:+d}", oblique_view(t.heights, t.mask, y, p, material="silver"))
                   for y, p in ((-35, 15), (35, 15), (0, 45))]
        panels.append(("(d) NPR image turned into geometry", t.npr))
        written.append(save_figure(out / "fig08_relief_geometry.png", panels, columns=4, cell=200))

    def grid(set_name: str, keys: list[str], row_methods: list[str], name: str, photo_caption=str):
        panels = []
        keys = [key for key in keys if (set_name, key) in store]
        if not keys:
            return
        for key in keys:
            panels.append((photo_caption(key), photos[(set_name, key)]))
        for m in row_methods:
            for key in keys:
                t = store[(set_name, key)].get(m)
                panels.append((_caption(m, t), render(t, "silver" if m == "ps" else "gold")) if t is not None
                              else ("-", _blank(photos[(set_name, key)])))
        written.append(save_figure(out / name, panels, columns=len(keys), cell=130))

    pose_keys = [f"yaw{y:+d} pitch{p:+d}" for y, p in FIG9_POSES]
    grid("lps_poses", pose_keys, [m for m in ("sfs", "no_npr", "truth") if m in methods + ["truth"]],
         "fig09_pose.png", lambda k: "LPS " + k)
    grid("ict_expressions", [f"{ICT_EXPRESSION_SEEDS[0]} {e}" for e in EXPRESSIONS],
         [m for m in ("sfs", "no_npr", "truth") if m in methods + ["truth"]], "fig10_expression.png")
    light_keys = [f"az{a:+d} el{e:+d}" for a, e in FIG11_LIGHTS]
    rows11 = [m for m in ("sfs", "ps", "fused", "no_npr", "naive") if m in methods]
    grid("lps_lights", light_keys, rows11 + ["truth"], "fig11_illumination_lps.png", lambda k: "LPS " + k)
    grid("ict_lights", light_keys, rows11 + ["truth"], "fig11_illumination_ict.png", lambda k: f"ICT {ICT_LIGHT_SEED} " + k)
    grid("yale_lights", light_keys, rows11, "fig11_illumination_yale.png", lambda k: "Yale B01 " + k)

    # Fig. 12: the cat (no face is found: the relief is of its main subject, on a dome of its silhouette).
    if ("extra", "cat") in store:
        t = store[("extra", "cat")]
        panels = [("photo (no face found: its subject sculpted)", photos[("extra", "cat")]), ("NPR", t["sfs"].npr),
                  ("height field (sfs)", height_colormap(t["sfs"].heights, t["sfs"].mask))]
        panels += [(_caption(m, t[m]), render(t[m], "gold" if m != "ps" else "silver")) for m in ("sfs", "ps") if m in t]
        panels.append(("oblique view (sfs)", oblique_view(t["sfs"].heights, t["sfs"].mask, 30, 20, material="silver")))
        written.append(save_figure(out / "fig12_cat.png", panels, columns=3, cell=200))
    return written


# ------------------------------------------------------------------------------------------ the plan

def plan(quick: bool, size: tuple[int, int]):
    """``(set, key, make_photo)`` for every photo; ``make_photo()`` gives (image, truth or None)."""
    lights = FIG11_LIGHTS if not quick else (FIG11_LIGHTS[0], FIG11_LIGHTS[4])
    poses = FIG9_POSES if not quick else (FIG9_POSES[0], FIG9_POSES[5])
    exprs = list(EXPRESSIONS) if not quick else ["neutral", "surprise"]
    seeds = ICT_EXPRESSION_SEEDS if not quick else ICT_EXPRESSION_SEEDS[:1]
    items = []
    for a, e in lights:
        items.append(("lps_lights", f"az{a:+d} el{e:+d}", lambda a=a, e=e: _with_truth(lps_photo(0, 0, (a, e), size))))
    for y, p in poses:
        items.append(("lps_poses", f"yaw{y:+d} pitch{p:+d}", lambda y=y, p=p: _with_truth(lps_photo(y, p, PHOTO_LIGHT, size))))
    for s in seeds:
        for x in exprs:
            items.append(("ict_expressions", f"{s} {x}", lambda s=s, x=x: _with_truth(ict_photo(s, x, PHOTO_LIGHT, size))))
    for a, e in lights:
        items.append(("ict_lights", f"az{a:+d} el{e:+d}",
                      lambda a=a, e=e: _with_truth(ict_photo(ICT_LIGHT_SEED, "neutral", (a, e), size))))
    for a, e in lights:
        if yale_photo((a, e)) is not None:
            items.append(("yale_lights", f"az{a:+d} el{e:+d}", lambda a=a, e=e: (yale_photo((a, e)), None)))
    items.append(("extra", "astronaut", lambda: (_bundled("astronaut.png"), None)))
    items.append(("extra", "cat", lambda: (_bundled("chelsea.png"), None)))
    return items


def _with_truth(t):
    return t.photo, t


def _bundled(name: str) -> np.ndarray:
    from basrelief import cli
    from basrelief.core.imageio import read_image

    return read_image(Path(cli.__file__).parent / "assets" / "photos" / name, colour=True)


# ------------------------------------------------------------------------------------------ summary

LIGHT_SETS = ("lps_lights", "ict_lights", "yale_lights")


def summarise(rows: list[dict], spreads: dict) -> dict:
    """Per set and method: median normal error, mean height r, convexity pass rate, spread, seconds."""
    out: dict = {}
    for r in rows:
        s = out.setdefault(r["set"], {}).setdefault(r["method"], {"err": [], "flat": [], "r": [], "rms": [], "conv": [], "s": []})
        if "median_normal_error_deg" in r:
            s["flat"].append(r["flat_normal_error_deg"])
            s["err"].append(r["median_normal_error_deg"])
            s["r"].append(r["height_correlation"])
            s["rms"].append(r["rms_height_error"])
        s["conv"] += list(r["convexity"].values())
        s["s"].append(r["seconds"])
    summary = {}
    for set_name, by_m in out.items():
        for m, s in by_m.items():
            summary.setdefault(set_name, {})[m] = {
                "n": len(s["s"]),
                "median_normal_error_deg": float(np.median(s["err"])) if s["err"] else None,
                "flat_normal_error_deg": float(np.median(s["flat"])) if s["flat"] else None,
                "height_correlation": float(np.mean(s["r"])) if s["r"] else None,
                "rms_height_error": float(np.median(s["rms"])) if s["rms"] else None,
                "convexity_pass": float(np.mean(s["conv"])) if s["conv"] else None,
                "spread_across_lights": spreads.get(set_name, {}).get(m),
                "seconds": float(np.median(s["s"])),
            }
    return summary


def region_rates(rows: list[dict]) -> dict:
    """Per method: how often each landmark region has the right convexity, over every photo of a face."""
    acc: dict = {}
    for r in rows:
        if r["set"] == "extra":
            continue
        for region, ok in r["convexity"].items():
            acc.setdefault(r["method"], {}).setdefault(region, []).append(ok)
    return {m: {k: float(np.mean(v)) for k, v in regs.items()} for m, regs in acc.items()}


def _f(v, fmt):
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, fmt)


def markdown(result: dict) -> str:
    summary, regions = result["summary"], result["regions"]
    lines = [f"Quality against ground truth at {result['size'][0]}x{result['size'][1]} "
             f"({result['runs']} pipeline runs, {result['wall_s']:.0f} s). Normal error: median angle to the "
             "true relief's normals (lower is better); r: height correlation; convex: share of the "
             "landmark convexity checks passed (5 per photo); (flat relief): what a flat disc would score, for scale; spread: RMS deviation across the set's lights / depth (lower is "
             "more stable). LPS is a training head and lends the template its colour map: its rows flatter us.", "",
             "| set | method | n | normal error ° (flat relief) | r | rms err / depth | convex | spread | s/run |",
             "|---|---|---|---|---|---|---|---|---|"]
    for set_name, by_m in summary.items():
        if set_name == "extra":
            continue
        for m, s in by_m.items():
            lines.append(f"| {set_name} | {METHOD_LABEL.get(m, m)} | {s['n']} | {_f(s['median_normal_error_deg'], '.2f')} ({_f(s['flat_normal_error_deg'], '.2f')}) | "
                         f"{_f(s['height_correlation'], '.3f')} | {_f(s['rms_height_error'], '.3f')} | "
                         f"{_f(s['convexity_pass'], '.0%')} | {_f(s['spread_across_lights'], '.3f')} | {_f(s['seconds'], '.1f')} |")
    names = sorted({k for regs in regions.values() for k in regs})
    lines += ["", "Landmark convexity, share of photos right per region (all sets with a face):", "",
              "| method | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for m, regs in regions.items():
        lines.append(f"| {METHOD_LABEL.get(m, m)} | " + " | ".join(_f(regs.get(k), ".0%") for k in names) + " |")
    per_pose = [r for r in result["rows"] if r["set"] in ("lps_poses", "ict_expressions") and "median_normal_error_deg" in r]
    if per_pose:
        keys = list(dict.fromkeys((r["set"], r["key"]) for r in per_pose))
        ms = list(dict.fromkeys(r["method"] for r in per_pose))
        table = {(r["set"], r["key"], r["method"]): r["median_normal_error_deg"] for r in per_pose}
        lines += ["", "Normal error (°) per pose (Fig. 9, LPS) and per expression (Fig. 10, held-out ICT):", "",
                  "| photo | " + " | ".join(METHOD_LABEL.get(m, m) for m in ms) + " |", "|---" * (len(ms) + 1) + "|"]
        for s, k in keys:
            lines.append(f"| {k} | " + " | ".join(_f(table.get((s, k, m)), ".2f") for m in ms) + " |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------ main

def run(quick: bool = False, size: tuple[int, int] | None = None, methods=None, items=None,
        figures_dir: Path | None = None, log=print) -> dict:
    """Run the plan (or ``items``) and return the result: rows, summary, spreads, regions."""
    size = size or ((351, 421) if quick else (701, 841))
    frame = dict(size=tuple(size), region="face")  # the paper's experiments are of the face
    cfgs = method_configs(frame, methods)
    depth = size[0] / 50.0
    items = items if items is not None else plan(quick, size)
    tile_w = min(size[0], 260)
    rows, groups, store, photos = [], {}, {}, {}
    t0, n_runs = time.perf_counter(), 0
    for set_name, key, make in items:
        image, truth = make()
        cat = key == "cat"
        these = cfgs if not cat else {m: _no_face(c) for m, c in cfgs.items() if m in ("sfs", "ps")}
        runs = run_photo(image, truth, these, naive=not cat and (methods is None or "naive" in methods), keep_images=True)
        n_runs += len([m for m in runs if m not in ("naive", "truth")])
        photos[(set_name, key)] = _picture(image, tile_w)
        box = bbox(next(iter(runs.values())).mask)
        store[(set_name, key)] = {m: tile(r, tile_w, box) for m, r in runs.items()}
        for m, r in runs.items():
            if m == "truth":
                continue
            rows.append({"set": set_name, "key": key, "method": m, "seconds": r.seconds, **r.scores,
                         "convexity": r.convexity})
            if set_name in LIGHT_SETS:
                groups.setdefault(set_name, {}).setdefault(m, []).append(Run(r.heights, r.mask, r.points, 0.0))
        log(f"  {set_name:16} {key:22} " + "  ".join(
            f"{m} {r.scores.get('median_normal_error_deg', float('nan')):.1f}° {sum(r.convexity.values())}/{len(r.convexity)}"
            for m, r in runs.items() if m != "truth"))
    spreads = {s: {m: spread(rs, depth) for m, rs in by_m.items()} for s, by_m in groups.items()}
    result = {"size": list(size), "quick": quick, "methods": [m for m in list(cfgs) + ["naive"] if methods is None or m in methods],
              "runs": n_runs, "wall_s": time.perf_counter() - t0, "rows": rows, "spreads": spreads,
              "summary": summarise(rows, spreads), "regions": region_rates(rows)}
    if figures_dir is not None:
        result["figures"] = [str(p) for p in figures(store, photos, figures_dir, result["methods"])]
    return result


def _no_face(cfg):
    """The cat's config: no face is found, so its subject is sculpted, at the bust's framing (all of it)."""
    from basrelief.config import replace

    return replace(cfg, region="bust")


# ------------------------------------------------------------------------------------------ Fig. 13

APPEARANCE_SEEDS = ICT_EXPRESSION_SEEDS  # held-out ICT heads, lit frontally, for the appearance under other lights
DESIGN_LIGHT = PAPER_LIGHT  # image-match's default design light (the paper's gold light)
COMPARED = ("image_match", "rubbing", "no_npr", "sfs", "fused")  # Fig. 13's columns: [5], [6], [7], NPR+SFS, default


def head_shading(seed: int, light, size: tuple[int, int]):
    """The true head's picture under ``light`` (a direction): the ICT head of ``seed`` rendered with its
    constant albedo, so the picture is its shading alone (what a relief of one metal can show)."""
    from basrelief.heads.models import ict_face
    from support.groundtruth import render_photo

    mesh = ict_face(np.random.default_rng(seed).standard_normal(100))
    t = render_photo(mesh, light=np.asarray(light, np.float64), shape=(size[1], size[0]))
    return t.photo @ np.array([0.299, 0.587, 0.114], np.float32), t.mask


PHOTO_UNDER_DESIGN = "photo, design light"  # the design light's column: the relief against the photo itself
FINE = "fine detail share"  # the share of a relief's height variation finer than 1% of the frame width


def fine_share(heights: np.ndarray, mask: np.ndarray, sigma: float = 0.01) -> float:
    """RMS of the heights minus their Gaussian blur (``sigma`` of the frame width) / RMS of the heights about
    their mean, over ``mask``: how much of the relief is small detail (the paper: [6] "has many small details
    which would be difficult to manufacture" and "lacks depth")."""
    import cv2

    from support.groundtruth import _interior

    m = _interior(mask)
    h = np.asarray(heights, np.float32)
    fine = h - cv2.GaussianBlur(h, (0, 0), sigma * h.shape[1])
    spread_ = float(np.std(h[m]))
    return float(np.sqrt(np.mean(fine[m] ** 2)) / spread_) if spread_ > 0 else float("nan")


def appearance_lights() -> dict[str, np.ndarray]:
    """The lights the appearance is measured under, other than the design light: the six of Fig. 11."""
    from basrelief.core import geometry

    return {f"az{a:+d} el{e:+d}": geometry.yale_light(a, e) for a, e in FIG11_LIGHTS}


def appearance(heights, mask, affine, references: dict, size, photo: np.ndarray | None = None) -> dict[str, float]:
    """Pearson r of the relief's Lambertian render under each light with the true head's picture under the
    same light (``references[name] = (light, picture, head mask)`` in photo pixels, moved into the frame by
    ``affine``), over the relief's mask and the head's, away from their edges. With ``photo`` (the aligned
    photo, in the frame) also :data:`PHOTO_UNDER_DESIGN`: the render under the design light against the
    photo, image-match's own goal."""
    import cv2

    from basrelief.core import geometry
    from support.groundtruth import _interior

    out = {}
    normals = geometry.height_to_normals(heights)
    if photo is not None:
        _, _, head = next(iter(references.values()))
        inside = cv2.warpAffine(head.astype(np.float32), np.asarray(affine, np.float64), size) > 0.99
        m = _interior(mask & inside)
        out[PHOTO_UNDER_DESIGN] = float(np.corrcoef(geometry.lambert(normals, DESIGN_LIGHT)[m], photo[m])[0, 1])
        out[FINE] = fine_share(heights, mask & inside)
    for name, (light, picture, head) in references.items():
        ref = cv2.warpAffine(picture.astype(np.float32), np.asarray(affine, np.float64), size, flags=cv2.INTER_AREA)
        inside = cv2.warpAffine(head.astype(np.float32), np.asarray(affine, np.float64), size) > 0.99
        m = _interior(mask & inside)
        shade = geometry.lambert(normals, light)
        out[name] = float(np.corrcoef(shade[m], ref[m])[0, 1]) if m.sum() > 10 else float("nan")
    return out


def run_methods(size: tuple[int, int] = (701, 841), figures_dir: Path | None = None, log=print) -> dict:
    """Issue 17's measurements, alone (a fraction of the whole suite's time): the quality and robustness
    rows of [5] image-match and [6] rubbing on the suite's photos (Fig. 11's lights on LPS and on a held-out
    ICT head, the held-out expressions of one ICT head, the astronaut), the appearance of every compared
    method under lights other than the design light, and Fig. 13."""
    from basrelief.relief.pipeline import make_relief
    from support.groundtruth import truth_in_frame

    t0 = time.perf_counter()
    frame = dict(size=tuple(size), region="face")
    ours = tuple(FIG13_METHODS)
    items = [it for it in plan(False, size) if it[0] in ("lps_lights", "ict_lights")
             or (it[0] == "ict_expressions" and it[1].startswith(str(ICT_EXPRESSION_SEEDS[0])))
             or it[1] == "astronaut"]
    quality = run(size=size, methods=ours, items=items, log=log)

    # The appearance under other lights, every compared method on the held-out heads, frontally lit.
    cfgs = method_configs(frame, COMPARED)
    lights = appearance_lights()
    appear: dict = {}
    store, photos = {}, {}
    tile_w = min(size[0], 260)
    for seed in APPEARANCE_SEEDS:
        photo = ict_photo(seed, "neutral", PHOTO_LIGHT, size)
        refs = {name: (l, *head_shading(seed, l, size)) for name, l in lights.items()}
        for m, cfg in cfgs.items():
            r = make_relief(photo.photo, cfg)
            appear.setdefault(m, []).append(appearance(r.heights, r.mask, r.affine, refs, size, r.images["input"]))
            if seed == APPEARANCE_SEEDS[0]:
                key = ("fig13", f"ICT {seed}")
                store.setdefault(key, {})[m] = Run(r.heights, r.mask, np.zeros((0, 3)), 0.0)
                photos[key] = _picture(photo.photo, tile_w)
        t, tm = truth_in_frame(photo, r.affine, size)
        appear.setdefault("truth", []).append(appearance(t, tm, r.affine, refs, size, r.images["input"]))
        log(f"  appearance ICT {seed}: " + "  ".join(f"{m} {np.nanmean(list(v[-1].values())):.2f}" for m, v in appear.items()))
    table = {m: {name: float(np.nanmean([row[name] for row in rows])) for name in [PHOTO_UNDER_DESIGN, *lights, FINE]}
             for m, rows in appear.items()}

    # Fig. 13 on two more photos: the astronaut and the LPS head, lit frontally.
    for key, image in ((("fig13", "astronaut"), _bundled("astronaut.png")),
                       (("fig13", "LPS"), lps_photo(0, 0, PHOTO_LIGHT, size).photo)):
        for m, cfg in cfgs.items():
            r = make_relief(image, replace_region(cfg, "bust" if key[1] == "astronaut" else "face"))
            store.setdefault(key, {})[m] = Run(r.heights, r.mask, np.zeros((0, 3)), 0.0)
        photos[key] = _picture(image, tile_w)
    result = {"size": list(size), "quality": {k: quality[k] for k in ("summary", "spreads", "rows")},
              "appearance": table, "appearance_lights": {k: v.round(4).tolist() for k, v in lights.items()},
              "wall_s": time.perf_counter() - t0}
    if figures_dir is not None:
        result["figures"] = [str(figure13(store, photos, figures_dir, tile_w))]
    return result


def replace_region(cfg, region: str):
    from basrelief.config import replace

    return replace(cfg, region=region)


def figure13(store: dict, photos: dict, out: Path, width: int) -> Path:
    """The paper's Fig. 13: [5], [6], [7] (no NPR), NPR+SFS and the default side by side on the same photos,
    each in gold under the paper's light, and again under a light from the side (az +25)."""
    from basrelief.core import geometry

    side = geometry.yale_light(25, 0)
    panels = []
    for key, runs in store.items():
        box = bbox(runs["sfs"].mask)
        tiles = {m: tile(runs[m], width, box) for m in COMPARED if m in runs}
        panels.append((f"{key[1]}: photo", photos[key]))
        panels += [(METHOD_LABEL[m], render(t)) for m, t in tiles.items()]
        panels.append(("", _blank(photos[key])))
        panels += [(f"{METHOD_LABEL[m].split(' (')[0]}, side light", render(t, "gold", side)) for m, t in tiles.items()]
    return save_figure(out / "fig13_comparison.png", panels, columns=len(COMPARED) + 1, cell=150)


def methods_markdown(result: dict, baseline: dict | None = None) -> str:
    """The tables of :func:`run_methods`; ``baseline``: the whole suite's summary (bench/results.json), whose
    rows of the other methods on the same sets are shown beside [5] and [6]."""
    summary = result["quality"]["summary"]
    lines = [f"[5] and [6] against ground truth at {result['size'][0]}x{result['size'][1]} "
             f"({result['wall_s']:.0f} s). Columns as in the quality table; the other methods' rows are the "
             "whole suite's (bench/results.json), on the same photos.", "",
             "| set | method | n | normal error ° (flat relief) | r | rms err / depth | convex | spread |",
             "|---|---|---|---|---|---|---|---|"]
    for set_name in ("lps_lights", "ict_lights", "ict_expressions"):
        rows = dict(summary.get(set_name, {}))
        for m, s in (baseline or {}).get(set_name, {}).items():
            rows.setdefault(m, s)
        for m, s in rows.items():
            lines.append(f"| {set_name} | {METHOD_LABEL.get(m, m)} | {s['n']} | {_f(s['median_normal_error_deg'], '.2f')} "
                         f"({_f(s['flat_normal_error_deg'], '.2f')}) | {_f(s['height_correlation'], '.3f')} | "
                         f"{_f(s['rms_height_error'], '.3f')} | {_f(s['convexity_pass'], '.0%')} | "
                         f"{_f(s['spread_across_lights'], '.3f')} |")
    names = [PHOTO_UNDER_DESIGN, *result["appearance_lights"]]
    fine = FINE in next(iter(result["appearance"].values()))
    lines += ["", "Appearance under other lights (held-out ICT heads "
              f"{', '.join(map(str, APPEARANCE_SEEDS))}, photographed frontally, over the head): first Pearson r of "
              "each relief's Lambertian render under the design light (0, 0.5, 1) with the photo (image-match's goal), "
              "then r of its render under each Fig. 11 light with the true head's shading under that light (higher is "
              "better); 'others' is the mean over those six. 'fine' is the share of the relief's height variation "
              "finer than 1% of the frame width (RMS of the heights minus their blur / RMS about their mean, over the "
              "head): the small detail the paper finds hard to manufacture.", "",
              "| method | " + " | ".join(names) + " | others |" + (" fine |" if fine else ""),
              "|---" * (len(names) + 2 + fine) + "|"]
    for m, row in result["appearance"].items():
        others = np.nanmean([row[n] for n in names[1:]])
        lines.append(f"| {METHOD_LABEL.get(m, m)} | " + " | ".join(_f(row[n], ".3f") for n in names)
                     + f" | {_f(float(others), '.3f')} |" + (f" {_f(row[FINE], '.3f')} |" if fine else ""))
    return "\n".join(lines) + "\n"


def weights_note() -> dict:
    """When the shipped mapping weights were written, and their training time (recorded in every result)."""
    from basrelief import cli

    w = Path(cli.__file__).parent / "assets" / "weights"
    m = w / "metrics.json"
    info = {"weights_mtime": {p.name: p.stat().st_mtime for p in sorted(w.glob("*"))}}
    if m.is_file():
        info["train_total_s"] = json.loads(m.read_text()).get("total_s")
    return info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few photos at 351x421 (minutes, for development)")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "out")
    ap.add_argument("--figures", type=Path, default=ROOT / "bench" / "figures")
    ap.add_argument("--only-methods", action="store_true",
                    help="only issue 17's sets: [5] image-match and [6] rubbing, the appearance under other lights, "
                         "Fig. 13 (OUT/methods.json, OUT/methods.md)")
    a = ap.parse_args(argv)
    if a.only_methods:
        result = run_methods(figures_dir=a.figures, log=lambda s: print(s, file=sys.stderr, flush=True))
        base = ROOT / "bench" / "results.json"
        baseline = json.loads(base.read_text()).get("quality", {}).get("summary") if base.is_file() else None
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "methods.json").write_text(json.dumps(result, indent=1))
        md = methods_markdown(result, baseline)
        (a.out / "methods.md").write_text(md)
        print(md)
        return 0
    result = run(quick=a.quick, figures_dir=a.figures, log=lambda s: print(s, file=sys.stderr, flush=True))
    result.update(weights_note())
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "quality.json").write_text(json.dumps(result, indent=1))
    md = markdown(result)
    (a.out / "quality.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
