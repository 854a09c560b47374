"""Accessories as geometry against ground truth (issue 26, "likeness"): held-out ICT heads wearing a hair mass, a
peaked cap, glasses or a beard, each real geometry with its own albedo (support.props.dress), and the clean head (the
torso only), rendered as photos with cast shadows, a smooth random skin tone and sRGB encoding, made into reliefs
with the default pipeline (``--region bust``) and scored in each accessory's own region and in the face.

    PYTHONPATH=src:tests:bench .venv/bin/python bench/bench_accessories.py [--seeds 7001,7002,7003]
        [--json OUT.json] [--figure OUT.png] [--no-remove] [--wears clean,hair,cap,glasses,beard]
        [--lens-exponent 4 --rim-radius 0.35] [--peak-tilt 40 --peak-length 0.6]

The last four change the props (support.props) to ones the pipeline was not tuned on: squarer lenses of thicker
wire, a steeper and shorter peak.

Identities 7001-7003 are in no training, fitting or tuning set; frontal and yaw 15. Per photo, per region
(the accessory's pixels by the render's part map, 3 px inside it, in the relief's frame; the glasses': their wire's
pixels and 3 px round them; the face: bench_fidelity's landmark face region), against the raw true depth (measures
a compression keeps, as bench_light's):
  convexity  the sign of the smoothed Laplacian against the truth's (support.groundtruth.curvature_agreement);
  detail r   Pearson's r of band-passed heights (2-6 px) with the truth's (detail_correlation);
  convex     where the truth is clearly convex, the share where the relief is too (convex_share; JSON only);
  visor step how far the cap's peak stands out over the brow under it (support.groundtruth.visor_step: the median
             height of the cap's pixels 2-8 px above its edge over the face's middle half, less the face's 2-8 px
             below it), as a share of the relief's depth.
The ideal relief (the true depth through Sun et al.'s AHE, as the truth carries it) is scored the same way: its own
row, the ceiling. With the glasses, the relief is made again with ``PipelineConfig(glasses="remove")`` and the
lenses' inside (the eyes behind the rims, the rims' own pixels left out) is scored for both reliefs and for the
clean head's relief over the same pixels (one camera: glasses change neither the bust's height nor its width): the
kept glasses against the truth that wears them, the removed ones against the clean head's truth, the eyes as the face
has them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_light import srgb  # noqa: E402
from experiments import SKIN  # noqa: E402
from support.props import lens_inside  # noqa: E402

SEEDS = (7001, 7002, 7003)
YAWS = (0.0, 15.0)
SIZE = (701, 841)
WEARS = {"clean": (), "hair": ("hair",), "cap": ("cap",), "glasses": ("glasses",), "beard": ("beard",)}
SKIN_PARTS = ("face", "scalp", "neck")


STRANDS = 0.35  # the strands' contrast: the albedo of hair and beard varies by this share either way (1 sigma)


def strands(shape: tuple[int, int], rng: np.random.Generator, length: float = 9.0) -> np.ndarray:
    """An albedo factor (H, W) of fine strands running down the picture, mean 1: noise blurred a little across and
    ``length`` pixels along, as hair and a beard show it (a plain-coloured mass reads as plastic, and the part finder
    rightly takes a beard without texture for skin)."""
    import cv2

    n = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), 0.7)
    n = cv2.GaussianBlur(n, (0, 0), sigmaX=0.01, sigmaY=length)
    return np.clip(1.0 + STRANDS * n / max(float(n.std()), 1e-6), 0.3, 1.7).astype(np.float32)


def photo(bust, seed: int, yaw: float):
    """The bust's photo as a camera writes it (linear render with cast shadows, the skin's parts toned by a smooth
    random field times bench_light's skin colour, the props in their own albedo, hair and beard with strands in it
    (:func:`strands`), then sRGB), with its truth and the part of every pixel."""
    from basrelief.relight.bootstrap import smooth_random_albedo
    from support.groundtruth import TruthPhoto, render_bust_photo
    from support.props import PARTS

    truth, parts = render_bust_photo(bust, yaw=yaw)
    tone = smooth_random_albedo(parts.shape, np.random.default_rng(seed + 7919), mean=1.0, spread=0.12)
    skin = np.isin(parts, [PARTS.index(k) for k in SKIN_PARTS])
    rgb = truth.photo * np.where(skin[..., None], tone[..., None] * SKIN, 1.0)
    haired = np.isin(parts, [PARTS.index(k) for k in ("hair", "beard")])
    if haired.any():
        rgb = rgb * np.where(haired, strands(parts.shape, np.random.default_rng(seed + 104729)), 1.0)[..., None]
    return TruthPhoto(srgb(np.clip(rgb, 0.0, 1.0)), truth.relief, truth.mask, truth.depth), parts


def _grown(mask: np.ndarray, px: int) -> np.ndarray:
    import cv2

    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * px + 1, 2 * px + 1))
    return cv2.dilate(mask.astype(np.uint8), k).astype(bool)


def region_scores(h, valid, t_depth, t_mask, region) -> dict:
    from support.groundtruth import convex_share, curvature_agreement, detail_correlation

    return {"convexity": curvature_agreement(h, valid, t_depth, t_mask, region),
            "detail": detail_correlation(h, valid, t_depth, t_mask, region),
            "convex": convex_share(h, valid, t_depth, t_mask, region)}


def measure(seeds, yaws=YAWS, remove: bool = True, keep_pictures: bool = False, hair: str = "carved",
            wears=tuple(WEARS)):
    """Rows of scores (seed, yaw, wear, row: ideal / fused / removed, region: the accessory / face / lenses), and the
    pictures of the first seed's frontal photos (photo, relief, ideal relief, in the frame) when asked; the reliefs'
    hair and beard ``hair`` (``PipelineConfig.hair``), the photos those of ``wears`` (names of :data:`WEARS`)."""
    from basrelief.config import PipelineConfig
    from basrelief.relief.pipeline import make_relief
    from bench_fidelity import face_region
    from support.groundtruth import _interior, heights_in_frame, mask_in_frame, truth_in_frame, visor_bands, visor_step
    from support.props import PARTS, dress

    cfg = PipelineConfig(size=SIZE, region="bust", hair=hair)
    rows, pictures = [], {}

    def emit(**row):
        rows.append(row)
        print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}), file=sys.stderr,
              flush=True)

    for seed in seeds:
        identity = np.random.default_rng(seed).standard_normal(100)
        for yaw in yaws:
            lenses = {}  # the glasses' lens pixels (photo), and each relief's in-frame heights for them
            for wear, worn in ((w, WEARS[w]) for w in wears):
                truth, parts = photo(dress(identity, None, worn), seed, yaw)
                runs = {"fused": make_relief(truth.photo, cfg)}
                if wear == "glasses" and remove:
                    runs["removed"] = make_relief(truth.photo, PipelineConfig(size=SIZE, region="bust", glasses="remove",
                                                                              hair=hair))
                run = runs["fused"]

                def in_frame(r):
                    """The truth and the regions in relief ``r``'s own frame (the glasses painted out, the face is
                    located again: ``removed`` has a frame of its own)."""
                    t_relief, t_mask = truth_in_frame(truth, r.affine, SIZE)
                    t_depth = heights_in_frame(truth.depth, r.affine, SIZE)
                    regions = {"face": face_region(r, t_mask, SIZE)}
                    if worn:
                        own = mask_in_frame(parts == PARTS.index(worn[0]), r.affine, SIZE)
                        # A mass's pixels 3 px inside it; the glasses' wire is a few pixels thick, so its pixels and
                        # 3 px round them (where a relief of them rises from the face) instead.
                        own = _grown(own, 3) if wear == "glasses" else _interior(own, 3)
                        regions[wear] = own & _interior(t_mask, 3) & r.mask
                    return t_relief, t_mask, t_depth, regions

                t_relief, t_mask, t_depth, regions = in_frame(run)
                if wear == "cap":  # does the peak stand out over the eyes, as the truth's does?
                    above, below = visor_bands(mask_in_frame(parts == PARTS.index("cap"), run.affine, SIZE),
                                               mask_in_frame(parts == PARTS.index("face"), run.affine, SIZE))
                    for name, (h, valid) in [("ideal", (t_relief, t_mask)), ("fused", (run.heights, run.mask))]:
                        emit(seed=seed, yaw=yaw, wear=wear, row=name, region="visor",
                             step=visor_step(h, valid, above, below) / (SIZE[0] / 50.0))
                if wear == "glasses":
                    lenses["pixels"] = lens_inside(parts)
                if "pixels" in lenses or wear == "clean":
                    lenses[wear] = (truth, runs)
                for where, region in regions.items():
                    emit(seed=seed, yaw=yaw, wear=wear, row="ideal", region=where,
                         **region_scores(t_relief, t_mask, t_depth, t_mask, region))
                for name, r in runs.items():
                    _, r_mask, r_depth, r_regions = (t_relief, t_mask, t_depth, regions) if r is run else in_frame(r)
                    for where, region in r_regions.items():
                        emit(seed=seed, yaw=yaw, wear=wear, row=name, region=where,
                             **region_scores(r.heights, r.mask, r_depth, r_mask, region))
                if keep_pictures and seed == seeds[0] and yaw == yaws[0]:
                    pictures[wear] = (truth.photo, run.heights, run.mask, t_relief, t_mask)
            if "pixels" in lenses and "glasses" in lenses and "clean" in lenses:
                clean_truth = lenses["clean"][0]
                for wear in ("glasses", "clean"):
                    truth, runs = lenses[wear]
                    for name, r in runs.items():
                        region = _interior(mask_in_frame(lenses["pixels"], r.affine, SIZE), 1) & r.mask
                        # Glasses removed should leave the eyes as the face has them: scored against the face without
                        # them (one camera), not against a truth whose wire, 1.2 cm in front, fills the band round it.
                        t = clean_truth if name == "removed" else truth
                        _, t_mask = truth_in_frame(t, r.affine, SIZE)
                        t_depth = heights_in_frame(t.depth, r.affine, SIZE)
                        emit(seed=seed, yaw=yaw, wear=wear, row=name, region="lenses",
                             **region_scores(r.heights, r.mask, t_depth, t_mask, region))
    return rows, pictures


def summary(rows: list[dict]) -> dict:
    """Medians over the photos, keyed "wear/row/region"."""
    groups: dict = {}
    for r in rows:
        groups.setdefault(f"{r['wear']}/{r['row']}/{r['region']}", []).append(r)
    return {k: {m: float(np.nanmedian([x[m] for x in rs])) for m in ("convexity", "detail", "convex", "step")
                if m in rs[0]} | {"n": len(rs)} for k, rs in groups.items()}


def markdown(summ: dict) -> str:
    cols = [("clean", "face")] + [(w, reg) for w in ("hair", "cap", "glasses", "beard") for reg in (w, "face")]
    head = " | ".join(f"{w}: {'its region' if reg == w else 'face'}" if w != "clean" else "clean: face" for w, reg in cols)
    lines = [f"| relief | {head} |", "|---" * (len(cols) + 1) + "|"]
    for row in ("ideal", "fused"):
        cells = []
        for w, reg in cols:
            v = summ.get(f"{w}/{row}/{reg}")
            cells.append(f"{v['convexity']:.3f} / {v['detail']:.2f}" if v else "-")
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    visor = [summ.get(f"cap/{row}/visor") for row in ("ideal", "fused")]
    if all(visor):
        lines += ["", "The cap's peak over the eyes: how far it stands out over the brow just under it, as a share of "
                  "the relief's depth (medians): the ideal relief "
                  f"{visor[0]['step']:.3f}, fused {visor[1]['step']:.3f}."]
    lens = {k: summ.get(k) for k in ("glasses/fused/lenses", "glasses/removed/lenses", "clean/fused/lenses")}
    if all(lens.values()):
        a, b, c = lens.values()
        lines += ["", "Inside the lenses (the eyes behind the rims), convexity / detail r: glasses kept "
                  f"{a['convexity']:.3f} / {a['detail']:.2f} (against the truth with glasses), glasses removed "
                  f"{b['convexity']:.3f} / {b['detail']:.2f} and the clean head {c['convexity']:.3f} / "
                  f"{c['detail']:.2f} (against the clean head's truth)."]
    return "\n".join(lines)


def shaded(h: np.ndarray, valid: np.ndarray, light=(-0.4, 0.5, 1.0)) -> np.ndarray:
    """A height field (pixel units) as a grey picture under one light, the field's outside white."""
    from basrelief.core import geometry

    n = geometry.height_to_normals(np.asarray(h, np.float32))
    lit = np.clip(n @ (np.asarray(light) / np.linalg.norm(light)), 0, 1)
    return np.where(valid, 0.1 + 0.9 * lit, 1.0).astype(np.float32)


def figure(pictures: dict, path: Path, height: int = 240) -> None:
    """Per photo a row: the photo, its relief shaded, the ideal relief shaded (in the relief's frame)."""
    import cv2

    rows = []
    for wear, (pic, h, m, t, tm) in pictures.items():
        tiles = [pic, *[np.repeat(shaded(a, b)[..., None], 3, -1) for a, b in ((h, m), (t, tm))]]
        tiles = [cv2.resize(np.ascontiguousarray(x, np.float32), (round(height * x.shape[1] / x.shape[0]), height),
                            interpolation=cv2.INTER_AREA) for x in tiles]
        widths = [x.shape[1] for x in tiles]
        row = np.ascontiguousarray((np.clip(np.concatenate(tiles, axis=1), 0, 1) * 255).astype(np.uint8))
        cv2.putText(row, wear, (6, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 2, cv2.LINE_AA)
        rows.append(row)
    header = np.full((30, rows[0].shape[1], 3), 255, np.uint8)
    for k, title in enumerate(("photo (sRGB)", "relief (fused)", "ideal relief (truth, AHE)")):
        x = sum(widths[:k]) + 6
        cv2.putText(header, title, (x, 21), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    img = np.concatenate([header, *rows], axis=0)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img[..., ::-1], [cv2.IMWRITE_PNG_COMPRESSION, 9])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    ap.add_argument("--json", type=Path)
    ap.add_argument("--figure", type=Path, help="a PNG: photo, relief and ideal relief of the first seed, frontal")
    ap.add_argument("--no-remove", action="store_true", help="skip the glasses='remove' relief")
    ap.add_argument("--hair", default="carved", choices=("carved", "smooth"), help="the reliefs' hair and beard")
    ap.add_argument("--wears", default=",".join(WEARS), help=f"which photos, of {', '.join(WEARS)}")
    ap.add_argument("--lens-exponent", type=float, default=None,
                    help="the glasses' lens outline (support.props.LENS_EXPONENT: 2 an ellipse, the default; 4 "
                         "squarer)")
    ap.add_argument("--rim-radius", type=float, default=None,
                    help="the glasses' wire radius, cm (support.props.RIM_RADIUS, default 0.2)")
    ap.add_argument("--peak-tilt", type=float, default=None,
                    help="the cap's peak's tilt down, degrees (support.props.PEAK_TILT, default 22)")
    ap.add_argument("--peak-length", type=float, default=None,
                    help="the cap's peak's length, skull half-widths (support.props.PEAK_LENGTH, default 0.85)")
    a = ap.parse_args(argv)
    from support import props

    if a.lens_exponent is not None:
        props.LENS_EXPONENT = a.lens_exponent
    if a.rim_radius is not None:
        props.RIM_RADIUS = a.rim_radius
    if a.peak_tilt is not None:
        props.PEAK_TILT = a.peak_tilt
    if a.peak_length is not None:
        props.PEAK_LENGTH = a.peak_length
    seeds = [int(s) for s in a.seeds.split(",") if s]
    rows, pictures = measure(seeds, remove=not a.no_remove, keep_pictures=a.figure is not None, hair=a.hair,
                             wears=tuple(w for w in a.wears.split(",") if w))
    summ = summary(rows)
    print(f"\nMedians over identities {', '.join(map(str, seeds))}, yaw 0 and 15 (convexity / detail r):\n")
    print(markdown(summ))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"rows": rows, "summary": summ}, indent=1) + "\n")
    if a.figure:
        figure(pictures, a.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
