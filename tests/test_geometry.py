"""The frame conventions everything else relies on."""

import math

import numpy as np
import pytest

from basrelief.core import geometry as g
from basrelief.core.errors import ConfigError
from basrelief.shape.scale import scale_to_ratio


def test_ps_lights_are_the_papers():
    r2, r3, r6 = math.sqrt(2), math.sqrt(3), math.sqrt(6)
    expected = np.array([[r2 / 2, r6 / 4, r2 / 4], [-r2 / 2, r6 / 4, r2 / 4], [0, -0.5, r3 / 2]])
    np.testing.assert_allclose(g.ps_lights(), expected, atol=1e-12)
    np.testing.assert_allclose(g.ps_lights() @ g.ps_lights().T, np.eye(3), atol=1e-12)


def test_sfs_lights_above_right_and_left():
    l1, l2 = g.sfs_lights()
    assert l1[0] > 0 and l2[0] < 0 and l1[1] > 0 and l2[1] > 0
    np.testing.assert_allclose(np.linalg.norm(g.sfs_lights(), axis=1), 1.0)


def test_yale_positive_azimuth_lights_image_left():
    assert g.yale_light(25, 0)[0] < 0
    assert g.yale_light(0, 20)[1] > 0
    np.testing.assert_allclose(g.yale_light(0, 0), [0, 0, 1], atol=1e-12)


def test_head_rotation_semantics():
    face = np.array([0, 0, 1.0])
    assert (g.head_rotation(yaw=30) @ face)[0] > 0.4   # turns to the image's right
    assert (g.head_rotation(pitch=30) @ face)[1] > 0.4  # tilts up
    assert (g.head_rotation(roll=30) @ np.array([1.0, 0, 0]))[1] > 0.4  # counter-clockwise


def test_parse_vector_and_refusals():
    np.testing.assert_allclose(g.parse_vector("-1,1,1"), np.array([-1, 1, 1]) / math.sqrt(3))
    for bad in ("0,0,0", "1,2", "a,b,c", "1,nan,1"):
        with pytest.raises(ConfigError):
            g.parse_vector(bad)


def test_normals_of_a_plane_tilted_towards_the_right_face_right():
    rows, cols = np.mgrid[0:20, 0:30].astype(float)
    h = -0.5 * cols  # falls towards the right: the surface faces right (+x)
    n = g.height_to_normals(h)
    np.testing.assert_allclose(n[..., 0], 0.5 / math.sqrt(1.25), atol=1e-6)
    h = -0.5 * rows  # falls towards the bottom: faces down (-y)
    assert np.all(g.height_to_normals(h)[..., 1] < -0.4)
    p, q = g.normals_to_gradients(g.gradients_to_normals(np.full((3, 3), 0.3), np.full((3, 3), -0.2)))
    np.testing.assert_allclose(p, 0.3, atol=1e-6)
    np.testing.assert_allclose(q, -0.2, atol=1e-6)


def test_lambert_attached_shadow_and_angle():
    n = np.array([[[0, 0, 1.0], [1.0, 0, 0]]])
    img = g.lambert(n, (-1, 0, 0))
    assert img[0, 0] == 0 and img[0, 1] == 0  # facing away: black, not negative
    assert g.angular_error_deg(n[:, :1], n[:, 1:]).item() == pytest.approx(90.0)


def test_scale_to_ratio_is_exact():
    rng = np.random.default_rng(0)
    h = rng.normal(size=(50, 80))
    mask = np.zeros(h.shape, bool)
    mask[5:45, 10:70] = True
    out = scale_to_ratio(h, mask, 50.0)
    assert out[mask].min() == 0.0
    assert out[mask].max() == pytest.approx(80 / 50.0, rel=1e-6)
    assert np.all(out[~mask] == 0)
    with pytest.raises(ConfigError):
        scale_to_ratio(h, mask, 0.0)


def test_scale_to_ratio_leaves_its_input_as_it_was():
    h = np.random.default_rng(1).normal(size=(30, 40))
    kept = h.copy()
    scale_to_ratio(h, h > 0, 50.0)
    assert np.array_equal(h, kept)


@pytest.mark.parametrize("shape", [(841, 701), (2, 2), (2, 9), (9, 2), (5, 3), (400, 700)])
def test_normals_made_in_bands_of_rows_are_those_of_the_whole_frames_gradients_bit_for_bit(shape, monkeypatch):
    rng = np.random.default_rng(3)
    for h in (rng.random(shape).astype(np.float32) * 40, rng.random(shape) * 40):
        whole = g.gradients_to_normals(*g.height_gradients(h))
        assert np.array_equal(g.height_to_normals(h), whole)
        monkeypatch.setattr(g, "_BAND_PIXELS", 1)  # a band for every core, however small the frame
        assert np.array_equal(g.height_to_normals(h), whole)
        monkeypatch.undo()


def test_normals_to_gradients_of_float32_normals_is_that_of_float64_and_of_a_view():
    rng = np.random.default_rng(5)
    n = rng.standard_normal((40, 30, 3)).astype(np.float32)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    ref = g.normals_to_gradients(n.astype(np.float64), min_nz=0.05)
    for v in (n, n[5:, ::2]):
        p, q = g.normals_to_gradients(v, min_nz=0.05)
        assert p.dtype == q.dtype == np.float64
        r = ref if v is n else (ref[0][5:, ::2], ref[1][5:, ::2])
        assert np.array_equal(p, r[0]) and np.array_equal(q, r[1])


def test_mask_box_is_the_grown_bounding_box_within_the_frame():
    m = np.zeros((20, 30), bool)
    assert g.mask_box(m, 3) == (slice(0, 20), slice(0, 30))
    m[2, 5] = m[10, 26] = True
    assert g.mask_box(m) == (slice(2, 11), slice(5, 27))
    assert g.mask_box(m, 4) == (slice(0, 15), slice(1, 30))
