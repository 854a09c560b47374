"""``basrelief shape IMAGE --light X,Y,Z [IMAGE --light X,Y,Z ...] --method sfs|ps -o OUT/``.

Images of a relief under known lights to the relief's heights: shape from shading on each image
and the average of the scaled surfaces (paper section 3.4), or photometric stereo with the
salient-feature enhancement (section 5; eq. 2 when the three lights are orthonormal, least squares
otherwise). The n-th image goes with the n-th ``--light``.

Shape from shading starts by default from a dome of the mask (``--start dome``: Poisson inflation, as deep as
the relief, ``W / --ratio``) and refines it variationally on the images; ``--start none`` is the paper's
Worthington-Hancock iteration alone. The dome gives the azimuths one image leaves open, which more than halves
the normal error on a held-out relief's exact images (bench/README.md, "Tuning record": ``shape --start``).

Without ``--mask`` the relief is found in the images (:func:`object_mask`): the field is what the images' border
shows, the relief all that differs from it. It writes what ``make`` writes of a relief: height.tiff, height.png,
render.png, relief.stl (the mesh options of ``make``, or ``--no-mesh``) and report.json.
"""

from __future__ import annotations

import inspect
import time

import numpy as np

from ..config import WIDTH_TO_DEPTH, PipelineConfig, to_dict
from ..core.errors import ConfigError, InputError
from ..core.geometry import RENDER_LIGHT, unit
from ..core.files import atomic_dir, write_json
from ..core.imageio import read_image
from ..outputs import report, write_height_files
from .common import add_mesh_outputs, check_output, mesh_config, positive_float, progress, read_mask, vector, write_mesh
from . import COMMANDS

NAME = "shape"
HELP = COMMANDS[NAME].help


def _allow_intermixed(p) -> None:
    """Let this subcommand's parser take ``IMAGE --light L IMAGE --light L`` (positionals between options).

    argparse fills a positional from one run of tokens only; its intermixed parse, which is made
    for exactly this, calls ``parse_known_args`` itself, hence the guard against re-entry.
    """
    plain = p.parse_known_args
    busy = []

    def parse_known_args(args=None, namespace=None):
        if busy:
            return plain(args, namespace)
        busy.append(True)
        try:
            return p.parse_known_intermixed_args(args, namespace)
        finally:
            busy.pop()

    p.parse_known_args = parse_known_args


def add_arguments(p) -> None:
    _allow_intermixed(p)
    p.add_argument("images", nargs="+", metavar="IMAGE", help="grey images of the relief, one per --light")
    p.add_argument("--light", action="append", type=vector, default=[], metavar="X,Y,Z",
                   help="light of the matching IMAGE, in the camera frame (x right, y up, z to the viewer)")
    p.add_argument("--method", choices=("sfs", "ps"), default="sfs",
                   help="sfs: shape from shading per image, averaged; ps: photometric stereo, >= 3 images (default sfs)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder")
    p.add_argument("--mask", metavar="MASK.png", help="foreground picture, white = foreground (default: found in the "
                                                  "images: all that differs from the field their border shows)")
    p.add_argument("--ratio", type=positive_float, default=WIDTH_TO_DEPTH, metavar="R",
                   help="image width : relief depth, for the height field and the mesh (default 50, the paper's)")
    p.add_argument("--start", choices=STARTS, default="dome",
                   help="sfs only: dome = refine from a dome of the mask, as deep as the relief (default); "
                        "none = Worthington-Hancock's iteration alone, the paper's")
    add_mesh_outputs(p)


STARTS = ("dome", "none")


def dome_start(mask: np.ndarray | None, shape: tuple[int, int], width_to_depth: float) -> np.ndarray:
    """The start of shape from shading when nothing is known but the silhouette: a dome over ``mask`` (the
    whole image if None) as deep as the relief the images show, ``W / width_to_depth`` pixels.

    It is the unit Poisson inflation scaled up, so its rim keeps the inflation's steep square-root profile
    (a head's silhouette falls steeply too); inflating to that height directly would bound the rim's slope
    and start from a flat-edged cushion, which recovers the relief worse (bench/README.md, "Tuning record":
    ``dome_start``)."""
    from ..prior.inflate import inflate

    m = np.ones(shape, bool) if mask is None else np.asarray(mask, bool)
    dome = inflate(m)
    top = float(dome.max())
    return dome * np.float32(shape[1] / width_to_depth / top) if top > 0 else dome


FIELD_BORDER = 2  # pixels of each side that show the field the relief stands on
FIELD_TOLERANCE = 1.5 / 255  # grey (of 1) within which a pixel is the field: an 8-bit step is no outline yet
OBJECT_LIMITS = (0.01, 0.97)  # a found relief outside these fractions of the image is no silhouette


def field_difference(images: list[np.ndarray], border: int = FIELD_BORDER) -> np.ndarray:
    """How far each pixel is from the field, (H, W): the largest over the images of its distance from the image's
    border level (the median of its ``border`` outer pixels), less three times the border's own spread.

    A relief stands on a flat field and the photos frame it with some field around: the field is lit alike
    everywhere (it has one normal), so it is what the border shows, under each light."""
    far = np.zeros(images[0].shape, np.float32)
    for img in images:
        a = np.asarray(img, np.float32)
        ring = np.concatenate([a[:border].ravel(), a[-border:].ravel(), a[:, :border].ravel(), a[:, -border:].ravel()])
        level = float(np.median(ring))
        spread = 1.4826 * float(np.median(np.abs(ring - level)))  # a textured or noisy field's own variation
        far = np.maximum(far, np.abs(a - level) - np.float32(3 * spread))
    return far


def object_mask(images: list[np.ndarray], tolerance: float = FIELD_TOLERANCE) -> np.ndarray | None:
    """The relief in images of it, found without a mask: what differs from the field (:func:`field_difference`)
    by more than ``tolerance``, closed over small gaps, its largest piece with its holes filled (the relief's flat
    tops are lit as the field is, but lie inside its outline). None when that is not a plausible silhouette."""
    import cv2

    from ..face.segment import largest_component

    differs = (field_difference(images) > tolerance).astype(np.uint8)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    outline = largest_component(cv2.morphologyEx(differs, cv2.MORPH_CLOSE, k).astype(bool))
    found = _filled_to_the_edges(outline)
    lo, hi = OBJECT_LIMITS
    return found if lo <= found.mean() <= hi else None


def _filled_to_the_edges(outline: np.ndarray) -> np.ndarray:
    """``outline`` with what it encloses, the image's edges counted as closing it where it runs off them (a bust's
    neck, a relief cut by the frame): under a light from the front the relief's flat tops are lit as the field is,
    so often only its outline differs from the field. Without that edge when it would take in almost everything."""
    from ..face.mask import fill_holes

    plain = fill_holes(outline)
    sides = [bool(outline[0].any()), bool(outline[-1].any()), bool(outline[:, 0].any()), bool(outline[:, -1].any())]
    if not any(sides) or all(sides):
        return plain
    top, bottom, left, right = (int(s) for s in sides)
    padded = np.pad(outline, ((top, bottom), (left, right)), constant_values=False)
    # The sides it runs off are closed; the background still reaches the others.
    if top:
        padded[0] = True
    if bottom:
        padded[-1] = True
    if left:
        padded[:, 0] = True
    if right:
        padded[:, -1] = True
    h, w = outline.shape
    closed = fill_holes(padded)[top:top + h, left:left + w]
    return closed if closed.mean() <= OBJECT_LIMITS[1] else plain


def _read_inputs(args):
    if len(args.images) != len(args.light):
        raise ConfigError(f"each image needs its --light: got {len(args.images)} images and {len(args.light)} lights")
    images = [read_image(path) for path in args.images]
    shape = images[0].shape
    for path, img in zip(args.images, images):
        if img.shape != shape:
            raise InputError(f"{path}: is {img.shape[1]}x{img.shape[0]} but {args.images[0]} is {shape[1]}x{shape[0]}")
    mask = None
    if args.mask:
        mask = read_mask(args.mask, shape, "each image")
    for l in args.light:
        if unit(l)[2] <= 0.05:
            raise ConfigError(f"light {l} does not shine on the front of the relief (its z must be > 0.05)")
    return images, mask


def _found_mask_warning(mask: np.ndarray | None) -> str:
    """What a user is told when no --mask was given: the relief's outline was found, or the whole image taken."""
    if mask is None:
        return ("no --mask given and no relief found apart from the field the border shows: the whole image is "
                "taken as the relief; give --mask for a better one")
    return (f"no --mask given: the relief's outline was found automatically ({mask.mean():.0%} of the image, all "
            "that differs from the field its border shows); give --mask if it is wrong")


def _render(h: np.ndarray, mask) -> np.ndarray:
    from ..render.shade import render_relief

    return render_relief(h, mask, material="plain", light=RENDER_LIGHT)


def _solver(args) -> str:
    if args.method == "sfs" and args.start == "dome":
        return "variational SFS refined from a dome of the mask, one surface for all images"
    if args.method == "sfs":
        return "structure-preserving SFS per image, scaled reliefs averaged"
    from ..shape.photometric import is_orthonormal

    ls = np.stack([unit(l) for l in args.light])
    return "photometric stereo, eq. 2 (orthonormal lights)" if is_orthonormal(ls) else "photometric stereo, least squares"


def _parameters(method: str) -> dict:
    """The recovery's parameters as it runs them, its own defaults (for report.json)."""
    from ..shape import RECOVERIES

    return {name: p.default for name, p in inspect.signature(RECOVERIES[method]).parameters.items()
            if p.kind is p.KEYWORD_ONLY and name not in ("width_to_depth", "init")}


def run(args) -> int:
    from ..shape import recover

    times: dict[str, float] = {}
    warnings: list[str] = []
    t0 = time.perf_counter()
    check_output(args.output)
    PipelineConfig(width_to_depth=args.ratio)  # validates the ratio before any work
    export = mesh_config(args)
    images, mask = _read_inputs(args)
    if args.method == "ps" and len(images) < 3:
        raise ConfigError(f"photometric stereo needs at least 3 images with their lights, got {len(images)}")
    found = "given"
    if mask is None:
        mask = object_mask(images)
        found = "found" if mask is not None else None
        warnings.append(_found_mask_warning(mask))
        progress(args, f"note: {warnings[-1]}")
    times["read"] = time.perf_counter() - t0
    h, w = images[0].shape
    progress(args, f"recovering a {w}x{h} relief by {args.method} from {len(images)} image(s)")
    t = time.perf_counter()
    start = dome_start(mask, (h, w), args.ratio) if args.method == "sfs" and args.start == "dome" else None
    relief = recover(images, args.light, mask, args.method, width_to_depth=args.ratio, init=start)
    times["shape"] = time.perf_counter() - t
    t = time.perf_counter()
    picture = _render(relief, mask)
    times["render"] = time.perf_counter() - t
    t = time.perf_counter()
    with atomic_dir(args.output) as out:
        scale = write_height_files(out, relief, picture)
        times["write"] = time.perf_counter() - t
        t = time.perf_counter()
        mesh = write_mesh(out, relief, mask, export, args.ratio)
        if mesh is not None:
            times["mesh"] = time.perf_counter() - t
        lights = [[float(v) for v in unit(l)] for l in args.light]
        write_json(out / "report.json", report(
            command=NAME, source=[str(p) for p in args.images], heights=relief, mask=mask, method=args.method,
            lights=lights, width_to_depth=args.ratio, timings=times, warnings=warnings,
            config={args.method: _parameters(args.method), "export": None if export is None else to_dict(export)},
            scale=scale,
            extra={"solver": _solver(args), "mesh": mesh,
                   "mask": str(args.mask) if args.mask else ("found in the images" if found else None),
                   "start": args.start if args.method == "sfs" else None,
                   "inputs": [{"image": str(p), "light": l} for p, l in zip(args.images, lights)]}))
    progress(args, f"wrote {args.output} (relief depth {relief.max():.2f} px, {time.perf_counter() - t0:.2f} s)")
    return 0
