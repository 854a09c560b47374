"""A capped, uniformed bust with known geometry (render.props): the props fit the head they dress, and in a frontal
portrait the cap and the shoulders rise with the rest, convex where the true shape is (issue 14)."""

from __future__ import annotations

import numpy as np
import pytest

from basrelief.config import PipelineConfig
from basrelief.relief.pipeline import make_relief
from support.props import PARTS, dressed_bust
from support.groundtruth import (_interior, convex_share, mask_in_frame, render_bust_photo,
                                            truth_in_frame)

SMALL = (351, 421)  # the default region (bust) at half the paper's frame
SEED = 5101  # an identity held out of every training set


@pytest.fixture(scope="module")
def bust():
    return dressed_bust(np.random.default_rng(SEED).standard_normal(100))


@pytest.fixture(scope="module")
def photo(bust):
    return render_bust_photo(bust, shape=(480, 480))


def test_every_pixel_of_the_bust_has_its_part_and_the_silhouette_is_solid(photo):
    truth, parts = photo
    assert np.array_equal(parts >= 0, truth.mask)  # the label map is the render's coverage
    counts = {name: int(np.sum(parts == i)) for i, name in enumerate(PARTS)}
    assert all(counts[name] > 200 for name in ("face", "cap", "collar", "shoulders")), counts
    # Outward winding everywhere: a part wound inside out would be culled and show the background through it.
    # (A few pixels may: the real gaps behind an ear, or between the peak's end and the temple.)
    from basrelief.face.segment import largest_component

    assert np.sum(largest_component(truth.mask) & ~truth.mask) < 1e-3 * truth.mask.sum()


def test_the_cap_covers_the_crown_and_the_shoulders_are_a_persons(bust, photo):
    truth, parts = photo
    rows = np.flatnonzero(truth.mask.any(axis=1))
    top = parts[rows[0]:rows[0] + 10]
    assert np.all(top[top >= 0] == PARTS.index("cap"))  # nothing of the scalp pokes through at the top
    width = lambda i: np.ptp(np.nonzero(parts == PARTS.index(i))[1])  # noqa: E731 (pixels, left to right)
    assert width("shoulders") > 2.5 * width("face")  # a person's shoulders are about three faces wide
    # The cap is dark and the skin light, as in a photo; the cap stands off the scalp, never inside it.
    grey = truth.photo.mean(axis=2)
    assert np.median(grey[parts == PARTS.index("cap")]) < 0.5 * np.median(grey[parts == PARTS.index("face")])
    # The shell lies over the scalp: no skin shows through it (no hole in the cap's own outline).
    from basrelief.face.segment import largest_component

    cap = parts == PARTS.index("cap")
    assert np.sum(largest_component(cap) & ~cap) < 0.005 * cap.sum()


@pytest.mark.slow
def test_the_cap_and_the_shoulders_rise_with_the_rest_convex_where_the_truth_is(photo):
    """>= 90 % of the cap's and the shoulders' pixels above the field, and off the strikeable edge's ramp (5 % of
    the frame width) convex where the true bust is; of the shoulders, what the bust's truncation keeps. Measured at
    351x421: raised 100 % (cap and shoulders);
    convex 99.7 % (cap) and 83 % (shoulders). For scale, on the same pixels: a flat plateau with the same edge
    78 % and 34 %, the silhouette's dome alone 100 % and 100 %."""
    truth, parts = photo
    r = make_relief(truth.photo, PipelineConfig(size=SMALL))
    t, tm = truth_in_frame(truth, r.affine, SMALL)
    off_rim = _interior(tm, round(0.05 * SMALL[0])) & r.mask
    kept = _interior(r.mask, round(0.05 * SMALL[0]))  # the bust inside its truncation, off its edge's ramp
    for name, convex in (("cap", 0.9), ("shoulders", 0.72)):
        region = _interior(mask_in_frame(parts == PARTS.index(name), r.affine, SMALL), 3)
        # the truncation keeps most of the shoulders (measured 82 %, the cap all of it)
        assert (region & r.mask).sum() >= 0.7 * region.sum(), name
        assert np.mean(r.heights[region & kept] > 0.05 * r.depth) >= 0.9, name
        assert convex_share(r.heights, r.mask, t, tm, region & off_rim) >= convex, name


@pytest.mark.slow
def test_the_caps_peak_stands_out_over_the_eyes(photo):
    """Issue 26: the peak is a ledge over the brow, not a groove along its shadow: the cap's pixels just above its
    edge over the face's middle half stand higher than the brow just under it (support.groundtruth.visor_step).
    Measured at 351x421: 0.176 of the relief's depth, the ideal relief 0.196 (701x841: 0.205 and 0.279)."""
    from support.groundtruth import visor_bands, visor_step

    truth, parts = photo
    r = make_relief(truth.photo, PipelineConfig(size=SMALL))
    t, tm = truth_in_frame(truth, r.affine, SMALL)
    above, below = visor_bands(mask_in_frame(parts == PARTS.index("cap"), r.affine, SMALL),
                               mask_in_frame(parts == PARTS.index("face"), r.affine, SMALL))
    assert above.sum() > 100 and below.sum() > 100
    step = visor_step(r.heights, r.mask, above, below) / r.depth
    ideal = visor_step(t, tm, above, below) / (SMALL[0] / 50.0)
    assert ideal > 0.1 and step > 0.5 * ideal, (step, ideal)
