"""One module per subcommand. Each has NAME, HELP, ``add_arguments(parser)`` and ``run(args) -> int``.

:data:`COMMANDS` is the table ``basrelief --help`` is built from: each command's module and one-line
help, so listing the commands imports none of them (the web, batch and mesh stacks cost a second of
imports), and running one imports only its own module (:func:`load`). A new subcommand is a new file
here and a row in the table, in the order ``--help`` lists it; each module takes its HELP from its row.

Shared argument helpers live in :mod:`basrelief.commands.common`.
"""

from __future__ import annotations

from importlib import import_module
from typing import NamedTuple


class Command(NamedTuple):
    module: str  # the module under basrelief.commands
    help: str


COMMANDS: dict[str, Command] = {
    "make": Command("make", "Make the bas-relief of a frontal face photograph (heights, STL, renders, stage sheet, "
                            "report)."),
    "batch": Command("batch", "Make the bas-reliefs of a folder or a CSV list of photos, one folder each, on a Dask "
                              "cluster (resumable)."),
    "serve": Command("serve", "Serve the web page and its API: upload a photo, watch the stages, turn the relief, "
                              "download meshes."),
    "shape": Command("shape", "Recover a relief from images of it under known lights (SFS averaging, or photometric "
                              "stereo)."),
    "from-depth": Command("from_depth", "Compress a depth map (float TIFF or 16-bit PNG) into a bas-relief (Sun et al. "
                                        "2009 AHE, or gradient)."),
    "render": Command("render", "Render a height map as a metal relief (or a false-colour height map) into a PNG"),
    "mesh": Command("mesh", "Turn a height map into a watertight solid (STL/OBJ/PLY/GLB/3MF) or a height map in mm, "
                            "for a mint, CNC or printer"),
    "reverse": Command("reverse", "Make a coin's other side: lines of text and an emblem in the field, with the same "
                                  "outline, rim, border and legends (STL, mm height map, proof)."),
    "train": Command("train", "Retrain the learned image mapping (one network per light) from rendered 3D heads; "
                              "prints validation metrics."),
    "template": Command("template", "Regenerate the template assets: assets/template/head_landmarks.npz (the template "
                                    "heads' landmark vertices) and the mean template's skin texture."),
}


def load(name: str):
    """The module of the command ``name`` (imported now, with what it needs)."""
    return import_module(f"{__name__}.{COMMANDS[name].module}")
