"""The fast area opening/closing must equal scikit-image's, bit for bit, on every kind of binary image."""

import numpy as np
import pytest
from skimage import morphology as skm

from basrelief.npr.setmorph import area_closing, area_opening


def _image(rng, shape, density, smooth):
    """A binary uint8 image: white noise, or blurred noise thresholded (large blobs with holes and nested
    components, unlike white noise)."""
    if smooth:
        from scipy.ndimage import uniform_filter

        noise = uniform_filter(rng.random(shape), 5)
        return (noise > np.quantile(noise, 1 - density)).astype(np.uint8)
    return (rng.random(shape) < density).astype(np.uint8)


CASES = [
    # (height, width, share of 1s, smooth, area threshold, connectivity)
    (7, 9, 0.5, False, 3, 1),
    (20, 31, 0.5, True, 10, 2),
    (33, 17, 0.3, False, 5, 1),
    (40, 40, 0.6, True, 30, 2),
    (25, 38, 0.5, False, 4, 1),
    (25, 38, 0.4, True, 60, 2),
    (64, 80, 0.7, False, 16, 1),
    (64, 80, 0.5, True, 100, 2),
    (48, 52, 0.5, True, 2, 1),
    (10, 12, 0.5, False, 500, 1),  # threshold above the image's area: skimage returns zeros
    (3, 3, 0.5, False, 1, 2),  # threshold 1: the identity
]


@pytest.mark.parametrize("h,w,density,smooth,area,conn", CASES)
def test_equals_skimage_uint8(h, w, density, smooth, area, conn):
    rng = np.random.default_rng(h * 1000 + w)
    img = _image(rng, (h, w), density, smooth)
    np.testing.assert_array_equal(area_opening(img, area, conn), skm.area_opening(img, area, conn))
    np.testing.assert_array_equal(area_closing(img, area, conn), skm.area_closing(img, area, conn))


@pytest.mark.parametrize("dtype", [bool, np.uint8, np.uint16, np.int64, np.float32, np.float64])
def test_equals_skimage_in_every_dtype(dtype):
    # The closing inverts in the image's dtype as skimage does (255 - x, -1 - x, 1 - x, not x): still exact,
    # and the result keeps the input's dtype.
    rng = np.random.default_rng(7)
    img = _image(rng, (50, 61), 0.5, True).astype(dtype)
    for area, conn in ((3, 1), (25, 2)):
        for ours, theirs in ((area_opening, skm.area_opening), (area_closing, skm.area_closing)):
            out = ours(img, area, conn)
            assert out.dtype == img.dtype
            np.testing.assert_array_equal(out, theirs(img, area, conn))


def test_uniform_images():
    for value in (0, 1):
        img = np.full((9, 11), value, np.uint8)
        for area in (5, 200):
            np.testing.assert_array_equal(area_opening(img, area), skm.area_opening(img, area))
            np.testing.assert_array_equal(area_closing(img, area), skm.area_closing(img, area))


def test_removes_small_blob_keeps_large_and_fills_small_hole():
    img = np.zeros((40, 40), np.uint8)
    img[5:8, 5:8] = 1  # 9 pixels
    img[20:30, 20:30] = 1  # 100 pixels
    img[24:26, 24:26] = 0  # a 4-pixel hole in it
    img[33:39, 2:38] = 1
    img[34:38, 3:17] = 0  # a 56-pixel hole
    out = area_opening(img, 20)
    assert out[6, 6] == 0
    assert (out[20:30, 20:30] == img[20:30, 20:30]).all()  # the large blob stays, hole and all
    closed = area_closing(img, 20)
    assert (closed[20:30, 20:30] == 1).all()  # the small hole is filled
    assert (closed[34:38, 3:17] == 0).all()  # the large one stays
    assert closed[6, 6] == 1


def test_rejects_bad_input():
    with pytest.raises(ValueError):
        area_opening(np.zeros((3, 3, 3)), 4)
    with pytest.raises(ValueError):
        area_closing(np.zeros((5, 5)), 4, connectivity=3)


@pytest.mark.parametrize("img", [np.array([[0, 1], [2, 1]], np.uint8), np.array([[0.0, 0.5], [1.0, 1.0]]),
                                 np.array([[0.0, np.nan], [1.0, 1.0]]), np.array([[0, -1], [1, 1]])])
def test_refuses_a_grey_image(img):
    for fn in (area_opening, area_closing):
        with pytest.raises(ValueError, match="binary image"):
            fn(img, 4)


@pytest.mark.parametrize("h,w,density,smooth,area,conn", CASES[:-2])
def test_clean_lines_is_closing_then_opening(h, w, density, smooth, area, conn):
    # clean_lines labels the lines and then the white directly: the same as the closing and opening here.
    from basrelief.npr.abstract import clean_lines
    from basrelief.npr.setmorph import large_components

    rng = np.random.default_rng(h * 7 + w)
    img = _image(rng, (h, w), density, smooth)
    expected = area_opening(area_closing(img, area, conn), max(2, area // 3), conn)
    np.testing.assert_array_equal(clean_lines(img.astype(np.float32), area, max(2, area // 3), conn), expected)
    np.testing.assert_array_equal(large_components(img.astype(bool), area, conn), area_opening(img, area, conn) > 0)
