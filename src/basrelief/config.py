"""Every tunable parameter, one frozen dataclass per stage, defaults from the paper, validated once.

A parameter exists here and nowhere else: the command line and the web form are built from, or
checked against, these classes. Each class validates itself in ``__post_init__`` and raises
:class:`~basrelief.core.errors.ConfigError` with a message naming the parameter.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from .core.errors import ConfigError
from .variants import DEFAULT_REGION, OUTLINES, REGIONS, SHAPE_METHODS

# The one source of each of the paper's working constants.
WIDTH_TO_DEPTH = 50.0  # image width : relief depth (paper section 3.4)
FRAME_SIZE = (701, 841)  # (width, height) of the working frame, the paper's image size (section 6.5)
# The mesh's default simplification bound (mm): a hundredth of a millimetre is below what a printer's
# layer or a cutter's step resolves, and brings a 60 mm plaque from 1.19 M triangles (59 MB) to ~51 k (2.6 MB).
MAX_ERROR_MM = 0.01
COIN_RIM_MM = 1.5  # a coin's rim width when none is asked
FRAME_SIDE_LIMITS = (64, 2048)  # a working frame's side, at the doors (command line, batch, web)


def check(cond: bool, message: str) -> None:
    if not cond:
        raise ConfigError(message)


def positive(name: str, value: float) -> None:
    check(value > 0, f"{name} must be positive, got {value}")


@dataclass(frozen=True)
class CompressConfig:
    """3D depth to bas-relief (Sun et al. 2009 AHE, or gradient-domain attenuation)."""

    method: str = "ahe"  # "ahe" (Sun et al. 2009, the paper's) or "gradient"
    bins: int = 64  # AHE histogram bins over the foreground's height range (mapping is linear inside a bin)
    windows: tuple[int, ...] = (16, 32, 64, 128)  # AHE window sizes in pixels, averaged (multi-window)
    clip: float = 4.0  # AHE clip limit: largest local mapping slope as a multiple of the linear one (1 = linear)
    gradient_threshold: float = 5.0  # gradients steeper than this (pixel units) are silhouette jumps
    mix: float = 0.5  # weight of the equalised heights against the linearly scaled heights
    attenuation_alpha: float = 0.1  # gradient method: Fattal-style attenuation strength
    attenuation_beta: float = 0.9  # gradient method: attenuation exponent
    detail_boost: float = 0.0  # gradient method: unsharp-mask gain on slope detail finer than detail_sigma (0 = off)
    detail_sigma: float = 4.0  # gradient method: scale (pixels) of that detail

    def __post_init__(self):
        check(self.method in ("ahe", "gradient"), f"compression method must be 'ahe' or 'gradient', got {self.method!r}")
        positive("bins", self.bins)
        check(len(self.windows) > 0 and all(w >= 2 for w in self.windows), f"windows must be sizes >= 2, got {self.windows}")
        check(self.clip >= 1, f"clip must be >= 1 (1 = linear scaling), got {self.clip}")
        check(0 < self.attenuation_beta <= 1, f"attenuation_beta must be in (0, 1], got {self.attenuation_beta}")
        positive("attenuation_alpha", self.attenuation_alpha)
        check(self.detail_boost >= 0, f"detail_boost must be >= 0, got {self.detail_boost}")
        positive("detail_sigma", self.detail_sigma)
        check(0 <= self.mix <= 1, f"mix must be in [0, 1], got {self.mix}")
        positive("gradient_threshold", self.gradient_threshold)


@dataclass(frozen=True)
class SFSConfig:
    """Structure-preserving shape from shading (Worthington & Hancock family), paper section 3.4."""

    iterations: int = 3  # smooth-and-project iterations at the finest level; each coarser level doubles them
    levels: int = 3  # coarse-to-fine pyramid levels
    smoothing: float = 1.0  # spatial sigma (pixels) of the smoothing between projections
    kernel_sigma: float = 0.3  # final width of the robust kernel on normal differences (~radians)
    albedo: float = 1.0  # brightness of a surface facing the light: the cone is arccos(I / albedo)
    init_sigma: float = 2.0  # blur (pixels) of the image whose gradient gives the initial azimuths
    convexity: float = 0.01  # weight of the downhill-gradient azimuth against "face the viewer" at the start
    integration_tol: float = 1e-5  # relative residual where the normals' integration stops; see DETAIL_ONLY_TOL
    # Variational refinement from a prior height field (Horn 1990, shape/variational.py); runs when an init is given.
    # Measured on held-out ICT reliefs at 701x841 from the neutral template (bench_shape.py --roundtrip, bench_sfs_prior.py).
    refine_iterations: int = 2  # Levenberg-Marquardt steps per pyramid level (0 = use the prior only as given)
    refine_levels: int = 2  # pyramid levels of the refinement
    refine_smooth: float = 1e-2  # weight of the curvature term sum (Laplacian z)^2
    refine_prior: float = 1e-3  # weight of the tie to the prior heights: one image fixes only the slope along l
    refine_cg: int = 5  # conjugate-gradient iterations per linear solve
    refine_joint: bool = True  # several images: one surface fits them all (else one per image, then the mean)
    refine_side: int = 200  # the solve's finest level has its longer side at most this (pixels); detail comes from the cones

    def __post_init__(self):
        positive("iterations", self.iterations)
        positive("levels", self.levels)
        positive("smoothing", self.smoothing)
        positive("kernel_sigma", self.kernel_sigma)
        positive("albedo", self.albedo)
        check(self.init_sigma >= 0, f"init_sigma must be >= 0, got {self.init_sigma}")
        check(self.convexity >= 0, f"convexity must be >= 0, got {self.convexity}")
        check(0 < self.integration_tol < 1, f"integration_tol must be in (0, 1), got {self.integration_tol}")
        check(isinstance(self.refine_iterations, int) and self.refine_iterations >= 0,
               f"refine_iterations must be a whole number >= 0, got {self.refine_iterations}")
        positive("refine_levels", self.refine_levels)
        check(self.refine_smooth >= 0, f"refine_smooth must be >= 0, got {self.refine_smooth}")
        positive("refine_prior", self.refine_prior)
        positive("refine_cg", self.refine_cg)
        check(isinstance(self.refine_joint, bool), f"refine_joint must be true or false, got {self.refine_joint!r}")
        check(isinstance(self.refine_side, int) and self.refine_side >= 8,
              f"refine_side must be a whole number of pixels >= 8, got {self.refine_side}")


@dataclass(frozen=True)
class PSConfig:
    """Photometric stereo (paper section 5) and the salient-feature enhancement after it."""

    enhance: float = 1.0  # strength of the enhancement of salient features (0 = off)
    enhance_sigma: float = 4.0  # scale (pixels) of the base that enhancement boosts detail against
    shadow: float = 0.02  # with more than 3 lights, observations darker than this are left out as shadow

    def __post_init__(self):
        check(self.enhance >= 0, f"enhance must be >= 0, got {self.enhance}")
        positive("enhance_sigma", self.enhance_sigma)
        check(0 <= self.shadow < 1, f"shadow must be in [0, 1), got {self.shadow}")


@dataclass(frozen=True)
class ImageMatchConfig:
    """Reliefs as images (Alexa & Matusik 2010, ref. [5]): shading under the design light(s) matches the
    photo's gradients, within the depth bound (shape/image_match.py)."""

    lights: tuple[tuple[float, float, float], ...] = ((0.0, 0.5, 1.0),)  # design lights (the paper's gold light)
    compress: float = 0.0  # gradient compression sign(g) log(1 + a|g|) / a (0 = off): fewer edges spend the depth,
    # at the cost of the likeness (measured in bench_methods.py)
    height_weight: float = 1e-12  # mu of mu ||h||^2, per pixel at 701 wide; larger: more contrast, less likeness
    smooth_weight: float = 1e-3  # weight of ||Lap h||^2: no ripples at the frequencies central differences cannot see
    iterations: int = 1  # linearised solves; more re-linearise the radiance at the last heights (Gauss-Newton),
    # which at 50:1 spends depth on ramps the light cannot see (measured), so one is the default
    tol: float = 1e-4  # conjugate gradients' relative residual
    max_iter: int = 8  # conjugate-gradient iterations per solve (0: the preconditioner's mirrored-frame solve)

    def __post_init__(self):
        check(len(self.lights) >= 1 and all(len(l) == 3 for l in self.lights),
              f"design lights are one or more X,Y,Z, got {self.lights!r}")
        for l in self.lights:
            check(all(math.isfinite(v) for v in l) and l[2] > 0,
                  f"a design light must be finite and shine from in front (z > 0), got {l}")
        check(self.compress >= 0, f"compress must be >= 0, got {self.compress}")
        positive("height_weight", self.height_weight)
        check(self.smooth_weight >= 0, f"smooth_weight must be >= 0, got {self.smooth_weight}")
        check(isinstance(self.iterations, int) and self.iterations >= 1, f"iterations must be >= 1, got {self.iterations}")
        check(0 < self.tol < 1, f"tol must be in (0, 1), got {self.tol}")
        check(isinstance(self.max_iter, int) and self.max_iter >= 0, f"max_iter must be a whole number >= 0, got {self.max_iter}")


@dataclass(frozen=True)
class RubbingConfig:
    """Restoration from a rubbing (Li et al. 2012, ref. [6]): edge-preserving base layer + detail layer
    (shape/rubbing.py)."""

    raised: str = "bright"  # which tone is nearer: "bright" (a photo) or "dark" (a rubbing's ink on raised stone)
    base_sigma: float = 0.015  # bilateral smoothing's spatial sigma / frame width: the base layer's scale
    base_range: float = 0.1  # bilateral range sigma (grey levels): edges stronger than this stay in the base
    base_passes: int = 2  # bilateral passes (each smooths the last)
    detail_compress: float = 20.0  # detail gradients compressed sign(g) log(1 + a|g|) / a before integration
    detail_weight: float = 0.5  # the detail relief's depth / the base relief's depth

    def __post_init__(self):
        check(self.raised in ("bright", "dark"), f"raised must be 'bright' or 'dark', got {self.raised!r}")
        check(0 < self.base_sigma <= 0.2, f"base_sigma must be in (0, 0.2], got {self.base_sigma}")
        positive("base_range", self.base_range)
        check(isinstance(self.base_passes, int) and 1 <= self.base_passes <= 8,
              f"base_passes must be 1 to 8, got {self.base_passes}")
        check(self.detail_compress >= 0, f"detail_compress must be >= 0, got {self.detail_compress}")
        check(0 <= self.detail_weight <= 10, f"detail_weight must be in [0, 10], got {self.detail_weight}")


@dataclass(frozen=True)
class PriorConfig:
    """The fused method: a landmark-fitted face prior gives the relief's low frequencies and its finest band,
    shape recovery the detail between: fused = lowpass(prior) + (prior - finepass(prior))
    + detail_gain * (finepass(recovered) - lowpass(recovered))."""

    source: str = "fitted"  # "template": the mean template head warped onto the landmarks (relighting and prior);
    # "fitted": the ICT face fitted to this person's landmarks, posed, for both; "landmarks": the landmarks' own z
    compress: bool = True  # "landmarks" source: compress the interpolated z like the training data (AHE)
    sigma: float = 0.01  # low-pass sigma / frame width (7 px at 701); best of 0.005-0.05 on ICT faces (bench_prior)
    detail_gain: float = 1.0  # weight of the recovered detail on the prior's low-pass
    # Below this sigma / frame width (5 px at 701) the detail is the prior's, not the recovery's: there the shaded
    # relief images carry the mapping's blur, and the prior refined by the photo's shading lies closer to the truth
    # (tuning faces, fused detail r 0.733 at 5 px against 0.722 at 3). 0 = the recovery's whole band. Issue 15.
    fine_sigma: float = 0.0071
    sfs_start: bool = False  # shape from shading starts from the prior's low-pass (variational refinement)
    # The fitted head's depth refined by the photo's own shading before it is compressed (prior/shading.py): its
    # features where the photo shows them. Tuning faces 6104-6109, neutral: detail r 0.660 -> 0.744, convexity
    # 92.7% -> 95.1%. Used with source "fitted" where the photo shows a face.
    shading: bool = True

    @property
    def photo_refined(self) -> bool:
        """Whether a face's fitted head is refined by the photo's shading (with no face there is no fitted head)."""
        return self.shading and self.source == "fitted"

    def __post_init__(self):
        check(self.source in ("template", "fitted", "landmarks"),
              f"prior source must be 'template', 'fitted' or 'landmarks', got {self.source!r}")
        check(isinstance(self.compress, bool), f"prior compress must be true or false, got {self.compress!r}")
        check(0 < self.sigma <= 1, f"prior sigma must be in (0, 1] (a fraction of the frame width), got {self.sigma}")
        check(0 <= self.detail_gain <= 10, f"prior detail_gain must be in [0, 10], got {self.detail_gain}")
        check(isinstance(self.shading, bool), f"prior shading must be true or false, got {self.shading!r}")
        check(0 <= self.fine_sigma < self.sigma,
              f"prior fine_sigma must be in [0, sigma) (a fraction of the frame width), got {self.fine_sigma}")


LEGEND_STYLES = ("raised", "incuse")
BORDERS = ("none", "beads", "denticles", "line")
FIELDS = ("flat", "basin")


@dataclass(frozen=True)
class DesignConfig:
    """What a mint sets around a coin's portrait: legends on the arcs inside the rim, a border, the field.

    Sizes are in mm; None takes the size :mod:`basrelief.design.layout` derives from the coin's diameter.
    """

    legend: str = ""  # follows the top arc inside the rim, letters' feet towards the centre
    legend_bottom: str = ""  # follows the bottom arc, reading upright (an exergue, a date)
    legend_mm: float | None = None  # the capitals' height
    legend_style: str = "raised"  # raised letters, or incuse (sunk into the field)
    legend_font: str = ""  # a TTF/OTF file; "" = the bundled Roman capitals (Quattrocento, OFL)
    border: str = "none"  # beads, denticles or a line inside the rim
    field: str = "flat"  # flat, or basin: dished, lowest at the centre, as mints strike large coins
    inscription: tuple[str, ...] = ()  # lines set straight in the portrait's place (a reverse: ONE DOLLAR, 2026)

    def __post_init__(self):
        check(self.legend_style in LEGEND_STYLES,
              f"legend_style must be one of {', '.join(LEGEND_STYLES)}, got {self.legend_style!r}")
        check(self.border in BORDERS, f"border must be one of {', '.join(BORDERS)}, got {self.border!r}")
        check(self.field in FIELDS, f"field must be one of {', '.join(FIELDS)}, got {self.field!r}")
        check(self.legend_mm is None or 0 < self.legend_mm < 1e6,
              f"legend_mm must be positive, got {self.legend_mm}")
        for text in (self.legend, self.legend_bottom, *self.inscription):
            check(isinstance(text, str) and "\n" not in text, f"a legend or inscription must be one line of text, "
                                                               f"got {text!r}")

    @property
    def legends(self) -> bool:
        return bool(self.legend.strip() or self.legend_bottom.strip())

    @property
    def coin_only(self) -> bool:
        """Legends, a border or a basin: parts of a coin's rings."""
        return self.legends or self.border != "none" or self.field != "flat"

    @property
    def plain(self) -> bool:
        """Nothing to set: the portrait alone on a flat field."""
        return not self.coin_only and not any(t.strip() for t in self.inscription)


SIZE_MM = {"rectangle": 60.0, "ellipse": 60.0, "coin": 38.6}  # each outline's size when none is asked (a coin: a
# silver dollar's 38.6 mm)
MARGIN_MM = 0.5  # the gap a plain coin leaves between the portrait and its rim, or a framed plaque inside its frame
GRID_CELLS = 8192  # the finest top grid across a solid: finer is gigabytes of triangles, not a finer coin


@dataclass(frozen=True)
class ExportConfig:
    """Height field to a solid for a mint, a CNC router or a slicer (sizes in millimetres).

    The relief's depth follows the run's width : depth ratio (:attr:`PipelineConfig.width_to_depth`, or ``basrelief
    mesh --ratio``), given to :func:`basrelief.export.relief_solid` beside this config, unless ``depth_mm`` is set.
    """

    shape: str = "rectangle"  # an outline of basrelief.variants.OUTLINES: rectangle, ellipse (medal, cameo), coin
    size_mm: float | None = None  # a rectangle's or an ellipse's width (its height follows the relief's aspect), a
    # coin's diameter; None: SIZE_MM's for the outline
    depth_mm: float | None = None  # highest relief above the field; None: the size / the run's width : depth ratio
    base_mm: float = 2.0  # solid below the field
    rim_mm: float | None = None  # the rim's width: a coin's (None: COIN_RIM_MM), a plaque's raised frame (None: none)
    rim_height_mm: float | None = None  # rim above the field; None: the relief depth (protects it)
    blend_mm: float = 0.5  # heights fade to the field over this distance inside the mask's silhouette (0: a step)
    die: bool = False  # the mirrored, incuse negative for striking
    # the top simplified while no grid point moves more than this (mm); 0 or None: every grid triangle
    max_error_mm: float | None = MAX_ERROR_MM
    triangles: int | None = None  # decimate to this many triangles
    design: DesignConfig = DesignConfig()  # a coin's legends, border and field

    def __post_init__(self):
        check(self.shape in OUTLINES, f"shape must be one of {', '.join(OUTLINES)}, got {self.shape!r}")
        check(self.base_mm > 0 and self.base_mm < 1e6, f"base_mm must be positive (and finite), got {self.base_mm}")
        for name in ("size_mm", "depth_mm", "rim_height_mm", "rim_mm"):
            v = getattr(self, name)
            check(v is None or (v > 0 and v < 1e6), f"{name} must be positive (and finite), got {v}")
        v = self.max_error_mm
        check(v is None or (v >= 0 and v < 1e6), f"max_error_mm must be 0 (no simplification) or positive, got {v}")
        check(self.blend_mm >= 0, f"blend_mm must be >= 0, got {self.blend_mm}")
        check(self.triangles is None or int(self.triangles) >= 100,
               f"triangles must be at least 100, got {self.triangles}")
        check(isinstance(self.die, bool), f"die must be true or false, got {self.die!r}")
        check(self.shape == "coin" or not self.design.coin_only,
              f"legends, borders and a basin field are set inside a coin's rim; a {self.shape} has none "
              "(use shape coin)")
        if self.shape == "coin":
            check(self.across_mm / 2 - self.rim_width_mm - MARGIN_MM > 0,
                   f"a {self.across_mm:g} mm coin leaves no room inside a {self.rim_width_mm:g} mm rim "
                   f"and a {MARGIN_MM:g} mm margin")

    @property
    def rim_width_mm(self) -> float:
        """The rim's width: as given, else a coin's :data:`COIN_RIM_MM`; 0 for a plaque without a frame."""
        if self.rim_mm is not None:
            return self.rim_mm
        return COIN_RIM_MM if self.shape == "coin" else 0.0

    @property
    def across_mm(self) -> float:
        """The solid's size across, which the depth ratio refers to: a coin's diameter, else the width."""
        return self.size_mm if self.size_mm is not None else SIZE_MM[self.shape]

    def relief_depth_mm(self, width_to_depth: float = WIDTH_TO_DEPTH) -> float:
        """The relief's highest point above the field: ``depth_mm``, else the size across / ``width_to_depth``."""
        return self.depth_mm if self.depth_mm is not None else self.across_mm / width_to_depth


def replace(cfg, **changes):
    """``dataclasses.replace`` that re-validates (frozen dataclasses validate in ``__post_init__``)."""
    return dataclasses.replace(cfg, **changes)


def to_dict(cfg) -> dict[str, Any]:
    """A config as plain JSON-able data, for report.json."""
    return dataclasses.asdict(cfg)


@dataclass(frozen=True)
class PipelineConfig:
    """The whole method (paper Fig. 1b): which route, and every stage's own parameters."""

    method: str = "fused"  # a name of basrelief.variants.SHAPE_METHODS: fused (face prior + SFS detail), sfs, ps
    use_npr: bool = True  # False gives the paper's previous method (Wu et al., CAD 2013), for comparison
    width_to_depth: float = WIDTH_TO_DEPTH  # image width : relief depth (paper: 50:1)
    alignment: str = "dense"  # "similarity": eyes + nose tip only (the paper's); "dense": the template is also
    # warped onto all 468 landmarks of the photo
    region: str = DEFAULT_REGION  # a name of basrelief.variants.REGIONS: face, head or bust
    size: tuple[int, int] = FRAME_SIZE  # (width, height) of the working frame, pixels (the paper's 701x841)
    face_index: str | int = "largest"  # which face when there are several: "largest" or an index, largest first
    require_face: bool = False  # no face found: fail (exit 4) instead of making the relief of the main subject
    crop: tuple[float, float, float, float] | None = None  # the part of the working frame the relief holds, x, y, w, h
    # as fractions of it (relief/framing.py); None: all of it
    edge_slope: float = 0.45  # a portrait's largest slope (height per pixel) where it meets the field: no cliff;
    # 24 degrees at 50:1. 0.25 capped the jaw and cheeks too (held-out busts: face curvature 0.838 -> 0.904), and
    # with the roll below 0.45 beat 0.35 (tuning seeds 6101-6103: head curvature 0.857 -> 0.867, face detail
    # 0.745 -> 0.773, before bounded_edge's 1.5 px blur was put back; 0.868 and 0.768 with it)
    edge_roll: float = 12.0  # px: the relief rolls over into that ramp across this (a sigma), as a head curves
    # away, not at a ridge (shape.edge.bounded_edge)
    sfs: SFSConfig = field(default_factory=SFSConfig)
    ps: PSConfig = field(default_factory=PSConfig)
    prior: PriorConfig = field(default_factory=PriorConfig)  # method "fused" only
    image_match: ImageMatchConfig = field(default_factory=ImageMatchConfig)  # method "image-match" only
    rubbing: RubbingConfig = field(default_factory=RubbingConfig)  # method "rubbing" only

    def __post_init__(self):
        check(self.method in SHAPE_METHODS, f"method must be one of {', '.join(SHAPE_METHODS)}, got {self.method!r}")
        check(self.width_to_depth > 0 and self.width_to_depth < 1e6,
               f"width:depth ratio must be positive and finite, got {self.width_to_depth}")
        check(0 < self.edge_slope <= 10, f"edge_slope must be in (0, 10], got {self.edge_slope}")
        check(0 <= self.edge_roll <= 100, f"edge_roll must be in [0, 100] px, got {self.edge_roll}")
        check(self.alignment in ("similarity", "dense"), f"alignment must be 'similarity' or 'dense', got {self.alignment!r}")
        check(self.region in REGIONS, f"region must be one of {', '.join(REGIONS)}, got {self.region!r}")
        check(isinstance(self.size, tuple) and len(self.size) == 2
              and all(isinstance(v, int) and not isinstance(v, bool) and v >= 16 for v in self.size),
              f"the working frame's size must be a (width, height) tuple of at least 16x16 pixels, got {self.size!r}")
        check(self.face_index == "largest" or (isinstance(self.face_index, int) and self.face_index >= 0),
               f"face must be 'largest' or an index >= 0, got {self.face_index!r}")
