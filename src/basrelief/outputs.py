"""What a run leaves on disk: one folder per photo, the same from every door.

:func:`make_folder` is the one path from a photo and its :class:`~basrelief.options.RunConfig` to a
folder; ``basrelief make``, ``basrelief batch`` and the web app's jobs all call it. It writes, atomically
(all the files appear, or none do):

``height.tiff`` (float32, pixel units), ``height.png`` (16-bit, its scale in ``height.json`` and in the
report), ``render.png`` (gold, light (0, 0.5, 1)), ``relief.stl`` and ``sheet.png`` (unless turned off),
and ``report.json``. :func:`report` is the one schema of ``report.json``, which ``shape`` and
``from-depth`` share.
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .core import geometry
from .version import __version__
from .core.concurrency import beside
from .core.files import atomic_dir, write_json
from .relief.framing import framed_config
from .core.imageio import MAX_PIXELS, write_height_png16, write_height_tiff, write_png
from .options import RunConfig
from .relief.photo import in_photo_pixels, read_for_frame
from .relief.pipeline import STAGES as PIPELINE_STAGES
from .relief.pipeline import Relief, make_relief
from .core.stages import Progress

STAGES = (*PIPELINE_STAGES, "outputs")  # what a folder's progress reports, in order
# Every file a run may write: a rerun into the same folder removes those of an earlier run that this one
# does not write (its relief.stl beside a --no-mesh run's heights would describe another relief).
OUTPUT_NAMES = ("height.tiff", "height.png", "height.json", "render.png", "relief_mm.png", "relief_mm.json",
                "relief.stl", "sheet.png", "report.json")
PAPER = (1.0, 1.0, 1.0)  # the proofs' background, outside the solid's outline (a coin's corners)


@dataclass(frozen=True)
class Folder:
    """A finished folder: the relief it holds, its files, and its report (as written)."""

    relief: Relief
    files: list[Path]
    report: dict
    later: Callable[[], Path] | None = None  # with make_folder's sheet_later: writes sheet.png, returns its path
    beside: Any = None  # what make_folder's while_writing returned


def _parts_panels(relief: Relief) -> list[tuple[str, np.ndarray]]:
    """The portrait's parts over the aligned photo, with their legend (none without a face)."""
    if relief.parts is None or "input" not in relief.images:
        return []
    from .render.parts import parts_picture

    return [("parts", parts_picture(relief.images["input"], relief.parts.labels, relief.parts.names))]


def _grey_panels(name: str, stack: np.ndarray, lights: np.ndarray) -> list[tuple[str, np.ndarray]]:
    return [(f"{name} ({', '.join(f'{v:+.2f}' for v in l)})", img) for img, l in zip(stack, lights)]


def shown_size(heights: np.ndarray, mask: np.ndarray | None, width: int) -> tuple[np.ndarray, np.ndarray | None]:
    """A height field (pixel units) and its mask at ``width`` columns (no larger than they are), for a
    picture that is shown that wide: area-averaged, the heights scaled with the pixels so every slope,
    and so the shading and the shadows, stay what they were."""
    import cv2

    h, w = heights.shape
    if width >= w:
        return heights, mask
    f = width / w
    size = (width, max(1, int(round(h * f))))
    small = cv2.resize(np.asarray(heights, np.float32), size, interpolation=cv2.INTER_AREA) * np.float32(f)
    if mask is None:
        return small, None
    return small, cv2.resize(mask.astype(np.float32), size, interpolation=cv2.INTER_AREA) > 0.5


def _lit_panels(small: np.ndarray, mask: np.ndarray | None) -> list[tuple[str, np.ndarray]]:
    """The solid in gold under the paper's Fig. 8 lights, and in silver from an angle, on paper."""
    from .render.shade import render_relief
    from .render.views import oblique_view

    panels = [(f"gold, light ({l[0]:g}, {l[1]:g}, {l[2]:g})", render_relief(small, mask, light=l, background=PAPER))
              for l in geometry.FIG8_LIGHTS]
    panels.append(("oblique view (yaw 30, pitch 20)",
                   oblique_view(small, mask, 30.0, 20.0, material="silver", background=PAPER)))
    return panels


def relief_sheet(relief: Relief, picture: np.ndarray | None = None, cell_width: int = 240,
                 ordered: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """The paper's Fig. 3/6/7 panel: input, NPR, relit images, bas-relief images, height map,
    renders under (1/2, 1/2, 1) and (-1/2, 1/2, 1), and an oblique view (RGB float32). ``picture`` is
    the relief's gold render under the paper's light when the caller has it already. ``ordered``: the
    solid's top as a height field and where the solid is (:func:`basrelief.export.ordered_top`), so the
    renders show the plaque, coin or die as ordered; by default the relief's own heights.

    The renders made only for the sheet are made at the size they are shown (``cell_width`` wide,
    :func:`shown_size`), not at the relief's and then shrunk: a tenth of the pixels to shade."""
    from .render.colormap import height_colormap
    from .render.shade import render_relief
    from .render.sheet import contact_sheet
    from .variants import shape_method

    def shown(heights, mask=relief.mask):
        return shown_size(heights, mask, cell_width)

    im = relief.images
    method = shape_method(relief.config.method)
    ordered = ordered or (relief.heights, None)
    if not method.relit:  # a method that takes the photo as it is: its own pictures, then the relief's
        return _photo_method_sheet(relief, method, picture, cell_width, ordered)
    panels = [("input (aligned)", im["input"]), ("NPR" if relief.config.use_npr else "no NPR", im["npr"])]
    if "subject" in im:  # what the relief holds, tinted on the photo
        tinted = np.repeat(np.asarray(im["input"], np.float32)[..., None], 3, axis=-1)
        tinted[im["subject"]] = 0.55 * tinted[im["subject"]] + 0.45 * np.array([0.85, 0.62, 0.2], np.float32)
        panels.append((f"subject ({relief.config.region})", tinted))
    panels += _parts_panels(relief)
    panels += _grey_panels("relit", im["relit"], relief.lights)
    panels += _grey_panels("relief image", im["relief_images"], relief.lights)
    small, small_mask = shown(*ordered)
    if "prior" in im and "detail" in im:  # a method with a face prior: its two halves beside the result
        if picture is None:
            picture = render_relief(small, small_mask, light=geometry.RENDER_LIGHT, background=PAPER)
        head = "fitted head"
        if method.prior_params.get("shading") and len(relief.landmarks):
            head = "photo-refined head"  # the fitted head refined by the photo's own shading (prior/shading.py)
        prior_name = f"prior ({head})" if relief.config.region == "face" else f"prior ({head} on a dome)"
        panels.append((prior_name, render_relief(*shown(im["prior"]), light=geometry.RENDER_LIGHT)))
        panels.append(("recovered detail (high-pass)", render_relief(*shown(im["detail"]), material="silver",
                                                                     light=geometry.RENDER_LIGHT, exaggerate=2.0)))
        panels.append(("fused relief", picture))
    panels.append(("height map", height_colormap(relief.heights, relief.mask)))
    panels += _lit_panels(small, small_mask)
    return contact_sheet(panels, columns=4 if len(panels) <= 12 else 5, cell_width=cell_width)


def _photo_method_sheet(relief: Relief, method, picture, cell_width: int, ordered) -> np.ndarray:
    """The sheet of image-match and rubbing: the photo, what the method made of it, the relief in the light."""
    from .render.colormap import height_colormap
    from .render.shade import render_relief
    from .render.sheet import contact_sheet

    im = relief.images
    panels = [("input (aligned)", im["input"]), *_parts_panels(relief)]
    if method.recovery == "image_match":
        panels += _grey_panels("shading under design light", im["relief_images"], relief.lights)
    else:
        panels += [("base layer (edge-preserving)", im["relit"][0]), ("detail layer", im["relit"][1])]
    small, small_mask = shown_size(*ordered, cell_width)  # rendered at the size shown
    if picture is None:
        picture = render_relief(small, small_mask, light=geometry.RENDER_LIGHT, background=PAPER)
    panels += [(f"{method.name} relief, gold", picture), ("height map", height_colormap(relief.heights, relief.mask))]
    panels += _lit_panels(small, small_mask)
    return contact_sheet(panels, columns=4, cell_width=cell_width)


def report(*, command: str, source, heights: np.ndarray, mask: np.ndarray | None, method: str, lights,
           width_to_depth: float, timings: dict[str, float], warnings: list[str], config: dict,
           scale: dict | None, extra: dict | None = None) -> dict:
    """``report.json``: the keys every relief-making command writes, then the command's own (``extra``).

    ``timings_s`` are seconds per stage; ``total_s`` is their sum (for ``make`` from the command line, the
    wall time from the process's start to this report); ``config`` is what was actually used.
    """
    h, w = heights.shape
    fg = heights[mask] if mask is not None and mask.any() else heights
    out = {
        "basrelief_version": __version__,
        "python": platform.python_version(),
        "command": command,
        "input": source,
        "method": method,
        "size": {"width": int(w), "height": int(h)},
        "depth_px": float(fg.max()) if fg.size else 0.0,
        "width_to_depth": float(width_to_depth),
        "height_png_scale": scale,
        "lights": np.asarray(lights, np.float64).round(6).tolist(),
        "timings_s": {k: round(float(v), 4) for k, v in timings.items()},
        "total_s": round(float(sum(timings.values())), 4),
        "warnings": list(warnings),
        "config": config,
    }
    out.update(extra or {})
    return out


def write_height_files(folder: Path, heights: np.ndarray, picture: np.ndarray, times: dict | None = None) -> dict:
    """The files every relief-making command writes: height.tiff, height.png (+ height.json), render.png.
    Returns the 16-bit PNG's scale (for the report); ``times`` gets each file's seconds, by name."""
    times = {} if times is None else times
    t = time.perf_counter()
    write_height_tiff(folder / "height.tiff", heights)
    t = _lap(times, "height.tiff", t)
    scale = write_height_png16(folder / "height.png", heights)
    t = _lap(times, "height.png", t)
    write_png(folder / "render.png", picture)
    _lap(times, "render.png", t)
    return scale


def _lap(times: dict, name: str, since: float) -> float:
    """Add the seconds since ``since`` to ``times[name]``; returns now."""
    now = time.perf_counter()
    times[name] = times.get(name, 0.0) + now - since
    return now


def write_solid_files(folder: Path, solid, cfg, times: dict, mesh: bool = True):
    """The files of a solid as ordered: ``render.png`` (its proof in gold under the paper's light; not
    written here, returned for the caller's other files), ``relief_mm.png`` and ``relief_mm.json`` (its top in
    mm, for CNC), and ``relief.stl`` unless ``mesh`` is off. Returns the top as a height field and where
    the solid is (for more pictures), the proof, and the report's entries."""
    from .export import export_solid, ordered_top, write_heightmap
    from .render.shade import render_relief

    t = time.perf_counter()
    ordered = ordered_top(solid)
    picture = render_relief(*ordered, material="gold", light=geometry.RENDER_LIGHT, background=PAPER)
    t = _lap(times, "render.png", t)
    extra = {"relief_mm": {**write_heightmap(solid, folder / "relief_mm.png"), "path": "relief_mm.png"},
             "clearance_mm": solid.clearance_mm, "mesh": None}
    t = _lap(times, "relief_mm.png", t)
    if mesh:
        stats = export_solid(solid, folder / "relief.stl", cfg, build_s=times.get("solid", 0.0))
        _lap(times, "relief.stl", t)
        extra["mesh"] = {**stats, "path": "relief.stl"}  # the file's final name, not the temporary folder's
    return ordered, picture, extra


def _write_sheet_later(path: Path, relief: Relief, picture: np.ndarray, ordered) -> Path:
    """The stage sheet written into a folder already made (write_png is atomic: a reader never sees half a PNG)."""
    return write_png(path, relief_sheet(relief, picture, ordered=ordered))


def _write(relief: Relief, folder, run: RunConfig, source: str | None, startup_s: float | None = None,
           started: float | None = None, sheet_later: bool = False) -> tuple[list[Path], dict, Callable | None]:
    from .export import relief_solid

    t0 = time.perf_counter()
    files: dict[str, float] = {}  # seconds per file, making its picture or mesh included
    with atomic_dir(folder, replaces=OUTPUT_NAMES) as tmp:
        # The solid as ordered (outline, rim, legends; a die as a die) is built once: its proof is
        # render.png, its top in mm is relief_mm.png, and relief.stl is made from it.
        # as `mesh` sizes height.tiff (shapes.standing), at the relief's width : depth ratio
        solid = relief_solid(relief.heights, None, run.export, width_to_depth=relief.config.width_to_depth)
        _lap(files, "solid", t0)
        ordered, picture, solid_extra = write_solid_files(tmp, solid, run.export, files, mesh=run.mesh)
        scale = write_height_files(tmp, relief.heights, picture, files)
        extra = {"npr": relief.config.use_npr, "affine_photo_to_height": np.asarray(relief.affine).tolist(),
                 "landmarks_photo_px": np.asarray(relief.landmarks).round(2).tolist(), **solid_extra}
        if relief.parts is not None:  # the portrait's parts found, with their areas in height-map pixels
            extra["parts"] = relief.parts.areas()
        if relief.config.method == "image-match":  # the lights its shading was designed for
            extra["design_lights"] = np.asarray(relief.lights, np.float64).round(6).tolist()
        later = None
        if run.sheet and sheet_later:  # the caller writes it once the rest is there (the web page's "done")
            later = partial(_write_sheet_later, Path(folder) / "sheet.png", relief, picture, ordered)
        elif run.sheet:
            t = time.perf_counter()
            write_png(tmp / "sheet.png", relief_sheet(relief, picture, ordered=ordered))
            _lap(files, "sheet.png", t)
        # The whole wall time: the process's start-up (interpreter, imports, reading the photo) when the
        # caller measured it, the stages, the outputs (report.json's own write, the last, excluded), and
        # "other": the time between them no stage counts, so the timings add up to the wall clock's.
        timings = {**({"startup": startup_s} if startup_s is not None else {}), **relief.timings,
                   "outputs": time.perf_counter() - t0}
        if started is not None:
            timings["other"] = max(0.0, time.perf_counter() - started - sum(timings.values()))
        extra["outputs_s"] = {k: round(v, 4) for k, v in files.items()}
        rep = report(command="make", source=source, heights=relief.heights, mask=relief.mask,
                     method=relief.config.method, lights=relief.lights, width_to_depth=relief.config.width_to_depth,
                     timings=timings, warnings=relief.warnings, config=run.to_dict(), scale=scale, extra=extra)
        write_json(tmp / "report.json", rep)
        names = sorted(p.name for p in tmp.iterdir())
    return [Path(folder) / n for n in names], rep, later


def write_outputs(relief: Relief, folder: str | Path, *, source: str | None = None, mesh: bool = True,
                  sheet: bool = True, export_config=None) -> list[Path]:
    """Write a relief's folder (see the module's docstring): all the files appear, or none do.
    ``export_config`` (the solid's outline and sizes) is the plain plaque unless given; its depth follows the
    relief's own width : depth ratio."""
    from .config import ExportConfig

    files = frozenset(name for name, wanted in (("mesh", mesh), ("sheet", sheet)) if wanted)
    return _write(relief, folder, RunConfig(relief.config, export_config or ExportConfig(), files), source)[0]


def make_folder(photo: str | Path, run: RunConfig, folder: str | Path, *, source: str | None = None,
                progress: Progress | None = None, started: float | None = None, max_pixels: int = MAX_PIXELS,
                sheet_later: bool = False, while_writing: Callable[[Relief], Any] | None = None) -> Folder:
    """The one path from a photo to its folder: read it, make its relief, write every file.

    ``progress(stage, done, total)`` is told each of :data:`STAGES` as it starts, then ``("done", n, n)``.
    ``started``: the ``time.perf_counter()`` at which the caller's process started (the command line
    gives it): the time from then until the photo is read is the report's ``startup`` timing.
    A photo of more than ``max_pixels`` is refused before it is decoded.

    For a caller that can show the rest before the stage sheet (the web page): ``sheet_later`` leaves
    ``sheet.png`` out of the folder as written and returns its writing as ``Folder.later``; ``while_writing(relief)``
    runs beside the files' writing (on another core) and its result is ``Folder.beside``.
    """
    n = len(STAGES)

    def stage(name: str, done: int, total: int) -> None:
        if progress is not None and name != "done":
            progress(name, done, n)

    framed, _, _ = framed_config(run.pipeline, run.pipeline.crop)  # the frame the method runs on
    # As reduced as the working frame allows (a large photo is mostly pixels the frame never samples).
    image, reduced = read_for_frame(photo, framed, max_pixels=max_pixels)
    startup_s = None if started is None else time.perf_counter() - started
    relief = in_photo_pixels(make_relief(image, run.pipeline, progress=stage), reduced)
    del image
    stage("outputs", n - 1, n)
    made_beside = beside(partial(while_writing, relief)) if while_writing is not None else None
    files, rep, later = _write(relief, folder, run, str(photo) if source is None else source, startup_s, started,
                               sheet_later=sheet_later)
    if progress is not None:
        progress("done", n, n)
    return Folder(relief=relief, files=files, report=rep, later=later,
                  beside=None if made_beside is None else made_beside.result())
