"""The user's choices: the relief's (:class:`PipelineConfig`), the solid's (:class:`ExportConfig`) and a coin's design
(:class:`DesignConfig`), and the paper's working constants.

These are what a person chooses, at the command line, in a batch list or on the web form (:mod:`basrelief.options`
builds all three from them). A stage's own parameters are keyword defaults of its function, documented there; a
method's settings are its preset in :mod:`basrelief.variants`. Each class validates itself in ``__post_init__`` and
raises :class:`~basrelief.core.errors.ConfigError` with a message naming the parameter.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from .core import geometry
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


GLASSES = ("keep", "remove")
HAIR_STYLES = ("carved", "smooth")  # hair and beard: strands cut along their flow, or the smooth masses alone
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

    def __post_init__(self):
        check(self.legend_style in LEGEND_STYLES,
              f"legend_style must be one of {', '.join(LEGEND_STYLES)}, got {self.legend_style!r}")
        check(self.border in BORDERS, f"border must be one of {', '.join(BORDERS)}, got {self.border!r}")
        check(self.field in FIELDS, f"field must be one of {', '.join(FIELDS)}, got {self.field!r}")
        check(self.legend_mm is None or 0 < self.legend_mm < 1e6,
              f"legend_mm must be positive, got {self.legend_mm}")
        for text in (self.legend, self.legend_bottom):
            check(isinstance(text, str) and "\n" not in text, f"a legend must be one line of text, got {text!r}")

    @property
    def legends(self) -> bool:
        return bool(self.legend.strip() or self.legend_bottom.strip())

    @property
    def coin_only(self) -> bool:
        """Legends, a border or a basin: parts of a coin's rings."""
        return self.legends or self.border != "none" or self.field != "flat"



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
    """The user's choices for one relief (paper Fig. 1b): the route and what it is made of. Everything else a stage
    needs is a keyword default of that stage's function; a method's own settings are its preset in
    :data:`basrelief.variants.SHAPE_METHODS`."""

    method: str = "fused"  # a name of basrelief.variants.SHAPE_METHODS: fused (face prior + SFS detail), sfs, ps
    use_npr: bool = True  # False gives the paper's previous method (Wu et al., CAD 2013), for comparison
    width_to_depth: float = WIDTH_TO_DEPTH  # image width : relief depth (paper: 50:1)
    alignment: str = "dense"  # "similarity": eyes + nose tip only (the paper's); "dense": the template is also
    # warped onto all 468 landmarks of the photo
    region: str = DEFAULT_REGION  # a name of basrelief.variants.REGIONS: face, head or bust
    size: tuple[int, int] = FRAME_SIZE  # (width, height) of the working frame, pixels (the paper's 701x841)
    face_index: str | int = "largest"  # which face when there are several: "largest" or an index, largest first
    require_face: bool = False  # no face found: fail (exit 4) instead of making the relief of the main subject
    # method image-match: the lights its relief's shading is designed for (the paper's gold light)
    design_lights: tuple[tuple[float, float, float], ...] = (geometry.RENDER_LIGHT,)
    crop: tuple[float, float, float, float] | None = None  # the part of the working frame the relief holds, x, y, w, h
    # as fractions of it (relief/framing.py); None: all of it
    glasses: str = "keep"  # glasses found on the face: "keep" (raised frames in front of the eyes) or "remove"
    hair: str = "carved"  # hair and beard found: "carved" (strands along their flow, prior/strands.py) or "smooth"

    def __post_init__(self):
        check(self.method in SHAPE_METHODS, f"method must be one of {', '.join(SHAPE_METHODS)}, got {self.method!r}")
        check(self.width_to_depth > 0 and self.width_to_depth < 1e6,
               f"width:depth ratio must be positive and finite, got {self.width_to_depth}")
        check(self.alignment in ("similarity", "dense"), f"alignment must be 'similarity' or 'dense', got {self.alignment!r}")
        check(self.region in REGIONS, f"region must be one of {', '.join(REGIONS)}, got {self.region!r}")
        check(isinstance(self.size, tuple) and len(self.size) == 2
              and all(isinstance(v, int) and not isinstance(v, bool) and v >= 16 for v in self.size),
              f"the working frame's size must be a (width, height) tuple of at least 16x16 pixels, got {self.size!r}")
        check(self.face_index == "largest" or (isinstance(self.face_index, int) and self.face_index >= 0),
               f"face must be 'largest' or an index >= 0, got {self.face_index!r}")
        check(len(self.design_lights) >= 1 and all(len(l) == 3 for l in self.design_lights),
              f"design lights are one or more X,Y,Z, got {self.design_lights!r}")
        for l in self.design_lights:
            check(all(math.isfinite(v) for v in l) and l[2] > 0,
                  f"a design light must be finite and shine from in front (z > 0), got {l}")
        check(self.glasses in GLASSES, f"glasses must be one of {', '.join(GLASSES)}, got {self.glasses!r}")
        check(self.hair in HAIR_STYLES, f"hair must be one of {', '.join(HAIR_STYLES)}, got {self.hair!r}")
        check(self.crop is None or (len(self.crop) == 4 and all(math.isfinite(v) for v in self.crop)
                                    and self.crop[2] > 0 and self.crop[3] > 0),
              f"crop is None or x, y, w, h (fractions of the frame, w and h positive), got {self.crop!r}")
