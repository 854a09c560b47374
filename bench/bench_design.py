"""What a coin's design costs over the relief itself: ``python bench/bench_design.py [--runs N] [--json PATH]``.

The relief is the bundled astronaut's, made once at the working size (701x841, the default ``fused``
method). Each case is the median (min..max) of N runs after a warm-up, of the files ``make`` writes from
that relief (outputs._write: the solid, its proof render.png, relief_mm.png, relief.stl, sheet.png,
report.json):

  * a plain 38.6 mm coin (no legend, no border, a flat field);
  * the issue's coin: ``--legend "GRACE HOPPER" --legend-bottom "1906 1992" --border beads``;
  * the same with incuse letters, denticles and a basin field;
  * its die;
  * the design alone: ``design.design_heights`` on that coin's top-surface points.

The design's cost is the designed coin's time minus the plain coin's (target <= 1 s).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

import numpy as np

from basrelief import make_relief, read_image
from basrelief.design import design_heights, layout_for
from basrelief.export import relief_solid
from basrelief.options import run_config
from basrelief.outputs import _write

import stagejson  # bench/: the --json rows

PHOTO = Path(__file__).resolve().parent.parent / "src" / "basrelief" / "assets" / "photos" / "astronaut.png"
COIN = {"shape": "coin", "size_mm": 38.6}
CASES = {
    "plain coin": {},
    "coin + legends + beads": {"legend": "GRACE HOPPER", "legend_bottom": "1906 1992", "border": "beads"},
    "coin + incuse legends + denticles + basin": {"legend": "GRACE HOPPER", "legend_bottom": "1906 1992",
                                                  "border": "denticles", "legend_style": "incuse", "field": "basin"},
    "die of the coin + legends + beads": {"legend": "GRACE HOPPER", "legend_bottom": "1906 1992", "border": "beads",
                                          "die": True},
}




def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    relief = make_relief(read_image(PHOTO, colour=True), run_config({}).pipeline)
    size = f"{relief.heights.shape[1]}x{relief.heights.shape[0]}"
    print(f"astronaut relief {size}; the files make writes for each coin; {args.runs} runs after a warm-up")
    rows, medians = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, extra in CASES.items():
            run = run_config({**COIN, **extra})
            times = stagejson.timed(lambda: _write(relief, Path(tmp) / "out", run, None), args.runs)
            medians[name] = statistics.median(times)
            rows.append(stagejson.row(name, times, size))
            print(f"{name:<46} {medians[name]:7.3f} s  ({min(times):.3f}..{max(times):.3f})")
    cfg = run_config({**COIN, **CASES["coin + legends + beads"]}).export
    solid = relief_solid(relief.heights, None, cfg)
    layout = layout_for(cfg)
    gx, gy = np.meshgrid(solid.lattice.xs, solid.lattice.ys)
    inside = np.hypot(gx, gy) < layout.rim_inner
    points = np.column_stack([gx[inside], gy[inside]])
    times = stagejson.timed(lambda: design_heights(points, cfg.design, layout, layout.portrait, cfg.across_mm,
                                                   solid.depth_mm, solid.lattice.spacing), args.runs)
    rows.append(stagejson.row("design_heights alone", times, f"{len(points)} points"))
    print(f"{'design_heights alone (' + str(len(points)) + ' points)':<46} {statistics.median(times):7.3f} s")
    cost = medians["coin + legends + beads"] - medians["plain coin"]
    print(f"the design's cost over the plain coin: {cost:.3f} s (target <= 1 s)")
    rows.append(stagejson.row("design cost (legends + beads - plain)", [cost], size))
    stagejson.write(args.json, rows)


if __name__ == "__main__":
    main()
