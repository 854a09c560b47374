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

from .core import geometry
from .core.errors import ConfigError
from .variants import DEFAULT_REGION, OUTLINES, REGIONS, SHAPE_METHODS

# The one source of each of the paper's working constants.
WIDTH_TO_DEPTH = 50.0  # image width : relief depth (paper section 3.4)
FRAME_SIZE = (701, 841)  # (width, height) of the working frame, the paper's image size (section 6.5)
from .core.imageio import MAX_PIXELS  # noqa: F401  (the limit the doors publish)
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
class LoadConfig:
    """Reading the photograph."""

    max_pixels: int = MAX_PIXELS  # refuse larger inputs before decoding them

    def __post_init__(self):
        positive("max_pixels", self.max_pixels)


@dataclass(frozen=True)
class NPRConfig:
    """NPR abstraction of the face (paper section 4): lines per pyramid level, cleaned, mixed 50:50."""

    levels: int = 3  # pyramid levels (full, 1/2, 1/4...), averaged
    flow_method: str = "tensor"  # "tensor" (smoothed structure tensor) or "etf" (Kang's iterated ETF)
    flow_sigma: float = 3.0  # coherence scale of the flow (pixels of each level)
    pre_sigma: float = 1.0  # pre-smoothing before the gradient
    sigma_c: float = 1.0  # FDoG centre scale across the flow: line width (Kang: 1.0)
    rho: float = 0.99  # FDoG surround weight: noise rejection (Kang: 0.99)
    sigma_m: float = 3.0  # FDoG smoothing along the flow: line coherence (Kang: 3.0)
    flow_step: float = 1.0  # Euler step (pixels) along the flow curves
    tau: float = 0.995  # Kang's threshold on 1 + tanh(H), for images in [0, 1] (tuned on three faces and the cat)
    close_area: float = 60.0  # full-resolution pixels: dark line fragments smaller than this are removed
    open_area: float = 12.0  # full-resolution pixels: white holes inside lines smaller than this are filled
    eye_area_scale: float = 0.25  # eye regions filter with thresholds this much lower (paper section 4.3)
    connectivity: int = 2  # 8-neighbour components, so diagonal strokes stay whole
    tone_sigma: float = 4.0  # bilateral smoothing (pixels) of the tonal half against skin texture (0: raw input)
    mix: float = 0.5  # weight of the NPR image against the input (paper: 50:50)
    midtone: float | None = None  # target median of the result (paper section 3.2), None: keep

    def __post_init__(self):
        check(1 <= self.levels <= 6, f"NPR levels must be 1 to 6, got {self.levels}")
        check(self.flow_method in ("tensor", "etf"), f"flow_method must be 'tensor' or 'etf', got {self.flow_method!r}")
        for name in ("flow_sigma", "sigma_c", "sigma_m", "flow_step"):
            positive(name, getattr(self, name))
        check(self.pre_sigma >= 0 and self.tone_sigma >= 0, "pre_sigma and tone_sigma must be >= 0")
        check(0 < self.rho <= 1, f"rho must be in (0, 1], got {self.rho}")
        check(0 < self.tau < 2, f"tau must be in (0, 2), got {self.tau}")
        check(self.close_area >= 0 and self.open_area >= 0, "close_area and open_area must be >= 0")
        check(0 < self.eye_area_scale <= 1, f"eye_area_scale must be in (0, 1], got {self.eye_area_scale}")
        check(self.connectivity in (1, 2), f"connectivity must be 1 or 2, got {self.connectivity}")
        check(0 <= self.mix <= 1, f"mix must be in [0, 1], got {self.mix}")
        check(self.midtone is None or 0 < self.midtone < 1, f"midtone must be in (0, 1), got {self.midtone}")


@dataclass(frozen=True)
class RenderConfig:
    """Pictures of a relief: material, light and view (paper section 6: light (0, 0.5, 1))."""

    material: str = "gold"  # "gold", "silver", "bronze" or "plain"
    light: tuple[float, float, float] = (0.0, 0.5, 1.0)
    view: tuple[float, float] = (0.0, 0.0)  # yaw, pitch in degrees of the camera around the relief

    def __post_init__(self):
        check(self.material in ("gold", "silver", "bronze", "plain"),
               f"material must be gold, silver, bronze or plain, got {self.material!r}")
        check(len(self.light) == 3 and any(abs(v) > 0 for v in self.light), f"light must be a non-zero X,Y,Z, got {self.light}")
        check(len(self.view) == 2 and all(abs(v) < 90 for v in self.view), f"view angles must be within (-90, 90), got {self.view}")


@dataclass(frozen=True)
class FaceConfig:
    """Face detection, landmarks, alignment to the canonical frame, masks (paper section 3.2)."""

    width: int = FRAME_SIZE[0]  # canonical frame, pixels (the paper's working size 701x841)
    height: int = FRAME_SIZE[1]
    region: str = DEFAULT_REGION  # a name of basrelief.variants.REGIONS: face, head or bust
    min_detection_score: float = 0.5  # BlazeFace score threshold (MediaPipe's default)
    nms_overlap: float = 0.3  # IoU above which detections merge (weighted NMS)
    min_face_score: float = 0.5  # landmark model's face-presence threshold
    crop_scale: float = 1.5  # side of the landmark crop / face box side (MediaPipe's 1.5)
    refine: bool = True  # second landmark pass with the crop recomputed from the first landmarks
    blend_band: float = 0.12  # dense-to-similarity blend band outside the mesh / frame height
    forehead_extend: float = 0.6  # mask grows above the eyes by this fraction of the eyes-to-top height
    mask_feather: float = 0.03  # soft mask edge width / frame height
    eye_margin: float = 0.12  # eye regions grow by this fraction of the eye-centre distance

    def __post_init__(self):
        check(self.width >= 16 and self.height >= 16, f"canonical size must be at least 16x16, got {self.width}x{self.height}")
        check(self.region in REGIONS, f"region must be one of {', '.join(REGIONS)}, got {self.region!r}")
        check(0 < self.min_detection_score < 1, f"min_detection_score must be in (0, 1), got {self.min_detection_score}")
        check(0 < self.nms_overlap < 1, f"nms_overlap must be in (0, 1), got {self.nms_overlap}")
        check(0 < self.min_face_score < 1, f"min_face_score must be in (0, 1), got {self.min_face_score}")
        check(1 <= self.crop_scale <= 4, f"crop_scale must be in [1, 4], got {self.crop_scale}")
        check(self.blend_band > 0, f"blend_band must be positive, got {self.blend_band}")
        check(0 <= self.forehead_extend <= 2, f"forehead_extend must be in [0, 2], got {self.forehead_extend}")
        check(self.mask_feather >= 0, f"mask_feather must be >= 0, got {self.mask_feather}")
        check(self.eye_margin >= 0, f"eye_margin must be >= 0, got {self.eye_margin}")

    @property
    def size(self) -> tuple[int, int]:
        """The canonical frame as OpenCV's ``(width, height)``."""
        return (self.width, self.height)

    @property
    def face_height(self) -> float:
        """The canonical face's height (forehead landmark 10 to chin 152) / frame height, by the region."""
        return REGIONS[self.region].face_height

    @property
    def face_centre_y(self) -> float:
        """The canonical face's vertical centre / frame height, by the region (room for hair and shoulders)."""
        return REGIONS[self.region].face_centre_y


@dataclass(frozen=True)
class RelightConfig:
    """Quotient-image relighting (paper section 3.2; Shashua & Riklin-Raviv 2001)."""

    n_objects: int = 8  # objects (albedo variants) of the rendered bootstrap
    dark: float = 0.05  # input or model values below this are shadow: left out of the fit, quotient filled
    bright: float = 0.98  # input values above this are saturated: left out of the fit
    iterations: int = 2  # fit passes; later passes drop pixels the previous fit calls shadow or outlier
    fit_stride: int = 2  # the fit (3 + N unknowns) uses every stride-th pixel in each direction
    outlier_ratio: float = 3.0  # pixels whose quotient is this far (either way) from the median leave the fit
    quotient_max: float = 4.0  # quotient clipped to [0, quotient_max x its median]
    keep_dark: bool = True  # dark input pixels are features (NPR lines, pupils, brows), not shadows: their
    # quotient is kept. False: they and low quotients (shadow_ratio) count as shadow and are filled
    # smoothly - for photos under harsh directional light (paper Fig. 11), at the cost of dark features.
    shadow_ratio: float = 0.4  # a quotient below this x its median counts as unknown shadow and is filled (0 = off)
    shadow_margin: float = 0.01  # unreliable regions widened by this fraction of the frame's longer side
    fill_sigma: float = 0.03  # smoothing scale (fraction of the frame's longer side) filling unreliable quotient

    def __post_init__(self):
        positive("n_objects", self.n_objects)
        check(0 <= self.dark < self.bright <= 1, f"need 0 <= dark < bright <= 1, got dark={self.dark}, bright={self.bright}")
        positive("iterations", self.iterations)
        positive("fit_stride", self.fit_stride)
        check(self.outlier_ratio > 1, f"outlier_ratio must be > 1, got {self.outlier_ratio}")
        check(self.quotient_max > 1, f"quotient_max must be > 1, got {self.quotient_max}")
        check(0 <= self.shadow_ratio < 1, f"shadow_ratio must be in [0, 1), got {self.shadow_ratio}")
        check(0 <= self.shadow_margin < 0.2, f"shadow_margin must be in [0, 0.2), got {self.shadow_margin}")
        check(0 < self.fill_sigma <= 1, f"fill_sigma must be in (0, 1], got {self.fill_sigma}")


@dataclass(frozen=True)
class MappingConfig:
    """The learned face-image to relief-image mapping (paper sections 3.1, 3.3), one network per light."""

    enabled: bool = True  # False: the relit images go to shape recovery unmapped (for comparison)
    weights: str = ""  # folder of <light>.npz written by `basrelief train`; "" = the shipped weights
    chunk: int = 65536  # foreground pixels evaluated per matmul batch (memory ~ chunk x features x 4 bytes)

    def __post_init__(self):
        check(isinstance(self.enabled, bool), f"mapping enabled must be true or false, got {self.enabled!r}")
        check(isinstance(self.weights, str), f"mapping weights must be a folder path or '', got {self.weights!r}")
        check(int(self.chunk) >= 256, f"mapping chunk must be at least 256 pixels, got {self.chunk}")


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
    inscription_at: float = 0.0  # the inscription's middle, in radii of the portrait's disc above the centre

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
        check(-1 < self.inscription_at < 1, f"inscription_at must be within the disc (-1, 1), got {self.inscription_at}")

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


@dataclass(frozen=True)
class ExportConfig:
    """Height field to a solid for a mint, a CNC router or a slicer (sizes in millimetres)."""

    shape: str = "rectangle"  # an outline of basrelief.variants.OUTLINES: rectangle, ellipse (medal, cameo), coin
    width_mm: float = 60.0  # rectangle/ellipse: width; the height follows the height field's aspect
    diameter_mm: float = 38.6  # coin: outer diameter
    depth_mm: float | None = None  # highest relief above the field; None: width (or diameter) / width_to_depth
    width_to_depth: float = WIDTH_TO_DEPTH  # the paper's 50:1; a run sets it to its relief's ratio
    base_mm: float = 2.0  # solid below the field
    rim_mm: float | None = None  # the rim's width: a coin's (None: COIN_RIM_MM), a plaque's raised frame (None: none)
    rim_height_mm: float | None = None  # coin: rim above the field; None: the relief depth (protects it)
    margin_mm: float = 0.5  # coin: gap between the relief's foreground and the rim
    blend_mm: float = 0.5  # heights fade to the field over this distance inside the mask's silhouette (0: a step)
    grid_mm: float | None = None  # top-surface grid spacing; None: one height-field pixel
    die: bool = False  # the mirrored, incuse negative for striking
    # the top simplified while no grid point moves more than this (mm); 0 or None: every grid triangle
    max_error_mm: float | None = MAX_ERROR_MM
    triangles: int | None = None  # decimate to this many triangles
    design: DesignConfig = DesignConfig()  # a coin's legends, border and field

    def __post_init__(self):
        check(self.shape in OUTLINES, f"shape must be one of {', '.join(OUTLINES)}, got {self.shape!r}")
        for name in ("width_mm", "diameter_mm", "width_to_depth", "base_mm"):
            v = getattr(self, name)
            check(v > 0 and v < 1e6, f"{name} must be positive (and finite), got {v}")
        for name in ("depth_mm", "rim_height_mm", "grid_mm", "rim_mm"):
            v = getattr(self, name)
            check(v is None or (v > 0 and v < 1e6), f"{name} must be positive (and finite), got {v}")
        v = self.max_error_mm
        check(v is None or (v >= 0 and v < 1e6), f"max_error_mm must be 0 (no simplification) or positive, got {v}")
        check(self.margin_mm >= 0 and self.blend_mm >= 0,
               f"margin_mm and blend_mm must be >= 0, got {self.margin_mm} and {self.blend_mm}")
        check(self.triangles is None or int(self.triangles) >= 100,
               f"triangles must be at least 100, got {self.triangles}")
        check(isinstance(self.die, bool), f"die must be true or false, got {self.die!r}")
        if self.grid_mm is not None:  # a grid finer than this is gigabytes of triangles, not a finer coin
            side = self.size_mm / self.grid_mm
            check(side <= 8192, f"grid_mm {self.grid_mm} gives {side:.0f} grid cells across {self.size_mm} mm; "
                                 f"the finest allowed is {self.size_mm / 8192:.4g} mm (8192 cells)")
        check(self.shape == "coin" or not self.design.coin_only,
              f"legends, borders and a basin field are set inside a coin's rim; a {self.shape} has none "
              "(use shape coin)")
        if self.shape == "coin":
            check(self.diameter_mm / 2 - self.rim_width_mm - self.margin_mm > 0,
                   f"a {self.diameter_mm} mm coin leaves no room inside a {self.rim_width_mm} mm rim "
                   f"and a {self.margin_mm} mm margin")

    @property
    def rim_width_mm(self) -> float:
        """The rim's width: as given, else a coin's :data:`COIN_RIM_MM`; 0 for a plaque without a frame."""
        if self.rim_mm is not None:
            return self.rim_mm
        return COIN_RIM_MM if self.shape == "coin" else 0.0

    @property
    def size_mm(self) -> float:
        """The width the depth ratio refers to: the coin's diameter, else the width."""
        return self.diameter_mm if self.shape == "coin" else self.width_mm

    @property
    def relief_depth_mm(self) -> float:
        return self.depth_mm if self.depth_mm is not None else self.size_mm / self.width_to_depth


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
    face_index: str | int = "largest"  # which face when there are several: "largest" or an index, largest first
    require_face: bool = False  # no face found: fail (exit 4) instead of making the relief of the main subject
    # method image-match: the lights its relief's shading is designed for (the paper's gold light)
    design_lights: tuple[tuple[float, float, float], ...] = (geometry.RENDER_LIGHT,)
    load: LoadConfig = field(default_factory=LoadConfig)
    face: FaceConfig = field(default_factory=FaceConfig)  # also the working resolution (canonical frame)
    npr: NPRConfig = field(default_factory=NPRConfig)
    relight: RelightConfig = field(default_factory=RelightConfig)
    mapping: MappingConfig = field(default_factory=MappingConfig)

    def __post_init__(self):
        check(self.method in SHAPE_METHODS, f"method must be one of {', '.join(SHAPE_METHODS)}, got {self.method!r}")
        check(self.width_to_depth > 0 and self.width_to_depth < 1e6,
               f"width:depth ratio must be positive and finite, got {self.width_to_depth}")
        check(self.alignment in ("similarity", "dense"), f"alignment must be 'similarity' or 'dense', got {self.alignment!r}")
        check(self.face_index == "largest" or (isinstance(self.face_index, int) and self.face_index >= 0),
               f"face must be 'largest' or an index >= 0, got {self.face_index!r}")
        check(len(self.design_lights) >= 1 and all(len(l) == 3 for l in self.design_lights),
              f"design lights are one or more X,Y,Z, got {self.design_lights!r}")
        for l in self.design_lights:
            check(all(math.isfinite(v) for v in l) and l[2] > 0,
                  f"a design light must be finite and shine from in front (z > 0), got {l}")
