"""The options a person gives, the same at every door, and the one function that turns them into configs.

``basrelief make`` flags, ``basrelief batch`` flags and the columns of its photo list, and the web
form's fields are all built from :data:`OPTIONS`, and all of them hand what they got to
:func:`run_config`. So an option means the same everywhere: ``--ratio 20`` on the command line, a
``ratio`` column of 20 and a form field ``ratio=20`` make the same relief *and* the same mesh.

Values may be given as text (a command-line argument, a CSV cell, a form field) or as Python values;
an empty or missing one takes the default. A bad value is a :class:`~basrelief.core.errors.ConfigError`
naming the option.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Callable, Mapping

from .config import (BORDERS, FIELDS, FRAME_SIDE_LIMITS, FRAME_SIZE, GLASSES, HAIR_STYLES, LEGEND_STYLES, SIZE_MM,
                     WIDTH_TO_DEPTH, DesignConfig, ExportConfig, PipelineConfig, to_dict)
from .core.errors import ConfigError
from .core.imageio import MAX_PIXELS
from .variants import DEFAULT_METHOD, DEFAULT_OUTLINE, DEFAULT_REGION, OUTLINES, REGIONS, SHAPE_METHODS

RELIEF, FILES, MESH = "relief", "files", "mesh"  # the groups, as --help and the web form show them


@dataclass(frozen=True)
class Option:
    """One option. ``name`` is the CSV column and the form field; the command-line flag is ``--name``
    with dashes, or ``--no-name`` for a yes/no option that is on by default."""

    name: str
    kind: type  # str, float, int or bool
    default: Any
    help: str
    group: str
    choices: tuple[str, ...] | None = None
    metavar: str | None = None
    # Turns the text into the value the configs take (``701x841`` -> (701, 841)), raising ConfigError naming the
    # option for a bad one; a value already converted (not text: a library caller's) is taken as it is.
    convert: Callable[[str], Any] | None = None
    # A number's range, checked here and published (the web form's OpenAPI schema): ``low < value`` (or
    # ``low <= value`` when ``low_closed``) and ``value < high``; None = unbounded on that side.
    low: float | None = None
    high: float | None = None
    low_closed: bool = False
    web: bool = True  # a field of the web form (False: a command-line name the form says another way)
    repeat: bool = False  # the flag may be given several times; its values are joined with ";" (as a CSV cell
    # or a form field writes several)
    former: tuple[str, ...] = ()  # names it had before: still taken (a hidden flag, a CSV column, a key), never shown

    @property
    def flag(self) -> str:
        base = self.name.replace("_", "-")
        return f"--no-{base}" if self.kind is bool and self.default is True else f"--{base}"


LIMIT = 1e6  # no size, ratio or count reaches this (the configs refuse it too)


def in_range(option: Option, value) -> None:
    """A ConfigError naming the option when ``value`` is outside its range (or not finite)."""
    lo, hi = option.low, option.high
    if lo is None and hi is None:
        return
    ok = math.isfinite(value) and (lo is None or value > lo or (option.low_closed and value == lo)) \
        and (hi is None or value < hi)
    if not ok:
        low = "" if lo is None else (f"at least {lo:g}" if option.low_closed else
                                     ("positive" if lo == 0 else f"more than {lo:g}"))
        high = "" if hi is None else f"less than {hi:g}"
        raise ConfigError(f"{option.name} must be {' and '.join(t for t in (low, high) if t)}, got {value}")


def _export_option(name: str, help: str, metavar: str = "MM", kind: type = float, zero: bool = False,
                   low: float = 0.0, web: bool = True) -> Option:
    """A mesh option from :class:`ExportConfig`'s field (its default): a positive number, or 0 and up with
    ``zero``, or at least ``low`` when that is not 0."""
    default = {f.name: f.default for f in dataclasses.fields(ExportConfig)}[name]
    number = kind in (float, int)
    return Option(name, kind, default, help, MESH, metavar=metavar, low=low if number else None,
                  high=(100 * LIMIT if kind is int else LIMIT) if number else None, low_closed=zero or low > 0,
                  web=web)


def size_defaults() -> dict[str, float]:
    """size_mm's default for each outline: the coin's diameter, else the width."""
    return {name: SIZE_MM[name] for name in OUTLINES}


OPTIONS: tuple[Option, ...] = (
    Option("method", str, DEFAULT_METHOD, "how the shape is recovered: "
           + "; ".join(f"{m.name}: {m.help}" for m in SHAPE_METHODS.values()), RELIEF, tuple(SHAPE_METHODS)),
    Option("design_light", str, "0,0.5,1", "method image-match: a light X,Y,Z its shading is designed for "
           "(the paper's gold light; repeat the flag, or separate with ';', for several)", RELIEF,
           metavar="X,Y,Z", convert=lambda text: design_lights(text), repeat=True),
    Option("npr", bool, True, "the NPR abstraction before relighting (with method sfs and no NPR, the relief is the "
           "paper's previous method, Wu et al. CAD 2013)", RELIEF),
    Option("ratio", float, WIDTH_TO_DEPTH, "image width : relief depth, for the height field and the mesh", RELIEF,
           metavar="R", low=0.0, high=LIMIT),
    Option("alignment", str, "dense", "dense: the template is warped onto all 468 landmarks; similarity: eyes and "
           "nose tip only (the paper's)", RELIEF, ("dense", "similarity")),
    # Named for what it is, the working frame in pixels: "size" would read as the solid's size (size_mm).
    Option("frame_size", str, "", f"the working frame in pixels, WIDTHxHEIGHT, each side {FRAME_SIDE_LIMITS[0]} to "
           f"{FRAME_SIDE_LIMITS[1]}: the height maps' resolution, not the solid's size (that is --size-mm) (default: "
           f"{FRAME_SIZE[0]}x{FRAME_SIZE[1]}, the paper's)", RELIEF, metavar="WxH",
           convert=lambda text: frame_size(text), former=("size",)),
    Option("face", str, "largest", "which face when there are several: largest, or its index (0 = the largest)",
           RELIEF, metavar="N", convert=lambda text: face_index(text)),
    Option("region", str, DEFAULT_REGION, "how much of the subject: "
           + "; ".join(f"{r.name}: {r.help}" for r in REGIONS.values()), RELIEF, tuple(REGIONS)),
    Option("require_face", bool, False, "fail (exit 4) when no face is found, instead of making the relief of the "
           "photo's main subject (an animal, an object) with a warning", RELIEF),
    Option("glasses", str, "keep", "glasses found on the face: keep (their frames raised in front of the eyes, as a "
           "medallist models them) or remove (painted out of the photo: the eyes as the face has them)", RELIEF, GLASSES),
    Option("hair", str, "carved", "hair and beard found: carved (strands cut along the hair's flow, as a medallist "
           "cuts them) or smooth (their masses alone)", RELIEF, HAIR_STYLES),
    Option("crop", str, "", "the part of the working frame the relief holds, X,Y,W,H as fractions of it: "
           "0.1,0,0.8,0.8 crops to 80% (the subject larger), -0.25,-0.25,1.5,1.5 adds field around it (the subject "
           "smaller), 0.1,0,1,1 moves it left (default: the whole frame)", RELIEF, metavar="X,Y,W,H",
           convert=lambda text: crop_box(text)),
    Option("mesh", bool, True, "relief.stl, the watertight solid", FILES),
    Option("sheet", bool, True, "sheet.png, the picture of every stage", FILES),
    Option("shape", str, DEFAULT_OUTLINE, "outline of the solid: "
           + "; ".join(f"{o.name}: {o.help}" for o in OUTLINES.values()), MESH, tuple(OUTLINES)),
    Option("size_mm", float, None, "the solid's size in mm: a rectangle's or an ellipse's width (its height follows "
           "the relief's aspect), a coin's diameter (default: {rectangle:g} mm for a rectangle or an ellipse, "
           "{coin:g} mm for a coin)".format(**size_defaults()),
           MESH, metavar="MM", low=0.0, high=LIMIT, former=("width_mm", "diameter_mm")),
    _export_option("depth_mm", "highest relief above the field (default: the width or diameter / ratio)"),
    _export_option("base_mm", "solid below the field"),
    _export_option("rim_mm", "the rim's width: a coin's (1.5 unless given), or a raised frame round a rectangle or "
                             "an ellipse (none unless given)"),
    _export_option("rim_height_mm", "rim or frame height above the field (default: the relief depth); the relief "
                                    "stays below it"),
    _export_option("blend_mm", "the relief fades into the field over this width inside its outline", zero=True),
    _export_option("die", "the mirrored, incuse die for striking, instead of the relief", None, bool),
    _export_option("max_error_mm", "simplify the top to few triangles, no grid point of it further than this from "
                   "the full grid (measured, in report.json); 0: every grid triangle", zero=True),
    _export_option("triangles", "decimate to N triangles (with max_error_mm: at most N)", "N", int, low=100),
    Option("legend", str, "", "coin: a legend along the top arc inside the rim", MESH, metavar="TEXT"),
    Option("legend_bottom", str, "", "coin: a legend along the bottom arc, reading upright (an exergue, a date)",
           MESH, metavar="TEXT"),
    Option("legend_mm", float, None, "coin: the legend's capital height (default 7% of the diameter)", MESH,
           metavar="MM", low=0.0, high=LIMIT),
    Option("legend_style", str, "raised", "coin: raised letters, or incuse (sunk into the field)", MESH,
           LEGEND_STYLES),
    Option("legend_font", str, "", "coin: a TTF/OTF font for the legends (default: the bundled Quattrocento, "
           "Roman capitals)", MESH, metavar="FONT", convert=lambda text: legend_font(text), web=False),
    Option("border", str, "none", "coin: a border inside the rim: beads, denticles (teeth) or a line", MESH,
           BORDERS),
    Option("field", str, "flat", "coin: the field around the portrait, flat or a basin (dished, lowest at the "
           "centre)", MESH, FIELDS),
)
BY_NAME = {o.name: o for o in OPTIONS}
DESIGN_FIELDS = tuple(f.name for f in dataclasses.fields(DesignConfig) if f.name in BY_NAME)  # reverse sets the rest
FILES_OPTIONS = tuple(o.name for o in OPTIONS if o.group == FILES)  # the files a run may leave out
FORMER = {old: o.name for o in OPTIONS for old in o.former}  # an option's former name -> its name


def current_names(options: Mapping[str, Any]) -> dict[str, Any]:
    """``options`` with every former name (``size``) under the option's name now (``frame_size``); both given is
    refused rather than one silently winning."""
    out = {k: v for k, v in options.items() if k not in FORMER}
    for old, name in FORMER.items():
        if old in options:
            if name in options and options[name] not in (None, "") and options[old] not in (None, ""):
                raise ConfigError(f"{old} is the former name of {name}; give one of them")
            if out.get(name) in (None, ""):
                out[name] = options[old]
    return out


@dataclass(frozen=True)
class RunConfig:
    """Everything one photo's run uses: the method's config, the mesh's, and which files to write."""

    pipeline: PipelineConfig = dataclasses.field(default_factory=PipelineConfig)
    export: ExportConfig = dataclasses.field(default_factory=ExportConfig)  # the solid: relief.stl, its proof
    files: frozenset[str] = frozenset(FILES_OPTIONS)  # the optional files written: "mesh" (relief.stl), "sheet"

    def __post_init__(self):
        unknown = set(self.files) - set(FILES_OPTIONS)
        if unknown:
            raise ConfigError(f"files are some of {', '.join(FILES_OPTIONS)}, got {', '.join(sorted(unknown))}")

    @property
    def mesh(self) -> bool:
        return "mesh" in self.files

    @property
    def sheet(self) -> bool:
        return "sheet" in self.files

    def to_dict(self) -> dict:
        """What the run used, as JSON-able data (``report.json``'s ``config``; what batch's records hash)."""
        return {"pipeline": to_dict(self.pipeline), "export": to_dict(self.export) if self.mesh else None,
                "mesh": self.mesh, "sheet": self.sheet}


_YES, _NO = ("yes", "y", "true", "1", "on"), ("no", "n", "false", "0", "off")


def parse(option: Option, value: Any) -> Any:
    """``value`` (text or a Python value; None or "" = the default) as the value the configs take: of the option's
    kind, within its choices and range, converted (:attr:`Option.convert`). The one place an option is parsed:
    the command line's flags, a batch list's cells and the web form's fields all come here."""
    if value is None or (isinstance(value, str) and not value.strip()):
        return option.default if option.convert is None else option.convert(option.default)
    if option.convert is not None and not isinstance(value, str):
        return value  # converted already (a library caller's value; the configs check it)
    name = option.name
    if option.kind is bool:
        if isinstance(value, bool):
            return value
        text = str(value).strip().lower()
        if text in _YES or text in _NO:
            return text in _YES
        raise ConfigError(f"{name} must be yes or no, got {value!r}")
    if option.kind in (float, int):
        try:
            number = option.kind(str(value).strip()) if isinstance(value, str) else option.kind(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{name} must be {'a whole number' if option.kind is int else 'a number'}, "
                              f"got {value!r}") from None
        if isinstance(value, float) and option.kind is int and number != value:
            raise ConfigError(f"{name} must be a whole number, got {value!r}")
        return _checked(option, number)
    text = str(value).strip()
    if option.choices is not None:
        text = text.lower()
        if text not in option.choices:
            raise ConfigError(f"{name} must be one of {', '.join(option.choices)}, got {value!r}")
    return _checked(option, text)


def _checked(option: Option, value):
    if option.kind in (float, int):
        in_range(option, value)
    return value if option.convert is None else option.convert(value)


def frame_size(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` (empty: the paper's 701x841) as (width, height), each side within the limits."""
    if not text:
        return FRAME_SIZE
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"frame_size is WIDTHxHEIGHT in pixels, e.g. 701x841, got {text!r}") from None
    lo, hi = FRAME_SIDE_LIMITS
    if not (lo <= w <= hi and lo <= h <= hi):
        raise ConfigError(f"frame_size must be between {lo}x{lo} and {hi}x{hi}, got {w}x{h}")
    return w, h


CROP_LIMITS = (0.05, 4.0)  # a crop's side, as a fraction of the frame: from a 20x close-up to 4x the field


def crop_box(text: str) -> tuple[float, float, float, float] | None:
    """``X,Y,W,H`` (fractions of the working frame; empty: the whole frame) as a tuple, or None for the whole.

    The box may reach past the frame (the field continues there), but must overlap it.
    """
    if not text:
        return None
    try:
        x, y, w, h = (float(v) for v in text.replace(" ", "").split(","))
    except ValueError:
        raise ConfigError(f"crop is X,Y,W,H as fractions of the frame, e.g. 0.1,0,0.8,0.8, got {text!r}") from None
    lo, hi = CROP_LIMITS
    if not all(math.isfinite(v) for v in (x, y, w, h)) or not (lo <= w <= hi and lo <= h <= hi):
        raise ConfigError(f"crop's width and height must be {lo:g} to {hi:g} of the frame, got {text!r}")
    if x >= 1 or y >= 1 or x + w <= 0 or y + h <= 0:
        raise ConfigError(f"crop {text!r} lies outside the frame (it must overlap 0,0,1,1)")
    if (x, y, w, h) == (0.0, 0.0, 1.0, 1.0):
        return None
    return (x, y, w, h)


def design_lights(text: str) -> tuple[tuple[float, float, float], ...]:
    """``X,Y,Z[;X,Y,Z...]`` as unit design lights, each shining from in front (z > 0)."""
    from .core.geometry import parse_vector

    parts = [t for t in str(text).split(";") if t.strip()]
    if not parts:
        raise ConfigError("design_light needs at least one X,Y,Z")
    out = []
    for part in parts:
        try:
            v = parse_vector(part)
        except ConfigError as exc:
            raise ConfigError(f"design_light: {exc}") from None
        if v[2] <= 0:
            raise ConfigError(f"design_light {part.strip()!r} shines from behind the relief; its z must be > 0")
        out.append(tuple(round(float(x), 9) for x in v))
    return tuple(out)


def legend_font(text: str) -> str:
    """A font file's path, refused unless FreeType can read it (checked before any work)."""
    if text:
        from .design.lettering import font_for

        font_for(text, 20)
    return text


def face_index(text: str) -> str | int:
    if text == "largest":
        return "largest"
    if text.isdigit():
        return int(text)
    raise ConfigError(f"face is 'largest' or a face's index (0 = the largest), got {text!r}")


def parse_all(options: Mapping[str, Any]) -> dict[str, Any]:
    """Every option's value, parsed: ``options`` over the defaults. An unknown name is refused."""
    options = current_names(options)
    unknown = [k for k in options if k not in BY_NAME]
    if unknown:
        raise ConfigError(f"unknown option(s) {', '.join(map(str, unknown))}; known: {', '.join(BY_NAME)}")
    return {o.name: parse(o, options.get(o.name)) for o in OPTIONS}


def run_config(options: Mapping[str, Any] | None = None, *, max_pixels: int = MAX_PIXELS) -> RunConfig:
    """The configs of a run from ``options`` (names of :data:`OPTIONS`; missing ones take their defaults).

    The relief's ``ratio`` is also the mesh's, so the STL is exactly as deep as the height field says.
    """
    v = parse_all(options or {})  # max_pixels is accepted and unused: the door that reads the photo holds the limit
    pipeline = PipelineConfig(method=v["method"], use_npr=v["npr"], width_to_depth=v["ratio"],
                              alignment=v["alignment"], face_index=v["face"], require_face=v["require_face"],
                              size=v["frame_size"], region=v["region"], design_lights=v["design_light"],
                              crop=v["crop"], glasses=v["glasses"], hair=v["hair"])
    export_fields = {f.name for f in dataclasses.fields(ExportConfig)} - {"design"}
    design = DesignConfig(**{k: v[k] for k in DESIGN_FIELDS})
    export = ExportConfig(design=design, **{k: val for k, val in v.items() if k in export_fields})
    return RunConfig(pipeline=pipeline, export=export, files=frozenset(n for n in FILES_OPTIONS if v[n]))


def export_config(options: Mapping[str, Any] | None = None) -> ExportConfig:
    """The mesh's config alone (``basrelief mesh``): the mesh options over their defaults."""
    return run_config(options).export
