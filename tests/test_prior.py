"""The fused method: a face prior's low frequencies plus the recovered relief's detail."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from basrelief.config import PipelineConfig
from basrelief.core.errors import ConfigError
from basrelief.core.geometry import mask_box
from basrelief.core.numerics import masked_gaussian, pyramid_blur
from basrelief.prior.masked import MaskedLowpass, zero_outside
from basrelief.prior.relief import frequency_split, fuse, masked_lowpass, prior_relief
from basrelief.variants import SHAPE_METHODS


def _disc(h=160, w=140, r=62):
    rr, cc = np.mgrid[0:h, 0:w]
    return (rr - h / 2) ** 2 + (cc - w / 2) ** 2 < r * r, rr.astype(np.float64), cc.astype(np.float64)


def test_masked_lowpass_keeps_a_constant_up_to_the_silhouette():
    mask, _, _ = _disc()
    h = np.where(mask, 3.5, 100.0)  # the background's value must not leak in
    out = masked_lowpass(h, mask, 6.0)
    assert np.allclose(out[mask], 3.5, atol=1e-4)
    assert np.all(out[~mask] == 0)


def test_frequency_split_gives_back_prior_low_plus_recovered_detail():
    mask, rr, cc = _disc()
    low = 9.0 * np.exp(-((rr - 80) ** 2 + (cc - 70) ** 2) / (2 * 70.0**2))  # the true coarse shape
    detail = 0.4 * np.sin(2 * np.pi * cc / 6.0) * np.cos(2 * np.pi * rr / 7.0)  # the true fine detail
    template_detail = 0.5 * np.sin(2 * np.pi * (cc + rr) / 5.0)  # the prior's own detail: not this face's
    drift = 0.05 * rr + 0.0004 * (cc - 70) ** 2  # what SFS gets wrong: a tilt and a sag
    fused, got_detail = frequency_split(low + template_detail, detail + drift, mask, sigma=4.0)
    inner = mask & ((rr - 80) ** 2 + (cc - 70) ** 2 < 40**2)  # 3 sigma and more inside the silhouette
    want = low + detail
    err = (fused - want)[inner]
    assert np.abs(err - err.mean()).max() < 0.02  # of a 9 px relief with 0.4 px detail
    d = (got_detail - detail)[inner]
    assert np.abs(d - d.mean()).max() < 0.01
    assert np.all(fused[~mask] == 0) and np.all(got_detail[~mask] == 0)


def test_frequency_split_takes_the_finest_band_from_the_prior():
    mask, rr, cc = _disc()
    low = 9.0 * np.exp(-((rr - 80) ** 2 + (cc - 70) ** 2) / (2 * 70.0**2))
    fine = 0.3 * np.sin(2 * np.pi * cc / 3.0)  # the eyelids' scale: the fitted head has it right
    mid = 0.4 * np.sin(2 * np.pi * rr / 16.0)  # the cheeks' and brows' scale: shading has it right
    blur = 0.3 * np.sin(2 * np.pi * (cc + 0.5) / 3.0 + 1.0)  # the recovery's finest band: not this face's
    prior = low + fine + 0.4 * np.cos(2 * np.pi * rr / 16.0)
    recovered = mid + blur + 0.05 * rr
    inner = mask & ((rr - 80) ** 2 + (cc - 70) ** 2 < 40**2)
    want = low + fine + mid

    def error(fine_sigma):
        fused, detail = frequency_split(prior, recovered, mask, sigma=8.0, fine_sigma=fine_sigma)
        assert np.all(fused[~mask] == 0) and np.all(detail[~mask] == 0)
        e = (fused - want)[inner]
        return float(np.std(e))

    assert error(1.0) < 0.07  # of 0.3 px and 0.4 px bands, whose wrong versions differ from them by ~0.4
    assert error(1.0) < 0.3 * error(0.0)  # without the split the recovery's blur stands in for the eyelids
    with pytest.raises(ConfigError, match="fine_sigma"):
        fuse(recovered, prior, mask, fine_sigma=0.02)  # not below sigma


def test_frequency_split_fills_holes_of_the_prior():
    mask, rr, cc = _disc()
    prior = 0.02 * rr
    known = mask & ~((rr - 80) ** 2 + (cc - 70) ** 2 < 10**2)
    fused, _ = frequency_split(np.where(known, prior, 0.0), np.zeros_like(prior), mask, 5.0, prior_mask=known)
    hole = mask & ~known
    # a smooth fill from the known part within ~sigma: off the plane by about slope x sigma (0.1 px) at most
    assert np.all(np.isfinite(fused)) and np.abs(fused[hole] - prior[hole]).max() < 0.15


def test_the_mask_helpers_are_what_they_stand_for():
    # The quick forms give the plain forms' numbers: zeroing (NaN off the mask included), the masked low-pass on a
    # box, the scaling; the half-resolution blur within 1e-3 of the full one on a smooth field.
    mask, rr, cc = _disc()
    field = (0.02 * rr + np.sin(cc / 9.0)).astype(np.float32)
    noisy = np.where(mask, field, np.nan).astype(np.float32)
    assert np.array_equal(zero_outside(noisy, mask), np.where(mask, field, 0.0).astype(np.float32))
    for sigma in (2.0, 6.0):
        want = np.where(mask, masked_gaussian(field, mask, sigma), 0.0)
        np.testing.assert_allclose(masked_lowpass(noisy, mask, sigma), want, atol=1e-5)
        got = np.where(mask, MaskedLowpass(mask, coarse=True)(noisy, sigma), 0.0)
        np.testing.assert_allclose(got, want, atol=2e-3 * np.ptp(field[mask]))
    smooth = np.exp(-((rr - 80) ** 2 + (cc - 70) ** 2) / 800.0).astype(np.float32)
    full = cv2.GaussianBlur(smooth, (0, 0), 7.0, borderType=cv2.BORDER_REFLECT)
    assert np.abs(pyramid_blur(smooth, 7.0) - full).max() < 1e-3
    # with zeros round it, the plain blur padded with zeros (the bounded edge's roll)
    padded = np.pad(smooth, 6)
    full = cv2.GaussianBlur(padded, (0, 0), 12.0, borderType=cv2.BORDER_CONSTANT)
    assert np.abs(pyramid_blur(padded, 12.0, cv2.BORDER_CONSTANT) - full).max() < 1e-3 * full.max()
    assert mask_box(np.zeros((4, 4), bool), 2) == (slice(0, 4), slice(0, 4))  # empty: the whole frame


def test_frequency_split_with_and_without_a_prior_mask_agree_where_it_covers_all():
    mask, rr, cc = _disc()
    prior, rec = (0.02 * rr + np.cos(cc / 5.0)).astype(np.float32), np.sin(rr / 4.0).astype(np.float32)
    a = frequency_split(prior, rec, mask, 7.0, fine_sigma=5.0)
    b = frequency_split(prior, rec, mask, 7.0, prior_mask=mask.copy(), fine_sigma=5.0)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_the_finest_band_is_the_recoverys_where_the_prior_is_only_a_dome():
    mask, rr, cc = _disc()
    prior, rec = (0.02 * rr + np.cos(cc / 5.0)).astype(np.float32), np.sin(rr / 1.5).astype(np.float32)
    prior_fine, rec_fine = frequency_split(prior, rec, mask, 7.0, fine_sigma=5.0), frequency_split(prior, rec, mask, 7.0)
    none = frequency_split(prior, rec, mask, 7.0, fine_sigma=5.0, recovered_fine=0.0)
    everywhere = frequency_split(prior, rec, mask, 7.0, fine_sigma=5.0, recovered_fine=1.0)
    assert np.array_equal(none[0], prior_fine[0]) and np.array_equal(none[1], prior_fine[1])  # the default, exactly
    assert np.allclose(everywhere[0], rec_fine[0], atol=1e-5) and np.allclose(everywhere[1], rec_fine[1], atol=1e-5)
    left = (cc < 70).astype(np.float32)  # a weight map: the recovery's finest band on the left, the prior's on the right
    mixed = frequency_split(prior, rec, mask, 7.0, fine_sigma=5.0, recovered_fine=left)
    far_left, far_right = mask & (cc < 40), mask & (cc > 100)
    assert np.allclose(mixed[0][far_left], rec_fine[0][far_left], atol=1e-5)
    assert np.array_equal(mixed[0][far_right], prior_fine[0][far_right])
    with pytest.raises(ConfigError, match="recovered_fine"):
        frequency_split(prior, rec, mask, 7.0, fine_sigma=5.0, recovered_fine=left[:10])


def test_the_prior_s_settings_are_checked():
    mask, _, cc = _disc()
    h = 0.01 * cc * mask
    with pytest.raises(ConfigError, match="source"):
        prior_relief(np.zeros((468, 3)), mask, source="nose")
    with pytest.raises(ConfigError, match="sigma"):
        fuse(h, h, mask, sigma=0)
    with pytest.raises(ConfigError, match="detail_gain"):
        fuse(h, h, mask, detail_gain=-1)
    fused = SHAPE_METHODS["fused"]  # its preset: the fitted head refined by the photo's shading, SFS for the detail
    assert fused.prior and fused.prior_params["shading"] and fused.recovery_params["integration_tol"] == 1e-2


def test_fuse_scales_to_the_exact_ratio():
    mask, rr, cc = _disc()
    fused, _ = fuse(0.01 * cc * mask, 0.03 * rr * mask, mask, sigma=0.05, width_to_depth=40.0)
    assert fused[mask].min() == 0 and fused[mask].max() == pytest.approx(140 / 40.0, rel=1e-6)


@pytest.fixture(scope="module")
def ict_runs():
    """One held-out ICT identity (seed 5001: not among the faces sigma was chosen on) turned 15 degrees,
    where SFS drifts most, the pipeline's sfs and fused reliefs, and the truth in the pipeline's frame."""
    from support.groundtruth import render_photo, truth_in_frame
    from basrelief.relief.pipeline import make_relief
    from basrelief.heads.models import ict_face

    tp = render_photo(ict_face(np.random.default_rng(5001).standard_normal(100)), yaw=15.0, light=(0.3, 0.3, 1.0))
    region = "face"  # the truth is the head's own relief
    sfs = make_relief(tp.photo, PipelineConfig(method="sfs", region=region))
    fused = make_relief(tp.photo, PipelineConfig(method="fused", region=region))
    truth, tmask = truth_in_frame(tp, fused.affine, fused.config.size)
    return sfs, fused, truth, tmask


@pytest.mark.slow
def test_fused_relief_beats_sfs_on_a_rendered_ict_head(ict_runs):
    from support.groundtruth import compare

    sfs, fused, truth, tmask = ict_runs
    m = fused.mask & tmask
    c_sfs, c_fused = compare(sfs.heights, truth, m), compare(fused.heights, truth, m)
    # Measured with the fitted head as template and prior (the default): height correlation 0.922 (sfs) ->
    # 0.952 (fused), median normal error 1.18 -> 0.97 degrees. With the mean template instead: sfs 0.611 and
    # 1.38 degrees, fused 0.682 and 1.22 degrees - the fitted head is what makes both follow this face.
    assert c_fused["height_correlation"] > max(0.85, c_sfs["height_correlation"])
    assert c_fused["median_normal_error_deg"] < c_sfs["median_normal_error_deg"]


@pytest.mark.slow
def test_fused_relief_is_finite_at_the_exact_ratio_and_keeps_its_stages(ict_runs):
    _, fused, _, _ = ict_runs
    h, m = fused.heights, fused.mask
    w = h.shape[1]
    assert np.all(np.isfinite(h)) and np.all(h[~m] == 0)
    assert h[m].min() == 0 and h[m].max() == pytest.approx(w / 50.0, rel=1e-6)
    assert fused.images["prior"].shape == h.shape and fused.images["detail"].shape == h.shape
    assert np.all(np.isfinite(fused.images["prior"])) and np.all(np.isfinite(fused.images["detail"]))
    assert len(fused.lights) == 2  # the detail comes from SFS under its two lights
