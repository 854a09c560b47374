"""``basrelief batch INPUT_DIR|LIST.csv -o OUT/``: every photo of a folder or a list, one folder each, on Dask.

A ``LocalCluster`` (one single-threaded worker process per core) by default; ``--scheduler tcp://HOST:8786``
runs the same batch on any running Dask cluster whose workers see the photos and the output folder at the same
paths (one single-threaded worker per core: ``dask worker tcp://HOST:8786 --nworkers N --nthreads 1``). The relief and mesh
options are those of ``make`` (:data:`basrelief.options.OPTIONS`); a CSV list may change any of them per photo
(columns in :data:`basrelief.batch.CSV_COLUMNS`).
A second run skips the photos already made with the same config, and says which folders it replaces because
their options changed. Exit 2 when a row of the list gives an option a bad value (the other rows are made),
3 when a photo failed.
"""

from __future__ import annotations

import argparse
import sys

from ..batch import RETRIES
from . import make
from .common import add_options, check_output, options_from_args
from . import COMMANDS

NAME = "batch"
HELP = COMMANDS[NAME].help

EXIT_SOME_FAILED = 3  # as for an input refused: at least one photo could not be made
EXIT_BAD_ROW = 2  # as for a bad parameter: a row of the list gives an option a value it cannot take


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def add_arguments(p) -> None:
    p.add_argument("input", metavar="INPUT",
                   help="a folder of photos (sub-folders too) or a CSV list: a 'photo' column (paths relative to the "
                        "list), an optional 'name', and any of the options below as columns, with underscores "
                        "(method, npr, ratio, shape, width_mm, depth_mm, ...)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder: one folder per photo, summary.csv/json")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                   help="a running Dask cluster's scheduler (default: a local cluster on this machine); its workers "
                        "must see the photos and OUT at the same paths")
    p.add_argument("--workers", type=_workers, default=None, metavar="N",
                   help="local worker processes (default: one per core); with --scheduler: wait for N workers")
    p.add_argument("--retries", type=int, default=RETRIES, metavar="N",
                   help="resubmit a photo whose worker died this many times (default: %(default)s)")
    p.add_argument("--redo", action="store_true", help="make every photo again, even those already made")
    add_options(p, make.GROUPS, {"relief": "relief options (as for make)", "files": "files (as for make)",
                                 "mesh": "mesh options (as for mesh)"})


def run(args) -> int:
    from ..batch import batch
    from ..core.extras import require

    require("batch", "basrelief batch")
    check_output(args.output)
    summary = batch(args.input, args.output, options_from_args(args, make.GROUPS), scheduler=args.scheduler,
                    workers=args.workers, progress=not args.quiet, retries=args.retries, redo=args.redo)
    c = summary.counts
    if not args.quiet:
        rate = f", {summary.photos_per_minute:.1f} photos/min" if c["ok"] + c["failed"] else ""
        print(f"{c['ok']} made, {c['skipped']} skipped (done before), {c['failed']} failed of {len(summary.results)} "
              f"photos in {summary.seconds:.1f} s{rate} -> {summary.out_dir}/summary.csv", file=sys.stderr)
        for r in summary.by_status("failed")[:5]:
            print(f"failed: {r.name}: {r.reason}", file=sys.stderr)
    bad_rows = [r for r in summary.by_status("failed") if r.error == "ConfigError"]
    if bad_rows:  # the list is at fault, not a photo: the row and the option, as for a bad flag
        more = f" (and {len(bad_rows) - 1} more rows; all in {summary.out_dir}/summary.csv)" if len(bad_rows) > 1 else ""
        print(f"basrelief: error: {bad_rows[0].reason}{more}", file=sys.stderr)
        return EXIT_BAD_ROW
    if c["failed"]:
        print(f"basrelief: error: {c['failed']} of {len(summary.results)} photos failed "
              f"(reasons in {summary.out_dir}/summary.csv)", file=sys.stderr)
        return EXIT_SOME_FAILED
    return 0
