"""``basrelief from-depth DEPTH -o OUT/``: a depth map (float TIFF or 16-bit PNG) to a bas-relief.

The depth is read in its own units and taken as pixel units (larger = nearer the viewer) unless
``--depth-scale`` says how many pixels one unit is, or ``--invert`` says it stores distance. The
foreground is ``--mask`` (a picture, white = foreground) or, by default, every pixel above the depth
map's minimum: a rendered depth map stores its background as one lowest value, and such a file
cannot hold NaN (the reader refuses it).

It writes what ``make`` writes of a relief: height.tiff, height.png, render.png, relief.stl (the mesh options of
``make``, or ``--no-mesh``) and report.json. An 8-bit file (256 levels: the relief shows them as terraces) and a
colour picture (a photo, not a depth map: its channels are mixed as luma) are taken with a warning.
"""

from __future__ import annotations

import inspect
import time

import numpy as np

from ..compress import compress
from ..config import WIDTH_TO_DEPTH, PipelineConfig, to_dict
from ..core.errors import InputError
from ..core.files import atomic_dir, write_json
from ..core.geometry import LUMA, RENDER_LIGHT
from ..core.imageio import height_format, read_height
from ..outputs import report, write_height_files
from .common import add_mesh_outputs, check_output, mesh_config, positive_float, progress, read_mask, vector, write_mesh
from . import COMMANDS

NAME = "from-depth"
HELP = COMMANDS[NAME].help
# The compression's parameters with their defaults (compress's keywords).
COMPRESSION = {name: p.default for name, p in inspect.signature(compress).parameters.items()
               if p.kind is p.KEYWORD_ONLY and name != "width_to_depth"}


def add_arguments(p) -> None:
    d = COMPRESSION
    p.add_argument("depth", metavar="DEPTH", help="depth map: float TIFF, or 16-bit PNG (with its .json scale if any)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder")
    p.add_argument("--method", choices=("ahe", "gradient"), default=d["method"],
                   help=f"compression (default {d['method']})")
    p.add_argument("--ratio", type=positive_float, default=WIDTH_TO_DEPTH, metavar="R",
                   help="image width : relief depth, for the height field and the mesh (default 50, the paper's)")
    p.add_argument("--mask", metavar="MASK.png", help="foreground picture, white = foreground (default: depth above its minimum)")
    p.add_argument("--depth-scale", type=positive_float, default=1.0, metavar="FACTOR",
                   help="pixels per depth unit, so jumps can be told from slopes (default 1: the file is in pixels)")
    p.add_argument("--invert", action="store_true", help="the file stores distance (larger = farther)")
    p.add_argument("--clip", type=float, default=d["clip"], metavar="LIMIT",
                   help=f"AHE clip limit, >= 1 (default {d['clip']})")
    p.add_argument("--mix", type=float, default=d["mix"], metavar="WEIGHT",
                   help=f"AHE weight of the equalised heights, 0..1 (default {d['mix']})")
    p.add_argument("--light", type=vector, default=RENDER_LIGHT, metavar="X,Y,Z",
                   help=f"light for render.png (default {','.join(f'{v:g}' for v in RENDER_LIGHT)})")
    p.add_argument("--material", choices=("plain", "gold", "silver", "bronze"), default="plain",
                   help="material of render.png (default plain grey)")
    add_mesh_outputs(p)


def format_warnings(levels: int | None, channels: int, colour: bool) -> list[str]:
    """What a user is told about a depth file that is no proper depth map (:func:`~basrelief.core.imageio.height_format`):
    too few levels for a smooth relief, or a colour photo."""
    out = []
    if levels is not None and levels <= 256:
        out.append(f"the depth map has only {levels} levels ({'1' if levels == 2 else '8'}-bit): the relief will show "
                   "them as terraces; give a float TIFF or a 16-bit PNG")
    if colour:
        r, g, b = (float(v) for v in LUMA)
        out.append(f"the depth map is a colour picture (a photo, not a depth map?): its red, green and blue were mixed "
                   f"as luma, {r:.3f} R + {g:.3f} G + {b:.3f} B; give a one-channel depth map")
    return out


def default_mask(depth: np.ndarray) -> np.ndarray:
    """Every pixel above the depth map's minimum (the background a renderer leaves)."""
    return depth > float(depth.min())


def _render(h: np.ndarray, mask: np.ndarray, light, material: str) -> np.ndarray:
    from ..render.shade import render_relief

    return render_relief(h, mask, material=material, light=light)


def run(args) -> int:
    times: dict[str, float] = {}
    warnings: list[str] = []
    t0 = time.perf_counter()
    check_output(args.output)
    export = mesh_config(args)  # the mesh's options checked before any work too
    depth = read_height(args.depth)
    warnings += format_warnings(*height_format(args.depth))
    if args.invert:
        depth = -depth
    depth = depth * np.float32(args.depth_scale)
    mask = read_mask(args.mask, depth.shape, "the depth map") if args.mask else default_mask(depth)
    if not mask.any():
        raise InputError(f"{args.depth}: the depth map is flat, nothing stands above its background")
    span = float(depth[mask].max() - depth[mask].min())
    if span < 2.0:
        warnings.append(f"the foreground's depth spans only {span:.3g} units; if they are not pixels, "
                        "pass --depth-scale so that jumps are told from slopes")
    times["read"] = time.perf_counter() - t0
    chosen = {"method": args.method, "clip": args.clip, "mix": args.mix}
    PipelineConfig(width_to_depth=args.ratio)  # validates the ratio before any work
    progress(args, f"compressing {depth.shape[1]}x{depth.shape[0]} by {args.method}")
    t = time.perf_counter()
    relief = compress(depth, mask, **chosen, width_to_depth=args.ratio)
    times["compress"] = time.perf_counter() - t
    t = time.perf_counter()
    picture = _render(relief, mask, args.light, args.material)
    times["render"] = time.perf_counter() - t
    t = time.perf_counter()
    with atomic_dir(args.output) as out:
        scale = write_height_files(out, relief, picture)
        times["write"] = time.perf_counter() - t
        t = time.perf_counter()
        mesh = write_mesh(out, relief, mask, export, args.ratio)
        if mesh is not None:
            times["mesh"] = time.perf_counter() - t
        write_json(out / "report.json", report(
            command=NAME, source=str(args.depth), heights=relief, mask=mask, method=args.method, lights=[args.light],
            width_to_depth=args.ratio, timings=times, warnings=warnings,
            config={"compress": {**COMPRESSION, **chosen}, "depth_scale": args.depth_scale,
                    "invert": bool(args.invert),
                    "render": {"light": list(args.light), "material": args.material},
                    "export": None if export is None else to_dict(export)},
            scale=scale, extra={"mask": str(args.mask) if args.mask else "depth above its minimum",
                                "foreground_fraction": float(mask.mean()), "mesh": mesh}))
    progress(args, f"wrote {args.output} (relief depth {relief.max():.2f} px, {time.perf_counter() - t0:.2f} s)")
    for w in warnings:
        progress(args, f"warning: {w}")
    return 0
