"""Depth map -> bas-relief (basrelief.compress): both methods, their knobs, and ``from-depth``.

The fixture is compress.synthetic_head at 280x234 (a third of the paper's 841x701): a head with
nose, eye sockets, brow and lips in front of a torso (an internal jump of ~0.26 of the depth range),
on a background of 0. Thresholds were measured with /tmp/compress/measure.py-style runs of these
same functions on this fixture; each comment gives the measured value.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import ndimage
from scipy.stats import spearmanr

from basrelief.cli import main
from basrelief.compress import adaptive_equalize, compress, linear_shape, synthetic_head
from basrelief.compress.ahe import clip_histograms
from basrelief.core.errors import ConfigError
from basrelief.core.imageio import read_height, write_height_png16, write_height_tiff, write_png

H, W = 280, 234


@pytest.fixture(scope="module")
def head():
    d, m, pts = synthetic_head(H, W)
    front = d > 0.25 * H  # the head; the rest of the mask is the torso behind it
    band = ndimage.binary_dilation(front, iterations=2) & ndimage.binary_dilation(m & ~front, iterations=2)
    inner = ndimage.binary_erosion(m, iterations=2)
    face = ndimage.binary_erosion(front, iterations=8)
    return dict(d=d, m=m, pts=pts, band=band & inner, face=face)


def _run(head, **kw):
    return compress(head["d"], head["m"], **kw)


def jump(h, head):
    """Steepest slope where the head meets the torso, as a fraction of the foreground's range."""
    g = np.hypot(*np.gradient(h.astype(np.float64)))
    return g[head["band"]].max() / np.ptp(h[head["m"]])


def detail(h, head, sigma=3.0):
    """Fine detail on the face: std of the band above ``sigma`` px, with the range normalised to 1."""
    h = h.astype(np.float64) / np.ptp(h[head["m"]])
    return np.std((h - ndimage.gaussian_filter(h, sigma))[head["face"]])


def rank(h, head):
    return spearmanr(h[head["m"]], head["d"][head["m"]]).correlation


def dog(h, p, sigma=8.0):
    """Relief at ``p`` minus its surroundings: > 0 on a bump, < 0 in a hollow."""
    h = h.astype(np.float64)
    return (h - ndimage.gaussian_filter(h, sigma))[p]


METHODS = [dict(method="ahe"), dict(method="ahe", mix=1.0), dict(method="gradient"),
           dict(method="gradient", detail_boost=2.0)]


@pytest.mark.parametrize("kw", METHODS, ids=lambda kw: "-".join(f"{v}" for v in kw.values()))
def test_relief_basics(head, kw):
    r = _run(head, **kw)
    m = head["m"]
    assert r.dtype == np.float32 and r.shape == (H, W)
    assert np.all(np.isfinite(r))
    assert np.all(r[~m] == 0)
    assert r[m].min() == pytest.approx(0.0, abs=1e-6)
    assert r.max() == pytest.approx(W / 50, rel=1e-5)
    # Rank correlation with the depth inside the mask, measured: ahe 0.975, ahe mix=1 0.920,
    # gradient 0.999, gradient+boost 0.994.
    assert rank(r, head) > 0.88
    # The head/torso jump, measured: input 0.26; ahe 0.063, ahe mix=1 0.080, gradient 0.051,
    # gradient+boost 0.108 (this measure includes the head's own steep rim beside the jump).
    assert jump(r, head) < 0.5 * jump(head["d"], head)
    # Features keep their sign: nose above cheek, sockets below the brow; measured (px of 4.68):
    # nose-cheek 1.46..1.61, brow-socket 0.27..0.90 (input scaled linearly: 1.0, 0.18).
    p = head["pts"]
    assert r[p["nose"]] > r[p["cheek"]] + 0.5
    assert r[p["brow"]] > r[p["socket"]] + 0.1
    assert dog(r, p["nose"]) > 0.1 and dog(r, p["socket"]) < -0.05  # measured >= 0.32, <= -0.13


def test_width_to_depth_exact(head):
    r = compress(head["d"], head["m"], width_to_depth=20)
    assert r.max() == pytest.approx(W / 20, rel=1e-5)


def test_clip_one_is_linear(head):
    d, m = head["d"], head["m"]
    e = adaptive_equalize(d, m, clip=1.0)
    lin = (d - d[m].min()) / np.ptp(d[m])
    np.testing.assert_allclose(e[m], lin[m], atol=1e-9)


def test_clip_limit_direction(head):
    # Larger clip limits let local mappings steepen: more face detail, less global order.
    # Measured detail: clip 1 0.0025, 2 0.0048, 4 0.0094, 8 0.0112; rank 1.000, 0.989, 0.920, 0.869.
    rs = [_run(head, mix=1.0, clip=c) for c in (1.0, 2.0, 8.0)]
    dets = [detail(r, head) for r in rs]
    ranks = [rank(r, head) for r in rs]
    assert dets[0] < 0.8 * dets[1] < 0.8 * dets[2]
    assert ranks[0] > ranks[1] > ranks[2]


def test_windows_direction(head):
    # Small windows equalise locally: more fine detail than large ones (measured 0.0113 vs 0.0055).
    small = detail(_run(head, mix=1.0, windows=(16,)), head)
    large = detail(_run(head, mix=1.0, windows=(128,)), head)
    assert small > 1.5 * large


def test_mix_keeps_shape(head):
    # Blending with the jump-free linear shape restores global order (measured 0.975 vs 0.920).
    assert rank(_run(head, mix=0.5), head) > rank(_run(head, mix=1.0), head) + 0.02


def test_gradient_detail_boost_direction(head):
    # Unsharp boost of the slopes raises fine detail (measured 0.0030 -> 0.0045).
    plain = detail(_run(head, method="gradient"), head)
    boosted = detail(_run(head, method="gradient", detail_boost=2.0), head)
    assert boosted > 1.3 * plain


def test_gradient_attenuation_direction(head):
    # Stronger attenuation (smaller beta) squeezes the steepest slopes hardest: the jump band's
    # residual slope drops (measured beta 1: 0.059, 0.9: 0.051, 0.5: 0.026).
    js = [jump(_run(head, method="gradient", attenuation_beta=b), head) for b in (1.0, 0.5)]
    assert js[1] < 0.7 * js[0]


def test_linear_shape_without_jumps_is_the_depth():
    # On a jump-free, everywhere-masked field, closing jumps changes nothing.
    r, c = np.mgrid[0:60, 0:50].astype(np.float64)
    d = 0.05 * r + 0.02 * c + 3 * np.exp(-((r - 30) ** 2 + (c - 25) ** 2) / 50)
    m = np.ones(d.shape, bool)
    h = linear_shape(d, m)
    np.testing.assert_allclose(h - h.mean(), d - d.mean(), atol=1e-3)


def test_clip_histograms_properties():
    rng = np.random.default_rng(0)
    p = rng.random((50, 32)) ** 6
    p[:, 10:14] = 0.0  # an empty height range, as a jump leaves
    p /= p.sum(axis=-1, keepdims=True)
    c = clip_histograms(p, 3.0)
    np.testing.assert_allclose(c.sum(axis=-1), 1.0, atol=1e-12)
    assert c.max() <= 3.0 / 32 * (1 + 1e-4)
    assert np.all(c[:, 10:14] == 0)  # clipped mass does not refill it
    assert np.all(c >= -1e-15)
    flat = np.full((1, 32), 1 / 32)
    np.testing.assert_allclose(clip_histograms(flat, 3.0), flat)


def _bisected(p, clip, steps=60):
    """The clipped histograms with the cut level found by plain bisection (the definition clip_histograms meets)."""
    B = p.shape[-1]
    limit = clip / B
    occ = p > 1e-9 / B
    n_occ = np.maximum(occ.sum(axis=-1, keepdims=True), 1)
    spread = np.where(n_occ * limit >= 1.0, occ / n_occ, 1.0 / B)
    share = spread.max(axis=-1, keepdims=True)
    lo, hi = np.zeros(p.shape[:-1] + (1,)), np.full(p.shape[:-1] + (1,), limit)
    for _ in range(steps):
        x = 0.5 * (lo + hi)
        over = x + (1.0 - np.minimum(p, x).sum(axis=-1, keepdims=True)) * share > limit
        hi, lo = np.where(over, x, hi), np.where(over, lo, x)
    c = np.minimum(p, lo)
    return c + (1.0 - c.sum(axis=-1, keepdims=True)) * spread


def test_clip_histograms_meets_the_bisection():
    # Newton's cut level is the bisection's root, exactly: peaked, flat, one-bin and sparse histograms.
    rng = np.random.default_rng(1)
    p = rng.random((400, 64)) ** 6
    p[rng.random(p.shape) < 0.5] = 0.0
    p[:10] = 0.0
    p[:10, 3] = 1.0
    p[10:20] = 1.0
    p /= p.sum(axis=-1, keepdims=True)
    for clip in (1.0, 1.5, 4.0, 30.0):
        np.testing.assert_allclose(clip_histograms(p, clip), _bisected(p, clip), atol=1e-12)


def test_refusals(head):
    with pytest.raises(ConfigError, match="clip"):
        compress(head["d"], head["m"], clip=0.5)
    with pytest.raises(ConfigError, match="method"):
        compress(head["d"], head["m"], method="linear")
    with pytest.raises(ConfigError):
        compress(head["d"], np.zeros((H, W), bool))
    with pytest.raises(ConfigError):
        compress(head["d"], head["m"][:10])


def test_tiny_and_flat_inputs():
    d = np.zeros((8, 8), np.float32)
    d[3:5, 3:5] = 1.0
    for method in ("ahe", "gradient"):
        r = compress(d, d > 0, method=method)
        assert np.all(np.isfinite(r)) and np.all(r[d == 0] == 0)


def test_cli_from_depth_tiff(head, tmp_path):
    src = tmp_path / "depth.tiff"
    write_height_tiff(src, head["d"])
    out = tmp_path / "out"
    assert main(["from-depth", str(src), "-o", str(out), "--ratio", "25", "-q"]) == 0
    for name in ("height.tiff", "height.png", "render.png", "report.json"):
        assert (out / name).is_file()
    h = read_height(out / "height.tiff")
    assert h.max() == pytest.approx(W / 25, rel=1e-5)
    assert np.all(h[~head["m"]] == 0)  # the default mask is "above the minimum": the background here
    rep = json.loads((out / "report.json").read_text())
    assert rep["basrelief_version"] and rep["command"] == "from-depth" and rep["config"]["compress"]["method"] == "ahe"
    assert rep["timings_s"]["compress"] > 0 and rep["total_s"] >= rep["timings_s"]["compress"]
    # The 16-bit PNG maps back through its sidecar to within one level.
    h16 = read_height(out / "height.png")
    assert np.abs(h16 - h).max() <= rep["height_png_scale"]["per_level"]


def test_cli_from_depth_png_with_mask(head, tmp_path):
    src = tmp_path / "depth.png"
    write_height_png16(src, head["d"])
    mask = tmp_path / "mask.png"
    write_png(mask, head["m"].astype(np.float32))
    out = tmp_path / "out"
    assert main(["from-depth", str(src), "-o", str(out), "--method", "gradient", "--mask", str(mask), "-q"]) == 0
    h = read_height(out / "height.tiff")
    assert h.max() == pytest.approx(W / 50, rel=1e-5)


def test_cli_from_depth_errors(head, tmp_path):
    assert main(["from-depth", str(tmp_path / "missing.tiff"), "-o", str(tmp_path / "o")]) == 3
    src = tmp_path / "depth.tiff"
    write_height_tiff(src, head["d"])
    small = tmp_path / "small.png"
    write_png(small, np.ones((5, 5), np.float32))
    assert main(["from-depth", str(src), "-o", str(tmp_path / "o"), "--mask", str(small)]) == 3
    assert main(["from-depth", str(src), "-o", str(tmp_path / "o"), "--clip", "0.5"]) == 2
    assert not (tmp_path / "o").exists()
