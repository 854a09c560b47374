"""The paper's method, stage after stage: photo -> face frame -> NPR -> relit images -> relief images ->
shape -> height field. Each stage is a function of the sub-packages; this module only composes them,
times them and keeps their pictures (Wu et al., Fig. 1b).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace

import numpy as np

from ..core import geometry
from ..core.concurrency import beside
from ..config import WIDTH_TO_DEPTH, PipelineConfig
from ..core.errors import ConfigError
from ..core.stages import Progress, StageRecorder
from .framing import crop_relief, framed_config
from ..variants import ShapeMethod, shape_method
from .locate import Located, in_photo, locate

STAGES = ("face", "subject", "align", "npr", "relight", "mapping", "shape")


@dataclass
class Relief:
    """Everything a run produced: the height field and what it was made from.

    heights : (H, W) float32, pixel units, 0 on the background, ``W / width_to_depth`` at its highest.
    normals : (H, W, 3) float32 unit normals of ``heights``, made when first asked for (no door's output needs
        them: 16 ms of a relief's CPU at 701x841 saved; bench/README.md, "Speed (issue 30), stop 44").
    mask : (H, W) bool, what the relief holds: the face, or the whole subject (head, hair, shoulders, an animal).
    images : each stage's picture by name (grey (H, W) in [0, 1], or a stack (k, H, W) for the lights).
    lights : (k, 3) the light of each relit / relief image.
    landmarks : (468, 3) in input-photo pixels ((0, 3) when no face was found); ``affine`` (2x3) maps
        input-photo pixels to height-map pixels.
    parts : the portrait's parts in height-map pixels (:class:`~basrelief.face.parts.Parts`); None without a face.
    """

    heights: np.ndarray
    mask: np.ndarray
    images: dict[str, np.ndarray]
    lights: np.ndarray
    timings: dict[str, float]
    landmarks: np.ndarray
    affine: np.ndarray
    config: PipelineConfig
    warnings: list[str] = field(default_factory=list)
    parts: object | None = None

    @property
    def depth(self) -> float:
        return float(self.heights[self.mask].max()) if self.mask.any() else 0.0

    @functools.cached_property
    def normals(self) -> np.ndarray:
        return geometry.height_to_normals(self.heights)


def _as_rgb(image: np.ndarray) -> np.ndarray:
    try:
        a = np.asarray(image, dtype=np.float32)
    except (TypeError, ValueError):
        raise ConfigError("an image must be an array of numbers in [0, 1]") from None
    if a.ndim == 2:
        return np.repeat(a[..., None], 3, axis=-1)
    if a.ndim == 3 and a.shape[-1] == 3:
        return a
    raise ConfigError(f"an image is (H, W) grey or (H, W, 3) colour, got shape {a.shape}")


def make_relief(image: np.ndarray, config: PipelineConfig | None = None, progress: Progress | None = None) -> Relief:
    """Make the bas-relief of a photograph (float in [0, 1], grey or RGB): of its face, head or bust
    (``config.region``), or of its main subject when it shows no face; of the part of the working frame
    ``config.crop`` asks for, when it asks (:mod:`basrelief.relief.framing`).

    Raises :class:`~basrelief.core.errors.FaceNotFoundError` when there is nothing to sculpt (a blank image),
    or when no face is found and ``config.require_face`` is set.

    The caller's thread settings are its own: the doors (``basrelief make``, the batch's workers, the web page's
    jobs) hold BLAS to one thread around it (:func:`~basrelief.core.concurrency.parts_own_the_cores`); a library
    caller may do the same.
    """
    cfg = config or PipelineConfig()
    if cfg.crop is None:
        return _make_relief(image, cfg, progress)
    # Framed: the method runs on a frame scaled so that the crop's box is the working size, then the box is cut.
    framed, size, warning = framed_config(cfg, cfg.crop)
    relief = _make_relief(image, replace(framed, crop=None), progress)
    return replace(crop_relief(relief, cfg.crop, cfg.width_to_depth, size, warning), config=cfg)


def _make_relief(image: np.ndarray, cfg: PipelineConfig, progress: Progress | None) -> Relief:
    """The relief of ``image`` in ``cfg``'s working frame: the subject located, then the method's route."""
    method = shape_method(cfg.method)
    rgb = np.clip(np.nan_to_num(_as_rgb(image)), 0.0, 1.0)
    rec = StageRecorder(list(STAGES), progress)
    warnings: list[str] = []
    where = locate(rgb, cfg, method, rec, warnings)
    heights, mask, lights = ROUTES[_route(method)](where, method, cfg, rec)
    rec.done()
    landmarks, affine = in_photo(where.landmarks, where.affine, where.turn, where.photo_shape)
    return Relief(heights=heights, mask=mask, images=rec.images, lights=lights,
                  timings=rec.timings, landmarks=landmarks, affine=affine, config=cfg, warnings=warnings,
                  parts=where.parts)


def _route(method: ShapeMethod) -> str:
    """Which way a method goes from the located subject: the paper's front end, or the photo itself."""
    return "relit" if method.relit else method.recovery


def _relit_relief(where: Located, method: ShapeMethod, cfg: PipelineConfig, rec: StageRecorder):
    """The paper's route (Fig. 1b): NPR, relighting to the method's lights, the mapping networks, shape recovery;
    with a prior (``fused``), its low frequencies and finest band fused with the recovered detail."""
    from ..mapping import map_images
    from ..prior.relief import fuse, relief_prior
    from ..shape import heights_from_lattice, images_from_lattice, lattice_to_grid, recover
    from .frontend import match_tone, relight_to

    frame, lights = where.frame, method.lights()
    # What the relief's last steps need of the frame alone, made beside the rest: the tail after the recovery
    # runs on one core.
    ramp = beside(lambda: _edge_ramp(frame.mask, where))
    # Where the fused relief keeps less of the prior's and the recovery's finer bands (see the fuse below).
    own_bands = beside(lambda: _fine_bands(where, cfg)) if method.prior else None
    # The prior's compression needs only the frame: it is made beside the relighting, the mapping and the recovery.
    prior_made = None
    if method.prior:
        covered = None if where.parts is None else where.parts.over_skin()
        prior_made = beside(lambda: relief_prior(frame, where.frame_points, where.aligned, size=cfg.size,
                                                 region=cfg.region, width_to_depth=cfg.width_to_depth,
                                                 covered=covered, **method.prior_params))
    with rec.stage("npr"):  # begun beside the align stage: what is timed here is what was left of it
        toned = match_tone(where.abstraction.result(), frame)
        rec.keep("npr", toned)
    with rec.stage("relight"):
        relit = relight_to(toned, frame, lights, cfg)
        rec.keep("relit", relit)
    stride = method.stride  # the networks and the recovery on this lattice of the frame (shape.lattice)
    lattice = frame.mask[::stride, ::stride]
    with rec.stage("mapping"):
        # the lights' networks together, on all cores
        coarse = method.mapping_stride
        mapped = map_images(relit, frame.mask, method.networks, stride=coarse)
        if coarse != stride:  # the networks on a coarser lattice than the recovery's: their images brought to its
            mapped = images_from_lattice(mapped, frame.mask[::coarse, ::coarse], coarse, frame.mask.shape)
        rec.keep("relief_images", mapped if stride == 1 else
                 np.stack([lattice_to_grid(m, stride, frame.mask.shape) for m in mapped]))
    # The strands beside the recovery, which leaves a core free; not beside the abstraction, the relighting or the
    # networks, which fill both (bench/README.md, "Speed (issue 30), stop 46").
    strands = beside(lambda: _strands(where, cfg)) if cfg.hair == "carved" and where.parts is not None else None
    with rec.stage("shape"):
        start = _sfs_start(prior_made, method, cfg) if method.prior else None
        if start is not None and stride > 1:  # heights in the lattice's pixels
            start = start[::stride, ::stride] / np.float32(stride)
        heights = recover(list(mapped), lights, lattice, method.recovery, width_to_depth=cfg.width_to_depth,
                          init=start, **method.recovery_params)
        if stride > 1:
            heights = heights_from_lattice(heights, lattice, frame.mask, stride, cfg.width_to_depth)
        if method.prior:
            prior, known = prior_made.result()
            recovered_fine, detail_gain = own_bands.result()
            heights, detail = fuse(heights, prior, frame.mask, prior_mask=known, width_to_depth=cfg.width_to_depth,
                                   recovered_fine=recovered_fine, detail_gain=detail_gain)
            rec.keep("prior", prior)  # height fields (pixel units), not greys
            rec.keep("detail", detail)
        if strands is not None:
            heights = heights + strands.result()
        heights = _finished(heights, frame.mask, where, cfg, ramp.result())
    return heights, frame.mask, lights


# The soft edge, a share of the frame's width, of the parts over which the fused relief keeps other bands
# (_fine_bands).
PART_SOFT = 0.006


def _fine_bands(where: Located, cfg: PipelineConfig) -> tuple[np.ndarray | float, np.ndarray | float]:
    """``fuse``'s ``(recovered_fine, detail_gain)`` for the relief of ``where``, each a weight in [0, 1] for the
    whole frame or per pixel (bench/README.md, "The finest band over a dome" and "Accessories as geometry"):

    * the finest band is the recovery's where the prior is a dome with none of its own: everywhere for a subject
      with no face; over the clothes, where the prior's finest band is only the compression's bins (rings of ripples
      across a bust's chest) and the recovery's holds the cloth's folds;
    * over the hair and a beard neither finer band: their form is their mass's (prior.masses), their texture the
      strands' (``_strands``). The prior's band there is a mass's, with little of its own (over a beard, the chin's
      folds under it: kept, the beard's convexity 0.776 against 0.842 on the tuning faces), and the recovery's is the
      photo's strands of colour read as grooves and bumps (crumpled lumps under the strands; over a beard, with its
      jaw grown out under it, convexity 0.771 against 0.842). So there the finest band is handed to the recovery,
      and the recovery's detail, that band with it, has a gain of 0.
    Headwear keeps the recovery's detail: a cap's badge, its seams and its braid are the photo's to give.
    """
    from ..face.parts import BEARD, CLOTHES, HAIR

    if where.frame_points is None:
        return 1.0, 1.0
    hair, beard, cloth = (_soft_part(where, cfg, part) for part in (HAIR, BEARD, CLOTHES))
    carved = np.maximum(hair, beard)
    return np.maximum(carved, cloth), 1.0 - carved


def _soft_part(where: Located, cfg: PipelineConfig, part: int) -> np.ndarray | float:
    """The parts map's ``part`` as a weight in [0, 1] with a soft edge (:data:`PART_SOFT`) on the frame's mask, or 0
    where the map has none."""
    from ..core.numerics import gaussian

    if where.parts is None:
        return 0.0
    found = np.asarray(where.parts.labels) == part
    if not found.any():
        return 0.0
    return np.clip(gaussian(found.astype(np.float32), PART_SOFT * cfg.size[0]) * where.frame.mask, 0.0, 1.0)


def _strands(where: Located, cfg: PipelineConfig) -> np.ndarray:
    """The hair's and the beard's strands (:func:`~basrelief.prior.strands.carved_strands`) for the relief of
    ``where``, at the depth its ratio gives the frame: (H, W) float32 heights to add, 0 off them."""
    from ..face.parts import BEARD, HAIR, face_axes
    from ..prior.masses import OUTLINE_SOFT, smoothed
    from ..prior.strands import carved_strands

    axes = face_axes(where.frame_points)
    labels = np.asarray(where.parts.labels)
    region = smoothed((labels == HAIR) | (labels == BEARD), OUTLINE_SOFT * axes.unit) & where.frame.mask
    return carved_strands(where.aligned, region, axes.origin, axes.up, axes.unit, cfg.size[0] / cfg.width_to_depth)


def _sfs_start(prior_made, method: ShapeMethod, cfg: PipelineConfig) -> np.ndarray | None:
    """Where shape from shading starts when the preset's ``sfs_start`` asks it to start from the prior (then it
    waits for the prior): the prior's low frequencies (its finer kinks, the compression's bins, are no detail to
    keep) at the paper's 50:1 the relief images stand for, whatever the ratio asked for; else None."""
    start_sigma = method.prior_params.get("sfs_start")
    if not start_sigma or method.recovery != "sfs":
        return None
    from ..prior.relief import masked_lowpass

    prior, known = prior_made.result()
    low = masked_lowpass(prior, known, start_sigma * cfg.size[0])
    return np.where(known, low * np.float32(cfg.width_to_depth / WIDTH_TO_DEPTH), np.nan)


def _image_match_relief(where: Located, method: ShapeMethod, cfg: PipelineConfig, rec: StageRecorder):
    """Reliefs as images (paper Fig. 13, [5]): the whole frame designed so that its shading under the design lights
    is the aligned photo. The stage pictures stand in for the relit and relief images: the target and what the
    relief shows."""
    from ..shape import recover
    from ..shape.image_match import radiance

    aligned, mask = where.aligned, where.held
    with rec.stage("npr"):
        rec.keep("npr", aligned)  # no NPR: the method takes the photograph as it is
    lights = np.stack([geometry.unit(l) for l in cfg.design_lights])
    with rec.stage("relight"):
        rec.keep("relit", np.stack([aligned] * len(lights)))  # the picture each design light is to show
    with rec.stage("shape"):
        heights = recover([aligned] * len(lights), lights, mask, "image_match", width_to_depth=cfg.width_to_depth)
    rec.keep("relief_images", np.stack([np.clip(radiance(heights.astype(np.float64), l), 0, 1) for l in lights]
                                       ).astype(np.float32))
    return heights, mask, lights


def _rubbing_relief(where: Located, method: ShapeMethod, cfg: PipelineConfig, rec: StageRecorder):
    """Restoration from a rubbing (paper Fig. 13, [6]): the aligned photo as a rubbing, what the relief holds
    restored as a base layer and a detail layer (shown as the relit and relief images)."""
    from ..shape import recover
    from ..shape.rubbing import rubbing_layers

    aligned, mask = where.aligned, where.held
    lights = np.zeros((0, 3))
    with rec.stage("npr"):
        rec.keep("npr", aligned)  # no NPR: the method takes the photograph as it is
    with rec.stage("shape"):
        layers = rubbing_layers(aligned, mask)
        rec.keep("relit", np.stack([layers.base, np.clip(layers.detail * 2.0 + 0.5, 0, 1)]))  # the two layers
        heights = recover([aligned], lights, mask, "rubbing", width_to_depth=cfg.width_to_depth)
        heights = _finished(heights, mask, where, cfg)
    rec.keep("relief_images", rec.images["relit"])
    return heights, mask, lights


#: Each method's route from the located subject to its heights, mask and lights (:func:`_route`).
ROUTES = {"relit": _relit_relief, "image_match": _image_match_relief, "rubbing": _rubbing_relief}


def _finished(heights: np.ndarray, mask: np.ndarray, where: Located, cfg: PipelineConfig, ramp=None) -> np.ndarray:
    """The relief as the user asked it: the glasses' frames standing on it (``glasses`` keep), and meeting the field
    with a bounded slope where a silhouette bounds it, at the exact width : depth ratio. ``ramp``: the edge's
    (:func:`_edge_ramp`), when the caller has made it."""
    if where.glasses is None or cfg.glasses != "keep":
        return _strikeable(heights, mask, cfg, ramp) if where.silhouette else heights
    from ..shape.scale import scale_to_ratio
    from .accessories import raised_frames

    heights = raised_frames(heights, where.glasses, mask, heights.shape[1] / cfg.width_to_depth)
    return _strikeable(heights, mask, cfg, ramp) if where.silhouette else scale_to_ratio(heights, mask,
                                                                                         cfg.width_to_depth)


def _edge_ramp(mask: np.ndarray, where: Located):
    """The ramp of the bounded edge :func:`_strikeable` gives a relief on ``mask``, or None where no silhouette
    bounds it: it depends on the mask alone (:func:`~basrelief.shape.edge.edge_ramp`)."""
    from ..shape.edge import edge_ramp

    return edge_ramp(mask) if where.silhouette else None


def _strikeable(heights: np.ndarray, mask: np.ndarray, cfg: PipelineConfig, ramp=None) -> np.ndarray:
    """The relief meeting the flat field with a bounded slope (no cliff at the silhouette: a die can strike
    it), at the exact width:depth ratio again; ``ramp``, the edge's of ``mask`` (:func:`_edge_ramp`), or None."""
    from ..shape.edge import bounded_edge
    from ..shape.scale import scale_to_ratio

    return scale_to_ratio(bounded_edge(heights, mask, ramp=ramp), mask, cfg.width_to_depth)
