"""Properties of the geometry core that must hold for every input, checked on random ones (hypothesis).

Each test draws a few numbers (sizes, a seed, a scale) and builds its arrays from a seeded generator,
so a failure shrinks to a small, reproducible case. Examples are bounded so the file runs in seconds.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from basrelief.core import geometry
from basrelief.compress import compress
from basrelief.core.errors import BasReliefError, ConfigError
from basrelief.render.shade import render_relief
from basrelief.shape.integrate import integrate_gradients
from basrelief.shape.scale import scale_to_ratio

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

sizes = st.integers(min_value=2, max_value=28)
seeds = st.integers(min_value=0, max_value=2**32 - 1)


F32_MAX = float(np.finfo(np.float32).max)


def field(kind: str, h: int, w: int, seed: int, scale: float) -> np.ndarray:
    """A finite float32 height field of a shape that breaks renderers: noise, smooth, flat, spikes, a step."""
    return np.clip(_field(kind, h, w, seed, scale), -F32_MAX, F32_MAX).astype(np.float32)


def _field(kind: str, h: int, w: int, seed: int, scale: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if kind == "flat":
        return np.full((h, w), scale, np.float32)
    if kind == "noise":
        return rng.standard_normal((h, w)) * scale
    if kind == "smooth":
        return ndimage.gaussian_filter(rng.standard_normal((h, w)), 2.0) * scale
    if kind == "spikes":
        a = np.zeros((h, w), np.float32)
        idx = rng.integers(0, h * w, size=max(1, h * w // 20))
        a.flat[idx] = scale * rng.choice([-1.0, 1.0], size=idx.size)
        return a
    a = np.zeros((h, w), np.float32)  # "step": a cliff down the middle
    a[:, w // 2:] = scale
    return a


kinds = st.sampled_from(["flat", "noise", "smooth", "spikes", "step"])
scales = st.sampled_from([0.0, 1e-6, 1e-2, 1.0, 30.0, 1e4, 1e8, 1e20, 3e38])


def random_mask(h: int, w: int, seed: int, density: float) -> np.ndarray:
    rng = np.random.default_rng(seed + 1)
    m = ndimage.binary_opening(rng.random((h, w)) < density) if min(h, w) > 4 else rng.random((h, w)) < density
    return m if m.any() else rng.random((h, w)) < 1.1  # never empty


# ------------------------------------------------------------------------------------ integration

def _forward_differences(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The exact gradients of the "forward" sampling: p = h[r, c+1] - h[r, c], q = h[r, c] - h[r+1, c]."""
    p = np.zeros_like(h)
    q = np.zeros_like(h)
    p[:, :-1] = h[:, 1:] - h[:, :-1]
    q[:-1, :] = h[:-1, :] - h[1:, :]
    return p, q


@FAST
@given(h=sizes, w=sizes, seed=seeds, scale=st.sampled_from([1e-2, 1.0, 50.0]))
def test_exact_forward_gradients_integrate_back_on_the_full_frame(h, w, seed, scale):
    truth = (np.random.default_rng(seed).standard_normal((h, w)) * scale).astype(np.float64)
    p, q = _forward_differences(truth)
    got = integrate_gradients(p, q, None, sampling="forward").astype(np.float64)
    assert got.shape == (h, w)
    err = (got - got.mean()) - (truth - truth.mean())
    assert np.abs(err).max() <= 1e-4 * max(1.0, np.abs(truth).max())


@FAST
@given(h=st.integers(3, 28), w=st.integers(3, 28), seed=seeds, density=st.floats(0.3, 1.0))
def test_exact_forward_gradients_integrate_back_on_random_masks(h, w, seed, density):
    truth = ndimage.gaussian_filter(np.random.default_rng(seed).standard_normal((h, w)), 1.0) * 20.0
    mask = random_mask(h, w, seed, density)
    p, q = _forward_differences(truth)
    got = integrate_gradients(p, q, mask, sampling="forward", tol=1e-10, max_iter=2000).astype(np.float64)
    assert np.all(got[~mask] == 0)
    # Only edges between two foreground pixels are integrated: each 4-connected part is free up to a constant.
    labels, n = ndimage.label(mask)
    for k in range(1, n + 1):
        part = labels == k
        diff = got[part] - truth[part]
        assert np.ptp(diff) <= 1e-3 * max(1.0, np.ptp(truth[part])), f"part {k} of {n}, {part.sum()} px"
        assert abs(got[part].mean()) <= 1e-3 * max(1.0, np.abs(truth).max())  # documented: mean 0 per part


# ------------------------------------------------------------------------------------ scaling

@FAST
@given(h=sizes, w=sizes, seed=seeds, kind=kinds, scale=scales, ratio=st.floats(0.5, 500.0),
       masked=st.booleans())
def test_scale_to_ratio_gives_the_exact_depth(h, w, seed, kind, scale, ratio, masked):
    hf = field(kind, h, w, seed, scale)
    mask = random_mask(h, w, seed, 0.6) if masked else None
    out = scale_to_ratio(hf, mask, ratio)
    m = np.ones((h, w), bool) if mask is None else mask
    assert out.dtype == np.float32 and np.all(np.isfinite(out))
    assert np.all(out[~m] == 0)
    span_in = float(np.ptp(hf[m].astype(np.float64)))
    if span_in > 0:
        assert out[m].min() == 0
        np.testing.assert_allclose(out[m].max(), w / ratio, rtol=1e-6)
    else:
        assert np.all(out == 0)


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), float("inf"), 1e-320])
def test_scale_to_ratio_refuses_absurd_ratios(bad):
    with pytest.raises(ConfigError):
        scale_to_ratio(np.ones((4, 4), np.float32), None, bad)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(h=st.integers(4, 40), w=st.integers(4, 40), seed=seeds, method=st.sampled_from(["ahe", "gradient"]),
       ratio=st.floats(1.0, 200.0), amplitude=st.floats(0.5, 40.0), masked=st.booleans())
def test_compress_holds_the_ratio_exactly(h, w, seed, method, ratio, amplitude, masked):
    # Smooth depths (slopes under the jump threshold) must keep some relief; then its depth is exact.
    rng = np.random.default_rng(seed)
    depth = ndimage.gaussian_filter(rng.standard_normal((h, w)), 3.0)
    depth = depth / max(np.abs(np.diff(depth, axis=0)).max(initial=0), np.abs(np.diff(depth, axis=1)).max(initial=0), 1e-9)
    depth = depth * min(amplitude, 4.0)  # steepest slope <= 4 px/px, under the default threshold of 5
    mask = random_mask(h, w, seed, 0.8) if masked else None
    m = np.ones((h, w), bool) if mask is None else mask
    assume(np.ptp(depth[m]) > 1e-3)
    out = compress(depth, mask, method=method, width_to_depth=ratio)
    assert out.shape == (h, w) and np.all(np.isfinite(out))
    assert np.all(out[~m] == 0)
    assert out[m].min() == 0
    np.testing.assert_allclose(out[m].max(), w / ratio, rtol=1e-5)


@settings(max_examples=25, deadline=None)
@given(h=st.integers(2, 30), w=st.integers(2, 30), seed=seeds, kind=kinds, scale=scales,
       method=st.sampled_from(["ahe", "gradient"]))
def test_compress_of_any_field_is_finite_and_never_deeper_than_asked(h, w, seed, kind, scale, method):
    depth = field(kind, h, w, seed, scale)
    out = compress(depth, None, method=method, width_to_depth=50.0)
    assert np.all(np.isfinite(out))
    span = float(out.max() - out.min())
    assert span == 0 or np.isclose(span, w / 50.0, rtol=1e-5)


# ------------------------------------------------------------------------------------ rendering

lights = st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)).filter(lambda l: max(map(abs, l)) > 1e-3)


@settings(max_examples=60, deadline=None)
@given(h=sizes, w=sizes, seed=seeds, kind=kinds, scale=scales, light=lights,
       material=st.sampled_from(["gold", "silver", "bronze", "plain"]), masked=st.booleans())
def test_render_relief_is_never_nan(h, w, seed, kind, scale, light, material, masked):
    hf = field(kind, max(h, 2), max(w, 2), seed, scale)
    mask = random_mask(*hf.shape, seed, 0.5) if masked else None
    img = render_relief(hf, mask, material=material, light=light)
    assert img.shape == hf.shape + (3,) and img.dtype == np.float32
    assert np.all(np.isfinite(img)) and img.min() >= 0 and img.max() <= 1


@settings(max_examples=20, deadline=None)
@given(seed=seeds, kind=kinds, scale=scales, exaggerate=st.sampled_from([1e-30, 1e-3, 1.0, 1e3, 1e30, 1e300]),
       view=st.sampled_from([(0.0, 0.0), (30.0, 20.0), (-60.0, 10.0)]))
def test_render_relief_with_any_exaggeration_or_view_is_a_picture_or_a_clear_refusal(seed, kind, scale, exaggerate, view):
    hf = field(kind, 12, 16, seed, scale)
    try:
        img = render_relief(hf, None, material="silver", exaggerate=exaggerate, view=view)
    except BasReliefError as exc:
        assert "exaggerat" in str(exc) or "height" in str(exc)
        return
    assert np.all(np.isfinite(img)) and img.min() >= 0 and img.max() <= 1


@settings(max_examples=60, deadline=None)
@given(h=sizes, w=sizes, seed=seeds, kind=kinds, scale=scales, light=lights,
       albedo=st.floats(0.0, 1.0))
def test_lambert_of_any_height_field_is_finite_and_in_range(h, w, seed, kind, scale, light, albedo):
    hf = field(kind, h, w, seed, scale)
    n = geometry.height_to_normals(hf)
    assert np.all(np.isfinite(n))
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-5)
    img = geometry.lambert(n, light, albedo)
    assert np.all(np.isfinite(img)) and img.min() >= 0 and img.max() <= albedo + 1e-6


# ------------------------------------------------------------------------------------ meshes

from basrelief.export import mesh as export_mesh



@settings(max_examples=20, deadline=None)
@given(h=st.integers(2, 24), w=st.integers(2, 24), seed=seeds, kind=kinds,
       scale=st.sampled_from([0.0, 1.0, 30.0, 1e6]), shape=st.sampled_from(["rectangle", "ellipse", "coin"]),
       masked=st.booleans(), die=st.booleans())
def test_relief_meshes_are_watertight(h, w, seed, kind, scale, shape, masked, die):
    from basrelief.config import ExportConfig

    hf = field(kind, h, w, seed, scale)
    mask = random_mask(h, w, seed, 0.6) if masked else None
    cfg = ExportConfig(shape=shape, die=die)
    try:
        mesh = export_mesh.relief_solid(hf, mask, cfg).mesh
    except ConfigError as exc:  # a lattice too small for a curved outline is refused, by name
        assert "too small" in str(exc)
        return
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    assert np.all(np.isfinite(mesh.vertices))
    assert mesh.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)


def test_a_coin_from_a_field_too_small_for_it_is_refused_by_name():
    from basrelief.config import ExportConfig

    with pytest.raises(ConfigError, match="too small"):
        export_mesh.relief_solid(np.zeros((2, 2), np.float32), None, ExportConfig(shape="coin"))
