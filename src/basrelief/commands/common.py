"""Argument types and small helpers every subcommand shares."""

from __future__ import annotations

import argparse
import sys

from ..core.errors import ConfigError
from ..core.geometry import parse_vector


def vector(text: str):
    """argparse type for ``X,Y,Z``; the CLI joins ``--light -1,1,1`` so negatives work."""
    try:
        return tuple(float(v) for v in parse_vector(text))
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return v


def read_mask(path, shape: tuple[int, int], of: str = "the height map"):
    """A foreground picture (white = foreground) as bool, refused unless it matches ``shape`` and has
    foreground: the one ``--mask`` reader of every command."""
    from ..core.errors import InputError
    from ..core.imageio import read_image

    mask = read_image(path) > 0.5
    if mask.shape != tuple(shape):
        raise InputError(f"{path}: the mask is {mask.shape[1]}x{mask.shape[0]} but {of} is {shape[1]}x{shape[0]}")
    if not mask.any():
        raise InputError(f"{path}: the mask is empty (no white pixels)")
    return mask


def check_output(path, folder: bool = True) -> None:
    """Refuse an output that cannot be written (exit 5) before the command reads its input or does any work:
    every command that writes calls this first."""
    from ..core.files import check_writable

    if path is not None:
        check_writable(path, folder)


def progress(args, message: str) -> None:
    """One progress line on stderr, unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(message, file=sys.stderr, flush=True)


def add_options(parser, groups: tuple[str, ...], titles: dict[str, str] | None = None) -> None:
    """The options of :data:`basrelief.options.OPTIONS` in ``groups`` as flags of ``parser``, each under its
    group's title. Each value is parsed and checked by :func:`basrelief.options.parse`, as a batch list's
    cell and a web form's field are, so a bad one is a usage error naming its flag."""
    from ..options import OPTIONS, parse

    def typed(option):
        def convert(text: str):
            try:
                return parse(option, text)
            except ConfigError as exc:
                raise argparse.ArgumentTypeError(str(exc)) from None
        return convert

    titles = titles or {}
    sections = {g: (parser.add_argument_group(titles[g]) if g in titles else parser) for g in groups}
    for o in OPTIONS:
        if o.group not in sections:
            continue
        help = o.help.replace("%", "%%")
        if o.kind is bool:
            sections[o.group].add_argument(o.flag, dest=o.name, action="store_false" if o.default else "store_true",
                                           help=("without " if o.default else "") + help)
            continue
        shown = "" if o.default in (None, "") else " (default: %(default)s)"
        if o.repeat:  # each occurrence checked on its own; options_from_args joins them
            sections[o.group].add_argument(o.flag, dest=o.name, default=None, type=typed(o), action="append",
                                           metavar=o.metavar, help=help + f" (default: {o.default})")
            continue
        sections[o.group].add_argument(o.flag, dest=o.name, default=o.default, type=typed(o), choices=o.choices,
                                       metavar=o.metavar, help=help + shown)
        for old in o.former:  # still understood, not shown: and without it argparse would read --size as --size-mm
            sections[o.group].add_argument(f"--{old.replace('_', '-')}", dest=o.name, default=argparse.SUPPRESS,
                                           type=typed(o), choices=o.choices, help=argparse.SUPPRESS)


def options_from_args(args, groups: tuple[str, ...]) -> dict:
    """The values of the :func:`add_options` flags, by option name."""
    from ..options import OPTIONS

    def value(o):  # each occurrence of a repeated flag is parsed on its own: its values are joined
        v = getattr(args, o.name)
        return tuple(x for part in v for x in part) if o.repeat and v is not None else v

    return {o.name: value(o) for o in OPTIONS if o.group in groups}


MESH_TITLE = "relief.stl (as `basrelief mesh`)"


def add_mesh_outputs(parser) -> None:
    """``relief.stl`` for a command that makes a height field (``from-depth``, ``shape``), as ``make`` writes it: its
    ``--no-mesh`` and the mesh options of :data:`basrelief.options.OPTIONS`, under make's title."""
    from ..options import BY_NAME

    parser.add_argument("--no-mesh", dest="mesh", action="store_false", help="without " + BY_NAME["mesh"].help)
    add_options(parser, ("mesh",), {"mesh": MESH_TITLE})


def mesh_config(args):
    """The mesh's config from the :func:`add_mesh_outputs` flags (checked before any work); None under ``--no-mesh``.
    The solid is as deep as the relief's width : depth ratio says (:func:`write_mesh`)."""
    from ..options import run_config

    export = run_config(options_from_args(args, ("mesh",))).export
    return export if args.mesh else None


def write_mesh(folder, heights, mask, export, width_to_depth: float) -> dict | None:
    """``folder/relief.stl`` by the export ``make`` uses (:func:`basrelief.export.export_relief`); its stats for the
    report, under the file's final name, or None when ``export`` is None (``--no-mesh``)."""
    if export is None:
        return None
    from ..export import export_relief

    stats = export_relief(heights, mask, folder / "relief.stl", export, width_to_depth=width_to_depth)
    return {**stats, "path": "relief.stl"}
