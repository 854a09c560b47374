"""``basrelief reverse -o OUT/ --text "ONE DOLLAR" --text 2026 [--image LOGO.png]``: a coin's inscription side.

The same outline, rim, border, legends and die as ``make`` and ``mesh`` take (the mesh options of
:data:`basrelief.options.OPTIONS`; the outline defaults to a coin here), with lines of text set in the
field and, above them, an emblem from a picture (its dark parts raised). It writes ``relief.stl``,
``relief_mm.png`` with ``relief_mm.json``, ``render.png`` (the proof) and ``report.json``.
"""

from __future__ import annotations

import time

import numpy as np

from ..config import WIDTH_TO_DEPTH
from ..core.errors import ConfigError
from .common import add_options, check_output, options_from_args, progress
from . import COMMANDS

NAME = "reverse"
HELP = COMMANDS[NAME].help
SIDE = 701  # the emblem's square, in pixels: the obverse's working width, so both sides share a grid


def add_arguments(p) -> None:
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder")
    p.add_argument("--text", action="append", default=[], metavar="LINE",
                   help="a line of the inscription, set straight in the field (repeat for more lines, top first)")
    p.add_argument("--image", metavar="LOGO.png", help="an emblem above the text: the picture's dark parts raised")
    add_options(p, ("mesh",))
    p.set_defaults(shape="coin")


def emblem_scale(cfg) -> float:
    """mm per pixel of the emblem's square as the solid will place it (the field fills the portrait's disc
    on a coin, the plaque's width otherwise)."""
    from ..design import layout_for

    if cfg.shape == "coin":
        return layout_for(cfg).portrait / ((SIDE - 1) / 2 + 1)
    return cfg.across_mm / (SIDE - 1)


def run(args) -> int:
    import dataclasses

    from ..design.reverse import ABOVE_EMBLEM, emblem_field
    from ..export import relief_solid
    from ..core.files import atomic_dir, write_json
    from ..core.imageio import read_image, write_png
    from ..options import export_config
    from ..outputs import OUTPUT_NAMES, report, write_solid_files

    t0 = time.perf_counter()
    cfg = export_config(options_from_args(args, ("mesh",)))
    check_output(args.output)  # before the picture is read or the coin set
    lines = tuple(t for t in args.text if t.strip())
    if not (lines or args.image or cfg.design.legends):
        raise ConfigError("a reverse needs something to show: --text, --image or a --legend")
    inscription_at = ABOVE_EMBLEM if args.image and lines else 0.0  # below the emblem, or centred
    depth = cfg.relief_depth_mm()
    if args.image:
        picture = read_image(args.image)
        heights = emblem_field(picture, SIDE, emblem_scale(cfg), depth, with_text=bool(lines))
        if not heights.any():
            raise ConfigError(f"{args.image}: the picture has no dark part to raise as an emblem")
    else:
        heights = np.zeros((SIDE, SIDE), np.float32)
    progress(args, f"setting the reverse of a {cfg.across_mm:g} mm {cfg.shape}"
                   + (f": {' / '.join(lines)}" if lines else ""))
    times: dict[str, float] = {"read": time.perf_counter() - t0}
    t = time.perf_counter()
    # the square fills the disc, as emblem_scale says
    solid = relief_solid(heights, np.ones(heights.shape, bool), cfg, inscription=lines, inscription_at=inscription_at)
    times["solid"] = time.perf_counter() - t
    with atomic_dir(args.output, replaces=OUTPUT_NAMES) as out:
        files: dict[str, float] = {"solid": times["solid"]}
        _, picture, extra = write_solid_files(out, solid, cfg, files)
        write_png(out / "render.png", picture)
        times["outputs"] = sum(v for k, v in files.items() if k != "solid")
        write_json(out / "report.json", report(
            command=NAME, source=args.image, heights=heights, mask=None, method="reverse", lights=[],
            width_to_depth=WIDTH_TO_DEPTH, timings=times, warnings=[],
            config={"export": dataclasses.asdict(cfg)}, scale=None,
            extra={**extra, "inscription": list(lines), "outputs_s": {k: round(v, 4) for k, v in files.items()}}))
    mesh = extra["mesh"]
    progress(args, f"wrote {args.output}/ (relief.stl {mesh['triangles']:,} triangles, "
                   f"{'watertight' if mesh['watertight'] else 'NOT watertight'}; {time.perf_counter() - t0:.2f} s)")
    return 0
