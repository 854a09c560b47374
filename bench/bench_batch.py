"""Batch throughput: photos per minute of ``basrelief batch`` on a LocalCluster of 1 and of 2 workers, beside a
shell loop of ``basrelief make`` (one fresh process per photo).

    .venv/bin/python bench/bench_batch.py [--photos 4] [--size 701x841] [--workers 1,2] [--no-mesh] [--no-sheet]
                                          [--runs 3] [--no-loop] [--json PATH]

The photos are variants of the bundled astronaut (crops, mirror images, small turns, brightness), written to
a temporary folder. Every timed run starts from an empty output folder and includes what a user waits for: for
the loop, each process's start-up; for a batch, the cluster's start and close. The runs are interleaved (loop,
then each worker count, round after round) so that a shared machine's changing load falls on all of them alike;
the medians are printed, with each one's ratio to the loop's and the median seconds of one photo inside its task.
``--json PATH`` also writes the rows (bench/stagejson.py) for run_all.py's stage table.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import stagejson  # bench/: the --json rows


def make_photos(folder: Path, n: int) -> list[Path]:
    from importlib import resources

    from PIL import Image, ImageEnhance, ImageOps

    src = Image.open(resources.files("basrelief") / "assets" / "photos" / "astronaut.png").convert("RGB")
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for i in range(n):
        img = ImageOps.mirror(src) if i % 2 else src
        img = img.rotate(2.0 * (i // 2 % 3 - 1), resample=Image.BICUBIC)
        img = ImageEnhance.Brightness(img).enhance(0.8 + 0.1 * (i % 4))
        out.append(folder / f"face{i:03d}.png")
        img.crop((8 * (i % 4), 4 * (i % 3), 512 - 4 * (i % 2), 512)).save(out[-1])
    return out


def flags(w: int, h: int, mesh: bool, sheet: bool) -> list[str]:
    return ["--frame-size", f"{w}x{h}"] + ([] if mesh else ["--no-mesh"]) + ([] if sheet else ["--no-sheet"])


def time_loop(photos: list[Path], out: Path, extra: list[str]) -> float:
    """Wall seconds of ``for p in photos; do basrelief make $p -o out/...; done``, one process per photo."""
    t0 = time.perf_counter()
    for p in photos:  # the basrelief this interpreter imports (its PYTHONPATH is passed on)
        subprocess.run([sys.executable, "-m", "basrelief.cli", "make", str(p), "-o", str(out / p.stem), "-q", *extra],
                       check=True)
    return time.perf_counter() - t0


def time_batch(photos: Path, out: Path, options: dict, workers: int) -> tuple[float, float]:
    """(wall seconds of one batch, cluster start and close included; the median seconds of a photo in its task)."""
    from basrelief.batch import batch

    t0 = time.perf_counter()
    summary = batch(photos, out, options, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    made = [r for r in summary.results if r.status == "ok"]
    if len(made) != len(summary.results):
        failed = [f"{r.name}: {r.reason}" for r in summary.results if r.status != "ok"]
        raise SystemExit(f"only {len(made)} of {len(summary.results)} photos made: {failed}")
    return wall, statistics.median(r.seconds for r in made)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", type=int, default=4)
    ap.add_argument("--size", default="701x841", help="working frame WxH (default: the paper's 701x841)")
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts to compare")
    ap.add_argument("--no-mesh", action="store_true")
    ap.add_argument("--no-sheet", action="store_true")
    ap.add_argument("--no-loop", action="store_true", help="leave out the loop of make")
    ap.add_argument("--runs", type=int, default=3, help="interleaved rounds (medians printed)")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = ap.parse_args(argv)

    w, h = (int(v) for v in args.size.lower().split("x"))
    mesh, sheet = not args.no_mesh, not args.no_sheet
    options = {"frame_size": f"{w}x{h}", "mesh": mesh, "sheet": sheet}
    counts = [int(v) for v in args.workers.split(",")]
    what = f"mesh {'on' if mesh else 'off'}, sheet {'on' if sheet else 'off'}"
    print(f"{args.photos} photos (about 512x512) at {w}x{h}, {what}; {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f} at the start", flush=True)
    kinds = ([] if args.no_loop else ["loop"]) + counts
    walls: dict = {k: [] for k in kinds}
    in_task: dict = {k: [] for k in counts}
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        photos = make_photos(Path(tmp) / "photos", args.photos)
        for r in range(max(1, args.runs)):
            for k in kinds:
                out = Path(tmp) / f"out-{k}-{r}"
                if k == "loop":
                    walls[k].append(time_loop(photos, out, flags(w, h, mesh, sheet)))
                else:
                    wall, per = time_batch(Path(tmp) / "photos", out, options, k)
                    walls[k].append(wall)
                    in_task[k].append(per)
                print(f"  round {r + 1}: {k if k == 'loop' else f'{k} worker(s)'} {walls[k][-1]:.1f} s", flush=True)
    loop = statistics.median(walls["loop"]) if "loop" in walls else None
    print(f"{'run':>18} {'wall s':>7} {'photos/min':>11} {'vs loop':>8} {'s/photo in task':>16}")
    rows = []
    for k in kinds:
        wall = statistics.median(walls[k])
        rate = 60.0 * args.photos / wall
        ratio = f"{wall / loop:.2f}x" if loop else "-"
        per = f"{statistics.median(in_task[k]):.2f}" if k != "loop" else "-"
        name = "loop of make" if k == "loop" else f"batch, {k} worker{'s' if k > 1 else ''}"
        print(f"{name:>18} {wall:>7.1f} {rate:>11.1f} {ratio:>8} {per:>16}")
        note = f"{rate:.1f} photos/min"
        if loop and k != "loop":
            note += f", {wall / loop:.2f}x the loop of make's wall"
        note += (f", {statistics.median(in_task[k]):.2f} s/photo in its task" if k != "loop" else
                 ", one fresh process per photo") + f", {what}"
        rows.append(stagejson.row(f"{args.photos} photos: {name}", walls[k], f"{w}x{h}", note, photos_per_min=rate,
                                  workers=0 if k == "loop" else k))
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    stagejson.write(args.json, rows)


if __name__ == "__main__":
    main()
