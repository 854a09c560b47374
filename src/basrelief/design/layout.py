"""Where a coin's parts go: the rings inside the rim (border, legend) and the disc the portrait fills.

All radii are millimetres from the coin's centre. From the rim inwards: the rim's inner edge, a
border band (beads, denticles, a line), the legend band (the capitals' height), a clearance, and the
portrait's disc. Proportions follow struck coins: letters about 7 % of the diameter, a border about
3 %, the clearances a fraction of the letter height.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..config import MARGIN_MM, DesignConfig
from ..core.errors import ConfigError

LEGEND_SHARE = 0.07  # the capitals' height / the diameter (a 38.6 mm crown: 2.7 mm letters)
BORDER_SHARE = 0.03  # the border band's width / the diameter
BORDER_GAP = 0.15  # between the border and the letters' outer side, in letter heights
PORTRAIT_GAP = 0.3  # between the letters' inner side and the portrait, in letter heights
RIM_GAP = 0.05  # between the rim's flank and the border band, in border widths
LETTER_RELIEF = 0.4  # the letters' and the border's height / the portrait's depth
BASIN_SHARE = 0.3  # a basin field's depth at the centre / the portrait's depth


@dataclass(frozen=True)
class CoinLayout:
    """The radii of a coin's parts (mm); a band is (inner, outer), None when the coin has no such part."""

    rim_inner: float
    border: tuple[float, float] | None
    legend: tuple[float, float] | None
    portrait: float  # the portrait's disc: the bust is scaled into it and truncated by its circle
    letter_mm: float  # the capitals' height (0 without a legend)


def layout_for(cfg) -> CoinLayout:
    """The layout of an :class:`~basrelief.config.ExportConfig`'s coin: its diameter, rim, margin and design."""
    return coin_layout(cfg.across_mm, cfg.rim_width_mm, MARGIN_MM, cfg.design)


def coin_layout(diameter_mm: float, rim_mm: float, margin_mm: float, design: DesignConfig) -> CoinLayout:
    """The rings of a ``diameter_mm`` coin with a ``rim_mm`` rim, from the outside in (see the module notes).

    Without border or legend the portrait's disc reaches ``margin_mm`` short of the rim, as a plain coin.
    A layout that leaves the portrait less than a quarter of the coin's radius is refused.
    """
    rim_inner = diameter_mm / 2 - rim_mm
    edge = rim_inner
    border = None
    if design.border != "none":
        width = BORDER_SHARE * diameter_mm
        outer = rim_inner - RIM_GAP * width
        border = (outer - width, outer)
        edge = border[0]
    legend, letter = None, 0.0
    if design.legends:
        letter = design.legend_mm if design.legend_mm is not None else LEGEND_SHARE * diameter_mm
        outer = edge - (BORDER_GAP * letter if border else margin_mm)
        legend = (outer - letter, outer)
        portrait = legend[0] - PORTRAIT_GAP * letter
    else:
        portrait = edge - margin_mm
    if portrait < 0.25 * diameter_mm / 2:
        raise ConfigError(f"a {diameter_mm:g} mm coin with a {rim_mm:g} mm rim"
                          + (f" and {letter:g} mm letters" if letter else "")
                          + (f", a {design.border} border" if border else "")
                          + f" leaves the portrait a {max(portrait, 0):.2f} mm radius; use smaller letters "
                            "(legend_mm) or a larger coin")
    return CoinLayout(rim_inner=rim_inner, border=border, legend=legend, portrait=portrait, letter_mm=letter)
