"""The quality harness (bench/experiments.py) on one face under one light, small and fast."""

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench" / "experiments.py"


@pytest.fixture(scope="module")
def experiments():
    spec = importlib.util.spec_from_file_location("bench_experiments", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def result(experiments, tmp_path_factory):
    size = (236, 283)  # a third of the paper's frame
    items = [("lps_lights", "az+0 el+0", lambda: experiments._with_truth(experiments.lps_photo(0, 0, (0, 0), (351, 421))))]
    out = tmp_path_factory.mktemp("figures")
    return experiments.run(size=size, methods=("sfs", "naive"), items=items, figures_dir=out, log=lambda s: None)


def test_the_harness_scores_every_method_with_finite_figures(result):
    summary = result["summary"]["lps_lights"]
    assert set(summary) == {"sfs", "naive"}
    for m, s in summary.items():
        for k in ("median_normal_error_deg", "flat_normal_error_deg", "height_correlation", "rms_height_error",
                  "convexity_pass", "seconds"):
            assert s[k] is not None and math.isfinite(s[k]), (m, k, s[k])
    # one light only: no spread to measure
    assert all(math.isnan(v) for v in result["spreads"]["lps_lights"].values())
    row = next(r for r in result["rows"] if r["method"] == "sfs")
    assert len(row["convexity"]) == 5


def test_the_harness_writes_a_small_figure_and_a_table(experiments, result):
    figs = [Path(p) for p in result["figures"]]
    assert any(p.name.startswith("fig07") for p in figs)
    assert all(p.stat().st_size < 400_000 for p in figs)
    md = experiments.markdown(result)
    assert "| lps_lights | NPR+SFS (ours) |" in md


def test_spread_is_zero_for_identical_reliefs_and_scales_with_depth(experiments):
    h = np.random.default_rng(0).random((20, 20)).astype(np.float32)
    m = np.ones_like(h, bool)
    R = experiments.Run
    assert experiments.spread([R(h, m, None, 0), R(h, m, None, 0)], 1.0) == 0.0
    s = experiments.spread([R(h, m, None, 0), R(h + 1, m, None, 0)], 2.0)
    assert s == pytest.approx(0.25)


def test_the_naive_baseline_takes_intensity_as_height(experiments):
    g = np.linspace(0, 1, 100, dtype=np.float32).reshape(10, 10)
    m = np.zeros_like(g, bool)
    m[2:8, 2:8] = True
    h = experiments.naive_relief(g, m, 14.0)
    assert h[~m].max() == 0 and h[m].min() == 0 and h[m].max() == pytest.approx(14.0)
    assert np.all(np.diff(h[m].reshape(6, 6), axis=1) > 0)


def test_appearance_scores_a_relief_against_the_heads_pictures(experiments):
    """A relief scored against its own renders is a perfect likeness; a flat one is none."""
    from basrelief.core import geometry

    yy, xx = np.mgrid[0:60, 0:50].astype(np.float64)
    h = 4 * np.exp(-((xx - 25) ** 2 + (yy - 30) ** 2) / 200.0) + 0.05 * xx
    head = np.ones(h.shape, bool)
    normals = geometry.height_to_normals(h)
    lights = experiments.appearance_lights()
    refs = {n: (l, geometry.lambert(normals, l), head) for n, l in lights.items()}
    affine = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    photo = geometry.lambert(normals, experiments.DESIGN_LIGHT)
    scores = experiments.appearance(h, head, affine, refs, (50, 60), photo)
    assert set(scores) == {experiments.PHOTO_UNDER_DESIGN, experiments.FINE, *lights}
    scores.pop(experiments.FINE)
    assert min(scores.values()) > 0.99
    bumpy = experiments.appearance(-h, head, affine, refs, (50, 60), photo)  # the relief turned inside out
    bumpy.pop(experiments.FINE)
    assert bumpy["az+0 el+0"] > 0.99  # a frontal light cannot tell a relief from its inverse
    assert max(v for n, v in bumpy.items() if n != "az+0 el+0") < 0.5


def test_fine_detail_share_tells_ripples_from_a_dome(experiments):
    yy, xx = np.mgrid[0:200, 0:200].astype(np.float64)
    dome = 10 * np.exp(-((xx - 100) ** 2 + (yy - 100) ** 2) / 5000.0)
    ripples = np.sin(xx / 1.5) * np.sin(yy / 1.5)
    m = np.ones(dome.shape, bool)
    assert experiments.fine_share(dome, m) < 0.05
    assert experiments.fine_share(ripples, m) > 0.7  # a 9-pixel period against a 2-pixel blur: 0.83 of it passes
