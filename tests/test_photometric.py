"""Photometric stereo (eq. 2 and least squares), the salient-feature enhancement, the PS relief."""

import cv2
import numpy as np
import pytest

from basrelief.config import WIDTH_TO_DEPTH
from basrelief.core.errors import ConfigError
from basrelief.core.geometry import angular_error_deg, height_to_normals, lambert, ps_lights, unit
from basrelief.shape import enhance_gradients, enhance_normals, photometric_stereo, ps_least_squares, ps_orthogonal, ps_relief, recover
from basrelief.shape.photometric import is_orthonormal
from support.synthetic import face_like, sphere_cap

H, W = 240, 200


@pytest.fixture(scope="module")
def face():
    h, m = face_like(H, W)
    n = height_to_normals(h)
    return h, m, n


def test_paper_lights_are_orthonormal_and_eq2_is_exact(face):
    h, m, n = face
    assert is_orthonormal(ps_lights())
    albedo = 0.8
    res = ps_orthogonal([lambert(n, l, albedo) for l in ps_lights()], mask=m)
    # Exact up to float32 rounding where no light is in attached shadow (all of a 50:1 face):
    # measured median 8e-5 degrees.
    assert np.median(angular_error_deg(res.normals, n, m)) < 1e-3
    assert np.allclose(res.albedo[m], albedo, atol=1e-4)
    with pytest.raises(ConfigError):
        ps_orthogonal([lambert(n, l) for l in ps_lights()], lights=[(1, 0, 1), (0, 1, 1), (0, 0, 1)])


def test_least_squares_with_shadows():
    # A steep cap under grazing lights: many pixels are in attached shadow under some light.
    h, m = sphere_cap(H, W, 90, 60)
    n = height_to_normals(h)
    lights = np.stack([unit(v) for v in [(1, 0, 0.4), (-1, 0, 0.4), (0, 1, 0.4), (0, -1, 0.4), (0.4, 0.4, 1), (0, 0, 1)]])
    imgs = [lambert(n, l) for l in lights]
    lit3 = (np.stack(imgs, -1) > 0.02).sum(-1) >= 3
    err = angular_error_deg(ps_least_squares(imgs, lights, m).normals, n, m & lit3)
    naive = angular_error_deg(ps_least_squares(imgs, lights, m, shadow=-1.0).normals, n, m & lit3)
    # Measured: with shadow handling p99 8e-5 degrees; treating shadows as data, median 8.3, p99 22.
    assert np.percentile(err, 99) < 0.5
    assert np.percentile(naive, 99) > 5.0
    res = photometric_stereo(imgs, lights, m)
    assert np.all(res.normals[..., 2] >= 0)


def test_enhancement_boosts_detail_only(face):
    h, m, n = face
    rng = np.random.default_rng(1)
    p = rng.standard_normal((H, W)).astype(np.float32) * 0.1 + 0.3  # detail on a constant base
    p0, q0 = enhance_gradients(p, p, m, strength=0.0)
    assert np.array_equal(p0[m], p[m])
    p1, _ = enhance_gradients(p, p, m, strength=1.0, sigma=4.0)
    interior = m & (np.abs(np.mgrid[:H, :W][0] - H / 2) < H / 4)
    # The base (0.3) is kept and the detail (std 0.1) doubled: measured mean 0.300, std 0.197.
    assert abs(p1[interior].mean() - 0.3) < 0.01
    assert 1.8 < p1[interior].std() / p[interior].std() < 2.1
    assert not p1[~m].any()
    ne = enhance_normals(n, m, strength=1.0)
    assert np.allclose(np.linalg.norm(ne[m], axis=-1), 1.0, atol=1e-5)


def test_ps_relief_recovers_the_face(face):
    h, m, n = face
    imgs = [lambert(n, l) for l in ps_lights()]
    plain = ps_relief(imgs, ps_lights(), m, enhance=0.0)
    assert float(np.corrcoef(plain[m], h[m])[0, 1]) > 0.9999  # measured 0.99998
    enh = ps_relief(imgs, ps_lights(), m)
    assert float(np.corrcoef(enh[m], h[m])[0, 1]) > 0.99  # measured 0.998 at 240x200: a mild boost
    # The boost sharpens: more energy in the relief's fine-scale curvature than the plain one.
    lap = lambda a: np.abs(np.diff(a, 2, axis=0))[m[1:-1]].mean()
    assert lap(enh) > 1.2 * lap(plain)  # measured ratio 1.36
    assert np.isclose(enh[m].max(), W / 50) and enh[m].min() == 0
    assert np.allclose(recover(imgs, ps_lights(), m, "ps", width_to_depth=WIDTH_TO_DEPTH), enh)


def test_refusals(face):
    h, m, n = face
    imgs = [lambert(n, l) for l in ps_lights()]
    with pytest.raises(ConfigError):
        ps_least_squares(imgs[:2], ps_lights()[:2])
    with pytest.raises(ConfigError):
        ps_least_squares(imgs, [(1, 0, 1), (2, 0, 2), (0, 1, 1)])  # dependent lights
    with pytest.raises(ConfigError):
        ps_least_squares([imgs[0], imgs[1], imgs[2][:10]], ps_lights())
    with pytest.raises(ConfigError, match="enhance"):
        ps_relief(imgs, ps_lights(), m, enhance=-1)


def test_the_enhancement_worked_in_the_masks_box_is_the_whole_frames():
    """Worked on the mask's box grown by the blur's reach: to a blur's last bit, the whole frame's."""
    from basrelief.shape.enhance import _boosted

    rng = np.random.default_rng(4)
    rr, cc = np.mgrid[:240, :200]
    for cy, cx in ((120, 100), (10, 190)):  # inside; over a corner
        m = (rr - cy) ** 2 + (cc - cx) ** 2 < 70 ** 2
        p, q = (rng.standard_normal(m.shape).astype(np.float32) for _ in range(2))
        whole = _boosted(p, q, m.astype(np.float32), 1.0, 4.0)
        for got, want in zip(enhance_gradients(p, q, m, strength=1.0, sigma=4.0), whole):
            assert np.abs(got - want).max() < 1e-5 and not got[~m].any()


def test_ps_networks_on_a_lattice_keep_the_relief():
    """``ps`` runs its networks on every other pixel each way and photometric stereo on their images interpolated
    (``ShapeMethod.map_stride``): on a held-out ICT relief's exact images so sampled, the relief is the full images'
    to a fraction of a percent of its depth, and keeps its 2-6 px detail."""
    from basrelief.shape import images_from_lattice
    from basrelief.variants import SHAPE_METHODS
    from support.groundtruth import band_pass
    from support.roundtrip import exact_images, held_out_relief

    method = SHAPE_METHODS["ps"]
    s = method.mapping_stride
    assert s == 2 and method.stride == 1
    h, m = held_out_relief(shape=(421, 351))
    imgs = exact_images(h, list(ps_lights()))
    full = recover(imgs, ps_lights(), m, "ps", width_to_depth=WIDTH_TO_DEPTH, **method.recovery_params)
    back = images_from_lattice(np.stack([i[::s, ::s] for i in imgs]), m[::s, ::s], s, m.shape)
    coarse = recover(list(back), ps_lights(), m, "ps", width_to_depth=WIDTH_TO_DEPTH, **method.recovery_params)
    depth = m.shape[1] / WIDTH_TO_DEPTH
    inner = cv2.erode(m.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    assert np.sqrt(np.mean((coarse - full)[inner] ** 2)) < 0.015 * depth  # measured 0.66 %
    detail = np.corrcoef(band_pass(coarse, m)[inner], band_pass(h, m)[inner])[0, 1]
    assert detail > np.corrcoef(band_pass(full, m)[inner], band_pass(h, m)[inner])[0, 1] - 0.01  # 0.979 and 0.979
