"""The fused method against plain SFS and PS on rendered heads with ground truth.

    .venv/bin/python bench/bench_prior.py [--faces lps,1004,1005,1006,1007] [--sigmas 0.005,0.01,...]
                                          [--cache bench/out/prior_cache] [--json bench/out/prior.json]

Each case is a head rendered as a photo (:func:`support.groundtruth.render_photo`) at a pose and a
light; the pipeline runs once with ``sfs`` and once with ``ps`` (cached in ``--cache``, keyed by face,
yaw and light), and the fused variants are made from those runs' reliefs exactly as the pipeline's
``method="fused"`` makes them (:func:`basrelief.prior.relief.prior_relief` then :func:`~basrelief.prior.relief.fuse`),
for each prior source, detail source and sigma.

Figures per relief, against the true relief (the head's depth AHE-compressed, in the pipeline's frame):
``err`` median normal error (degrees), ``corr`` height correlation, ``conv`` convexity checks right
(of 5), ``dog`` / ``dog2`` band-pass detail: correlation of the DoG (sigma 1-4 px / 2-6 px) of relief
and truth. Stability: for one face and pose under the three lights, the RMS difference between the
reliefs (pairwise, over the common mask) as a fraction of the relief depth; for the pose, the same
between yaw 0 and yaw 15 under one light.

Faces: ``lps`` is the Lee Perry-Smith head, i.e. the template itself (flattering for the template
prior, reported apart); numbers are ICT identities ``ict_face(default_rng(seed).standard_normal(100))``
the template and the mapping never saw, ``SEED+smile`` / ``SEED+puff`` the same with an expression
(:data:`EXPRESSIONS`). Sigma is chosen on the ICT faces only.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np

LIGHTS = ((0.3, 0.3, 1.0), (-0.4, 0.2, 1.0), (0.0, 0.5, 1.0))
POSE = 15.0  # the second pose's yaw, under LIGHTS[0]


# Expressions the template has not got (``SEED+smile``, ``SEED+puff``): shape the prior cannot know,
# the puffed cheeks a low-frequency one.
EXPRESSIONS = {"smile": {"mouthSmile_L": 0.9, "mouthSmile_R": 0.9, "cheekRaiser_L": 0.7, "cheekRaiser_R": 0.7},
               "puff": {"cheekPuff_L": 1.0, "cheekPuff_R": 1.0}}


def _mesh(face: str):
    from basrelief.heads.models import ict_face, lee_perry_smith

    if face == "lps":
        return lee_perry_smith()
    seed, _, expr = face.partition("+")
    return ict_face(np.random.default_rng(int(seed)).standard_normal(100), EXPRESSIONS[expr] if expr else None)


def _case(face: str, yaw: float, light, cache: Path) -> dict:
    """Pipeline runs (sfs, ps) and the truth for one rendered photo, from ``cache`` when there."""
    from basrelief.config import PipelineConfig
    from basrelief.face.align import transform_points
    from support.groundtruth import render_photo, truth_in_frame
    from basrelief.relief.pipeline import make_relief

    path = cache / f"d_{face}_{yaw:g}_{','.join(f'{v:g}' for v in light)}.npz"
    if path.is_file():
        with np.load(path) as z:
            return dict(z)
    tp = render_photo(_mesh(face), yaw=yaw, light=light)
    out = {}
    for method in ("sfs", "ps"):
        r = make_relief(tp.photo, PipelineConfig(method=method))
        out[method + "_h"] = r.heights
    truth, tmask = truth_in_frame(tp, r.affine, r.config.size)
    out.update(mask=r.mask, truth=truth, tmask=tmask, fp=transform_points(r.landmarks, r.affine))
    cache.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **out)
    return out


def dog_correlation(h: np.ndarray, t: np.ndarray, mask: np.ndarray, s1: float = 1.0, s2: float = 4.0) -> float:
    """Correlation of the difference-of-Gaussians (``s1`` - ``s2`` px, mask-aware) of two reliefs."""
    from support.groundtruth import _interior
    from basrelief.prior.relief import masked_lowpass

    inner = _interior(mask, 6)
    a = masked_lowpass(h, mask, s1) - masked_lowpass(h, mask, s2)
    b = masked_lowpass(t, mask, s1) - masked_lowpass(t, mask, s2)
    return float(np.corrcoef(a[inner], b[inner])[0, 1])


def figures(h: np.ndarray, d: dict) -> dict:
    from support.groundtruth import compare, convexity

    m = d["mask"] & d["tmask"]
    c = compare(h, d["truth"], m)
    return {"err": c["median_normal_error_deg"], "corr": c["height_correlation"],
            "conv": int(sum(convexity(h, d["fp"]).values())), "dog": dog_correlation(h, d["truth"], m),
            "dog2": dog_correlation(h, d["truth"], m, 2.0, 6.0)}


def variants(d: dict, sources, sigmas, gains) -> dict[str, np.ndarray]:
    """Every relief of one case by name: sfs, ps, each prior alone, each fused variant."""
    from basrelief.prior.relief import fuse, prior_relief

    out = {"sfs": d["sfs_h"], "ps": d["ps_h"]}
    for src in sources:
        prior, known = prior_relief(d["fp"], d["mask"], source=src.split(":")[0], compress=not src.endswith(":raw"))
        out[f"prior[{src}]"] = prior
        for det, s, g in itertools.product(("sfs", "ps"), sigmas, gains):
            fz, _ = fuse(d[det + "_h"], prior, d["mask"], sigma=s, detail_gain=g, prior_mask=known)
            out[f"fused[{src},{det},s={s:g},g={g:g}]"] = fz
    return out


def rms_between(reliefs: list[np.ndarray], masks: list[np.ndarray]) -> float:
    """Mean pairwise RMS difference (after matching means) over the common mask / mean depth."""
    vals = []
    for (a, ma), (b, mb) in itertools.combinations(zip(reliefs, masks), 2):
        m = ma & mb
        diff = a[m] - b[m]
        depth = 0.5 * (np.ptp(a[m]) + np.ptp(b[m]))
        vals.append(float(np.sqrt(np.mean((diff - diff.mean()) ** 2)) / depth))
    return float(np.mean(vals))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", default="lps,1004,1005,1006,1007")
    ap.add_argument("--sigmas", default="0.005,0.01,0.015,0.02,0.03,0.05")
    ap.add_argument("--gains", default="1")
    ap.add_argument("--sources", default="template,landmarks")
    ap.add_argument("--cache", type=Path, default=Path("bench/out/prior_cache"))
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    faces = a.faces.split(",")
    sigmas = [float(v) for v in a.sigmas.split(",")]
    gains = [float(v) for v in a.gains.split(",")]
    sources = a.sources.split(",")
    rows, stability = [], {}
    for face in faces:
        per_light = []
        cases = [(0.0, l) for l in LIGHTS] + [(POSE, LIGHTS[0])]
        for yaw, light in cases:
            t0 = time.perf_counter()
            d = _case(face, yaw, light, a.cache)
            rel = variants(d, sources, sigmas, gains)
            for name, h in rel.items():
                rows.append({"face": face, "yaw": yaw, "light": list(light), "relief": name, **figures(h, d)})
            per_light.append((rel, d["mask"]))
            print(f"# {face} yaw {yaw:g} light {light}: {time.perf_counter() - t0:.1f} s", flush=True)
        for name in per_light[0][0]:
            stability[(face, name)] = {
                "lights": rms_between([p[0][name] for p in per_light[:3]], [p[1] for p in per_light[:3]]),
                "pose": rms_between([per_light[0][0][name], per_light[3][0][name]], [per_light[0][1], per_light[3][1]]),
            }
    keys = ("err", "corr", "conv", "dog", "dog2")
    names = list(dict.fromkeys(r["relief"] for r in rows))
    print(f"{'relief':34s} {'faces':5s} " + " ".join(f"{k:>6s}" for k in keys) + "  rms_lights rms_pose")
    summary = {}
    groups = (("ict", [f for f in faces if f != "lps" and "+" not in f]), ("expr", [f for f in faces if "+" in f]),
              ("lps", [f for f in faces if f == "lps"]))
    for group, members in groups:
        if not members:
            continue
        for name in names:
            sel = [r for r in rows if r["relief"] == name and r["face"] in members]
            mean = {k: float(np.mean([r[k] for r in sel])) for k in keys}
            mean["rms_lights"] = float(np.mean([stability[(f, name)]["lights"] for f in members]))
            mean["rms_pose"] = float(np.mean([stability[(f, name)]["pose"] for f in members]))
            summary[f"{group}:{name}"] = mean
            print(f"{name:34s} {group:5s} " + " ".join(f"{mean[k]:6.3f}" for k in keys)
                  + f"  {mean['rms_lights']:10.3f} {mean['rms_pose']:8.3f}")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"rows": rows, "summary": summary}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
