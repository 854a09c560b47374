"""Where a relief's CPU goes: each part of the pipeline profiled (cProfile), on one thread so that nothing overlaps,
for the bundled astronaut, scikit-image's camera man and a held-out rendered head (bench_light's identity 7001 under
its frontal light), at the 701x841 frame.

    .venv/bin/python bench/profile_stages.py [--method fused] [--runs 3] [--json out.json]

Prints a markdown table: each part's CPU seconds per relief (its cumulative time under cProfile, which costs a few
percent of its own), its share of the relief's, and the wall time of the same photo made the way the doors make it
(its parts side by side on the machine's cores) for comparison. The indented rows are parts of the row above them;
the shares of the top-level rows sum to about 100 %. A part that a tree does not have (an older commit's) shows
as "-".
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import statistics
import subprocess
import sys
import time
from pathlib import Path

# (label, module, function, depth): the parts of a relief, in pipeline order; depth 1 is inside the row above it.
PARTS = (
    ("face: detection and landmarks", "basrelief/face/landmarks.py", "find_landmarks", 0),
    ("subject: the person's silhouette", "basrelief/face/segment.py", "subject_mask", 0),
    ("align: the photo into the frame", "basrelief/face/align.py", "align_face", 0),
    ("parts: hair, skin, clothes...", "basrelief/relief/locate.py", "portrait_parts", 0),
    ("NPR abstraction", "basrelief/npr/abstract.py", "abstract_face_stages", 0),
    ("the fitted head", "basrelief/relief/frontend.py", "fitted_head", 0),
    ("fit: the ICT head to the landmarks", "basrelief/prior/fit.py", "fit_face", 1),
    ("raster: the fitted head rendered", "basrelief/relight/template.py", "fitted_template_maps", 1),
    ("frame: template, masks, subject depth", "basrelief/relief/frontend.py", "face_frame", 0),
    ("bootstrap: the relighting objects", "basrelief/relight/bootstrap.py", "bootstrap_from_maps", 1),
    ("masses: hair, headwear, beard", "basrelief/prior/masses.py", "part_masses", 1),
    ("dome: the silhouette inflated", "basrelief/prior/portrait.py", "subject_dome", 1),
    ("subject depth: the head on the dome", "basrelief/prior/portrait.py", "portrait_depth", 1),
    ("bootstrap carried over the subject", "basrelief/relight/bootstrap.py", "extend_bootstrap", 1),
    ("prior: the compressed, refined head", "basrelief/prior/relief.py", "relief_prior", 0),
    ("shading refinement", "basrelief/prior/shading.py", "shading_refined_depth", 1),
    ("compression (AHE)", "basrelief/compress/__init__.py", "compress", 1),
    ("relight: quotient image", "basrelief/relight/quotient.py", "relight_many", 0),
    ("mapping: the networks", "basrelief/mapping/__init__.py", "map_images", 0),
    ("shape: SFS or PS", "basrelief/shape/__init__.py", "recover", 0),
    ("strands: hair and beard carved", "basrelief/prior/strands.py", "carved_strands", 0),
    ("fuse: prior and detail", "basrelief/prior/relief.py", "fuse", 0),
    ("finish: bounded edge, ratio", "basrelief/relief/pipeline.py", "_finished", 0),
)


def load_photo(name: str):
    """One of the profiled photos, float RGB or grey in [0, 1]."""
    import numpy as np
    import skimage.data

    from basrelief.commands.make import EXAMPLE_PHOTO
    from basrelief.core.imageio import read_image

    if name == "astronaut":
        return read_image(EXAMPLE_PHOTO, colour=True)
    if name == "camera man":
        return np.asarray(skimage.data.camera(), np.float32) / 255.0
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_light import photo

    return photo(7001, (0.0, 0.0)).photo  # azimuth, elevation: the frontal light


def _cumulative(stats: pstats.Stats, path: str, name: str) -> float:
    return sum(v[3] for (file, _, func), v in stats.stats.items() if func == name and file.endswith(path))


def profile(image, method: str, runs: int) -> dict:
    """CPU seconds per relief of each part, on one thread (cProfile), and the wall time made on all cores."""
    from basrelief.config import PipelineConfig
    from basrelief.core import concurrency
    from basrelief.relief.pipeline import make_relief

    cfg = PipelineConfig(method=method)
    make_relief(image, cfg)  # warm-up: models, caches
    with concurrency.parts_own_the_cores():
        walls = []
        for _ in range(runs):
            t0 = time.perf_counter()
            make_relief(image, cfg)
            walls.append(time.perf_counter() - t0)
    concurrency.share_cores(1)  # the parts in turn, so that the profile sees each one's own time
    try:
        prof = cProfile.Profile()
        c0 = time.process_time()
        prof.enable()
        for _ in range(runs):
            make_relief(image, cfg)
        prof.disable()
        cpu = (time.process_time() - c0) / runs
    finally:
        concurrency._SHARE = None
        import cv2

        cv2.setNumThreads(concurrency.machine_cores())
    stats = pstats.Stats(prof)
    parts = {label: _cumulative(stats, path, name) / runs for label, path, name, _ in PARTS}
    return {"cpu": cpu, "wall": statistics.median(walls), "parts": parts}


def markdown(results: dict, method: str) -> str:
    names = list(results)
    head = f"| part ({method}) | " + " | ".join(f"{n}: CPU s (share)" for n in names) + " |"
    lines = [head, "|---|" + "---|" * len(names)]
    for label, _, _, depth in PARTS:
        cells = []
        for n in names:
            r = results[n]
            v = r["parts"][label]
            cells.append(f"{v:.3f} ({100 * v / r['cpu']:.0f} %)" if v > 0 else "-")
        lines.append(f"| {'&nbsp;&nbsp;' * 2 * depth}{label} | " + " | ".join(cells) + " |")
    lines.append("| **the relief, one thread (CPU)** | " + " | ".join(f"{results[n]['cpu']:.3f}" for n in names) + " |")
    lines.append("| **the relief, all cores (wall)** | " + " | ".join(f"{results[n]['wall']:.3f}" for n in names) + " |")
    return "\n".join(lines)


def _one(method: str, name: str, runs: int) -> dict:
    return profile(load_photo(name), method, runs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="fused")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)  # a photo's profile in a process of its own
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(_one(a.method, a.one, a.runs)))
        return 0
    results = {}
    for name in ("astronaut", "camera man", "held-out head 7001"):
        # A fresh process per photo: one photo's caches and peak memory are not the next one's.
        out = subprocess.run([sys.executable, __file__, "--method", a.method, "--runs", str(a.runs), "--one", name],
                             capture_output=True, text=True, check=True)
        results[name] = json.loads(out.stdout.strip().splitlines()[-1])
    print(markdown(results, a.method))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"method": a.method, "runs": a.runs, "results": results}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
