"""Batch throughput: photos per minute on a LocalCluster of 1 and of 2 single-threaded workers.

    .venv/bin/python bench/bench_batch.py [--photos 8] [--size 701x841] [--workers 1,2] [--no-mesh] [--no-sheet]
                                          [--runs 1] [--json PATH]

The photos are variants of the bundled astronaut (crops, mirror images, small turns, brightness), written to
a temporary folder; every run starts from an empty output folder and includes the cluster's start, as a user's
batch does. Printed: wall time, photos per minute, the mean time of one photo inside its task, and the
speed-up over one worker. The load average is printed too: on a shared machine it is part of the result.
With ``--runs N`` each worker count is timed N times (a fresh output folder each) and the median is printed.
``--json PATH`` also writes the rows (bench/stagejson.py) for run_all.py's stage table: the batch's wall
time per worker count, photos per minute in the note.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import stagejson  # bench/: the --json rows


def make_photos(folder: Path, n: int) -> None:
    from PIL import Image, ImageEnhance, ImageOps

    src = Image.open(Path(__file__).resolve().parent.parent / "src" / "basrelief" / "assets" / "photos" / "astronaut.png")
    src = src.convert("RGB")
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        img = ImageOps.mirror(src) if i % 2 else src
        img = img.rotate(2.0 * (i // 2 % 3 - 1), resample=Image.BICUBIC)
        img = ImageEnhance.Brightness(img).enhance(0.8 + 0.1 * (i % 4))
        img.crop((8 * (i % 4), 4 * (i % 3), 512 - 4 * (i % 2), 512)).save(folder / f"face{i:03d}.png")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", type=int, default=8)
    ap.add_argument("--size", default="701x841", help="working frame WxH (default: the paper's 701x841)")
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts to compare")
    ap.add_argument("--no-mesh", action="store_true")
    ap.add_argument("--no-sheet", action="store_true")
    ap.add_argument("--runs", type=int, default=1, help="timed batches per worker count (median printed)")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = ap.parse_args(argv)

    from basrelief.batch import batch

    w, h = (int(v) for v in args.size.lower().split("x"))
    options = {"frame_size": f"{w}x{h}", "mesh": not args.no_mesh, "sheet": not args.no_sheet}
    counts = [int(v) for v in args.workers.split(",")]
    print(f"{args.photos} photos at {w}x{h}, mesh {'on' if options['mesh'] else 'off'}, "
          f"sheet {'on' if options['sheet'] else 'off'}; "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        photos = Path(tmp) / "photos"
        make_photos(photos, args.photos)
        for n in counts:
            walls, per_photo = [], []
            for k in range(max(1, args.runs)):
                t0 = time.perf_counter()
                summary = batch(photos, Path(tmp) / f"out-{n}-{k}", options, workers=n, progress=False)
                walls.append(time.perf_counter() - t0)
                made = [r for r in summary.results if r.status == "ok"]
                if len(made) != args.photos:
                    failed = [f"{r.name}: {r.reason}" for r in summary.results if r.status != "ok"]
                    raise SystemExit(f"only {len(made)} of {args.photos} photos made: {failed}")
                per_photo.append(sum(r.seconds for r in made) / len(made))
            wall = statistics.median(walls)
            rows.append((n, wall, 60.0 * args.photos / wall, statistics.median(per_photo), walls))
    base = rows[0][2]
    print(f"{'workers':>7} {'wall s':>8} {'photos/min':>11} {'s/photo in task':>16} {'speed-up':>9}")
    for n, wall, rate, per_photo, _ in rows:
        print(f"{n:>7} {wall:>8.1f} {rate:>11.1f} {per_photo:>16.2f} {rate / base:>8.2f}x")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    stagejson.write(args.json, [
        stagejson.row(f"batch of {args.photos} photos, {n} worker{'s' if n > 1 else ''}", walls, f"{w}x{h}",
                      f"{rate:.1f} photos/min, {rate / base:.2f}x, {per_photo:.2f} s/photo in its task, "
                      f"mesh {'on' if options['mesh'] else 'off'}, sheet {'on' if options['sheet'] else 'off'}",
                      photos_per_min=rate, workers=n)
        for n, wall, rate, per_photo, walls in rows])


if __name__ == "__main__":
    main()
