"""``basrelief mesh HEIGHT -o OUT.stl``: a height map to a watertight solid in mm, a die, or a height map in mm.

The format comes from the extension: .stl .obj .ply .glb .3mf (meshes) or .png .tif (height maps in
mm with a .json sidecar of the scale, for CNC packages). The solid's options are
those of :data:`basrelief.options.OPTIONS` (group ``mesh``), shared with ``make``, ``batch`` and the web.
"""

from __future__ import annotations

from .common import add_options, options_from_args
from . import COMMANDS

NAME = "mesh"
HELP = COMMANDS[NAME].help


def add_arguments(p) -> None:
    p.add_argument("height", metavar="HEIGHT", help="height map: float TIFF, or 16-bit PNG with its .json sidecar")
    p.add_argument("-o", "--output", required=True, metavar="OUT.stl",
                   help="file to write; format from the extension: .stl .obj .ply .3mf (in mm, as slicers take them), "
                        ".glb (in metres, glTF's unit), or .png/.tif height map in mm")
    add_options(p, ("mesh",))
    p.add_argument("--mask", default=None, metavar="MASK.png", help="foreground picture, white = relief")


def _stats_lines(stats: dict) -> list[str]:
    sx, sy, sz = stats["size_mm"]
    lines = [f"wrote {stats['path']}: {stats['triangles']:,} triangles, {sx:.3f} x {sy:.3f} x {sz:.3f} mm"
             + (" (stored in metres, glTF's unit)" if stats.get("format") == "glb" else "") + ", "
             f"{'watertight' if stats['watertight'] else 'NOT watertight'}, volume {stats['volume_mm3']:.1f} mm^3"]
    dev = stats.get("deviation")
    if dev:
        how = ("decimated" if stats.get("method") == "quadric" else
               f"fitted to the triangle budget on a {stats['grid_mm']:.3f} mm grid" if "grid_mm" in stats
               else "simplified within the bound")
        lines.append(f"{how} from {stats['original_triangles']:,} triangles: deviation max {dev['max_mm']:.4f} mm, "
                     f"RMS {dev['rms_mm']:.5f} mm over {dev['points']:,} grid points"
                     + (f"; outline moved in by up to {dev['uncovered_mm']:.3f} mm" if dev["uncovered"] else ""))
    if "heightmap" in stats:
        hm = stats["heightmap"]
        lines.append(f"height map {hm['mm_per_pixel']:.4f} mm/pixel, {hm['mm_per_level'] * 1000:.4f} um/level, "
                     f"{hm['width_mm']:.2f} x {hm['height_mm']:.2f} mm, depth {hm['depth_mm']:.3f} mm (scale in the .json)")
    if "warning" in stats:
        lines.append(f"warning: {stats['warning']}")
    return lines


def run(args) -> int:
    from ..export.formats import export_relief, output_kind
    from ..core.imageio import read_height
    from .common import check_output, progress, read_mask
    from ..options import export_config

    cfg = export_config(options_from_args(args, ("mesh",)))
    output_kind(args.output)  # refuse an unknown extension before reading anything
    check_output(args.output, folder=False)
    heights = read_height(args.height)
    mask = None if args.mask is None else read_mask(args.mask, heights.shape)
    progress(args, f"meshing {args.height} ({heights.shape[1]}x{heights.shape[0]}) as "
                   f"{'a die for a ' if cfg.die else ('an ' if cfg.shape == 'ellipse' else 'a ')}{cfg.shape}")
    stats = export_relief(heights, mask, args.output, cfg)
    for line in _stats_lines(stats):
        progress(args, line)
    return 0
