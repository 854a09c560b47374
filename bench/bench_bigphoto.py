"""A big photo against the same photo at its own size: ``basrelief make``'s wall time and peak memory, and how far
the relief from the reduced decoding is from the relief of the photo decoded whole.

    .venv/bin/python bench/bench_bigphoto.py [--side 6000] [--runs 3] [--no-compare] [--json PATH]

The photos are the bundled astronaut (512x512) saved as a JPEG (quality 92), and the same upscaled (Lanczos) to
``--side`` pixels square (6000: 36 MP) and to 6324 (40 MP, the largest basrelief takes), JPEG quality 92 and, at
40 MP, PNG too (no DCT scaling: decoded whole). All in a temporary folder. Each make is a fresh process, timed
round after round interleaved (512, big, 40 MP, ...), its peak RSS read from the kernel (``wait4``). The
medians are printed with the big photo's ratio to the small one's.

Unless ``--no-compare``: the relief of the big JPEG made as ``make`` makes it (``photo.read_for_frame``) and made
from its whole decode (``imageio.read_image``), in this process: the heights' RMS and largest difference in
pixel units over the pixels both masks hold, the share of pixels whose mask differs, and the relief's depth;
for scale, the same between the reliefs of the JPEG and of a PNG of the same pixels, both decoded whole.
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

FORTY_MP_SIDE = 6324  # 6324^2 = 39.99 MP, under config.MAX_PIXELS


def make_photos(folder: Path, side: int) -> dict[str, Path]:
    from importlib import resources

    from PIL import Image

    src = Image.open(resources.files("basrelief") / "assets" / "photos" / "astronaut.png").convert("RGB")
    folder.mkdir(parents=True, exist_ok=True)
    out = {"512": folder / "astronaut-512.jpg", f"{side}": folder / f"astronaut-{side}.jpg",
           "40MP-jpeg": folder / "astronaut-40mp.jpg", "40MP-png": folder / "astronaut-40mp.png"}
    src.save(out["512"], quality=92)
    big = src.resize((side, side), Image.LANCZOS)
    big.save(out[f"{side}"], quality=92)
    big.save(folder / f"astronaut-{side}.png", compress_level=1)  # for compare(), not timed
    del big
    forty = src.resize((FORTY_MP_SIDE, FORTY_MP_SIDE), Image.LANCZOS)
    forty.save(out["40MP-jpeg"], quality=92)
    forty.save(out["40MP-png"], compress_level=1)
    return out


def time_make(photo: Path, out: Path) -> tuple[float, float]:
    """(wall seconds, peak RSS in MB) of one fresh ``basrelief make PHOTO -o OUT``."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "basrelief.cli", "make", str(photo), "-o", str(out), "-q"])
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"make {photo} exited {proc.returncode}")
    return wall, usage.ru_maxrss / 1024.0  # kilobytes on Linux


def _apart(a, b) -> dict:
    """How far two reliefs' heights are, in pixel units, over the pixels both masks hold."""
    import numpy as np

    both = a.mask & b.mask
    d = (a.heights - b.heights)[both]
    return {"rms_px": float(np.sqrt(np.mean(d ** 2))), "max_px": float(np.abs(d).max()),
            "mask_differs": float(np.mean(a.mask != b.mask))}


def compare(jpeg: Path, png: Path) -> dict:
    """The relief as make reads the JPEG against the relief of its whole decode; and, for scale, the reliefs of the
    JPEG and of the PNG of the same pixels, both decoded whole (what the JPEG's own compression moves)."""
    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.relief.photo import read_for_frame
    from basrelief.relief.pipeline import make_relief

    cfg = PipelineConfig()
    reduced, r = read_for_frame(jpeg, cfg)
    fast = make_relief(reduced, cfg)
    del reduced
    whole = make_relief(read_image(jpeg, colour=True), cfg)
    lossless = make_relief(read_image(png, colour=True), cfg)
    return {"reduction": r, "depth_px": float(whole.depth), "reduced": _apart(fast, whole),
            "jpeg": _apart(whole, lossless)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--side", type=int, default=6000, help="the big photo's side (default 6000: 36 MP)")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--no-compare", action="store_true", help="leave out the reduced-against-whole relief")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)

    print(f"astronaut 512x512 against {args.side}x{args.side} ({args.side ** 2 / 1e6:.0f} MP) and "
          f"{FORTY_MP_SIDE}x{FORTY_MP_SIDE} (40 MP); default make (701x841, mesh, sheet); {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f} at the start", flush=True)
    with tempfile.TemporaryDirectory(prefix="bench-big-") as tmp:
        photos = make_photos(Path(tmp) / "photos", args.side)
        walls: dict[str, list[float]] = {k: [] for k in photos}
        peaks: dict[str, list[float]] = {k: [] for k in photos}
        for r in range(max(1, args.runs)):
            for k, p in photos.items():
                wall, peak = time_make(p, Path(tmp) / f"out-{k}-{r}")
                walls[k].append(wall)
                peaks[k].append(peak)
                print(f"  round {r + 1}: {k} {wall:.2f} s, peak RSS {peak:.0f} MB", flush=True)
        big = photos[f"{args.side}"]
        diff = None if args.no_compare else compare(big, big.with_suffix(".png"))
    small = statistics.median(walls["512"])
    if diff is not None:
        red, jpg = diff["reduced"], diff["jpeg"]
        apart = (f"relief from the {args.side} px JPEG decoded at 1/{diff['reduction']} against its whole decode: "
                 f"RMS {red['rms_px']:.3f} px, max {red['max_px']:.3f} px, masks differ on "
                 f"{100 * red['mask_differs']:.2f} % (relief {diff['depth_px']:.1f} px deep; the same pixels as PNG "
                 f"against the JPEG, both whole: RMS {jpg['rms_px']:.3f} px, max {jpg['max_px']:.3f} px)")
    rows = []
    print(f"{'photo':>12} {'wall s':>7} {'vs 512':>7} {'peak RSS MB':>12}")
    for k in photos:
        wall, peak = statistics.median(walls[k]), max(peaks[k])
        print(f"{k:>12} {wall:>7.2f} {wall / small:>6.2f}x {peak:>12.0f}")
        note = f"cold make, {wall / small:.2f}x the 512 px photo, peak RSS {peak:.0f} MB"
        compared = diff is not None and k == f"{args.side}"
        if compared:
            note += f"; {apart}"
        rows.append(stagejson.row(f"make, astronaut {k}", walls[k], "701x841", note, peak_rss_mb=peak,
                                  vs_512=wall / small, **({"compare": diff} if compared else {})))
    if diff is not None:
        print(apart)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    stagejson.write(args.json, rows)


if __name__ == "__main__":
    main()
