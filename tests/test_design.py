"""A coin as a mint designs it: legends read back by OCR, drafted flanks and nothing above the rim measured on the
mesh, the die the coin's mirror, the bust truncated by a curve, and the refusals of what cannot be struck."""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess

import numpy as np
import pytest
from scipy import ndimage

from basrelief.cli import main
from basrelief.config import DesignConfig, ExportConfig
from basrelief.design import coin_layout
from basrelief.design.lettering import font_for, pen_positions, set_line
from basrelief.design.profile import drafted
from basrelief.core.errors import ConfigError
from basrelief.export import read_binary_stl, relief_solid
from basrelief.export.formats import heightmap_mm
from basrelief.core.imageio import read_height, read_image, write_png

from conftest import ASTRONAUT

DIAMETER, RIM = 38.6, 1.5
LEGEND, BOTTOM = "GRACE HOPPER", "1906 1992"
DESIGN = DesignConfig(legend=LEGEND, legend_bottom=BOTTOM, border="beads")
LAYOUT = coin_layout(DIAMETER, RIM, 0.5, DESIGN)


@pytest.fixture(scope="module")
def coin(tmp_path_factory):
    """The issue's coin, made as a user makes it, on the bundled photo."""
    out = tmp_path_factory.mktemp("coin") / "hopper"
    rc = main(["make", str(ASTRONAUT), "-o", str(out), "--quiet", "--shape", "coin", "--size-mm", str(DIAMETER),
               "--legend", LEGEND, "--legend-bottom", BOTTOM, "--border", "beads"])
    assert rc == 0
    return out


def _unrolled(z: np.ndarray, spacing: float, top: bool) -> np.ndarray:
    """The legend's ring of a height map in mm, unrolled into a straight strip (letters upright, dark on white)."""
    inner, outer = LAYOUT.legend
    pad = 0.15 * LAYOUT.letter_mm
    r = np.linspace(outer + pad, inner - pad, 100) if top else np.linspace(inner - pad, outer + pad, 100)
    centre = np.pi / 2 if top else -np.pi / 2
    half = math.radians(80)
    a = np.linspace(centre + half, centre - half, 1400) if top else np.linspace(centre - half, centre + half, 1400)
    rr, aa = np.meshgrid(r, a, indexing="ij")
    rows, cols = z.shape
    v = ndimage.map_coordinates(z, [(rows - 1) / 2 - rr * np.sin(aa) / spacing,
                                    (cols - 1) / 2 + rr * np.cos(aa) / spacing], order=1)
    return np.where(v > np.median(v) + 0.1, 0.0, 1.0).astype(np.float32)


def _ocr(picture: np.ndarray, tmp_path, name: str) -> str:
    path = tmp_path / f"{name}.png"
    write_png(path, picture)
    out = subprocess.run(["tesseract", str(path), "stdout", "--psm", "7"], capture_output=True, text=True, timeout=60)
    return re.sub(r"[^A-Z0-9 ]", "", out.stdout.upper()).strip()


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("tesseract") is None, reason="needs Debian's tesseract-ocr (.ci/run installs it)")
def test_the_legends_read_back_by_ocr_from_relief_mm(coin, tmp_path):
    z = read_height(coin / "relief_mm.png")
    scale = json.loads((coin / "relief_mm.json").read_text())
    assert scale["units"] == "mm" and scale["mm_per_level"] > 0
    assert _ocr(_unrolled(z, scale["mm_per_pixel"], True), tmp_path, "top").replace(" ", "") == "GRACEHOPPER"
    assert _ocr(_unrolled(z, scale["mm_per_pixel"], False), tmp_path, "bottom").replace(" ", "") == "19061992"


@pytest.mark.slow
def test_the_coin_is_watertight_of_the_asked_size_and_its_render_shows_the_coin(coin):
    report = json.loads((coin / "report.json").read_text())
    mesh = report["mesh"]
    assert mesh["watertight"] and mesh["winding_consistent"]
    assert mesh["size_mm"][0] == pytest.approx(DIAMETER, abs=1e-6) and mesh["size_mm"][1] == pytest.approx(DIAMETER, abs=1e-6)
    assert report["clearance_mm"] >= 0 and report["relief_mm"]["path"] == "relief_mm.png"
    picture = read_image(coin / "render.png", colour=True)
    h, w = picture.shape[:2]
    assert h == w  # the coin's square, not the relief's 701x841 frame
    assert np.all(picture[:3, :3] > 0.98)  # the corners outside the coin are paper
    # the legend's band in the proof carries the letters: far more contrast than the plain field
    rr, cc = np.mgrid[:h, :w]
    r_mm = np.hypot(rr - (h - 1) / 2, cc - (w - 1) / 2) * (DIAMETER / w)
    grey = picture.mean(axis=2)
    band = (r_mm > LAYOUT.legend[0]) & (r_mm < LAYOUT.legend[1]) & (rr < h / 2)
    # bare field: the letters' drafted feet reach 0.1-0.2 mm inside the band's inner edge (the flank is centred on
    # the outline), so the gap stops 0.2 mm short of it; there the proof is flat (s.d. 1e-7 measured)
    gap = (r_mm > LAYOUT.portrait + 0.1) & (r_mm < LAYOUT.legend[0] - 0.2) & (rr < h / 2)
    assert grey[gap].std() < 0.01 and grey[band].std() > 0.1  # measured 0.16


@pytest.mark.slow
def test_letter_flanks_are_drafted_and_nothing_stands_above_the_rim(coin):
    v, f = read_binary_stl(coin / "relief.stl")
    tri = v[f].astype(np.float64)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    centre = tri.mean(axis=1)
    r = np.hypot(centre[:, 0], centre[:, 1])
    from_vertical = np.degrees(np.arcsin(np.clip(n[:, 2], -1, 1)))
    top = (n[:, 2] > 0) & (r < DIAMETER / 2 - RIM)  # the top inside the rim (not the walls nor the bottom)
    lettering = top & (r > LAYOUT.legend[0] - 0.2) & (r < LAYOUT.legend[1] + 0.2) & (from_vertical < 89.0)
    assert lettering.sum() > 1000  # the letters' flanks are there to measure
    assert from_vertical[lettering].min() >= 15.0
    assert from_vertical[top].min() >= 5.0  # every flank inside the rim: portrait, beads, letters
    vr = np.hypot(v[:, 0], v[:, 1])
    rim_top = v[vr > DIAMETER / 2 - 0.2, 2].max()
    assert v[vr < DIAMETER / 2 - RIM, 2].max() <= rim_top + 1e-6


def test_the_die_is_the_coins_mirror_with_its_lettering_reversed():
    heights = read_height_fixture()
    cfg = ExportConfig(shape="coin", design=DESIGN)
    coin = relief_solid(heights, heights > 0, cfg)
    die = relief_solid(heights, heights > 0, ExportConfig(shape="coin", design=DESIGN, die=True))
    zc, zd = coin.grid_top, die.grid_top
    both = np.isfinite(zc) & np.isfinite(zd[:, ::-1])
    assert both.mean() > 0.6  # the disc inside the rim, of its square lattice
    # the die's top is the coin's, mirrored left to right and sunk: their sum is one constant
    total = zd[:, ::-1][both] + zc[both]
    assert np.ptp(total) < 1e-3
    # and the letters really are reversed: the coin's legend is not symmetric, so the unmirrored die differs
    same = np.isfinite(zd) & np.isfinite(zc)
    assert np.ptp(zd[same] + zc[same]) > 0.1


def read_height_fixture() -> np.ndarray:
    """A bust-like field that runs off the frame's bottom and sides (as make's bust does)."""
    r, c = np.mgrid[:300, :250].astype(np.float64)
    head = 10 * np.exp(-(((r - 90) / 60) ** 2 + ((c - 125) / 45) ** 2))
    shoulders = np.where(r > 180, 6 * np.clip((r - 180) / 40, 0, 1), 0.0)
    h = head + shoulders + 0.5
    h[(r < 180) & (np.abs(c - 125) > 50 + (r > 150) * (r - 150) * 3)] = 0.0
    return h.astype(np.float32)


def test_the_bust_ends_in_a_curve_not_the_frames_straight_edge():
    heights = read_height_fixture()
    solid = relief_solid(heights, heights > 0, ExportConfig(shape="coin"))
    z = heightmap_mm(solid)
    raised = z > 0.05 * solid.depth_mm
    cols = np.flatnonzero(raised.any(axis=0))
    lowest = np.array([np.flatnonzero(raised[:, c]).max() for c in cols])
    middle = lowest[len(lowest) // 2]
    # the truncation is a circle's arc: its middle is the lowest, its ends far higher, and no straight run
    assert middle - lowest[[5, -6]].max() > 0.15 * len(cols)
    # and the field below it (between the bust and the rim) is bare all the way round: no strip cut by the frame
    rim_inner = ExportConfig(shape="coin").across_mm / 2 - RIM
    rr, cc = np.meshgrid(solid.lattice.ys, solid.lattice.xs, indexing="ij")
    ring = (np.hypot(rr, cc) > rim_inner - 0.45) & (np.hypot(rr, cc) < rim_inner - 0.1)
    assert z[ring].max() < 1e-9


def _has_raqm() -> bool:
    from PIL import features

    return bool(features.check("raqm"))


@pytest.mark.skipif(not _has_raqm(), reason="OpenType kerning needs Pillow's libraqm, which loads the system's "
                                            "FriBiDi (Debian: libfribidi0; .ci/run installs it)")
def test_kerning_and_letter_spacing_come_from_the_font():
    font = font_for(None, 200)
    kerned = pen_positions(font, "AV", 0.0, 0.0)[1]
    assert kerned < font.getlength("A") - 1  # the pair is set closer than the letters' own advances
    line = set_line("AVA", 2.0, 40.0)
    assert len(line.centres_mm) == 3 and np.all(np.diff(line.centres_mm) > 0)


def test_the_draft_profile_leans_back_by_the_angle_asked():
    d = np.linspace(-1, 1, 2001)
    for angle in (15.0, 30.0):
        z = drafted(d, 0.5, angle)
        slope = np.abs(np.diff(z) / np.diff(d)).max()
        assert math.degrees(math.atan(1 / slope)) == pytest.approx(angle, abs=0.01)
        assert z.min() == 0 and z.max() == pytest.approx(0.5)


@pytest.mark.parametrize("cfg, words", [
    (dict(shape="coin", design=DesignConfig(legend="THE UNITED STATES OF AMERICA IN GOD WE TRUST E PLURIBUS UNUM "
                                                   "LIBERTY 2026")), ["degrees", "shorten"]),
    (dict(shape="coin", design=DesignConfig(legend="GRACE HOPPER" * 3, legend_bottom="1906 1992" * 3)),
     ["degrees of the ring"]),
    (dict(shape="coin", size_mm=12.0, design=DesignConfig(legend="A", legend_mm=3.0)), ["portrait", "legend_mm"]),
])
def test_a_design_that_cannot_be_struck_is_refused_with_its_reason(cfg, words):
    with pytest.raises(ConfigError) as exc:
        relief_solid(read_height_fixture(), None, ExportConfig(**cfg))
    for w in words:
        assert w in str(exc.value)


def test_legends_on_a_plaque_and_a_bad_font_are_usage_errors(tmp_path, capsys):
    with pytest.raises(ConfigError, match="coin"):
        ExportConfig(shape="rectangle", design=DesignConfig(legend="X"))
    not_a_font = tmp_path / "font.ttf"
    not_a_font.write_text("hello")
    with pytest.raises(SystemExit) as exit_:
        main(["mesh", str(tmp_path / "h.tiff"), "-o", str(tmp_path / "c.stl"), "--shape", "coin",
              "--legend", "X", "--legend-font", str(not_a_font)])
    assert exit_.value.code == 2
    assert "not a TrueType or OpenType font" in capsys.readouterr().err


def _ocr_box(z: np.ndarray, spacing: float, x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    """A straight box (mm, +y up) of a height map in mm as dark-on-white, for OCR."""
    rows, cols = z.shape
    ys, xs = np.linspace(y1, y0, int(30 * (y1 - y0))), np.linspace(x0, x1, int(30 * (x1 - x0)))  # 30 px/mm
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    v = ndimage.map_coordinates(z, [(rows - 1) / 2 - yy / spacing, (cols - 1) / 2 + xx / spacing], order=1)
    return np.where(v > np.median(v) + 0.1, 0.0, 1.0).astype(np.float32)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("tesseract") is None, reason="needs Debian's tesseract-ocr (.ci/run installs it)")
def test_the_reverse_sets_its_lines_in_the_field_under_the_emblem(tmp_path):
    from PIL import Image, ImageDraw

    logo = Image.new("RGB", (300, 200), "white")
    ImageDraw.Draw(logo).ellipse((40, 20, 260, 180), fill="black")
    logo.save(tmp_path / "logo.png")
    out = tmp_path / "reverse"
    assert main(["reverse", "-o", str(out), "--quiet", "--text", "ONE DOLLAR", "--text", "2026",
                 "--image", str(tmp_path / "logo.png"), "--border", "beads"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["mesh"]["watertight"] and report["mesh"]["size_mm"][0] == pytest.approx(38.6, abs=1e-6)
    assert report["clearance_mm"] >= 0
    z = read_height(out / "relief_mm.png")
    s = json.loads((out / "relief_mm.json").read_text())["mm_per_pixel"]
    layout = coin_layout(38.6, 1.5, 0.5, DesignConfig(border="beads"))
    p = layout.portrait
    # the two lines sit in the lower half, the emblem above the centre
    below = _ocr_box(z, s, -0.85 * p, 0.85 * p, -0.95 * p, -0.05 * p)
    inked = np.pad((below < 0.5).any(axis=1), 1)
    below = np.pad(below, ((1, 1), (0, 0)), constant_values=1.0)
    starts = np.flatnonzero(inked[1:] & ~inked[:-1]) + 1
    ends = np.flatnonzero(~inked[1:] & inked[:-1]) + 1
    lines = [np.pad(below[a:b], 12, constant_values=1.0) for a, b in zip(starts, ends) if b - a > 10]
    assert [_ocr(line, tmp_path, f"line{k}") for k, line in enumerate(lines)] == ["ONE DOLLAR", "2026"]
    rows, cols = z.shape
    emblem = z[: rows // 2 - int(0.1 * p / s), cols // 2 - int(0.2 * p / s): cols // 2 + int(0.2 * p / s)]
    assert np.percentile(emblem, 60) > np.median(z) + 0.5 * report["mesh"]["depth_mm"]


def test_a_reverse_with_nothing_to_show_is_a_usage_error(tmp_path, capsys):
    assert main(["reverse", "-o", str(tmp_path / "r")]) == 2
    assert "--text" in capsys.readouterr().err and not (tmp_path / "r").exists()
