"""Quotient-image relighting against ground truth.

Synthetic ground truth: Lambertian faces (a half ellipsoid with a nose and brows, face-like albedos whose
features vary per object) with known normals, so the true image under any light is known. Thresholds were
measured with the fixtures below (numbers in each test) and set at roughly 2-3x the measured value.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from basrelief.core import geometry
from basrelief.core.errors import ConfigError, InputError
from basrelief.relight import (Bootstrap, basis_from_normals, bootstrap_from_maps, fit_lambertian_basis, fit_quotient,
                               load_yale_folder, relight, relight_many)
from basrelief.relight.bootstrap import parse_yale_name
from support.faces import synthetic_face_albedo, synthetic_face_height

SIZE = (168, 192)  # (width, height), the Yale B crop size
A = geometry.unit((1, 1, 1))
B = geometry.unit((-1, 1, 1))
NAIVE = dict(dark=0.0, iterations=1, outlier_ratio=1e6, quotient_max=1e6, shadow_ratio=0.0, shadow_margin=0.0)
# Photos under harsh directional light: dark pixels are shadows to fill, not features to keep.
SHADOWED = dict(keep_dark=False)


def rrms(a, b, m):
    return float(np.sqrt(np.mean((a[m] - b[m]) ** 2)) / np.sqrt(np.mean(b[m] ** 2)))


def angle(u, v):
    return float(np.degrees(np.arccos(np.clip(geometry.unit(u) @ geometry.unit(v), -1, 1))))


@pytest.fixture(scope="module")
def scene():
    h, m = synthetic_face_height(SIZE)
    n = geometry.height_to_normals(h)
    rng = np.random.default_rng(1)
    bootstrap = basis_from_normals(n, np.stack([synthetic_face_albedo(SIZE, rng) for _ in range(6)]), m)
    novel = synthetic_face_albedo(SIZE, np.random.default_rng(99))  # not one of the bootstrap's albedos
    return dict(h=h, m=m, n=n, bootstrap=bootstrap, novel=novel)


def render(scene, light, normals=None, mask=None):
    n = scene["n"] if normals is None else normals
    m = scene["m"] if mask is None else mask
    return geometry.lambert(n, light, scene["novel"]) * m


# ------------------------------------------------------------------------------------------ accuracy

def test_relight_a_to_b_matches_the_true_render(scene):
    # measured: rrms 0.013, light error 0.54 deg
    y = render(scene, A)
    fit = fit_quotient(y, scene["bootstrap"])
    out = relight(fit, scene["bootstrap"], B)
    assert rrms(out, render(scene, B), scene["m"]) < 0.03
    assert angle(fit.input_light, A) < 1.5
    assert abs(fit.alpha.sum() - scene["bootstrap"].n_objects) < 1e-6
    assert 0.8 < np.median(fit.quotient[scene["m"]]) < 1.2  # quotient ~1: input albedo ~ bootstrap's mean


def test_relight_a_novel_shape(scene):
    # The class assumption bent: the input's face is deeper-nosed and flatter than the bootstrap's.
    # measured: rrms 0.037 (A -> B), 0.04 (frontal -> B)
    h2, m2 = synthetic_face_height(SIZE, nose=0.3, depth=0.75)
    n2 = geometry.height_to_normals(h2)
    m = m2 & scene["m"]
    for la in (A, (0, 0, 1)):
        fit = fit_quotient(render(scene, la, n2, m), scene["bootstrap"], m)
        assert rrms(relight(fit, scene["bootstrap"], B), render(scene, B, n2, m), m) < 0.08


def test_round_trip_gives_back_the_input(scene):
    # (1,1,1) -> (1,1,1): measured rrms 0.0075 (the light estimate is 0.5 deg off)
    y = render(scene, A)
    fit = fit_quotient(y, scene["bootstrap"])
    assert rrms(relight(fit, scene["bootstrap"], A), y, scene["m"]) < 0.02
    # Relit to its own estimated light, the input comes back exactly where the quotient was measured.
    back = relight(fit, scene["bootstrap"], fit.input_light)
    sure = fit.reliability > 0.999
    assert sure.mean() > 0.5 * scene["m"].mean()
    assert np.max(np.abs(back - y)[sure]) < 1e-4


def test_relit_brightness_does_not_depend_on_input_exposure(scene):
    y = render(scene, A)
    a = relight(fit_quotient(y, scene["bootstrap"]), scene["bootstrap"], B)
    b = relight(fit_quotient(0.5 * y, scene["bootstrap"]), scene["bootstrap"], B)
    # same light strength as the input: half the exposure, half the relit brightness (not exactly: the
    # shadow threshold is absolute, so a few more pixels count as shadow). measured rrms 0.012
    assert rrms(b, 0.5 * a, scene["m"]) < 0.03


def test_shadows_grow_the_error_but_nothing_explodes(scene):
    """Grazing input lights with attached and cast (nose) shadows, the paper's Fig. 11 failure.

    measured relB rrms, robust vs naive (no shadow handling): az 0: 0.002/0.002, az 50: 0.004/0.030,
    az 70: 0.012/0.219, az 85: 0.015/0.110.
    """
    raster = pytest.importorskip("basrelief.heads.raster")
    m, n = scene["m"], scene["n"]
    maps = raster.Maps(scene["h"], n * m[..., None], np.repeat(scene["novel"][..., None], 3, -1), m,
                       np.where(m, 0, -1).astype(np.int32), np.eye(3), 1.0, np.zeros(3))
    truth = render(scene, B)
    errors, naive = {}, {}
    for az in (0, 50, 70, 85):
        la = geometry.yale_light(az, 0)
        y = render(scene, la) * raster.shadow_visibility(maps, la)
        out = relight(fit_quotient(y, scene["bootstrap"], **SHADOWED), scene["bootstrap"], B)
        assert np.all(np.isfinite(out)) and out.min() >= 0 and out.max() <= 1
        errors[az] = rrms(out, truth, m)
        naive[az] = rrms(relight(fit_quotient(y, scene["bootstrap"], **NAIVE), scene["bootstrap"], B), truth, m)
    assert errors[85] > errors[0]
    assert max(errors.values()) < 0.04
    assert errors[70] < 0.25 * naive[70]


def test_relight_many_is_fit_once_relight_each(scene):
    y = render(scene, A)
    many = relight_many(y, scene["bootstrap"], geometry.ps_lights())
    fit = fit_quotient(y, scene["bootstrap"])
    assert many.shape == (3, SIZE[1], SIZE[0]) and many.dtype == np.float32
    for k, l in enumerate(geometry.ps_lights()):
        assert np.array_equal(many[k], relight(fit, scene["bootstrap"], l))
    assert np.all(many[:, ~scene["m"]] == 0)


def test_clamped_basis_still_relights(scene):
    # Basis images as a camera sees them (max(0, n.l)): the combination is inexact in shadowed basis
    # pixels. measured rrms 0.016 with Yale-like basis lights (0,0), (-25,20), (25,20)
    rng = np.random.default_rng(1)
    albedos = np.stack([synthetic_face_albedo(SIZE, rng) for _ in range(6)])
    lights = [geometry.yale_light(a, e) for a, e in ((0, 0), (-25, 20), (25, 20))]
    bs = basis_from_normals(scene["n"], albedos, scene["m"], lights, clamp=True)
    fit = fit_quotient(render(scene, A), bs)
    assert rrms(relight(fit, bs, B), render(scene, B), scene["m"]) < 0.05


# ------------------------------------------------------------------------------------------ bootstrap

@pytest.mark.slow
def test_lambertian_basis_fit_rejects_shadows(scene):
    n, m = scene["n"], scene["m"]
    rng = np.random.default_rng(3)
    lights = np.stack([geometry.yale_light(a, e) for a in (-70, -35, 0, 35, 70) for e in (-20, 10, 40)])
    imgs = np.stack([geometry.lambert(n, l, scene["novel"]) for l in lights])
    imgs = np.clip(imgs + rng.normal(0, 0.005, imgs.shape), 0, 1).astype(np.float32)
    b, used = fit_lambertian_basis(imgs, lights)
    truth = scene["novel"][..., None] * n
    inner = m & (n[..., 2] > 0.3)
    assert np.median(np.linalg.norm(b - truth, axis=-1)[inner]) < 0.01  # measured 0.002
    assert np.all(used[inner] >= 3)


def write_yale(folder: Path, person: str, scene, lights_ae):
    folder.mkdir(parents=True, exist_ok=True)
    for a, e in lights_ae:
        img = geometry.lambert(scene["n"], geometry.yale_light(a, e), scene["novel"])
        Image.fromarray((np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)).save(folder / f"{person}_P00A{a:+04d}E{e:+03d}.pgm")
    Image.fromarray(np.full(scene["m"].shape, 10, np.uint8)).save(folder / f"{person}_P00_Ambient.pgm")


def test_yale_layout_loader_on_a_generated_folder(tmp_path, scene):
    ae = [(0, 0), (-25, 0), (25, 0), (0, 20), (0, -20), (-50, 10), (50, 10), (-35, 40), (35, -20)]
    write_yale(tmp_path / "yaleB90", "yaleB90", scene, ae)
    write_yale(tmp_path / "yaleB91", "yaleB91", scene, ae)
    assert parse_yale_name("yaleB01_P00A-035E+15.pgm") == ("yaleB01", -35.0, 15.0)
    assert parse_yale_name("yaleB01_P00_Ambient.pgm") is None
    bs = load_yale_folder(tmp_path)
    assert bs.names == ("yaleB90", "yaleB91") and bs.basis.shape == (2, 3, SIZE[1], SIZE[0])
    # The fitted basis renders the person under a light it was never photographed under.
    inner = scene["m"] & (scene["n"][..., 2] > 0.5)
    assert rrms(bs.render(0, B), render(scene, B), inner) < 0.03
    small = load_yale_folder(tmp_path, size=(84, 96), method="pick")
    assert small.shape == (96, 84) and np.linalg.matrix_rank(small.lights) == 3
    with pytest.raises(InputError):
        load_yale_folder(tmp_path / "nowhere")


def test_bad_inputs_are_refused(scene):
    bs = scene["bootstrap"]
    with pytest.raises(InputError):
        fit_quotient(np.zeros((10, 10), np.float32), bs)
    with pytest.raises(InputError):
        fit_quotient(np.zeros(bs.shape, np.float32), bs)  # black: nothing lit
    with pytest.raises(InputError):
        fit_quotient(np.full(bs.shape, np.nan, np.float32), bs)
    with pytest.raises(ConfigError):
        Bootstrap(bs.basis, [(1, 0, 1), (-1, 0, 1), (0, 0, 1)], bs.mask)  # coplanar lights
    with pytest.raises(ConfigError, match="dark"):
        fit_quotient(render(scene, A), bs, dark=0.5, bright=0.4)
    with pytest.raises(ConfigError, match="fill_sigma"):
        relight_many(render(scene, A), bs, [A], fill_sigma=0.0)
    with pytest.raises(ConfigError):
        relight_many(render(scene, A), bs, [1, 2])


def test_a_factored_bootstrap_fits_the_light_its_basis_given_whole_fits(scene):
    """The fit reads a factored bootstrap's albedos and shading without making its basis; the same objects given as
    their basis images fit the same light and albedo mix, and the same quotient, to float32 rounding."""
    from basrelief.relight.bootstrap import extend_bootstrap

    factored = basis_from_normals(scene["n"], scene["bootstrap"].albedos, scene["m"])
    assert factored.factored
    whole = Bootstrap(factored.basis.copy(), factored.lights, factored.mask, factored.reliable)
    y = render(scene, A)
    for kw in ({}, {"iterations": 3}):  # the later passes read the fitted model at the samples
        a, b = fit_quotient(y, factored, **kw), fit_quotient(y, whole, **kw)
        assert np.allclose(a.x, b.x, rtol=1e-5, atol=1e-6) and np.allclose(a.alpha, b.alpha, rtol=1e-5, atol=1e-6)
        assert np.abs(a.quotient - b.quotient).max() < 1e-4
    # carried over a wider mask: each object's typical albedo there is its basis' too
    wider = np.ones(scene["m"].shape, bool)
    ef, ew = (extend_bootstrap(bs, scene["n"], wider) for bs in (factored, whole))
    assert np.allclose(ef.basis, ew.basis, rtol=1e-5, atol=1e-6)


def test_rendered_bootstrap_relights_the_template_head():
    """LPS head with its colour map under (1,1,1); bootstrap of other albedos; relight to (-1,1,1).

    measured at 701x841 with 8 smooth/blurred albedos: rrms 0.059 (no cast shadows), 0.177 with cast
    shadows (the relit image has none: the quotient image cannot make them). Here at 140x168.
    """
    from basrelief.heads import raster
    from basrelief.heads.models import lee_perry_smith

    maps = raster.rasterize(lee_perry_smith(), np.eye(3), (168, 140))
    bs = bootstrap_from_maps(maps, 4, lights=geometry.ps_lights())
    assert bs.basis.shape == (4, 3, 168, 140) and bs.names[0] == "lps"
    others = Bootstrap(bs.basis[1:], bs.lights, bs.mask)  # leave the colour map's own albedo out
    y = raster.lambert_image(maps, A)
    out = relight(fit_quotient(y, others), others, B)
    assert rrms(out, raster.lambert_image(maps, B), maps.mask & bs.mask) < 0.12  # measured 0.06


# ------------------------------------------------------------------------------------------ Yale B

def yale_root() -> Path | None:
    env = os.environ.get("BASRELIEF_YALE")
    root = Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "data" / "yale-b"
    return root if root.is_dir() else None


@pytest.mark.slow
@pytest.mark.skipif(yale_root() is None, reason="Extended Yale B not present (set BASRELIEF_YALE)")
def test_yale_leave_one_light_out():
    """One person: input and target photos both left out of the basis fit; relit vs the real photo.

    measured rrms vs the target photo (0,0), over pixels not dark in it: input (0,20) 0.094,
    (-25,0) 0.113, (+50,0) 0.142; the Lambertian basis itself reaches 0.11 (the floor: skin is not Lambertian).
    Light-direction error: 0.7, 7.6 and 12.7 degrees.
    """
    from basrelief.relight.bootstrap import read_yale_folder

    data = next(iter(read_yale_folder(yale_root()).values()))
    imgs, ae, _ = data
    target = int(np.flatnonzero((ae == (0, 0)).all(1))[0])
    for (a, e), limit, max_angle in (((0, 20), 0.14, 3), ((-25, 0), 0.16, 10), ((50, 0), 0.2, 16)):
        bs = load_yale_folder(yale_root(), exclude=[(a, e), (0, 0)])
        i = int(np.flatnonzero((ae == (a, e)).all(1))[0])
        fit = fit_quotient(imgs[i], Bootstrap(bs.basis[:1], bs.lights, bs.mask, bs.reliable), **SHADOWED)
        out = relight(fit, bs, geometry.yale_light(0, 0))
        m = bs.mask & (imgs[target] > 0.03)
        assert rrms(out, imgs[target], m) < limit
        assert angle(fit.input_light, geometry.yale_light(a, e)) < max_angle
