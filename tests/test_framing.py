"""The crop option (framing the subject on the object) and size_mm, the outline's one size."""

from __future__ import annotations

import numpy as np
import pytest

from basrelief.config import PipelineConfig
from basrelief.core.errors import ConfigError
from basrelief.relief.framing import crop_relief
from basrelief.options import crop_box, run_config
from basrelief.relief.pipeline import Relief


def relief(h=40, w=30) -> Relief:
    rows, cols = np.mgrid[0:h, 0:w]
    heights = np.maximum(0.0, 10.0 - np.hypot(rows - 20, cols - 15)).astype(np.float32)
    return Relief(heights=heights, mask=heights > 0, images={"input": heights / 10,
                  "relit": np.stack([heights, heights]), "other": np.zeros((5, 5))}, lights=np.eye(2, 3),
                  timings={}, landmarks=np.zeros((0, 3)), affine=np.eye(2, 3), config=PipelineConfig())


def test_a_crop_cuts_the_frame_and_moves_the_affine():
    r = crop_relief(relief(), (0.2, 0.25, 0.5, 0.5))
    assert r.heights.shape == (20, 15) and r.mask.shape == (20, 15) and r.normals.shape == (20, 15, 3)
    assert r.images["relit"].shape == (2, 20, 15) and r.images["other"].shape == (5, 5)
    assert np.array_equal(r.heights, relief().heights[10:30, 6:21])  # whole pixels: the recovered heights
    assert r.affine[:, 2].tolist() == [-6.0, -10.0]  # photo pixel (6, 10) is the cut frame's (0, 0)


def test_a_box_larger_than_the_frame_adds_field_around_the_subject():
    base = relief()
    r = crop_relief(base, (-0.5, -0.5, 2.0, 2.0))
    assert r.heights.shape == (80, 60)
    assert r.mask.sum() == base.mask.sum() and r.heights.sum() == pytest.approx(base.heights.sum())
    assert not r.mask[:20].any() and np.all(r.normals[0, 0] == [0, 0, 1])  # the field continues, facing up


def test_crop_text_is_checked():
    assert crop_box("") is None and crop_box("0,0,1,1") is None
    assert crop_box("0.1, 0, 0.8, 0.8") == (0.1, 0.0, 0.8, 0.8)
    for bad in ["1,2,3", "a,b,c,d", "0,0,0.01,1", "1.5,0,1,1", "-2,0,1,1"]:
        with pytest.raises(ConfigError, match="crop"):
            crop_box(bad)


def test_size_mm_is_the_outlines_own_size():
    assert run_config({"size_mm": 80}).export.across_mm == 80
    coin = run_config({"shape": "coin", "size_mm": 30}).export
    assert coin.across_mm == 30 and coin.size_mm == 30
    assert run_config({"shape": "coin"}).export.across_mm == 38.6 and run_config({}).export.across_mm == 60
    assert run_config({"shape": "coin", "diameter_mm": 30}).export.across_mm == 30  # the former names still work
    assert run_config({"width_mm": 50}).export.across_mm == 50
    with pytest.raises(ConfigError, match="former name"):
        run_config({"shape": "coin", "size_mm": 30, "diameter_mm": 25})
    with pytest.raises(ConfigError, match="size_mm must be positive"):
        run_config({"size_mm": -1})


def test_a_crop_runs_a_frame_whose_box_is_the_working_size_at_the_asked_ratio():
    from basrelief.relief.framing import crop_pixels, framed_config

    cfg = PipelineConfig()
    for box in [(0.1, 0.1, 0.8, 0.8), (-0.25, -0.25, 1.5, 1.5), (0.1, 0.0, 0.8, 1.0)]:
        big, size, warning = framed_config(cfg, box)
        assert warning is None
        col, row, cols, rows = crop_pixels(box, big.size[::-1], size)
        assert (cols, rows) == cfg.size  # the files hold the working size
        # depth = the larger frame's width / its ratio = the box's width / the ratio asked
        assert big.size[0] / big.width_to_depth == pytest.approx(cols / cfg.width_to_depth)
    big, _, warning = framed_config(cfg, (0.3, 0.3, 0.1, 0.1))  # 7010 px: held at the largest working side
    assert max(big.size) <= 2048 and "not 701x841" in warning


@pytest.mark.slow
def test_make_with_a_crop_keeps_full_resolution_and_the_ratio(tmp_path):
    import json

    from basrelief.cli import main
    from conftest import ASTRONAUT

    out = tmp_path / "zoomed"
    assert main(["make", str(ASTRONAUT), "-o", str(out), "--quiet", "--crop", "0.1,0.1,0.8,0.8", "--no-mesh",
                 "--no-sheet"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["size"] == {"width": 701, "height": 841}  # was 561x673: the frame cut, not the subject placed
    assert report["width_to_depth"] == 50.0
    assert report["depth_px"] == pytest.approx(701 / 50, rel=1e-3)  # was 40:1 written as 50
