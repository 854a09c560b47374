"""``basrelief train``: regenerate the mapping networks' weights from rendered heads (paper section 3.1)."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from ..core.errors import ConfigError, OutputError
from .common import progress
from . import COMMANDS

NAME = "train"
HELP = COMMANDS[NAME].help


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", metavar="DIR", help="folder for the weights (<light>.npz) and metrics.json")
    p.add_argument("--install", action="store_true",
                   help="also overwrite the package's shipped weights (basrelief/assets/weights) with the new ones")
    p.add_argument("--quick", action="store_true", help="a seconds-long smoke run on tiny renders (weights not for use)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed of the data synthesis and the fit (default 0)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes rendering the views and fitting the networks side by side "
                        "(default 2, with --quick 1: a pool costs more than its tiny views)")
    p.add_argument("--select", action="store_true",
                   help="first compare neighbourhood radii and hidden sizes on held-out faces, then train the best")


def run(args) -> int:
    from ..mapping.network import LIGHT_NAMES, default_weights_dir
    import dataclasses

    from ..training.mapping import QUICK, TrainSettings, train_all

    if not args.output and not args.install:
        raise ConfigError("say where the weights go: -o DIR, or --install to replace the shipped ones")
    if args.install and args.quick:
        raise ConfigError("--quick weights are a smoke test; they cannot be installed over the shipped ones")
    out = Path(args.output) if args.output else None
    if out is not None and out.exists() and not out.is_dir():
        raise OutputError(f"{out}: is a file, the output must be a folder")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    base = QUICK if args.quick else TrainSettings()
    settings = dataclasses.replace(base, workers=args.workers or base.workers)
    target = out or Path(_scratch())
    metrics = train_all(target, quick=args.quick, seed=args.seed, select=args.select, settings=settings,
                        progress=lambda m: progress(args, m))
    if args.install:
        dest = default_weights_dir()
        try:
            dest.mkdir(parents=True, exist_ok=True)
            for name in LIGHT_NAMES:
                shutil.copyfile(target / f"{name}.npz", dest / f"{name}.npz")
            shutil.copyfile(target / "metrics.json", dest / "metrics.json")
        except OSError as exc:
            raise OutputError(f"{dest}: cannot install the weights there ({exc.strerror or exc})") from None
        progress(args, f"installed into {dest}")
        if out is None:
            shutil.rmtree(target, ignore_errors=True)
    print(f"{'light':8s} {'val RMSE':>9s} {'input':>9s} {'affine':>9s}")
    for name, m in metrics["lights"].items():
        print(f"{name:8s} {m['val_rmse']:9.4f} {m['input_rmse']:9.4f} {m['affine_baseline_rmse']:9.4f}")
    print(f"held-out ICT identity seeds: {metrics['held_out_seeds']}; total {metrics['total_s']:.0f} s")
    sys.stdout.flush()
    return 0


def _scratch() -> str:
    import tempfile

    return tempfile.mkdtemp(prefix="basrelief-train-")
