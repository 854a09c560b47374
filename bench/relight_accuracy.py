"""Relighting against ground truth: a rendered head, lit by light A, relit to light B by the
pipeline's quotient-image step, compared with the true render under B — for the coarse (similarity)
and the dense (template warped onto the 468 landmarks) alignment, and on the Yale B person across
its lights when ../shared/data/yale-b is there.

    .venv/bin/python bench/relight_accuracy.py [--json bench/out/relight_accuracy.json]

Heads: two ICT identities the mapping never saw (HELD_OUT_SEEDS[4:6]) with smooth random albedo, in a
few poses; the bootstrap is the Lee Perry-Smith template, so neither shape nor albedo is shared.
Error: RMS difference over the face mask after the best single gain (the relit image's overall
brightness is a free choice: the pipeline relights at unit strength), divided by the RMS of the truth.
Lights A are the paper's Fig. 11 (azimuth, elevation); B are the SFS lights (1,1,1) and (-1,1,1).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path

import numpy as np

FIG11 = ((0, 0), (0, 20), (-15, 20), (15, 20), (-25, 0), (25, 0))
POSES = ((0.0, 0.0), (8.0, -4.0))


def rel_rms(out: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> float:
    a, b = out[mask].astype(np.float64), truth[mask].astype(np.float64)
    gain = float(a @ b / max(a @ a, 1e-12))
    return float(np.sqrt(np.mean((gain * a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


TEMPLATES = ("similarity", "dense", "fitted")  # the mean template moved by the eyes and nose / warped densely; the fit


def rendered(template: str) -> list[dict]:
    import dataclasses

    from basrelief.core import geometry
    from basrelief.config import PipelineConfig
    from basrelief.relief.frontend import face_frame, relight_to
    from basrelief.training import mapping as T

    source, alignment = ("fitted", "dense") if template == "fitted" else ("template", template)
    # The training renders' frame (the face region), the front end the pipeline runs.
    cfg = PipelineConfig(alignment=alignment, region="face")
    rows = []
    for seed in T.HELD_OUT_SEEDS[4:6]:
        for yaw, pitch in POSES:
            for a, e in FIG11:
                sc = T.Scene("ict", seed, "neutral", "smooth", yaw, pitch, albedo_seed=seed, photo_light=(a, e),
                             ambient=0.2, background=0.6)
                view = T.render_view(sc)
                frame = face_frame(view.points, cfg, source=source)
                frame = dataclasses.replace(frame, mask=frame.mask & view.mask, face=frame.face & view.mask)
                mask = frame.mask
                relit = relight_to(view.photo, frame, geometry.sfs_lights(), cfg)
                for k, light in enumerate(geometry.sfs_lights()):
                    truth = view.albedo * geometry.lambert(view.normals, light)
                    rows.append({"seed": seed, "pose": [yaw, pitch], "light_A": [a, e], "light_B": k + 1,
                                 "error": rel_rms(relit[k], truth, mask)})
    return rows


def yale(root: Path) -> list[dict]:
    """Leave-one-light-out on the Yale person: basis fitted without the input and target photos."""
    from basrelief.core import geometry
    from basrelief.relight.bootstrap import Bootstrap, load_yale_folder, read_yale_folder
    from basrelief.relight.quotient import fit_quotient, relight

    rows = []
    data = next(iter(read_yale_folder(root).values()))
    imgs, ae, _ = data
    target = int(np.flatnonzero((ae == (0, 0)).all(1))[0])
    for a, e in FIG11[1:]:
        i = np.flatnonzero((ae == (a, e)).all(1))
        if not i.size:
            continue
        bs = load_yale_folder(root, exclude=[(a, e), (0, 0)])
        fit = fit_quotient(imgs[i[0]], Bootstrap(bs.basis[:1], bs.lights, bs.mask, bs.reliable), keep_dark=False)
        out = relight(fit, bs, geometry.yale_light(0, 0))
        m = bs.mask & (imgs[target] > 0.03)
        rows.append({"light_A": [a, e], "light_B": [0, 0], "error": rel_rms(out, imgs[target], m)})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    results = {}
    for alignment in TEMPLATES:
        rows = rendered(alignment)
        errs = [r["error"] for r in rows]
        results[alignment] = {"median": statistics.median(errs), "max": max(errs), "n": len(errs), "rows": rows}
        by_light = {}
        for r in rows:
            by_light.setdefault(tuple(r["light_A"]), []).append(r["error"])
        results[alignment]["median_by_light_A"] = {f"{a:+d},{e:+d}": statistics.median(v) for (a, e), v in by_light.items()}
    root = Path(os.environ.get("BASRELIEF_YALE", Path(__file__).resolve().parents[2] / "shared" / "data" / "yale-b" / "yaleB01"))
    if root.is_dir():
        results["yale"] = yale(root)
    print("relit vs true render, relative RMS over the face (lower is better)")
    for alignment in TEMPLATES:
        r = results[alignment]
        print(f"  {alignment:10} median {r['median']:.3f}  max {r['max']:.3f}  ({r['n']} relightings)  by light A: "
              + ", ".join(f"{k} {v:.3f}" for k, v in r["median_by_light_A"].items()))
    if "yale" in results:
        print("  Yale B person (leave-one-out, to (0,0)): " + ", ".join(f"{r['light_A']} {r['error']:.3f}" for r in results["yale"]))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
