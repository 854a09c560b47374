"""``basrelief make PHOTO -o OUT/``: the paper's whole method on one photograph (the tool's main job)."""

from __future__ import annotations

import sys
from pathlib import Path

from ..core.errors import ConfigError
from .common import add_options, check_output, options_from_args
from . import COMMANDS

NAME = "make"
HELP = COMMANDS[NAME].help

EXAMPLE_PHOTO = Path(__file__).resolve().parent.parent / "assets" / "photos" / "astronaut.png"


GROUPS = ("relief", "files", "mesh")
TITLES = {"mesh": "relief.stl (as `basrelief mesh`)"}


def add_arguments(p) -> None:
    p.add_argument("photo", nargs="?", metavar="PHOTO", help="a frontal face photograph (JPEG, PNG, TIFF, WebP, ...)")
    p.add_argument("--example", action="store_true", help="use the bundled astronaut photo (NASA, public domain)")
    p.add_argument("-o", "--output", metavar="OUT", help="output folder (default with --example: astronaut-relief)")
    add_options(p, GROUPS, TITLES)


def _progress_bar(quiet: bool):
    if quiet:
        return None, lambda: None
    from tqdm import tqdm

    # disable=None: no bar when stderr is not a terminal (a log file or a pipe gets no control characters)
    bar = tqdm(total=1, file=sys.stderr, bar_format="{desc:<12} {bar:24} {n_fmt}/{total_fmt} [{elapsed}]", leave=False,
               disable=None)

    def update(name: str, done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.set_description_str(name)
        bar.refresh()

    return update, bar.close


def run(args) -> int:
    from ..core.concurrency import keep_freed_memory, parts_own_the_cores
    from ..options import run_config
    from ..outputs import make_folder

    if args.example and args.photo:
        raise ConfigError("give a PHOTO or --example, not both")
    photo = EXAMPLE_PHOTO if args.example else args.photo
    if photo is None:
        raise ConfigError("no photo given: basrelief make PHOTO -o OUT/ (or --example)")
    out = args.output or ("astronaut-relief" if args.example else None)
    if out is None:
        raise ConfigError("no output folder given: add -o OUT/")
    run = run_config(options_from_args(args, GROUPS))  # validated before the photo is even read
    check_output(out)  # and the folder known to be writable: a refusal after the work is the work lost
    update, close = _progress_bar(args.quiet)
    keep_freed_memory()  # the process makes one relief and its files: malloc keeps what the relief frees
    try:
        with parts_own_the_cores():
            folder = make_folder(photo, run, out, progress=update, started=getattr(args, "_started", None))
    finally:
        close()
    if not args.quiet:
        relief, rep = folder.relief, folder.report
        print(f"relief {relief.heights.shape[1]}x{relief.heights.shape[0]}, depth {relief.depth:.2f} px, "
              f"{rep['total_s']:.2f} s -> {out}/ ({', '.join(f.name for f in folder.files)})", file=sys.stderr)
        for w in relief.warnings:
            print(f"warning: {w}", file=sys.stderr)
    return 0
