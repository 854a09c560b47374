"""Reading every format a user drops on us, refusing the rest, writing atomically."""

import io
import json

import numpy as np
import pytest
import tifffile
from PIL import Image

from basrelief.core import files, geometry, imageio
from basrelief.core.errors import InputError, OutputError
from conftest import ASTRONAUT



@pytest.fixture
def rgb():
    rng = np.random.default_rng(1)
    return (rng.random((24, 32, 3)) * 255).astype(np.uint8)


@pytest.mark.parametrize("ext,kw", [(".jpg", {"quality": 95}), (".png", {}), (".bmp", {}), (".webp", {"lossless": True}),
                                    (".tiff", {}), (".ppm", {}), (".gif", {})])
def test_formats_read_as_grey_float(tmp_path, rgb, ext, kw):
    p = tmp_path / f"img{ext}"
    Image.fromarray(rgb).save(p, **kw)
    a = imageio.read_image(p)
    assert a.dtype == np.float32 and a.shape == (24, 32)
    assert 0 <= a.min() and a.max() <= 1
    if ext in (".png", ".bmp", ".webp", ".tiff", ".ppm"):  # lossless: exact luma
        np.testing.assert_allclose(a, (rgb / 255.0) @ geometry.LUMA, atol=1e-5)


def test_pgm_16bit_png_palette_alpha(tmp_path):
    g16 = (np.arange(64 * 64).reshape(64, 64) * 16).astype(np.uint16)
    Image.fromarray(g16).save(tmp_path / "a.png")
    np.testing.assert_allclose(imageio.read_image(tmp_path / "a.png"), g16 / 65535.0, atol=1e-6)
    Image.fromarray(g16[:, :32].astype(np.uint8)).save(tmp_path / "a.pgm")
    assert imageio.read_image(tmp_path / "a.pgm").shape == (64, 32)
    pal = Image.fromarray(np.zeros((8, 8, 3), np.uint8)).convert("P")
    pal.save(tmp_path / "p.png")
    assert imageio.read_image(tmp_path / "p.png").max() == 0
    rgba = np.zeros((8, 8, 4), np.uint8)
    rgba[..., 3] = 0  # fully transparent black composites over white
    Image.fromarray(rgba, "RGBA").save(tmp_path / "t.png")
    np.testing.assert_allclose(imageio.read_image(tmp_path / "t.png"), 1.0)


def test_float_tiff_and_exif_orientation(tmp_path):
    f = np.linspace(-3, 5, 20 * 10, dtype=np.float32).reshape(20, 10)
    tifffile.imwrite(tmp_path / "f.tiff", f)
    a = imageio.read_image(tmp_path / "f.tiff")
    assert a.min() == 0 and a.max() == 1
    np.testing.assert_allclose(imageio.read_height(tmp_path / "f.tiff"), f)
    # A tall picture stored sideways with EXIF orientation 6 (rotate 90 degrees clockwise to view).
    img = Image.fromarray(np.zeros((10, 30), np.uint8))
    exif = Image.Exif()
    exif[0x0112] = 6
    img.save(tmp_path / "r.jpg", exif=exif)
    assert imageio.read_image(tmp_path / "r.jpg").shape == (30, 10)


@pytest.mark.parametrize("content,needle", [(b"", "empty"), (b"hello, I am text", "not an image")])
def test_refuses_non_images(tmp_path, content, needle):
    p = tmp_path / "photo.jpg"
    p.write_bytes(content)
    with pytest.raises(InputError, match=needle) as e:
        imageio.read_image(p)
    assert "photo.jpg" in str(e.value)


def test_refuses_truncated_and_missing(tmp_path):
    buf = io.BytesIO()
    Image.open(ASTRONAUT).save(buf, format="PNG")
    (tmp_path / "cut.png").write_bytes(buf.getvalue()[: len(buf.getvalue()) // 2])
    with pytest.raises(InputError, match="truncated|damaged"):
        imageio.read_image(tmp_path / "cut.png")
    with pytest.raises(InputError, match="no such file"):
        imageio.read_image(tmp_path / "nope.png")


def test_pixel_limit_checked_before_decoding(tmp_path):
    Image.fromarray(np.zeros((100, 100), np.uint8)).save(tmp_path / "a.png")
    with pytest.raises(InputError, match="megapixels"):
        imageio.read_image(tmp_path / "a.png", max_pixels=5000)


def test_height_png16_round_trip_within_one_level(tmp_path):
    h = np.random.default_rng(2).normal(size=(40, 50)).astype(np.float32) * 7
    scale = imageio.write_height_png16(tmp_path / "h.png", h)
    back = imageio.read_height(tmp_path / "h.png")
    assert np.max(np.abs(back - h)) <= scale["per_level"] * 0.5 + 1e-6
    assert json.loads((tmp_path / "h.json").read_text())["per_level"] == pytest.approx(scale["per_level"])


def test_nan_heights_refused(tmp_path):
    h = np.ones((4, 4), np.float32)
    h[1, 1] = np.nan
    tifffile.imwrite(tmp_path / "n.tiff", h)
    with pytest.raises(InputError, match="NaN"):
        imageio.read_height(tmp_path / "n.tiff")


def test_atomic_writes_leave_nothing_on_failure(tmp_path):
    with pytest.raises(RuntimeError):
        with files.atomic_path(tmp_path / "x.png") as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError):
        with files.atomic_dir(tmp_path / "out") as d:
            (d / "a.txt").write_text("x")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with files.atomic_dir(tmp_path / "out") as d:
        imageio.write_png(d / "a.png", np.zeros((3, 3)))
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["a.png"]
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="is a file"):
        with files.atomic_dir(tmp_path / "file"):
            pass
