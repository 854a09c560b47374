"""Least-squares integration: exactness of the discretisation, masks without bleeding, base level."""

import numpy as np
import pytest

from basrelief.core.errors import ConfigError
from basrelief.core.geometry import height_gradients, height_to_normals
from basrelief.shape.integrate import integrate_gradients, integrate_normals


def _surface(h=96, w=80):
    y, x = np.mgrid[:h, :w].astype(np.float64)
    return 6.0 * np.sin(x / 9.0) * np.cos(y / 13.0) + 0.002 * (x - 30) ** 2 - 0.03 * x * y / 10


def _forward(z):
    p = np.zeros_like(z)
    q = np.zeros_like(z)
    p[:, :-1] = np.diff(z, axis=1)
    q[:-1, :] = -np.diff(z, axis=0)  # q = -dh/drow
    return p, q


def _disc(h, w, r):
    y, x = np.mgrid[:h, :w]
    return (x - w / 2) ** 2 + (y - h / 2) ** 2 < r * r


def _err(a, b, m=None):
    m = np.ones(a.shape, bool) if m is None else m
    e = (np.asarray(a, np.float64) - b)[m]
    return np.abs(e - e.mean()).max()


def test_forward_differences_integrate_exactly_on_the_full_frame():
    z = _surface()
    out = integrate_gradients(*_forward(z), sampling="forward")
    # Measured 1.9e-6 = float32 rounding of heights spanning ~15 px; the solve itself is exact.
    assert _err(out, z) < 1e-5
    assert out.dtype == np.float32 and abs(float(out.mean())) < 1e-4


def test_forward_differences_integrate_exactly_on_a_masked_disc():
    z = _surface()
    m = _disc(*z.shape, 35)
    p, q = _forward(z)
    p[~m], q[~m] = np.nan, 1e6  # garbage outside must not matter
    out = integrate_gradients(p, q, m, sampling="forward", tol=1e-12, max_iter=500)
    assert _err(out, z, m) < 1e-5  # measured 1.9e-6 (float32 output)
    assert np.all(out[~m] == 0)
    assert abs(float(out[m].mean())) < 1e-4  # the documented base level


def test_centre_sampled_gradients_of_a_quadric_are_exact():
    # The trapezoid rule integrates a linear slope exactly, so any quadric comes back exactly.
    y, x = np.mgrid[:64, :70].astype(np.float64)
    z = 0.01 * x**2 - 0.02 * y**2 + 0.015 * x * y + 0.3 * x
    p, q = 0.02 * x + 0.015 * y + 0.3, -(-0.04 * y + 0.015 * x)
    assert _err(integrate_gradients(p, q), z) < 1e-5
    m = _disc(64, 70, 25)
    assert _err(integrate_gradients(p, q, m, tol=1e-12, max_iter=500), z, m) < 1e-5


def test_normals_of_a_smooth_surface_integrate_closely():
    z = _surface()
    m = _disc(*z.shape, 35)
    n = height_to_normals(z)
    # Central differences then trapezoid averaging smooth z by ~[1,2,1]/4: measured max error
    # 0.021 px on a 15 px relief (full frame and masked).
    assert _err(integrate_normals(n), z) < 0.05
    assert _err(integrate_normals(n, m), z, m) < 0.05


def test_no_bleeding_across_the_silhouette():
    # Two plateaus joined by a cliff: the cliff's edges are outside the mask, so each side keeps
    # its own flat shape (a full-frame solve would smear the step into both).
    z = np.zeros((60, 80))
    z[:, 40:] = 30.0
    z += np.mgrid[:60, :80][1] * 0.1
    m = np.ones_like(z, bool)
    m[:, 39:41] = False
    p, q = height_gradients(z)
    out = integrate_gradients(p, q, m)
    left, right = out[:, :39], out[:, 41:]
    assert np.ptp(left - z[:, :39]) < 1e-3 and np.ptp(right - z[:, 41:]) < 1e-3  # measured ~1e-5
    # Each connected part has mean 0 (the parts' relative level is unknowable).
    assert abs(left.mean()) < 1e-4 and abs(right.mean()) < 1e-4


def test_three_parts_cut_apart_each_keep_their_own_shape_in_float32():
    """Each part's level is free; in float32 the solve keeps them out of its iterates (else they diverged)."""
    rr, cc = np.mgrid[:90, :120]
    z = 0.05 * cc + 0.03 * rr + 8.0 * np.sin(rr / 9.0) * np.cos(cc / 13.0)
    m = np.ones(z.shape, bool)
    m[:, 39:41] = m[:, 79:81] = False  # three vertical strips
    z = z + np.where(cc >= 80, 25.0, np.where(cc >= 40, -12.0, 0.0))  # the steps inside the cuts
    p, q = height_gradients(z)
    out = integrate_gradients(p, q, m, tol=1e-5)
    assert out.dtype == np.float32
    for part in (slice(0, 39), slice(41, 79), slice(81, 120)):
        err = out[:, part] - z[:, part]
        assert np.ptp(err) < 0.05 and abs(out[:, part].mean()) < 1e-3  # its own shape, its own mean 0


def test_refuses_bad_shapes_and_nan():
    with pytest.raises(ConfigError):
        integrate_gradients(np.zeros((4, 4)), np.zeros((4, 5)))
    with pytest.raises(ConfigError):
        integrate_gradients(np.full((4, 4), np.nan), np.zeros((4, 4)))
    with pytest.raises(ConfigError):
        integrate_gradients(np.zeros((4, 4)), np.zeros((4, 4)), np.ones((3, 3), bool))
    assert not integrate_gradients(np.ones((5, 5)), np.ones((5, 5)), np.zeros((5, 5), bool)).any()


def test_normals_integrate_in_the_masks_box_as_over_the_frame():
    from basrelief.core.geometry import normals_to_gradients

    z = _surface()
    m = _disc(96, 80, 30)
    n = height_to_normals(z)
    p, q = normals_to_gradients(n, min_nz=0.05)
    assert np.array_equal(integrate_normals(n, m), integrate_gradients(p, q, m))
    with pytest.raises(ConfigError):
        integrate_normals(n, m[:-1])
