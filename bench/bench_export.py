"""Time the export of a 1024 x 1024 relief: ``python bench/bench_export.py [--runs N] [--size N] [--json PATH]``.

Cases, each the median (and min..max) of N runs after a warm-up:
  * the full-resolution solid (rectangle, 60 mm) built and written as binary STL (target < 2 s),
    plus its watertightness check on its own;
  * a 38.6 mm coin decimated to 200k triangles, with the measured deviation of its top from the
    height field's grid (target < 0.01 mm), 3 runs (it is the slow one);
  * a 38.6 mm coin decimated to the fewest triangles within 0.01 mm (bisection), 3 runs;
  * the default since issue 18: the coin's top simplified within 0.01 mm by the RTIN
    (basrelief.export.mesh.simplified) and its deviation measured, and the 60 mm rectangle made the
    way ``make`` makes it (build, simplify, measure, binary STL).
The relief is the bundled Lee Perry-Smith head rasterised at N x N and compressed by Sun et al.'s
AHE (basrelief.compress), so the timings see a real face's detail, not a smooth bump.
``--json PATH`` also writes the rows (bench/stagejson.py) for run_all.py's stage table.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from basrelief.compress import compress
from basrelief.config import ExportConfig
from basrelief.export.decimate import decimate, reference_top
from basrelief.export.formats import write_stl
from basrelief.export.formats import export_relief
from basrelief.export.mesh import relief_solid, simplified, solid_checks
from basrelief.export.decimate import deviation
from basrelief.heads.models import lee_perry_smith
from basrelief.heads.raster import rasterize

import stagejson  # bench/: the --json rows

ROWS: list[dict] = []  # what _row printed, for --json


def head_relief(size: int) -> tuple[np.ndarray, np.ndarray]:
    maps = rasterize(lee_perry_smith(), shape=(size, size))
    return compress(maps.depth, maps.mask), maps.mask


def timed(fn, repeat: int) -> tuple[list[float], object]:
    result = fn()  # warm-up: imports, allocator
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        out.append(time.perf_counter() - t)
    return out, result


def _row(name: str, times: list[float], note: str = "") -> None:
    print(f"{name:<58} {statistics.median(times):8.3f} s   ({min(times):.3f}..{max(times):.3f}, n={len(times)})  {note}")
    ROWS.append(stagejson.row(name.strip(), times, "", note))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", "--repeat", dest="repeat", type=int, default=5,
                    help="timed runs per case (decimation: at most 3)")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    ROWS.clear()
    h, mask = head_relief(args.size)
    print(f"height field {args.size}x{args.size}, Lee Perry-Smith head through AHE; {args.repeat} runs "
          f"({min(3, args.repeat)} for decimation)")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "relief.stl"
        rect = ExportConfig()

        def stl():
            s = relief_solid(h, mask, rect)
            write_stl(out, s.mesh.vertices, s.mesh.faces)
            return s

        times, solid = timed(stl, args.repeat)
        _row("rectangle 60 mm: build + binary STL", times,
             f"{len(solid.mesh.faces):,} triangles, {out.stat().st_size / 1e6:.0f} MB, target < 2 s")
        times, _ = timed(lambda: relief_solid(h, mask, rect), args.repeat)
        _row("  of which build", times)
        times, checks = timed(lambda: solid_checks(solid.mesh.vertices, solid.mesh.faces), args.repeat)
        _row("  watertight + winding check (solid_checks)", times,
             f"watertight={checks['watertight']}, volume {checks['volume_mm3']:.0f} mm^3")

    coin = relief_solid(h, mask, ExportConfig(shape="coin", size_mm=38.6))
    times, ref = timed(lambda: reference_top(coin), args.repeat)
    _row("coin 38.6 mm: reference top on its grid (reference_top)", times,
         f"{len(coin.mesh.faces):,} triangles, grid {coin.lattice.cols}x{coin.lattice.rows}")
    times, (mesh, stats) = timed(lambda: decimate(coin, triangles=200_000, reference=ref), min(3, args.repeat))
    dev = stats["deviation"]
    _row("coin: decimate to 200k + measure deviation", times,
         f"{stats['triangles']:,} triangles, max {dev['max_mm']:.4f} mm, RMS {dev['rms_mm']:.5f} mm "
         f"(target < 0.01), watertight={solid_checks(mesh.vertices, mesh.faces)['watertight']}")
    times, (mesh, stats) = timed(lambda: decimate(coin, max_error_mm=0.01, reference=ref), min(3, args.repeat))
    dev = stats["deviation"]
    _row("coin: fewest triangles within 0.01 mm (bisection)", times,
         f"{stats['triangles']:,} triangles after {len(stats['trials'])} trials, max {dev['max_mm']:.4f} mm, "
         f"RMS {dev['rms_mm']:.5f} mm")

    def rtin():
        v, f = simplified(coin, 0.01)
        return v, f, deviation(ref, v, f, coin.lattice, coin.base_mm / 2)

    times, (v, f, dev) = timed(rtin, args.repeat)
    _row("coin: RTIN within 0.01 mm + measure deviation (default)", times,
         f"{len(f):,} triangles, max {dev['max_mm']:.4f} mm, RMS {dev['rms_mm']:.5f} mm, "
         f"watertight={solid_checks(v, f)['watertight']}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "relief.stl"
        times, stats = timed(lambda: export_relief(h, mask, out, ExportConfig()), args.repeat)
        _row("rectangle 60 mm as make writes it (RTIN 0.01 mm, STL)", times,
             f"{stats['triangles']:,} triangles, {out.stat().st_size / 1e6:.1f} MB, "
             f"max {stats['deviation']['max_mm']:.4f} mm, watertight={stats['watertight']}")
    stagejson.write(args.json, [{**r, "size": f"{args.size}x{args.size}"} for r in ROWS])


if __name__ == "__main__":
    main()
