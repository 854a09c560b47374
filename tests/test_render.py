"""Pictures of reliefs: metal shading, shadows, oblique views, the colormap, the stage sheet, the CLI."""

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from basrelief import cli
from basrelief.core.errors import ConfigError
from basrelief.core.geometry import height_to_normals, lambert, unit
from basrelief.core.geometry import LUMA
from basrelief.core.imageio import write_height_tiff
from basrelief.render.colormap import colormap, contour_lines, height_colormap
from basrelief.render.metal import cast_shadow
from basrelief.render.shade import render_relief
from basrelief.render.sheet import contact_sheet
from basrelief.render.views import oblique_view, trace_height_field

N = 96


def bump(radius=30.0, height=None, size=N):
    """A hemisphere (or a hemi-ellipsoid of the given height) on a flat field, centred."""
    r, c = np.mgrid[0:size, 0:size].astype(np.float64)
    c0 = (size - 1) / 2
    rho2 = ((r - c0) ** 2 + (c - c0) ** 2) / radius**2
    h = np.sqrt(np.clip(1.0 - rho2, 0.0, None)) * (radius if height is None else height)
    return h.astype(np.float32), rho2 < 1.0


def luminance(rgb):
    return rgb @ LUMA


# --------------------------------------------------------------------------------------------- shading

@pytest.mark.parametrize("material", ["gold", "silver", "bronze", "plain"])
def test_light_from_the_right_brightens_the_right_side(material):
    h, m = bump()
    img = render_relief(h, m, material=material, light=(1.0, 0.0, 1.0))
    assert img.shape == (N, N, 3) and img.dtype == np.float32
    assert 0.0 <= img.min() and img.max() <= 1.0 and np.all(np.isfinite(img))
    lum = luminance(img)
    half = N // 2
    right, left = lum[:, half:][m[:, half:]].mean(), lum[:, :half][m[:, :half]].mean()
    # Measured (luma, right vs left half): gold 0.385 vs 0.294, silver 0.442 vs 0.349, bronze 0.366 vs
    # 0.245, plain 0.618 vs 0.188. A metal's left half still reflects the sky, hence the smaller margin;
    # a mirrored x convention would swap the halves.
    assert right > left + 0.05


def test_gold_is_warmer_than_silver():
    h, m = bump()
    gold = render_relief(h, m, material="gold")
    silver = render_relief(h, m, material="silver")
    warmth = lambda im: float(np.mean(im[..., 0] - im[..., 2]))
    # Measured: mean R - B is 0.292 for gold, 0.015 for silver.
    assert warmth(gold) > 0.15 and warmth(silver) < 0.08
    assert np.all(gold[..., 0] >= gold[..., 2] - 1e-6)


def test_specular_highlight_follows_the_light():
    h, m = bump()
    centre = (N - 1) / 2
    spots = {}
    for sx in (-1.0, 1.0):
        lum = luminance(render_relief(h, m, material="silver", light=(sx, 0.0, 1.0), shadows=False))
        row, col = np.unravel_index(np.argmax(np.where(m, lum, -1)), lum.shape)
        spots[sx] = col - centre
        # The mirror direction of (+-1, 0, 1) seen from +z is a normal tilted 22.5 degrees: x = R sin 22.5 = 11.5;
        # measured at columns -12.5 and +10.5 from the centre (the GGX peak sits on a sampled pixel).
        assert abs(row - centre) <= 2
    assert spots[1.0] > 6 and spots[-1.0] < -6
    assert abs(spots[1.0] - 11.5) <= 3 and abs(spots[-1.0] + 11.5) <= 3


def test_plain_is_the_pipelines_lambert_image():
    h, _ = bump()
    l = (0.3, 0.5, 1.0)
    img = render_relief(h, material="plain", light=l, shadows=False)
    np.testing.assert_allclose(img[..., 0], lambert(height_to_normals(h), unit(l), 0.8), atol=1e-6)
    assert np.array_equal(img[..., 0], img[..., 2])


def test_cast_shadow_falls_away_from_the_light():
    h = np.zeros((40, 60), np.float32)
    h[15:25, 28:32] = 10.0  # a wall
    lit = cast_shadow(h, (1.0, 0.0, 1.0))  # light from the right, 45 degrees: shadow 10 px to the left
    assert lit[20, 22] < 0.05 and lit[20, 34] > 0.99 and lit[5, 10] > 0.99
    assert lit[20, 15] > 0.99  # beyond the shadow's length


def test_background_colour_outside_mask():
    h, m = bump()
    img = render_relief(h, m, background=(0.0, 0.0, 1.0))
    assert np.all(img[~m] == np.array([0.0, 0.0, 1.0], np.float32))
    assert not np.all(render_relief(h, m)[~m] == np.array([0.0, 0.0, 1.0], np.float32))


def test_refuses_bad_heights_and_directions():
    h, m = bump()
    bad = h.copy()
    bad[3, 3] = np.nan
    with pytest.raises(ConfigError):
        render_relief(bad)
    with pytest.raises(ConfigError, match="zero"):
        render_relief(h, light=(0, 0, 0))
    with pytest.raises(ConfigError):
        render_relief(h, m[:10])
    with pytest.raises(ConfigError):
        render_relief(h, material="wood")


# --------------------------------------------------------------------------------------------- views

def test_oblique_view_shows_background_that_grows_with_yaw():
    h, m = bump(radius=30, height=8)
    dark = []
    for yaw in (0, 20, 40):
        img = oblique_view(h, m, yaw, 0, material="gold")
        assert img.shape == (N, N, 3) and not np.isnan(img).any()
        _, _, hit = trace_height_field(h, yaw, 0)
        dark.append(int((~hit).sum()))
    # Orthographic: a field N wide turned by yaw covers N cos(yaw): (1 - cos 40) * 96 = 22 columns missed.
    assert dark[0] == 0 and dark[0] < dark[1] < dark[2]
    assert abs(dark[2] / N - N * (1 - np.cos(np.radians(40)))) < 4


def test_frontal_view_through_views_matches_shade():
    h, m = bump()
    a = render_relief(h, m, material="silver", view=(0.0, 0.0))
    b = oblique_view(h, m, 0.0, 0.0, material="silver")
    assert np.abs(a - b).max() < 0.02


def _unseen_plane(h, m, yaw):
    """Grid pixels of the flat field that no output pixel sees (gaps of resampling closed by a dilation)."""
    rows, cols, hit = trace_height_field(h, yaw, 0)
    seen = np.zeros(h.shape, bool)
    seen[np.rint(rows[hit]).astype(int), np.rint(cols[hit]).astype(int)] = True
    seen = ndimage.binary_dilation(seen, iterations=1)
    return ~seen & ~m


def test_taller_relief_occludes_more_and_on_the_far_side():
    low, m = bump(radius=20, height=5)
    tall, _ = bump(radius=20, height=25)
    centre = (N - 1) / 2
    hidden_low = _unseen_plane(low, m, 40).sum()
    hidden_tall = _unseen_plane(tall, m, 40).sum()
    # Measured: 0 plane pixels hidden behind the low bump, 224 behind the tall one.
    assert hidden_tall > hidden_low + 100
    left_foot = (int(round(centre)), int(round(centre - 20 - 6)))
    assert _unseen_plane(tall, m, 40)[left_foot]  # camera to the right: the field left of the bump is hidden
    assert not _unseen_plane(tall, m, -40)[left_foot]


def test_oblique_view_refuses_edge_on():
    h, m = bump()
    with pytest.raises(ConfigError):
        oblique_view(h, m, 90, 0)


# --------------------------------------------------------------------------------------------- colormap

def test_colormap_luminance_rises_monotonically():
    lum = luminance(colormap(np.linspace(0, 1, 512)))
    assert np.all(np.diff(lum) > 0)
    assert lum[-1] - lum[0] > 0.6  # measured 0.120 -> 0.845 (dark purple to yellow)


def test_height_colormap_grey_outside_and_contours():
    h, m = bump(radius=30, height=10)
    img = height_colormap(h, m)
    assert np.allclose(img[~m], 0.5)
    lines = contour_lines(h, 2.0) & m
    assert lines.sum() > 0
    img2 = height_colormap(h, m, contour_step=2.0)
    assert np.all(img2[lines] < 0.1) and np.array_equal(img2[~lines], img[~lines])
    # Higher is brighter: the top of the bump is brighter than its foot.
    lum = luminance(img)
    assert lum[N // 2, N // 2] > lum[N // 2, N // 2 - 27] + 0.3


# --------------------------------------------------------------------------------------------- sheet

def test_contact_sheet_layout_and_labels():
    h, m = bump()
    panels = [(f"panel {i}", render_relief(h, m) if i % 2 else luminance(render_relief(h, m))) for i in range(7)]
    panels.append(("", np.full((50, 100), 0.3, np.float32)))  # wider panel, no caption
    sheet = contact_sheet(panels, columns=4, cell_width=120, padding=10)
    cell_h = 60  # the wide panel fits 120 wide at height 60, so every panel is scaled to height 60
    assert sheet.shape[1] == 10 + 4 * (120 + 10)
    assert sheet.dtype == np.float32 and sheet.shape[2] == 3
    rows = 2
    label_h = (sheet.shape[0] - 10 - rows * (cell_h + 10)) // rows
    assert 10 < label_h < 40
    bg = sheet[1, 1]
    for k in range(8):
        r, c = divmod(k, 4)
        x0 = 10 + c * 130
        y0 = 10 + r * (cell_h + label_h + 10)
        picture = sheet[y0:y0 + cell_h, x0:x0 + 120]
        strip = sheet[y0 + cell_h + 2:y0 + cell_h + label_h, x0:x0 + 120]
        ink = np.any(np.abs(strip - bg) > 0.2, axis=-1).sum()
        assert np.any(np.abs(picture - bg) > 0.05)
        if k < 7:
            assert ink > 20, f"caption {k} not drawn"
        else:
            assert ink == 0  # empty caption: the check above can fail


def test_contact_sheet_refuses_nothing_and_bad_shapes():
    with pytest.raises(ConfigError):
        contact_sheet([])
    with pytest.raises(ConfigError):
        contact_sheet([("x", np.zeros((4, 4, 2)))])


# --------------------------------------------------------------------------------------------- CLI

def test_cli_render_writes_a_png(tmp_path, capsys):
    h, _ = bump()
    src = write_height_tiff(tmp_path / "height.tiff", h)
    out = tmp_path / "pics" / "gold.png"
    assert cli.main(["render", str(src), "-o", str(out), "--light", "-1,1,1", "--view", "-30,20", "-q"]) == 0
    with Image.open(out) as im:
        assert im.format == "PNG" and im.mode == "RGB" and im.size == (N, N)
    out2 = tmp_path / "cm.png"
    assert cli.main(["render", str(src), "-o", str(out2), "--colormap", "--contours", "5", "-q"]) == 0
    assert Image.open(out2).size == (N, N)


def test_cli_render_rejects_a_zero_light(tmp_path, capsys):
    h, _ = bump()
    src = write_height_tiff(tmp_path / "height.tiff", h)
    out = tmp_path / "x.png"
    code = cli.main(["render", str(src), "-o", str(out), "--light", "0,0,0"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and not out.exists()
    assert len(err.splitlines()) == 1 and "--light" in err and "zero" in err


def test_a_grazing_light_over_extreme_heights_casts_shadows_without_overflow():
    # test_properties found it: a light a hair above the horizon over heights near float32's limit made the march's
    # stride count overflow (a RuntimeWarning, the count then capped); the cap is now compared before the division.
    import warnings

    from basrelief.render.metal import cast_shadow

    h = np.zeros((20, 30), np.float32)
    h[5, 5], h[6, 6] = 3e38, -3e38
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for light in ((1.0, 0.0, 1e-300), (1.0, 1.0, 1e-200), (0.3, 0.2, 1.0)):
            out = cast_shadow(h, light)
            assert out.shape == h.shape and np.isfinite(out).all() and out.min() >= 0 and out.max() <= 1
