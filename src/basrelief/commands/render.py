"""``basrelief render HEIGHT -o PICTURE.png``: a picture of a height map in gold, silver, bronze or grey."""

from __future__ import annotations

import numpy as np

from ..core.errors import ConfigError
from ..core.geometry import RENDER_LIGHT, parse_vector
from .common import check_output, positive_float, progress, read_mask
from . import COMMANDS

NAME = "render"
HELP = COMMANDS[NAME].help


def add_arguments(p) -> None:
    p.add_argument("height", metavar="HEIGHT", help="height map: float TIFF, or 16-bit PNG with its .json sidecar "
                                                    "(a map in mm, from `mesh -o MAP.png`, is read at its own scale)")
    p.add_argument("-o", "--output", required=True, metavar="PICTURE.png", help="picture to write (PNG)")
    p.add_argument("--material", choices=("gold", "silver", "bronze", "plain"), default="gold",
                   help="surface: Cook-Torrance metals, or 'plain' grey Lambert (default: %(default)s)")
    p.add_argument("--light", default=",".join(f"{v:g}" for v in RENDER_LIGHT), metavar="X,Y,Z",
                   help="direction towards the light: x right, y up, z to the viewer (default: %(default)s)")
    p.add_argument("--view", default="0,0", metavar="YAW,PITCH",
                   help="camera turned around the relief, degrees: yaw > 0 to the right, pitch > 0 above "
                        "(default: %(default)s, straight on)")
    p.add_argument("--exaggerate", type=positive_float, default=1.0, metavar="K",
                   help="multiply the heights before rendering (default: %(default)s)")
    p.add_argument("--colormap", action="store_true", help="draw a false-colour height map instead of a render")
    p.add_argument("--contours", type=positive_float, default=None, metavar="STEP",
                   help="with --colormap: a contour line every STEP height units")
    p.add_argument("--mask", default=None, metavar="MASK.png",
                   help="foreground mask (white = relief); outside it the colormap is grey")


def _view(text: str) -> tuple[float, float]:
    try:
        yaw, pitch = (float(s) for s in str(text).replace(" ", "").split(","))
    except ValueError:
        raise ConfigError(f"--view is written YAW,PITCH in degrees (e.g. 30,20), got {text!r}") from None
    if not (abs(yaw) < 90 and abs(pitch) < 90):  # checked before the height map is read
        raise ConfigError(f"view angles must be within (-90, 90), got {(yaw, pitch)}")
    return yaw, pitch


def run(args) -> int:
    from ..core.imageio import mm_per_pixel, read_height, write_png
    from ..render.colormap import height_colormap
    from ..render.shade import render_relief

    try:
        light = tuple(float(v) for v in parse_vector(args.light))
    except ConfigError as exc:
        raise ConfigError(f"--light: {exc}") from None
    view = _view(args.view)
    check_output(args.output, folder=False)
    heights = read_height(args.height)
    step = mm_per_pixel(args.height)
    if step is not None:  # a map in mm: shaded in its own pixels, or it would be rendered ~20x too flat
        heights = heights / np.float32(step)
        progress(args, f"{args.height}: heights in mm, {step:.4g} mm per pixel (from its .json)")
    mask = None if args.mask is None else read_mask(args.mask, heights.shape)
    if args.colormap:
        picture = height_colormap(heights * args.exaggerate, mask, contour_step=args.contours)
    else:
        progress(args, f"rendering {args.height} in {args.material}, light {args.light}, view {view}")
        picture = render_relief(heights, mask, material=args.material, light=light, view=view,
                                exaggerate=args.exaggerate)
    write_png(args.output, picture)
    progress(args, f"wrote {args.output}")
    return 0
