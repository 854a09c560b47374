"""Legends: a line of text set with its font's kerning, then laid letter by letter along an arc.

The line is drawn once, straight, by FreeType (Pillow), with the font's own kerning (OpenType GPOS
through libraqm where Pillow has it, else the ``kern`` table) and the open letter-spacing coin
lettering uses. Its signed distance (mm, positive inside a letter) is what the relief is made from
(:func:`basrelief.design.profile.drafted`), so the letters' flanks get their draft and their edges are
anti-aliased by the ramp itself.

On the coin each letter stands upright on the arc, as a die-sinker punches them: a point of the
legend's ring belongs to the letter whose centre is nearest in angle, and is mapped into that letter's
own frame (its foot on the baseline circle, its axis along the radius) by a rotation. A rotation keeps
distances, so the draft holds on the arc as it does on the straight line.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from ..core.errors import ConfigError
from .profile import signed_distance

DEFAULT_FONT = Path(__file__).resolve().parent.parent / "assets" / "fonts" / "Quattrocento-Regular.otf"
TRACKING = 0.12  # extra space after each letter, in capital heights: coin legends are set open
WORD_SPACE = 0.35  # extra space at a word break, in capital heights, so words read apart on the arc
PAD = 0.6  # the drawn line's margin around the capitals, in capital heights (descenders, accents)
FAR = -1e3  # signed distance (mm) of points no letter is near


@dataclass(frozen=True)
class SetLine:
    """A line of text set straight: where each letter stands on it, and each letter's signed distance.

    The letters are drawn apart, each in its own cell of ``atlas`` (so one letter's distance never sees
    its neighbour, and a point is measured against the two letters nearest it on the arc).
    """

    atlas: np.ndarray  # (rows, cols) float32, mm, positive inside a letter
    cells_px: np.ndarray  # (n, 2): each letter's centre column in the atlas, and its cell's half width
    centres_mm: np.ndarray  # each letter's centre along the set line, from the line's middle
    baseline_px: float  # the baseline's row in the atlas
    px_per_mm: float
    cap_mm: float


@functools.lru_cache(maxsize=8)
def _font(path: str, size: int):
    from PIL import ImageFont

    try:
        return ImageFont.truetype(path, size)
    except OSError:
        raise ConfigError(f"legend_font {path}: not a TrueType or OpenType font Pillow can read") from None


def font_for(path: str | Path | None, cap_px: float):
    """The font (default: the bundled Quattrocento) at the size whose capital H is ``cap_px`` tall."""
    path = str(path) if path else str(DEFAULT_FONT)
    if not Path(path).is_file():
        raise ConfigError(f"legend_font {path}: no such file")
    ref = _font(path, 200)
    _, top, _, bottom = ref.getbbox("H", anchor="ls")
    if bottom - top <= 0:
        raise ConfigError(f"legend_font {path}: has no capital H to size the letters by")
    return _font(path, max(4, round(200 * cap_px / (bottom - top))))


def pen_positions(font, text: str, tracking_px: float, word_px: float) -> np.ndarray:
    """Each character's pen position: the kerned advance of the text before it (as the font sets the
    pair), plus the letter-spacing, and the word spacing at each space before it."""
    kerned = np.array([font.getlength(text[: i + 1]) - font.getlength(text[i]) for i in range(len(text))])
    spaces = np.cumsum([0] + [c == " " for c in text[:-1]])
    return kerned + tracking_px * np.arange(len(text)) + word_px * spaces


def set_line(text: str, cap_mm: float, px_per_mm: float, font_path: str | Path | None = None) -> SetLine:
    """``text`` set straight with capitals ``cap_mm`` tall, each letter drawn at ``px_per_mm`` in its cell."""
    from PIL import Image, ImageDraw

    cap_px = cap_mm * px_per_mm
    font = font_for(font_path, cap_px)
    pen = pen_positions(font, text, TRACKING * cap_px, WORD_SPACE * cap_px)
    pad = PAD * cap_px
    letters = [(x + font.getlength(ch) / 2, ch) for x, ch in zip(pen, text) if not ch.isspace()]
    if not letters:
        return SetLine(np.full((1, 1), FAR, np.float32), np.zeros((0, 2)), np.zeros(0), 0.0, px_per_mm, cap_mm)
    halves = np.array([font.getlength(ch) / 2 + pad for _, ch in letters])
    starts = np.concatenate([[0.0], np.cumsum(2 * np.ceil(halves))])
    height = int(math.ceil(cap_px + 2 * pad))
    baseline = pad + cap_px
    canvas = Image.new("L", (int(starts[-1]), height), 0)
    draw = ImageDraw.Draw(canvas)
    for (_, ch), x0, half in zip(letters, starts, halves):
        draw.text((x0 + np.ceil(half) - font.getlength(ch) / 2, baseline), ch, fill=255, font=font, anchor="ls")
    atlas = signed_distance(np.asarray(canvas) >= 128) / np.float32(px_per_mm)
    centres = np.array([c for c, _ in letters])
    cells = np.column_stack([starts[:-1] + np.ceil(halves), halves])
    return SetLine(atlas.astype(np.float32), cells, (centres - (centres[0] + centres[-1]) / 2) / px_per_mm,
                   baseline, px_per_mm, cap_mm)


def _wrapped(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def arc_span(line: SetLine, mid_r: float) -> float:
    """The angle (radians) between the first and the last letters' centres on a circle of ``mid_r``."""
    c = line.centres_mm
    return float((c.max() - c.min()) / mid_r) if len(c) else 0.0


def on_arc(line: SetLine, xy: np.ndarray, baseline_r: float, mid_r: float, top: bool) -> np.ndarray:
    """The signed distance (mm) of points ``xy`` (n, 2; mm from the coin's centre) to the line set on
    an arc centred on the top (``top``: read clockwise, letters' feet on ``baseline_r`` towards the
    centre) or the bottom (read upright, left to right, feet towards the rim) of the coin: the larger of
    the distances to the two letters nearest in angle (a union of shapes is the max of their distances)."""
    out = np.full(len(xy), FAR, np.float32)
    n = len(line.centres_mm)
    if not n:
        return out
    angles = line.centres_mm / mid_r  # each letter's angle from the legend's middle, in reading order
    phi = np.arctan2(xy[:, 1], xy[:, 0])
    t = _wrapped(np.pi / 2 - phi) if top else _wrapped(phi + np.pi / 2)
    reach = float(line.cells_px[:, 1].max()) / line.px_per_mm / mid_r
    near = np.flatnonzero((t >= angles[0] - reach) & (t <= angles[-1] + reach))
    first = np.clip(np.searchsorted(angles, t[near]) - 1, 0, n - 1)  # the letter at or before each point
    for g in (first, np.minimum(first + 1, n - 1)):
        psi = (np.pi / 2 - angles[g]) if top else (angles[g] - np.pi / 2)  # the letter's polar angle
        er = np.stack([np.cos(psi), np.sin(psi)], axis=1)
        right = np.stack([np.sin(psi), -np.cos(psi)], axis=1) * (1 if top else -1)
        up = er if top else -er
        rel = xy[near] - baseline_r * er  # from the letter's foot, in its upright frame
        u = rel[:, 0] * right[:, 0] + rel[:, 1] * right[:, 1]
        v = rel[:, 0] * up[:, 0] + rel[:, 1] * up[:, 1]
        out[near] = np.maximum(out[near], letter_distance(line, g, u, v))
    return out


def on_line(line: SetLine, xy: np.ndarray, baseline_y: float, centre_x: float = 0.0) -> np.ndarray:
    """The signed distance (mm) of points ``xy`` to the line set straight, centred on ``centre_x``, its
    baseline at ``baseline_y`` (an inscription in the field)."""
    out = np.full(len(xy), FAR, np.float32)
    n = len(line.centres_mm)
    if not n:
        return out
    x = xy[:, 0] - centre_x
    reach = float(line.cells_px[:, 1].max()) / line.px_per_mm
    near = np.flatnonzero((x >= line.centres_mm[0] - reach) & (x <= line.centres_mm[-1] + reach))
    first = np.clip(np.searchsorted(line.centres_mm, x[near]) - 1, 0, n - 1)
    for g in (first, np.minimum(first + 1, n - 1)):
        d = letter_distance(line, g, x[near] - line.centres_mm[g], xy[near, 1] - baseline_y)
        out[near] = np.maximum(out[near], d)
    return out


def line_width_mm(line: SetLine) -> float:
    """The set line's width from its first letter's left to its last letter's right side (mm)."""
    if not len(line.centres_mm):
        return 0.0
    halves = line.cells_px[:, 1] / line.px_per_mm - PAD * line.cap_mm  # the cells' margins are not the letters'
    return float(line.centres_mm[-1] - line.centres_mm[0] + halves[0] + halves[-1])


def letter_distance(line: SetLine, g: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The signed distance of points to letter ``g[i]``, given in that letter's frame: ``u`` mm to the
    right of its centre, ``v`` mm above its baseline."""
    u_px, v_px = u * line.px_per_mm, v * line.px_per_mm
    centre, half = line.cells_px[g, 0], line.cells_px[g, 1]
    d = ndimage.map_coordinates(line.atlas, np.stack([line.baseline_px - v_px, centre + u_px]), order=1,
                                mode="constant", cval=FAR, prefilter=False)
    return np.where(np.abs(u_px) < half - 1, d, FAR)  # not into the next cell of the atlas
