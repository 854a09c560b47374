"""Height field to solids, dies, decimated meshes and height maps (basrelief.export, ``basrelief mesh``)."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
import trimesh

from basrelief.cli import main
from basrelief.config import MARGIN_MM, ExportConfig
from basrelief.core.errors import ConfigError
from basrelief.export import decimate, export_relief, rasterize_top, relief_solid, solid_checks
from basrelief.export.formats import heightmap_mm
from basrelief.core.imageio import read_height, write_height_tiff, write_png

H, W = 70, 84


def _field(h=H, w=W):
    """A face-sized bump with a nose and an off-centre dimple, on a mask not touching the border."""
    r, c = np.mgrid[:h, :w].astype(np.float64)
    y, x = (r - h / 2) / h, (c - w / 2) / w
    heights = 12 * np.exp(-(x**2 + y**2) / 0.06) + 4 * np.exp(-((x - 0.02) ** 2 + (y - 0.05) ** 2) / 0.002) \
        - 2 * np.exp(-((x + 0.15) ** 2 + (y + 0.1) ** 2) / 0.004)
    mask = (x / 0.38) ** 2 + (y / 0.42) ** 2 <= 1
    return heights.astype(np.float32), mask


HEIGHTS, MASK = _field()
SHAPES = ("rectangle", "ellipse", "coin")


def _expected_extents(cfg: ExportConfig, shape=(H, W)) -> np.ndarray:
    if cfg.shape == "coin":
        rim = cfg.rim_height_mm if cfg.rim_height_mm is not None else cfg.relief_depth_mm()
        return np.array([cfg.across_mm, cfg.across_mm, cfg.base_mm + max(cfg.relief_depth_mm(), rim)])
    s = cfg.across_mm / (shape[1] - 1)
    return np.array([cfg.across_mm, (shape[0] - 1) * s, cfg.base_mm + cfg.relief_depth_mm()])


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("die", [False, True])
@pytest.mark.parametrize("use_mask", [False, True])
def test_solids_are_closed_outward_and_the_requested_size(shape, die, use_mask):
    cfg = ExportConfig(shape=shape, die=die, rim_height_mm=1.0 if shape == "coin" else None)
    mesh = relief_solid(HEIGHTS, MASK if use_mask else None, cfg).mesh
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0  # outward normals
    checks = solid_checks(mesh.vertices, mesh.faces)
    assert checks["watertight"] and checks["volume_mm3"] == pytest.approx(mesh.volume, rel=1e-9)
    np.testing.assert_allclose(mesh.extents, _expected_extents(cfg), atol=1e-6)
    np.testing.assert_allclose(mesh.bounds[0, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(mesh.bounds.mean(axis=0)[:2], 0.0, atol=1e-9)  # centred on the origin
    # nothing folded: every face is up (top), vertical (wall) or down at z = 0 (bottom)
    n = mesh.face_normals
    bottom = np.all(np.isclose(mesh.vertices[mesh.faces][:, :, 2], 0.0), axis=1)
    assert np.all(n[bottom, 2] < -0.999) and np.all(n[~bottom, 2] > -1e-9)


def test_depth_defaults_to_the_papers_50_to_1_and_can_be_given():
    for cfg, depth in [(ExportConfig(size_mm=80.0), 80 / 50), (ExportConfig(size_mm=80.0, depth_mm=0.6), 0.6),
                       (ExportConfig(shape="coin", size_mm=30.0, rim_height_mm=0.7), 30 / 50)]:
        solid = relief_solid(HEIGHTS, MASK, cfg)
        z = heightmap_mm(solid)
        assert solid.depth_mm == pytest.approx(depth)
        assert z.max() == pytest.approx(max(depth, cfg.rim_height_mm or 0), abs=1e-9)


def test_a_coins_relief_stays_below_a_low_rim():
    """A rim lower than the relief's depth lowers the relief: nothing stands above the rim, so coins stack."""
    solid = relief_solid(HEIGHTS, MASK, ExportConfig(shape="coin", size_mm=30.0, rim_height_mm=0.1))
    assert solid.depth_mm == pytest.approx(0.1)
    assert solid.clearance_mm == pytest.approx(0.0, abs=1e-9)
    assert heightmap_mm(solid).max() == pytest.approx(0.1, abs=1e-9)


@pytest.mark.parametrize("shape", ["ellipse", "coin"])
def test_curved_outlines_lie_on_the_curve_not_on_a_staircase(shape):
    cfg = ExportConfig(shape=shape)
    mesh = relief_solid(HEIGHTS, MASK, cfg).mesh
    v = mesh.vertices
    rim = v[(np.abs(v[:, 2]) < 1e-12) & (np.hypot(v[:, 0], v[:, 1]) > 1e-9)]  # bottom outline, not the centre
    a, b = (mesh.extents[:2] / 2)
    np.testing.assert_allclose((rim[:, 0] / a) ** 2 + (rim[:, 1] / b) ** 2, 1.0, atol=1e-9)
    assert len(rim) >= 100  # a curve, sampled about one grid step apart
    ang = np.sort(np.arctan2(rim[:, 1], rim[:, 0]))
    assert np.diff(ang).max() < 3 * 2 * np.pi / len(rim)


@pytest.mark.parametrize("shape", SHAPES)
def test_the_die_is_the_mirrored_incuse_relief(shape):
    cfg = ExportConfig(shape=shape, rim_height_mm=1.0)
    relief = relief_solid(HEIGHTS, MASK, cfg)
    die = relief_solid(HEIGHTS, MASK, ExportConfig(shape=shape, rim_height_mm=1.0, die=True))
    assert die.lattice == relief.lattice and die.top_mm == pytest.approx(relief.top_mm)
    zr = rasterize_top(relief.mesh.vertices, relief.mesh.faces, relief.lattice)
    zd = rasterize_top(die.mesh.vertices, die.mesh.faces, die.lattice)
    # die top = base_top - mirrored relief heights, where base_top is the die's field (the relief's highest level)
    expected = die.top_mm - (zr[:, ::-1] - relief.base_mm)
    # the lattice vertices are exact; between them the two triangulations mirror each other's diagonals
    both = np.isfinite(zd) & np.isfinite(expected)
    assert both.mean() > 0.7
    np.testing.assert_allclose(zd[both], expected[both], atol=1e-9)
    assert np.nanmin(zd) == pytest.approx(die.base_mm, abs=1e-9)  # cut down to the base, no deeper
    if shape == "coin":  # the rim became a groove of the rim's height
        r = np.hypot(*np.meshgrid(die.lattice.xs, die.lattice.ys))
        groove = (r > cfg.across_mm / 2 - cfg.rim_width_mm / 2) & (r < cfg.across_mm / 2 - 0.05)
        np.testing.assert_allclose(zd[groove], die.top_mm - 1.0, atol=1e-9)


def test_coin_field_is_flat_inside_the_rim_and_the_face_fits_inside_it():
    cfg = ExportConfig(shape="coin", rim_height_mm=0.9)
    solid = relief_solid(HEIGHTS, MASK, cfg)
    z = rasterize_top(solid.mesh.vertices, solid.mesh.faces, solid.lattice)
    r = np.hypot(*np.meshgrid(solid.lattice.xs, solid.lattice.ys))
    inner = cfg.across_mm / 2 - cfg.rim_width_mm
    field = (r > inner - MARGIN_MM) & (r < inner)  # the margin: between the foreground and the rim
    np.testing.assert_allclose(z[field], cfg.base_mm, atol=1e-9)
    relief = z[r < inner] - cfg.base_mm
    assert relief.max() == pytest.approx(cfg.relief_depth_mm(), abs=1e-9)
    rim_top = (r > inner + 0.9) & (r < cfg.across_mm / 2 - 0.05)  # past the rim's flank
    np.testing.assert_allclose(z[rim_top], cfg.base_mm + 0.9, atol=1e-9)


def test_mask_silhouette_is_blended_into_the_field():
    """With a blend the relief meets the field without a cliff; without one the silhouette is a step."""
    r, c = np.mgrid[:60, :60]
    h = 5.0 * (1 - np.exp(-((r - 30.0) ** 2 + (c - 30.0) ** 2) / 30.0))  # a dish: its rim is at the silhouette
    mask = np.zeros_like(h, bool)
    mask[10:50, 10:50] = True
    steps = {}
    for blend in (0.0, 3.0):
        solid = relief_solid(h, mask, ExportConfig(size_mm=59.0, depth_mm=1.0, blend_mm=blend))
        z = heightmap_mm(solid)
        steps[blend] = float(np.abs(np.diff(z, axis=1)).max())
        assert np.all(z[~mask] == 0.0)
    # 1 mm per pixel: a step is the full 1 mm; a 3-pixel smoothstep's steepest step is ~1.5/3 of it
    assert steps[0.0] == pytest.approx(1.0, abs=1e-3) and steps[3.0] < 0.55


def test_the_rasterised_top_is_the_height_field_at_the_grid_points():
    cfg = ExportConfig(size_mm=41.5, depth_mm=0.75)
    solid = relief_solid(HEIGHTS, None, cfg)
    z = rasterize_top(solid.mesh.vertices, solid.mesh.faces, solid.lattice)
    h = HEIGHTS.astype(np.float64)
    expected = cfg.base_mm + (h - h.min()) / (h.max() - h.min()) * 0.75
    np.testing.assert_allclose(z, expected, atol=1e-9)


def _brute_heights(mesh, xy):
    """Top-surface z over each point by testing it against every triangle, with trimesh's barycentrics:
    an oracle sharing no code with rasterize_top (no bounding boxes, no chunks)."""
    tri = mesh.triangles[(mesh.face_normals[:, 2] > 0) & (mesh.triangles[:, :, 2].min(axis=1) > 1.0)]  # not walls
    flat = tri.copy()
    flat[:, :, 2] = 0.0
    out = np.full(len(xy), -np.inf)
    for k, (x, y) in enumerate(xy):
        bary = trimesh.triangles.points_to_barycentric(flat, np.tile([x, y, 0.0], (len(tri), 1)))
        inside = np.all(bary >= -1e-9, axis=1)
        out[k] = np.max(np.einsum("ij,ij->i", bary[inside], tri[inside, :, 2]))
    return out


def test_decimation_keeps_the_measured_deviation_under_the_bound_and_the_solid_closed():
    solid = relief_solid(HEIGHTS, MASK, ExportConfig(shape="coin"))
    bound = 0.005
    mesh, stats = decimate(solid, max_error_mm=bound)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert stats["deviation"]["max_mm"] <= bound
    assert stats["triangles"] < 0.5 * len(solid.mesh.faces)  # measured: 0.35 (4150 of 11792)
    assert stats["deviation"]["rms_mm"] <= stats["deviation"]["max_mm"]
    # the measurement agrees with a brute-force one at grid points well inside the outline
    rng = np.random.default_rng(0)
    lat = solid.lattice
    ii, jj = rng.integers(0, lat.rows, 300), rng.integers(0, lat.cols, 300)
    xy = np.column_stack([lat.xs[jj], lat.ys[ii]])
    keep = np.hypot(*xy.T) < 17.0
    xy, ii, jj = xy[keep], ii[keep], jj[keep]
    ref = rasterize_top(solid.mesh.vertices, solid.mesh.faces, lat)[ii, jj]
    brute = _brute_heights(mesh, xy)
    np.testing.assert_allclose(rasterize_top(mesh.vertices, mesh.faces, lat)[ii, jj], brute, atol=1e-6)
    assert np.abs(brute - ref).max() <= bound + 1e-6


def test_decimation_to_a_triangle_budget():
    solid = relief_solid(HEIGHTS, MASK, ExportConfig(shape="ellipse"))
    mesh, stats = decimate(solid, triangles=2000)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert 1900 <= len(mesh.faces) <= 2000 * 1.3  # backs off by 25 % steps only if a result is not closed
    assert stats["deviation"]["max_mm"] > 0  # measured, and a budget this small does cost accuracy
    b0, b1 = solid.mesh.bounds
    assert np.all(mesh.bounds[0] >= b0) and np.all(mesh.bounds[1] <= b1)  # never bigger than ordered
    with pytest.raises(ConfigError):
        decimate(solid)


@pytest.mark.parametrize("kwargs, words", [
    ({"shape": "coin", "size_mm": -5}, ["size_mm", "-5"]),
    ({"depth_mm": 0}, ["depth_mm", "positive", "0"]),
    ({"base_mm": 0.0}, ["base_mm"]),
    ({"shape": "hexagon"}, ["shape", "hexagon"]),
    ({"shape": "coin", "size_mm": 3.0, "rim_mm": 1.5}, ["no room", "rim"]),
    ({"triangles": 10}, ["triangles", "100"]),
    ({"max_error_mm": -1.0}, ["max_error_mm"]),
])
def test_invalid_sizes_are_refused_with_a_message(kwargs, words):
    with pytest.raises(ConfigError) as exc:
        ExportConfig(**kwargs)
    for w in words:
        assert w in str(exc.value)


def test_bad_height_fields_are_refused():
    with pytest.raises(ConfigError, match="NaN"):
        relief_solid(np.full((10, 10), np.nan))
    with pytest.raises(ConfigError, match="mask shape"):
        relief_solid(HEIGHTS, MASK[:-1])
    with pytest.raises(ConfigError, match="at least 2x2"):
        relief_solid(np.zeros(5))


def test_height_maps_round_trip_within_one_grey_level(tmp_path):
    cfg = ExportConfig(shape="coin")
    solid = relief_solid(HEIGHTS, MASK, cfg)
    z = heightmap_mm(solid)
    stats = export_relief(HEIGHTS, MASK, tmp_path / "coin.png", cfg)
    scale = json.loads((tmp_path / "coin.json").read_text())
    assert scale["units"] == "mm" and scale["mm_per_pixel"] == pytest.approx(solid.lattice.spacing)
    assert scale["mm_per_level"] == pytest.approx(z.max() / 65535)
    assert scale["width_mm"] >= cfg.across_mm and scale["depth_mm"] == pytest.approx(cfg.relief_depth_mm())
    back = read_height(tmp_path / "coin.png")
    assert back.shape == z.shape
    assert np.abs(back - z).max() <= scale["mm_per_level"] * 0.5 + 1e-6  # rounding: half a level (+ float32)
    export_relief(HEIGHTS, MASK, tmp_path / "coin.tif", cfg)
    np.testing.assert_allclose(read_height(tmp_path / "coin.tif"), z, atol=1e-6)
    assert stats["watertight"] and not list(tmp_path.glob("*.part*"))  # atomic: no leftovers


@pytest.fixture(scope="module")
def height_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("in")
    write_height_tiff(d / "h.tiff", HEIGHTS)
    write_png(d / "mask.png", MASK.astype(np.float32))
    return d


FORMATS = [".stl", ".obj", ".ply", ".glb"] + ([".3mf"] if importlib.util.find_spec("lxml") else [])


@pytest.mark.parametrize("ext", FORMATS)
def test_cli_writes_meshes_trimesh_loads_back(height_file, tmp_path, ext, capsys):
    out = tmp_path / f"coin{ext}"
    rc = main(["mesh", str(height_file / "h.tiff"), "-o", str(out), "--shape", "coin", "--diameter-mm", "30",
               "--mask", str(height_file / "mask.png")])
    assert rc == 0 and out.exists()
    assert "triangles" in capsys.readouterr().err
    mesh = trimesh.load(out, force="mesh")
    if ext != ".stl":  # STL stores triangle soup; trimesh merges it back on load
        mesh.merge_vertices()
    assert mesh.is_watertight and mesh.volume > 0
    unit = 1e-3 if ext == ".glb" else 1.0  # glTF's unit is the metre; the others are in mm, as slicers expect
    np.testing.assert_allclose(mesh.extents, np.array([30, 30, 2 + 30 / 50]) * unit, atol=1e-4 * unit)


def test_cli_die_decimation_and_quiet(height_file, tmp_path, capsys):
    out = tmp_path / "die.stl"
    rc = main(["mesh", str(height_file / "h.tiff"), "-o", str(out), "--shape", "ellipse", "--die",
               "--max-error-mm", "0.01", "--width-mm", "50", "--quiet"])
    assert rc == 0 and capsys.readouterr().err == ""
    mesh = trimesh.load(out, force="mesh")
    assert mesh.is_watertight and len(mesh.faces) < len(relief_solid(HEIGHTS, None, ExportConfig(shape="ellipse")).mesh.faces)


@pytest.mark.parametrize("args, code", [
    (["--diameter-mm", "-5", "--shape", "coin"], 2),
    (["--depth-mm", "0"], 2),
])
def test_cli_refuses_bad_values_with_one_line(height_file, tmp_path, capsys, args, code):
    with pytest.raises(SystemExit) as exit_:  # refused by the parser, naming the flag
        main(["mesh", str(height_file / "h.tiff"), "-o", str(tmp_path / "x.stl"), *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == code and len(err) == 1 and "must be positive" in err[0] and args[0] in err[0]
    assert not list(tmp_path.iterdir())


def test_cli_refuses_an_unknown_format(height_file, tmp_path, capsys):
    assert main(["mesh", str(height_file / "h.tiff"), "-o", str(tmp_path / "x.dxf")]) == 2
    assert ".stl" in capsys.readouterr().err


@pytest.mark.parametrize("size", [(61, 75), (60, 75), (9, 9)])
def test_ellipse_on_odd_and_even_grids_is_closed_and_exact(size):
    """Odd grids put lattice vertices on the axes (the extremes are projections); even ones need them added."""
    h, _ = _field(*size)
    cfg = ExportConfig(shape="ellipse", size_mm=33.0)
    mesh = relief_solid(h, None, cfg).mesh
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    np.testing.assert_allclose(mesh.extents, _expected_extents(cfg, size), atol=1e-6)


@pytest.mark.parametrize("shape", SHAPES)
def test_the_cheap_reference_top_equals_rasterising_the_whole_solid(shape):
    from basrelief.export.decimate import reference_top

    solid = relief_solid(HEIGHTS, MASK, ExportConfig(shape=shape))
    full = rasterize_top(solid.mesh.vertices, solid.mesh.faces, solid.lattice)
    cheap = reference_top(solid)
    assert np.array_equal(np.isfinite(full), np.isfinite(cheap))
    np.testing.assert_allclose(cheap, full, atol=1e-12)


def test_grid_mm_resamples_and_too_coarse_a_grid_is_refused():
    cfg = ExportConfig(shape="ellipse", size_mm=50.0)
    solid = relief_solid(HEIGHTS, MASK, cfg, grid_mm=1.25)
    assert solid.lattice.spacing == pytest.approx(1.25) and solid.lattice.cols == 41
    assert solid.mesh.is_watertight and solid.mesh.extents[0] == pytest.approx(50.0, abs=1e-6)
    assert heightmap_mm(solid).max() == pytest.approx(cfg.relief_depth_mm(), abs=1e-9)
    with pytest.raises(ConfigError, match="too small.*grid_mm"):
        relief_solid(HEIGHTS, MASK, ExportConfig(shape="coin"), grid_mm=12.0)
    with pytest.raises(ConfigError, match="foreground is too small"):  # a 2x2 coin: one pixel is ~17 mm
        relief_solid(np.zeros((2, 2), np.float32), None, ExportConfig(shape="coin"))


# ------------------------------------------------------------------ the default mesh: the RTIN-simplified top

from basrelief.export.formats import reduce  # noqa: E402
from basrelief.export.rtin import simplify  # noqa: E402


def _rough(h=H, w=W, seed=0):
    """The face-sized bump with fine noise on it: detail a simplification must keep within its bound."""
    heights, mask = _field(h, w)
    return heights + np.random.default_rng(seed).normal(0.0, 0.05, heights.shape).astype(np.float32), mask


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("die", [False, True])
def test_the_simplified_solid_is_closed_the_same_size_and_within_the_bound(shape, die):
    heights, mask = _rough()
    cfg = ExportConfig(shape=shape, die=die, max_error_mm=0.01)
    solid = relief_solid(heights, mask, cfg)
    (v, f), stats = reduce(solid, cfg)
    mesh = trimesh.Trimesh(v, f, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert solid_checks(v, f)["watertight"]
    assert len(f) < 0.8 * len(solid.faces)  # measured: 0.44 (rectangle) to 0.64 (coin) on this noisy field
    # the part as ordered: same bounding box (the highest and deepest points are kept as vertices)
    np.testing.assert_allclose(mesh.bounds, solid.mesh.bounds, atol=1e-9)
    assert stats["method"] == "rtin" and stats["deviation"]["uncovered"] == 0
    assert 0 < stats["deviation"]["max_mm"] <= 0.01
    # the same volume to within the bound times the area
    area = np.ptp(v[:, 0]) * np.ptp(v[:, 1])
    assert abs(mesh.volume - solid.mesh.volume) <= 0.01 * area


@pytest.mark.slow
def test_the_rtin_bound_holds_at_every_lattice_point_by_brute_force():
    """Every lattice point under each kept triangle, found by barycentrics (sharing no code with
    rasterize_top), is within the tolerance of its height; and a larger tolerance gives fewer triangles."""
    rng = np.random.default_rng(1)
    z = np.cumsum(np.cumsum(rng.normal(0, 1, (41, 57)), axis=0), axis=1) * 0.01  # rough, not smooth
    cells = np.ones((40, 56), bool)
    counts = []
    for tol in (0.02, 0.1, 0.5):
        faces = simplify(z, cells, tol, tile=16)
        counts.append(len(faces))
        rr, cc = np.divmod(faces, 57)
        pts = np.column_stack([np.repeat(np.arange(41), 57), np.tile(np.arange(57), 41)]).astype(float)
        worst = 0.0
        for k in range(len(faces)):
            p = np.column_stack([rr[k], cc[k]]).astype(float)
            t = np.column_stack([p, [0, 0, 0]])
            bary = trimesh.triangles.points_to_barycentric(np.repeat(t[None], len(pts), 0), np.column_stack([pts, 0 * pts[:, 0]]))
            inside = np.all(bary >= -1e-9, axis=1)
            plane = bary[inside] @ z[rr[k], cc[k]]
            worst = max(worst, float(np.abs(z.ravel()[inside] - plane).max()))
        assert worst <= tol + 1e-12
        # the cells are covered once: the triangles' areas add up to the rectangle's
        area = np.abs((rr[:, 1] - rr[:, 0]) * (cc[:, 2] - cc[:, 0]) - (rr[:, 2] - rr[:, 0]) * (cc[:, 1] - cc[:, 0])) / 2
        assert area.sum() == pytest.approx(40 * 56)
    assert counts[0] > counts[1] > counts[2]


def test_max_error_zero_keeps_every_triangle_and_the_default_simplifies(tmp_path):
    full = export_relief(HEIGHTS, MASK, tmp_path / "full.stl", ExportConfig(max_error_mm=0))
    assert full["triangles"] == len(relief_solid(HEIGHTS, MASK, ExportConfig()).faces)  # every lattice triangle
    assert full["deviation"] is None and "method" not in full  # nothing reduced, nothing to measure
    default = export_relief(HEIGHTS, MASK, tmp_path / "default.stl")
    assert ExportConfig().max_error_mm == 0.01 and default["max_error_mm"] == 0.01
    assert default["method"] == "rtin" and default["deviation"]["max_mm"] <= 0.01
    assert default["triangles"] < full["triangles"] / 3 and default["watertight"]
    assert (tmp_path / "default.stl").stat().st_size == 84 + 50 * default["triangles"]
    back = trimesh.load(tmp_path / "default.stl", force="mesh")
    assert back.is_watertight and len(back.faces) == default["triangles"]


def test_a_triangle_budget_below_the_bound_s_mesh_is_a_limit(tmp_path):
    heights, mask = _rough()
    stats = export_relief(heights, mask, tmp_path / "budget.stl", ExportConfig(triangles=1500))
    assert stats["triangles"] <= 1500 and stats["watertight"]  # a limit, not a wish (it was 1.3x over)
    assert "warning" in stats and "0.01" in stats["warning"]  # the budget wins, and says what it costs
    assert f"{stats['deviation']['max_mm']:.4f}" in stats["warning"]  # as measured on the full grid
    roomy = export_relief(heights, mask, tmp_path / "roomy.stl", ExportConfig(triangles=10**6))
    assert roomy["method"] == "rtin" and roomy["deviation"]["max_mm"] <= 0.01


@pytest.mark.slow
def test_a_60_mm_plaque_of_a_real_photo_is_small_and_within_a_hundredth(tmp_path):
    """The default mesh of the bundled photo's relief at the default 60 mm: <= 0.01 mm, <= 15 MB (issue 16)."""
    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.relief.pipeline import make_relief
    from conftest import ASTRONAUT

    relief = make_relief(read_image(ASTRONAUT, colour=True), PipelineConfig())
    stats = export_relief(relief.heights, relief.mask, tmp_path / "relief.stl")
    size = (tmp_path / "relief.stl").stat().st_size
    assert stats["watertight"] and stats["size_mm"][:2] == pytest.approx([60.0, 72.0])
    assert stats["deviation"]["max_mm"] <= 0.01 and size <= 15e6  # measured: 0.0076 mm, 2.6 MB (51 k triangles)
    assert stats["original_triangles"] > 1_000_000
