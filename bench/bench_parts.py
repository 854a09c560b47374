"""The portrait's parts (basrelief.face.parts) against ground truth: dressed busts (an ICT head in a peaked cap and
a uniform, tests/support/props.py) rendered as portrait photos with the true part of every pixel, their parts found
as the pipeline finds them (its face, subject and align stages), scored per part in the working frame.

    .venv/bin/python bench/bench_parts.py [--seeds 7001,7002,7003] [--size 701x841] [--json OUT.json]

The truth's parts as the portrait's: face and scalp (the bare head, the ears) are face, the cap and its peak
headwear, collar and shoulders clothes, off the bust background. Per part: IoU, precision and recall; and the
pixels of the parts the busts do not have (hair, glasses, beard).
The identities 6104-6109 tuned the thresholds; 7001-7003 are held out.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

SHOWN = ("face", "headwear", "neck", "clothes", "background")


def run(seeds, size, yaws=(0.0, 15.0)) -> list[dict]:
    from basrelief.face.parts import PART_NAMES
    from support.groundtruth import bust_parts_in_frame, located_parts, part_scores, render_bust_photo
    from support.props import dressed_bust

    rows = []
    for seed in seeds:
        bust = dressed_bust(np.random.default_rng(seed).standard_normal(100))
        for yaw in yaws:
            truth, parts = render_bust_photo(bust, yaw=yaw, shape=(720, 720))
            found, affine = located_parts(truth.photo, tuple(size))
            scores = part_scores(found.labels, bust_parts_in_frame(parts, affine, size), PART_NAMES)
            row = {"seed": seed, "yaw": yaw}
            for name in SHOWN:
                for measure in ("iou", "precision", "recall"):
                    row[f"{name}_{measure}"] = scores.get(name, {}).get(measure, float("nan"))
            row["false_parts"] = {n: v["pixels"] for n, v in found.areas().items()
                                  if n in ("hair", "glasses", "beard")}
            rows.append(row)
            print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}),
                  file=sys.stderr, flush=True)
    return rows


def summary(rows: list[dict]) -> dict:
    keys = [k for k in rows[0] if k not in ("seed", "yaw", "false_parts")]
    return ({f"{k}_median": float(np.nanmedian([r[k] for r in rows])) for k in keys}
            | {f"{k}_min": float(np.nanmin([r[k] for r in rows])) for k in keys} | {"n": len(rows)})


def markdown(summ: dict) -> str:
    lines = ["| part | IoU (median, min) | precision | recall |", "|---|---|---|---|"]
    for name in SHOWN:
        cell = lambda m: f"{summ[f'{name}_{m}_median']:.3f}, {summ[f'{name}_{m}_min']:.3f}"  # noqa: E731
        lines.append(f"| {name} | {cell('iou')} | {cell('precision')} | {cell('recall')} |")
    lines.append("")
    lines.append(f"{summ['n']} photos.")
    return "\n".join(lines)


def main(argv=None) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_portrait import seeded_main

    return seeded_main(argv, __doc__, "7001,7002,7003", run, summary, markdown)


if __name__ == "__main__":
    sys.exit(main())
