"""What a maker found wrong in the exports (issue 28, items 1-6, 12), each on a real relief of the bundled photo."""

from __future__ import annotations

import json

import numpy as np
import pytest

from basrelief.cli import main
from basrelief.export import read_binary_stl
from basrelief.core.imageio import read_height, read_image

from conftest import ASTRONAUT

COIN = ["--shape", "coin", "--size-mm", "38.6"]


@pytest.fixture(scope="module")
def coin_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("make") / "coin"
    assert main(["make", str(ASTRONAUT), "-o", str(out), "--quiet", *COIN]) == 0
    return out


@pytest.mark.slow
def test_make_and_mesh_size_the_same_coin_from_the_same_heights(coin_run, tmp_path):
    """They gave 0.0342 against 0.0411 mm per pixel and 120,592 against 106,112 triangles: mesh, without
    the relief's mask, fitted a different foreground into the coin."""
    made = json.loads((coin_run / "report.json").read_text())["mesh"]
    assert main(["mesh", str(coin_run / "height.tiff"), "-o", str(tmp_path / "coin.stl"), "--quiet", *COIN]) == 0
    v, f = read_binary_stl(tmp_path / "coin.stl")
    v0, f0 = read_binary_stl(coin_run / "relief.stl")
    assert len(f) == len(f0) == made["triangles"]
    np.testing.assert_array_equal(v, v0)
    assert main(["mesh", str(coin_run / "height.tiff"), "-o", str(tmp_path / "coin.png"), "--quiet", *COIN]) == 0
    ours = json.loads((tmp_path / "coin.json").read_text())
    assert ours["mm_per_pixel"] == pytest.approx(made["mm_per_pixel"], rel=1e-12)
    # and relief_mm.png, make's own map in mm, is that same map
    np.testing.assert_array_equal(read_height(tmp_path / "coin.png"), read_height(coin_run / "relief_mm.png"))


@pytest.mark.slow
def test_a_triangle_budget_is_a_limit_and_its_deviation_is_measured(coin_run, tmp_path, capsys):
    """``--triangles 5000`` wrote 25,966 triangles and said 5000 kept the top within 0.0114 mm."""
    for shape in ("rectangle", "coin"):
        out = tmp_path / f"{shape}.stl"
        assert main(["mesh", str(coin_run / "height.tiff"), "-o", str(out), "--shape", shape, "--triangles", "5000"]) == 0
        v, f = read_binary_stl(out)
        assert len(f) <= 5000
        err = capsys.readouterr().err
        assert f"wrote {out}: {len(f):,} triangles" in err and "watertight" in err and "NOT" not in err
        measured = float(err.split("deviation max ")[1].split(" mm")[0])
        assert f"keep the top within {measured:.4f} mm" in err  # the warning quotes what was measured


@pytest.mark.slow
def test_glb_is_in_metres_and_stl_obj_ply_in_millimetres(coin_run, tmp_path):
    import trimesh

    sizes = {}
    for ext in (".glb", ".obj", ".ply", ".stl"):
        out = tmp_path / f"plaque{ext}"
        assert main(["mesh", str(coin_run / "height.tiff"), "-o", str(out), "--quiet", "--max-error-mm", "0.05"]) == 0
        sizes[ext] = trimesh.load(out, force="mesh").extents[0]
    assert sizes[".glb"] == pytest.approx(0.060, abs=1e-6)  # a 60 mm plaque is 0.06 m in a viewer and in AR
    assert sizes[".stl"] == sizes[".obj"] == sizes[".ply"] == pytest.approx(60.0, abs=1e-4)


def test_a_rerun_into_the_same_folder_leaves_no_file_of_the_earlier_run(tmp_path):
    out = tmp_path / "d"
    assert main(["make", str(ASTRONAUT), "-o", str(out), "--quiet", "--frame-size", "201x241"]) == 0
    assert (out / "relief.stl").exists() and (out / "sheet.png").exists()
    (out / "notes.txt").write_text("mine")
    assert main(["make", str(ASTRONAUT), "-o", str(out), "--quiet", "--frame-size", "161x193", "--no-mesh", "--no-sheet"]) == 0
    assert not (out / "relief.stl").exists() and not (out / "sheet.png").exists()
    assert (out / "notes.txt").read_text() == "mine"  # not ours: kept
    assert read_height(out / "height.tiff").shape == (193, 161)
    assert json.loads((out / "report.json").read_text())["mesh"] is None


@pytest.mark.slow
def test_render_reads_a_mm_maps_scale(coin_run, tmp_path):
    """``mesh -o coin.png`` then ``render coin.png`` came out ~20x too flat: mm taken as pixels."""
    assert main(["mesh", str(coin_run / "height.tiff"), "-o", str(tmp_path / "coin.png"), "--quiet", *COIN]) == 0
    assert main(["render", str(tmp_path / "coin.png"), "-o", str(tmp_path / "mm.png"), "--quiet"]) == 0
    scale = json.loads((tmp_path / "coin.json").read_text())
    heights = read_height(tmp_path / "coin.png")
    (tmp_path / "coin.json").unlink()  # the same levels as if they were pixels: what render did before
    np.save(tmp_path / "h.npy", heights)
    from basrelief.core.imageio import write_height_tiff
    from basrelief.render.shade import render_relief

    write_height_tiff(tmp_path / "px.tiff", heights / np.float32(scale["mm_per_pixel"]))
    assert main(["render", str(tmp_path / "px.tiff"), "-o", str(tmp_path / "px.png"), "--quiet"]) == 0
    ours, truth = read_image(tmp_path / "mm.png", colour=True), read_image(tmp_path / "px.png", colour=True)
    assert np.abs(ours - truth).max() < 2 / 255
    flat = render_relief(heights, None)  # mm taken as pixels: nearly no shading
    contrast = [float(np.abs(np.diff(p.mean(axis=2), axis=0)).mean()) for p in (truth, flat)]
    assert contrast[0] > 2 * contrast[1], contrast


@pytest.mark.slow
def test_a_plaques_rim_is_a_raised_frame(coin_run, tmp_path):
    """``--rim-mm`` on a rectangle was silently ignored; it is now the plaque's frame, the relief inside it."""
    assert main(["mesh", str(coin_run / "height.tiff"), "-o", str(tmp_path / "p.png"), "--quiet", "--rim-mm", "3"]) == 0
    z = read_height(tmp_path / "p.png")
    scale = json.loads((tmp_path / "p.json").read_text())
    step = scale["mm_per_pixel"]
    assert scale["width_mm"] == pytest.approx(60.0)
    band = int(1.5 / step)  # 1.5 mm in: on the frame's flat top (its flank is the 1.2 mm inside that)
    frame = np.concatenate([z[:band].ravel(), z[-band:].ravel(), z[:, :band].ravel(), z[:, -band:].ravel()])
    top = scale["rim_height_mm"]
    assert top == pytest.approx(60 / 50) and np.all(frame[frame > 0] >= top * 0.999)
    inner = z[int(3.6 / step):-int(3.6 / step), int(3.6 / step):-int(3.6 / step)]  # inside the frame and margin
    assert inner.max() <= top + 1e-9 and inner.max() > 0.5 * top  # the relief, below the frame's top
    assert main(["mesh", str(coin_run / "height.tiff"), "-o", str(tmp_path / "plain.png"), "--quiet"]) == 0
    plain = read_height(tmp_path / "plain.png")
    assert plain[:band].max() < 0.5 * top  # without --rim-mm, no frame: the default is unchanged
