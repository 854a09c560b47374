"""NPR abstraction: flow, FDoG lines and the whole face abstraction (paper section 4).

Thresholds were measured on the fixtures below and set with a margin:
- disk ETF: mean |t . radial| on the edge ring is 0.008 (tensor) and 0.044 (Kang's ETF);
- disk FDoG: 97% of line pixels lie within 4 px of the circle, 71 of 72 angular bins are hit,
  no line pixel in the flat regions;
- astronaut face crop: |mean(out) - mean(in)| is about 0.01.
"""


import cv2
import numpy as np
import pytest

from basrelief.core.errors import ConfigError
from basrelief.core.imageio import read_image
from basrelief.npr.abstract import abstract_face, abstract_face_stages, match_midtone
from basrelief.npr.flow import edge_tangent_flow
from basrelief.npr.lines import fdog_lines
from conftest import PHOTOS

R = 35


@pytest.fixture(scope="module")
def disk():
    n = 128
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32)
    c = (n - 1) / 2
    r = np.hypot(xx - c, yy - c)
    img = cv2.GaussianBlur(np.where(r < R, 0.25, 0.75).astype(np.float32), (0, 0), 1.0)
    radial = np.stack([(xx - c) / np.maximum(r, 1e-6), (yy - c) / np.maximum(r, 1e-6)], axis=-1)
    return img, r, radial, np.arctan2(yy - c, xx - c)


@pytest.fixture(scope="module")
def face():
    img = read_image(PHOTOS / "astronaut.png")
    return cv2.resize(img[30:222, 145:307], (200, 238), interpolation=cv2.INTER_AREA)


@pytest.mark.parametrize("method,limit", [("tensor", 0.03), ("etf", 0.1)])
def test_flow_is_unit_and_perpendicular_to_gradient(disk, method, limit):
    img, r, radial, _ = disk
    t = edge_tangent_flow(img, method=method)
    assert t.shape == img.shape + (2,) and t.dtype == np.float32
    np.testing.assert_allclose(np.hypot(t[..., 0], t[..., 1]), 1.0, atol=1e-5)
    ring = np.abs(r - R) < 4
    dot = np.abs((t * radial).sum(-1))
    assert dot[ring].mean() < limit  # the gradient of a disk is radial, so tangents are circular


def test_fdog_draws_the_circle_and_nothing_in_flat_regions(disk):
    img, r, _, angle = disk
    lines = fdog_lines(img, edge_tangent_flow(img))
    assert lines.shape == img.shape and lines.dtype == np.float32
    assert set(np.unique(lines)) <= {0.0, 1.0}
    on = lines < 0.5
    assert on.sum() > 2 * np.pi * R  # at least one closed ring of pixels
    assert (np.abs(r[on] - R) <= 4).mean() > 0.9
    assert not (on & ((r < R - 8) | (r > R + 8))).any()
    bins = np.unique((angle[on] / (2 * np.pi) * 72).astype(int) % 72)
    assert bins.size >= 68  # the line goes all round


def test_fdog_on_flat_image_draws_nothing():
    img = np.full((40, 50), 0.4, np.float32)
    assert (fdog_lines(img, edge_tangent_flow(img)) == 1).all()


def test_abstract_face_shape_range_determinism_and_mean(face):
    out = abstract_face(face)
    again = abstract_face(face)
    assert out.shape == face.shape and out.dtype == np.float32
    assert np.isfinite(out).all() and out.min() >= 0 and out.max() <= 1
    np.testing.assert_array_equal(out, again)
    # The NPR ground is the input's median grey and the mix is 50:50: the brightness stays.
    assert abs(float(out.mean()) - float(face.mean())) < 0.04
    assert not np.array_equal(out, face)


def test_mix_weights(face):
    res = abstract_face_stages(face, tone_sigma=0.0)
    np.testing.assert_allclose(res.final, np.clip(0.5 * res.npr + 0.5 * face, 0, 1), atol=1e-6)
    np.testing.assert_allclose(abstract_face(face, tone_sigma=0.0, mix=0.0), face, atol=1e-6)
    np.testing.assert_allclose(abstract_face(face, tone_sigma=0.0, mix=1.0), res.npr, atol=1e-6)
    # The three tones: black lines, white lines, the mid-grey ground.
    full = res.filtered[0]
    assert set(np.unique(full)) <= {0.0, 1.0, np.float32(res.midtone)}
    assert (full == 0).mean() > 0.01 and (full == 1).mean() > 0.01


def test_eye_mask_adds_lines_inside_only(face):
    mask = np.zeros(face.shape, bool)
    mask[72:100, 20:170] = True  # both eyes of the crop
    plain = abstract_face_stages(face)
    eyes = abstract_face_stages(face, mask)
    ink = lambda r: np.abs(r.npr - r.midtone) > 0.3  # noqa: E731
    assert ink(eyes)[mask].sum() > ink(plain)[mask].sum()
    np.testing.assert_array_equal(eyes.npr[~mask], plain.npr[~mask])
    assert eyes.eye_lines is not None and np.isnan(eyes.eye_lines[~mask]).all()


def test_stages_are_kept_per_level(face):
    res = abstract_face_stages(face)
    assert len(res.lines) == len(res.filtered) == len(res.flows) == 3
    assert res.lines[1].shape == cv2.pyrDown(face).shape
    # Filtering removes clutter: fewer black pixels than the raw lines at full resolution.
    assert (res.filtered[0] == 0).sum() < (res.lines[0] == 0).sum()


def test_match_midtone():
    rng = np.random.default_rng(0)
    img = rng.random((60, 70)).astype(np.float32) ** 2
    out = match_midtone(img, 0.6)
    assert abs(float(np.median(out)) - 0.6) < 0.01
    assert np.all(np.diff(out.ravel()[np.argsort(img.ravel())]) >= 0)  # order of tones kept
    mask = np.zeros(img.shape, bool)
    mask[:20] = True
    assert abs(float(np.median(match_midtone(img, 0.3, mask)[mask])) - 0.3) < 0.01
    with pytest.raises(ValueError):
        match_midtone(img, 1.5)


def test_bad_inputs(face):
    with pytest.raises(ValueError):
        abstract_face(np.zeros((10, 10, 3), np.float32))
    with pytest.raises(ValueError):
        abstract_face(face, np.zeros((5, 5), bool))
    for bad in (dict(levels=0), dict(flow_method="sobel"), dict(sigma_c=0.0), dict(rho=1.5), dict(tau=2.0),
                dict(close_area=-1.0), dict(connectivity=3), dict(mix=1.5), dict(midtone=1.0)):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            abstract_face(face, **bad)


# ----------------------------------------------------------------------------- the fast paths, bit for bit

def _reference_dog(img, flow, sigma_c=1.0, rho=0.99):
    """dog_across_flow as first written: one remap of the whole frame per tap."""
    from basrelief.npr.lines import _dog_taps

    h, w = img.shape
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    nx, ny = flow[..., 1], -flow[..., 0]
    out = np.zeros_like(img)
    for d, weight in zip(*_dog_taps(sigma_c, rho)):
        if d == 0:
            out += np.float32(weight) * img
        else:
            out += np.float32(weight) * cv2.remap(img, xs + np.float32(d) * nx, ys + np.float32(d) * ny,
                                                  cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out


def _reference_smooth(resp, flow, sigma_m=3.0, step=1.0):
    """smooth_along_flow as first written: whole-frame Euler steps, the two-channel flow read by nearest remap."""
    from basrelief.npr.lines import flow_weights

    h, w = resp.shape
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    n, weights = flow_weights(sigma_m, step)
    out = np.float32(weights[n]) * resp
    step = np.float32(step)
    for sign in (1.0, -1.0):
        x, y = xs.copy(), ys.copy()
        dx, dy = flow[..., 0] * np.float32(sign), flow[..., 1] * np.float32(sign)
        for s in range(1, n + 1):
            x += step * dx
            y += step * dy
            out += np.float32(weights[n + s]) * cv2.remap(resp, x, y, cv2.INTER_LINEAR,
                                                          borderMode=cv2.BORDER_REPLICATE)
            if s < n:
                t = cv2.remap(flow, x, y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
                tx, ty = t[..., 0].copy(), t[..., 1].copy()
                back = tx * dx + ty * dy < 0
                dx, dy = np.where(back, -tx, tx), np.where(back, -ty, ty)
    return out


@pytest.fixture(scope="module")
def tall(face):
    return np.clip(cv2.resize(face, (96, 720), interpolation=cv2.INTER_LINEAR), 0, 1)


@pytest.fixture
def small_blocks(monkeypatch):
    """Blocks and bands of a few thousand pixels, so that the test images cross many of their seams."""
    from basrelief.npr import flow, lines

    monkeypatch.setattr(lines, "_BLOCK", 4096)
    monkeypatch.setattr(lines, "_BLOCK_WIDTH", 512)
    monkeypatch.setattr(flow, "_BAND_PIXELS", 96 * 50)


@pytest.mark.parametrize("method", ["tensor", "etf"])
def test_blocked_filters_equal_whole_frame_ones(tall, method, small_blocks):
    from basrelief.npr.flow import _gradients, _tensor_tangents, edge_tangent_flow_planes
    from basrelief.npr.lines import dog_across_flow, smooth_along_flow

    flow, fx, fy = edge_tangent_flow_planes(tall, method=method)
    np.testing.assert_array_equal(flow[..., 0], fx)
    np.testing.assert_array_equal(flow[..., 1], fy)
    if method == "tensor":  # the flow made band by band is the whole frame's
        whole = _tensor_tangents(*_gradients(tall, 1.0), 3.0)
        np.testing.assert_array_equal(fx, whole[0])
        np.testing.assert_array_equal(fy, whole[1])
    response = dog_across_flow(tall, flow)
    np.testing.assert_array_equal(response, _reference_dog(tall, flow))
    for step in (1.0, 0.7, 2.0):
        np.testing.assert_array_equal(smooth_along_flow(response, flow, 3.0, step),
                                      _reference_smooth(response, flow, 3.0, step))


@pytest.mark.parametrize("step,tau", [(1.0, 0.995), (0.7, 0.995), (2.0, 0.98), (1.0, 1.2)])
def test_line_pair_equals_thresholded_response(tall, disk, step, tau, small_blocks):
    # Only the pixels whose bounds leave a line possible are integrated; the others must be what H gives.
    from basrelief.npr.lines import fdog_line_pair, fdog_response, threshold_lines

    rng = np.random.default_rng(3)
    noisy = np.clip(tall + rng.normal(0, 0.03, tall.shape).astype(np.float32), 0, 1)
    for img in (tall, noisy, disk[0]):
        flow = edge_tangent_flow(img)
        h = fdog_response(img, flow, flow_step=step)
        dark, light = fdog_line_pair(img, flow, tau=tau, flow_step=step)
        np.testing.assert_array_equal(dark, threshold_lines(h, tau))
        np.testing.assert_array_equal(light, threshold_lines(np.float32(0.01) - h, tau))


@pytest.mark.parametrize("step", [1.0, 0.7, 2.0])
def test_bounds_along_flow_hold(step):
    # H must lie within the bounds (up to their float32 slack) whatever the flow; isolated spikes on an
    # axis-aligned flow are read by a curve's last steps at exactly its box's edge, where the bounds are tight.
    from basrelief.npr.lines import _bounds_along_flow, _bounds_slack, flow_weights, smooth_along_flow

    rng = np.random.default_rng(5)
    shape = (50, 64)
    angle = rng.uniform(0, np.pi, shape).astype(np.float32)
    flows = {"random": np.stack([np.cos(angle), np.sin(angle)], -1),
             "rows": np.stack([np.ones(shape), np.zeros(shape)], -1).astype(np.float32),
             "columns": np.stack([np.zeros(shape), np.ones(shape)], -1).astype(np.float32)}
    spikes = np.zeros(shape, np.float32)
    spikes[::11, ::13] = -1.0
    spikes[5::11, 6::13] = 1.0
    n, weights = flow_weights(3.0, step)
    for resp in (rng.normal(0, 0.1, shape).astype(np.float32), spikes):
        lo, hi = _bounds_along_flow(resp, weights, step)
        slack = _bounds_slack(shape, n, step, resp) + 1e-6
        for name, flow in flows.items():
            h = smooth_along_flow(resp, flow, 3.0, step)
            assert (h >= lo - slack).all() and (h <= hi + slack).all(), name


@pytest.mark.parametrize("step", [1.0, 1.96])
def test_curves_traced_once_integrate_as_the_flow_does(tall, step, small_blocks):
    # The strands draw several images out along one flow: the curves traced once give what along_flow_at gives
    # for each image, bit for bit, on a subset of pixels that crosses blocks.
    from basrelief.npr.flow import edge_tangent_flow_planes
    from basrelief.npr.lines import along_curves, along_flow_at, dog_across_flow, flow_curves, flow_weights

    flow, fx, fy = edge_tangent_flow_planes(tall)
    idx = np.flatnonzero(np.random.default_rng(1).random(tall.shape) < 0.4)
    n, weights = flow_weights(4.0, step)
    curves = flow_curves(fx, fy, idx, n, step)
    for image in (tall, dog_across_flow(tall, flow), np.ascontiguousarray(tall[::-1])):
        np.testing.assert_array_equal(along_curves(image, curves, weights),
                                      along_flow_at(image, fx, fy, idx, weights, step))
    with pytest.raises(ValueError, match="weights"):
        along_curves(tall, curves, weights[1:-1])
