"""A big photo costs what its working frame needs: a JPEG decoded reduced by DCT scaling, other formats averaged
over blocks, the face found on a small copy; the relief is the relief of the photo decoded whole, the EXIF
orientation still applied, the pixel limit still refusing before any decoding."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from basrelief.config import PipelineConfig
from basrelief.core.errors import InputError
from basrelief.core.imageio import Photo, read_image
from basrelief.relief.photo import in_photo_pixels, read_for_frame, reduction_allowed, search_size
from basrelief.relief.pipeline import make_relief
from conftest import ASTRONAUT

SIDE = 2560  # 6.6 MP: reduced twice for the face search; big enough to show the path, small enough for a test
CFG = PipelineConfig(size=(281, 337))  # the method at a fifth of the paper's pixels


@pytest.fixture(scope="module")
def big(tmp_path_factory):
    """The astronaut upscaled to SIDE x SIDE: as a JPEG (quality 92, as a camera saves) and as a PNG."""
    folder = tmp_path_factory.mktemp("big")
    img = Image.open(ASTRONAUT).convert("RGB").resize((SIDE, SIDE), Image.LANCZOS)
    img.save(folder / "big.jpg", quality=92)
    img.save(folder / "big.png", compress_level=1)
    return folder


def test_the_search_copy_and_the_reduction_the_frame_allows():
    assert search_size((6000, 4000)) == (1024, 683)
    assert search_size((300, 600)) == (512, 1024)
    # A copy reduced 4 times on which the frame takes 0.5 frame pixels per pixel: 8 times at one pixel per frame
    # pixel, 6 with the margin; a frame magnifying the copy (a small face) needs more than the copy.
    assert reduction_allowed(0.5, 4, margin=1.0) == 8
    assert reduction_allowed(0.5, 4, margin=1.25) == 6
    assert reduction_allowed(2.0, 4) == 1


@pytest.mark.slow
def test_a_jpeg_decodes_reduced_by_dct_scaling_as_the_mean_of_its_blocks(big):
    photo = Photo(big / "big.jpg")
    assert photo.size == (SIDE, SIDE) and photo.reductions == (8, 4, 2, 1)
    assert photo.reduction_for((1024, 1024)) == 2 and photo.reduction_for((600, 600)) == 4
    whole, one = photo.picture(1)
    for r in (2, 4, 8):
        small, got = photo.picture(r)
        assert got == r and small.shape == (SIDE // r, SIDE // r, 3) and small.dtype == np.float32
        means = whole.reshape(SIDE // r, r, SIDE // r, r, 3).mean(axis=(1, 3))
        assert np.abs(small - means).mean() < 0.01  # the same picture, up to the JPEG's own rounding
    assert one == 1


def test_a_cameras_mpo_jpeg_decodes_reduced_too(big, tmp_path):
    """Many cameras write MPO: a JPEG with its previews after it; Pillow names the format apart."""
    img = Image.open(big / "big.jpg")
    img.save(tmp_path / "camera.jpg", format="MPO", save_all=True, append_images=[img.resize((160, 160))])
    photo = Photo(tmp_path / "camera.jpg")
    assert photo.format == "MPO" and photo.reductions == (8, 4, 2, 1)
    small, r = photo.picture(4)
    assert r == 4 and small.shape == (SIDE // 4, SIDE // 4, 3)


@pytest.mark.slow
def test_a_big_jpegs_relief_is_the_relief_of_its_whole_decode(big):
    image, r = read_for_frame(big / "big.jpg", CFG)
    assert r == 4 and image.shape == (SIDE // 4, SIDE // 4, 3)  # the search copy (1/2) is more than needed
    reduced = in_photo_pixels(make_relief(image, CFG), r)
    whole = make_relief(read_image(big / "big.jpg", colour=True), CFG)
    both = reduced.mask & whole.mask
    d = np.abs(reduced.heights - whole.heights)[both]
    # Measured: RMS 0.062 px, max 0.23 px of a relief 5.6 px deep, the masks differing on 0.1 % of the frame; with
    # the landmarks averaged over crops and mirrors (face/landmarks.py), RMS 0.055 px, max 0.77 px. The JPEG itself
    # moves the relief as much: the same photo saved as PNG and as this JPEG, both decoded whole, give reliefs RMS
    # 0.046 px, max 0.18 px apart. The bounds are about twice the measures.
    assert np.sqrt(np.mean(d ** 2)) < 0.12 and d.max() < 1.5
    assert np.mean(reduced.mask != whole.mask) < 0.003
    # The landmarks and the affine are the photo's own pixels again, as report.json promises (measured: the
    # landmarks 2.5 photo pixels apart at most, a reduced pixel being 4).
    assert np.abs(reduced.landmarks[:, :2] - whole.landmarks[:, :2]).max() < 5.0
    corners = np.array([[0.0, 0.0, 1.0], [SIDE - 1.0, SIDE - 1.0, 1.0]])
    assert np.abs(corners @ reduced.affine.T - corners @ whole.affine.T).max() < 1.0  # frame pixels


def test_exif_orientation_is_applied_to_the_reduced_decoding(big, tmp_path):
    """A tall photo stored sideways with EXIF orientation 6 (turn 90 degrees clockwise to view) reads upright."""
    upright = Image.open(big / "big.jpg").crop((256, 0, SIDE - 256, SIDE))  # 2048 x 2560, portrait
    upright.save(tmp_path / "upright.jpg", quality=92)
    exif = Image.Exif()
    exif[0x0112] = 6
    upright.transpose(Image.Transpose.ROTATE_90).save(tmp_path / "sideways.jpg", quality=92, exif=exif)
    photo = Photo(tmp_path / "sideways.jpg")
    assert photo.size == (2048, 2560)
    a, ra = read_for_frame(tmp_path / "sideways.jpg", CFG)
    b, rb = read_for_frame(tmp_path / "upright.jpg", CFG)
    assert ra == rb == 4 and a.shape == b.shape == (640, 512, 3)
    assert np.abs(a - b).mean() < 0.01


@pytest.mark.slow
def test_a_png_is_decoded_whole_once_and_averaged_over_blocks(big):
    photo = Photo(big / "big.png")
    assert photo.reductions == (1,) and photo.reduction_for((1024, 1024)) == 2
    whole, _ = photo.picture(1)
    small, r = photo.picture(5)
    assert r == 5 and small.shape == (SIDE // 5, SIDE // 5, 3)
    means = whole.reshape(SIDE // 5, 5, SIDE // 5, 5, 3).mean(axis=(1, 3))
    assert np.abs(small - means).max() <= 1.0 / 255 + 1e-6  # Pillow's box filter, rounded to 8 bits
    image, r = read_for_frame(big / "big.png", CFG)
    assert r >= 2  # decoded whole, then taken as far down as the frame allows
    relief = in_photo_pixels(make_relief(image, CFG), r)
    assert relief.mask.any() and len(relief.landmarks) == 468


def test_a_small_photo_is_read_as_it_is():
    image, r = read_for_frame(ASTRONAUT, CFG)
    assert r == 1
    np.testing.assert_array_equal(image, read_image(ASTRONAUT, colour=True))


def test_the_pixel_limit_refuses_before_decoding(big, tmp_path):
    from basrelief.options import run_config
    from basrelief.outputs import make_folder

    with pytest.raises(InputError, match="6.6 megapixels, over the limit of 1.0"):
        Photo(big / "big.jpg", max_pixels=1_000_000)
    run = run_config({"frame_size": "281x337"})
    with pytest.raises(InputError, match="over the limit"):
        make_folder(big / "big.jpg", run, tmp_path / "out", max_pixels=1_000_000)
    assert not (tmp_path / "out").exists()
