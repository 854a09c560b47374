"""The numerics core: the Neumann DCT Poisson solve, conjugate gradients with its preconditioner, the
gradients and their adjoints, and the masked Gaussian."""

from __future__ import annotations

import numpy as np
import pytest

from basrelief.core.numerics import (central_gradient, central_gradient_adjoint, conjugate_gradients, dct_inverse,
                                     forward_gradient, gradient_adjoint, laplacian_eigenvalues, masked_gaussian,
                                     neg_laplacian, poisson_dirichlet, poisson_neumann)


def _bump(h: int, w: int) -> np.ndarray:
    """A smooth surface (float64, (h, w)): a tilted Gaussian bump and a ripple."""
    r, c = np.mgrid[0:h, 0:w].astype(np.float64)
    return (5.0 * np.exp(-((r - 0.4 * h) ** 2 + (c - 0.6 * w) ** 2) / (0.05 * h * w))
            + 0.01 * r + np.sin(c / 7.0))


def _disc(h: int, w: int, radius: float) -> np.ndarray:
    r, c = np.mgrid[0:h, 0:w]
    return (r - h / 2) ** 2 + (c - w / 2) ** 2 < radius**2


@pytest.mark.parametrize("shape", [(64, 64), (41, 57), (2, 9)])
def test_poisson_recovers_a_surface_from_its_discrete_laplacian(shape):
    u = _bump(*shape)
    out = poisson_neumann(neg_laplacian(u))
    np.testing.assert_allclose(out, u - u.mean(), atol=1e-9)
    assert abs(out.mean()) < 1e-12  # the free constant is left out


def test_poisson_recovers_a_smooth_surface_from_its_continuous_laplacian():
    """u = cos(pi x) cos(2 pi y) on the unit square meets the Neumann border; -Laplacian u = 5 pi^2 u. Sampled at
    the cell centres of an n x n grid the 5-point solve is second order: the error falls ~4x per halving."""
    errors = []
    for n in (32, 64, 128):
        x = (np.arange(n) + 0.5) / n
        u = np.cos(np.pi * x)[None, :] * np.cos(2 * np.pi * x)[:, None]
        out = poisson_neumann(5 * np.pi**2 * u / n**2)  # the grid's spacing 1/n: G^T G ~ -h^2 Laplacian
        errors.append(float(np.abs(out - u).max()))
    assert errors[-1] < 2e-4
    assert errors[0] / errors[1] > 3.5 and errors[1] / errors[2] > 3.5


def test_poisson_keeps_float32():
    u = _bump(48, 40).astype(np.float32)
    out = poisson_neumann(neg_laplacian(u))
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, u - u.mean(), atol=1e-4)


def test_dct_inverse_pads_to_its_frame_and_crops_back():
    """A frame padded to a larger (quick) size: the solve on it, cropped, is the operator's inverse there."""
    eig = laplacian_eigenvalues((40, 48)) + 0.5  # 0.5 + G^T G on the 40x48 frame
    rhs = np.zeros((40, 48))
    rhs[:33, :37] = np.random.default_rng(0).standard_normal((33, 37))
    np.testing.assert_array_equal(dct_inverse(eig)(rhs[:33, :37]), dct_inverse(eig)(rhs)[:33, :37])
    x = dct_inverse(eig)(rhs)
    np.testing.assert_allclose(0.5 * x + neg_laplacian(x), rhs, atol=1e-10)


def test_forward_gradient_adjoint_identity():
    rng = np.random.default_rng(1)
    x = rng.standard_normal((23, 31))
    gx, gy = rng.standard_normal((23, 30)), rng.standard_normal((22, 31))
    fx, fy = forward_gradient(x)
    assert fx.shape == gx.shape and fy.shape == gy.shape
    lhs = float(np.sum(fx * gx) + np.sum(fy * gy))
    assert abs(lhs - float(np.sum(x * gradient_adjoint(gx, gy)))) < 1e-10
    # G^T G is the negated Laplacian: symmetric, and 0 on a constant
    y = rng.standard_normal((23, 31))
    assert abs(float(np.sum(neg_laplacian(x) * y) - np.sum(x * neg_laplacian(y)))) < 1e-10
    np.testing.assert_allclose(neg_laplacian(np.full((5, 6), 3.0)), 0.0, atol=1e-12)


def test_central_gradient_adjoint_identity():
    rng = np.random.default_rng(2)
    x = rng.standard_normal((17, 26))
    gp, gq = rng.standard_normal((17, 26)), rng.standard_normal((17, 26))
    p, q = central_gradient(x)
    d_row, d_col = np.gradient(x)
    np.testing.assert_array_equal(p, d_col)
    np.testing.assert_array_equal(q, -d_row)
    lhs = float(np.sum(p * gp) + np.sum(q * gq))
    assert abs(lhs - float(np.sum(x * central_gradient_adjoint(gp, gq)))) < 1e-10


def test_masked_gaussian_of_a_constant_is_that_constant_and_ignores_the_outside():
    h, w = 80, 90
    mask = _disc(h, w, 30) | (np.arange(h)[:, None] > 70)  # a disc and a band along the frame's bottom border
    values = np.full((h, w), 2.5, np.float32)
    values[~mask] = np.nan  # read nowhere
    out = masked_gaussian(values, mask, 6.0)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out[mask], 2.5, rtol=1e-5)
    # what lies outside the weights does not matter: NaN there, or anything else, gives the same
    other = np.where(mask, values, 1e6).astype(np.float32)
    np.testing.assert_array_equal(masked_gaussian(other, mask, 6.0), out)
    # fractional weights: still a weighted mean, so a constant stays the constant
    weights = np.where(mask, np.random.default_rng(3).uniform(0.1, 1.0, (h, w)), 0.0)
    np.testing.assert_allclose(masked_gaussian(values, weights, 4.0)[mask], 2.5, rtol=1e-5)
    # float64 in, float64 out; no smoothing at sigma 0
    assert masked_gaussian(values.astype(np.float64), mask, 3.0).dtype == np.float64
    np.testing.assert_array_equal(masked_gaussian(values, mask, 0.0), np.where(mask, values, 0.0))


def test_masked_gaussian_fades_to_zero_where_no_weight_reaches():
    mask = np.zeros((60, 200), bool)
    mask[20:40, :20] = True
    out = masked_gaussian(np.ones((60, 200)), mask, 2.0)
    assert np.all(out[:, 60:] == 0.0)


def _masked_system(n: int = 96):
    """The masked Poisson system of integrate_gradients on a disc: A = G^T W G, b = G^T W g."""
    mask = _disc(n, n, 0.4 * n)
    eh = (mask[:, :-1] & mask[:, 1:]).astype(np.float64)
    ev = (mask[:-1, :] & mask[1:, :]).astype(np.float64)
    gx, gy = forward_gradient(_bump(n, n))
    b = gradient_adjoint(eh * gx, ev * gy)
    full = dct_inverse(laplacian_eigenvalues(mask.shape))
    return (lambda x: neg_laplacian(x, eh, ev)), b, (lambda r: full(r) * mask), mask


def test_cg_with_the_dct_preconditioner_converges_in_fewer_iterations():
    apply, b, precond, mask = _masked_system()
    x_plain, it_plain = conjugate_gradients(apply, b, rtol=1e-8, maxiter=5000)
    x_pre, it_pre = conjugate_gradients(apply, b, precond=precond, rtol=1e-8, maxiter=5000)
    for x in (x_plain, x_pre):
        assert np.linalg.norm(apply(x) - b) < 1e-8 * np.linalg.norm(b)
    assert it_pre < it_plain / 5  # measured: 12 against 286
    # both are the least-squares surface, up to the constant the Neumann problem leaves free
    np.testing.assert_allclose(x_pre[mask] - x_pre[mask].mean(), x_plain[mask] - x_plain[mask].mean(), atol=1e-5)


def test_cg_keeps_the_shape_and_dtype_and_starts_from_x0():
    apply, b, precond, _ = _masked_system(48)
    b32 = b.astype(np.float32)
    x, it = conjugate_gradients(apply, b32, precond=precond, rtol=1e-4, maxiter=100)
    assert x.shape == b.shape and x.dtype == np.float32 and it > 0
    _, it_again = conjugate_gradients(apply, b32, precond=precond, x0=x, rtol=1e-4, maxiter=100)
    assert it_again == 0  # already there


def test_poisson_dirichlet_of_a_disc_is_the_paraboloid():
    m = _disc(101, 101, 40)
    h = poisson_dirichlet(np.ones(m.shape), m)
    r, c = np.mgrid[0:101, 0:101]
    exact = ((40**2) - (r - 50.5) ** 2 - (c - 50.5) ** 2) / 4.0
    assert h[~m].max() == 0.0
    assert np.abs(h[m] - exact[m]).max() < 0.03 * exact.max()


def test_poisson_dirichlet_is_the_general_sparse_solve_on_a_ragged_mask():
    import scipy.sparse.linalg as spla

    from basrelief.core.numerics import dirichlet_laplacian

    rng = np.random.default_rng(7)
    m = rng.random((70, 60)) > 0.25  # holes and islands: many small parts, pixels with no neighbour
    rhs = rng.standard_normal(m.shape)
    h = poisson_dirichlet(rhs, m)
    ref = spla.spsolve(dirichlet_laplacian(m), rhs[m])
    assert np.abs(h[m] - ref).max() < 1e-12 * np.abs(ref).max() and not h[~m].any()


def test_poisson_dirichlet_by_conjugate_gradients_is_the_direct_solve_to_its_residual():
    rng = np.random.default_rng(3)
    rr, cc = np.mgrid[0:120, 0:100]
    blob = ((rr - 70) ** 2 / 45**2 + (cc - 50) ** 2 / 40**2 < 1) | ((rr > 95) & (np.abs(cc - 50) < 48))  # a bust
    ragged = rng.random((70, 60)) > 0.25  # holes and islands, pixels with no neighbour
    edge = np.ones((40, 50), bool)  # the whole frame: its borders are the zeros
    for m, rhs in ((blob, np.ones(blob.shape)), (blob, np.sin(rr / 9.0) * np.cos(cc / 7.0)),
                   (ragged, rng.standard_normal(ragged.shape)), (edge, np.ones(edge.shape))):
        direct = poisson_dirichlet(rhs, m)
        for rtol, bound in ((1e-4, 1e-4), (1e-6, 1e-5)):
            h = poisson_dirichlet(rhs, m, rtol=rtol)
            assert not h[~m].any() and np.abs(h - direct).max() < bound * np.abs(direct).max()
    assert not poisson_dirichlet(np.ones((5, 5)), np.zeros((5, 5), bool), rtol=1e-4).any()


@pytest.mark.parametrize("shape", [(149, 136), (75, 68), (300, 288), (401, 23)])
def test_dct_inverse_is_scipys_transform_whichever_way_each_axis_goes(shape):
    # Short or prime-length axes go by the DCT's matrix, the others by pocketfft: the same solve to rounding.
    import scipy.fft as sfft

    rhs = _bump(*shape)
    eig = laplacian_eigenvalues(shape)
    eig[0, 0] = 1.0
    c = sfft.dctn(rhs, type=2, norm="ortho") / eig
    c[0, 0] = 0.0
    expected = sfft.idctn(c, type=2, norm="ortho")
    got = dct_inverse(laplacian_eigenvalues(shape))(rhs)
    assert np.abs(got - expected).max() < 1e-10 * np.abs(expected).max()
    got32 = dct_inverse(laplacian_eigenvalues(shape).astype(np.float32))(rhs.astype(np.float32))
    assert got32.dtype == np.float32 and np.abs(got32 - expected).max() < 1e-4 * np.abs(expected).max()


def test_laplacian_eigenvalues_are_a_fresh_array_each_time():
    a = laplacian_eigenvalues((5, 7))
    a[:] = -1.0
    assert laplacian_eigenvalues((5, 7))[0, 1] > 0
