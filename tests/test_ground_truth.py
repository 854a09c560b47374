"""Issue 2's ground truth across modules: the Lee Perry-Smith head -> its bas-relief (Sun et al. AHE) ->
rendered under the paper's lights -> recovered by SFS and by PS -> compared with the relief itself.

Measured on this machine at 421x351 (scripted in this file; see each threshold's comment).
"""

import numpy as np
import pytest

from basrelief.core import geometry as g
from basrelief.compress import compress
from basrelief.heads.models import lee_perry_smith
from basrelief.heads.raster import rasterize
from basrelief.shape import recover


@pytest.fixture(scope="module")
def head_relief():
    maps = rasterize(lee_perry_smith(), shape=(421, 351))
    relief = compress(maps.depth, maps.mask, width_to_depth=50.0)
    return relief, maps.mask


def _render(relief, lights):
    n = g.height_to_normals(relief)
    return [g.lambert(n, l) for l in lights]


def _scores(h, truth, mask):
    inner = mask & (np.abs(np.gradient(mask.astype(float))[0]) + np.abs(np.gradient(mask.astype(float))[1]) == 0)
    err = np.median(g.angular_error_deg(g.height_to_normals(h), g.height_to_normals(truth), inner))
    corr = np.corrcoef(h[mask], truth[mask])[0, 1]
    return err, corr


def test_relief_has_the_papers_depth_and_is_a_face(head_relief):
    relief, mask = head_relief
    assert relief[mask].max() == pytest.approx(351 / 50.0, rel=1e-5)
    assert np.all(relief[~mask] == 0)


def test_sfs_recovers_the_head_relief(head_relief):
    relief, mask = head_relief
    lights = g.sfs_lights()
    h = recover(_render(relief, lights), lights, mask, "sfs", width_to_depth=50.0)
    err, corr = _scores(h, relief, mask)
    # Measured at 421x351: median 1.51 deg, correlation 0.9991 (701x841 gave 1.35 deg / 0.9973).
    assert err < 3.0
    assert corr > 0.98
    assert abs(h[mask].max() - relief[mask].max()) < 0.2 * relief[mask].max()


def test_ps_recovers_the_head_relief(head_relief):
    relief, mask = head_relief
    lights = g.ps_lights()
    h = recover(_render(relief, lights), lights, mask, "ps", width_to_depth=50.0)
    err, corr = _scores(h, relief, mask)
    # Measured at 421x351: median 0.40 deg, correlation 0.9985 (the enhancement sharpens a little past the truth).
    assert err < 3.0
    assert corr > 0.98


def test_single_light_sfs_is_worse_than_the_average(head_relief):
    """The paper averages the two SFS surfaces because one light alone drifts; check that it helps."""
    relief, mask = head_relief
    lights = g.sfs_lights()
    imgs = _render(relief, lights)
    one = recover(imgs[:1], lights[:1], mask, "sfs", width_to_depth=50.0)
    both = recover(imgs, lights, mask, "sfs", width_to_depth=50.0)
    # Measured: correlation 0.55 from (1,1,1) alone against 0.999 for the average.
    assert _scores(both, relief, mask)[1] > _scores(one, relief, mask)[1] + 0.1


# ---------------------------------------------------------------- the measures compression keeps (issue 15)

@pytest.fixture(scope="module")
def ict_truth():
    """A held-out ICT identity rendered as a photo, with its raw depth and its ideal (AHE) relief."""
    from basrelief.heads.models import ict_face
    from support.groundtruth import render_photo

    return render_photo(ict_face(np.random.default_rng(7001).standard_normal(100)), shape=(421, 351))


def test_the_ideal_relief_keeps_the_depths_convexity_and_detail(ict_truth):
    """Sun et al.'s AHE relief of the true depth is the paper's target: the measures that compression does not
    change must score it near 1 against the raw depth, and a flipped or flat relief low."""
    from support.groundtruth import _interior, curvature_agreement, detail_correlation

    t = ict_truth
    m = _interior(t.mask, 3)
    assert curvature_agreement(t.relief, t.mask, t.depth, t.mask, m) > 0.95
    assert detail_correlation(t.relief, t.mask, t.depth, t.mask, m) > 0.85
    flipped = np.where(t.mask, t.relief.max() - t.relief, 0.0)
    assert curvature_agreement(flipped, t.mask, t.depth, t.mask, m) < 0.1
    assert detail_correlation(flipped, t.mask, t.depth, t.mask, m) < -0.85
    smooth = np.where(t.mask, g.height_to_normals(t.relief)[..., 2], 0.0)  # no height detail of its own
    assert abs(detail_correlation(smooth, t.mask, t.depth, t.mask, m)) < 0.5


def test_masked_measures_ignore_the_field_beyond_the_mask(ict_truth):
    """The 0 off a height field's mask must not leak into its band-pass: the same heights on a raised field
    (a different off-mask value) score the same."""
    from support.groundtruth import _interior, band_pass, detail_correlation

    t = ict_truth
    m = _interior(t.mask, 3)
    lifted = np.where(t.mask, t.relief, 50.0)
    assert np.allclose(band_pass(lifted, t.mask)[m], band_pass(t.relief, t.mask)[m], atol=1e-3)
    assert detail_correlation(lifted, t.mask, t.depth, t.mask, m) == pytest.approx(
        detail_correlation(t.relief, t.mask, t.depth, t.mask, m), abs=1e-4)
