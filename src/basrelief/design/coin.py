"""What a coin's design adds to the portrait: the field's shape, the border and the legends, in mm.

:func:`design_heights` is evaluated on the coin's top-surface points; the solid adds it to the placed
portrait (:mod:`basrelief.export.mesh`). Raised parts stand on the field, incuse letters are sunk into
it, a basin lowers the field towards the centre. The die evaluates it mirrored, so its lettering reads
backwards, as a die's must.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import DesignConfig
from ..core.errors import ConfigError
from .borders import BORDERS
from .layout import BASIN_SHARE, LETTER_RELIEF, CoinLayout
from .lettering import arc_span, on_arc, set_line
from .profile import LETTER_DRAFT_DEG, drafted
from .reverse import inscription_heights

LETTER_PX = 2.0  # letters are drawn this many times finer than the coin's grid
MAX_SPAN = math.radians(330)  # a lone legend may run almost all the way round
GAP_BETWEEN = math.radians(10)  # the least gap between the top and the bottom legends, each side
BAND_PAD = 0.3  # letters are looked for this far (in letter heights) outside their band: descenders, commas


def letter_height(depth_mm: float) -> float:
    """The letters' and the border's height above the field, from the portrait's depth."""
    return LETTER_RELIEF * depth_mm


def field_heights(xy: np.ndarray, layout: CoinLayout, design: DesignConfig, depth_mm: float) -> np.ndarray:
    """The field's height (mm, <= 0): 0 when flat; a basin is a paraboloid 0 at the rim, lowest at the centre."""
    if design.field == "flat":
        return np.zeros(len(xy))
    r2 = np.sum(xy ** 2, axis=1) / layout.rim_inner ** 2
    return -BASIN_SHARE * depth_mm * (1.0 - np.minimum(r2, 1.0))


def legend_distance(xy: np.ndarray, layout: CoinLayout, design: DesignConfig, grid_mm: float) -> np.ndarray:
    """Signed distance (mm) of the points to the letters of both legends."""
    inner, outer = layout.legend
    mid = (inner + outer) / 2
    px_per_mm = LETTER_PX / grid_mm
    lines = {top: set_line(text, layout.letter_mm, px_per_mm, design.legend_font or None)
             for top, text in ((True, design.legend.strip()), (False, design.legend_bottom.strip())) if text}
    reach = {top: arc_span(line, mid) / 2 + line.cells_px[:, 1].max() / px_per_mm / mid if len(line.centres_mm) else 0.0
             for top, line in lines.items()}
    _check_spans(reach, design)
    out = np.full(len(xy), -np.inf)
    r = np.hypot(xy[:, 0], xy[:, 1])
    pad = BAND_PAD * layout.letter_mm
    band = np.flatnonzero((r > inner - pad) & (r < outer + pad))
    for top, line in lines.items():
        d = on_arc(line, xy[band], inner if top else outer, mid, top)
        out[band] = np.maximum(out[band], d)
    return out


def _check_spans(reach: dict[bool, float], design: DesignConfig) -> None:
    top, bottom = reach.get(True, 0.0), reach.get(False, 0.0)
    if top and bottom and top + bottom > math.pi - GAP_BETWEEN:
        raise ConfigError(f"the legends {design.legend!r} and {design.legend_bottom!r} need "
                          f"{math.degrees(2 * top):.0f} and {math.degrees(2 * bottom):.0f} degrees of the ring, "
                          "more than it has; shorten one or lower legend_mm")
    if max(top, bottom) * 2 > MAX_SPAN:
        text = design.legend if top >= bottom else design.legend_bottom
        raise ConfigError(f"the legend {text!r} needs {math.degrees(2 * max(top, bottom)):.0f} degrees, more than "
                          f"the {math.degrees(MAX_SPAN):.0f} it may have; shorten it or lower legend_mm")


def design_heights(xy: np.ndarray, design: DesignConfig, layout: CoinLayout | None, disc_r: float, size_mm: float,
                   depth_mm: float, grid_mm: float, mirror: bool = False, inscription: tuple[str, ...] = (),
                   inscription_at: float = 0.0) -> np.ndarray:
    """The design's heights (mm) at the points ``xy`` (n, 2; mm from the centre, +y up the picture): the
    field, plus the border, plus raised letters or minus incuse ones, plus an inscription in the disc of
    ``disc_r`` (a coin's ``layout`` gives the rings; None for a plaque's outline). ``depth_mm`` is the
    relief's; ``mirror``: the die's, evaluated at ``(-x, y)``; ``inscription``: lines set straight in the disc (a
    reverse's), ``inscription_at`` their centre, in
    radii of the disc above its centre."""
    if mirror:
        xy = xy * np.array([-1.0, 1.0])
    height = letter_height(depth_mm)
    out = np.zeros(len(xy))
    if layout is not None:
        out = out + field_heights(xy, layout, design, depth_mm)
        if layout.border is not None:
            out = out + BORDERS[design.border](xy, layout.border, height)
        if layout.legend is not None:
            letters = drafted(legend_distance(xy, layout, design, grid_mm), height, LETTER_DRAFT_DEG)
            out = out + (letters if design.legend_style == "raised" else -letters)
    if any(t.strip() for t in inscription):
        out = out + inscription_heights(xy, inscription, disc_r, inscription_at, size_mm, height,
                                        grid_mm, design.legend_font or None)
    return out
