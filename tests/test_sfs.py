"""Shape from shading on synthetic reliefs with known shape, under the paper's two lights."""

import json

import cv2
import numpy as np
import pytest

from basrelief.core import imageio
from basrelief.cli import main
from basrelief.config import WIDTH_TO_DEPTH
from basrelief.core.errors import ConfigError
from basrelief.core.geometry import angular_error_deg, height_to_normals, lambert, mask_box, sfs_lights, unit
from basrelief.shape import recover, sfs_average, sfs_normals, sfs_relief
from support.synthetic import face_like, sphere_cap

H, W = 240, 200


@pytest.fixture(scope="module")
def face():
    h, m = face_like(H, W)
    n = height_to_normals(h)
    return h, m, n, [lambert(n, l) for l in sfs_lights()]


def _corr(a, b, m):
    return float(np.corrcoef(a[m], b[m])[0, 1])


def test_normals_lie_on_the_irradiance_cone(face):
    h, m, n, imgs = face
    for l, img in zip(sfs_lights(), imgs):
        ns = sfs_normals(img, l, m)
        assert ns.shape == (H, W, 3) and ns.dtype == np.float32
        assert np.allclose(np.linalg.norm(ns[m], axis=-1), 1.0, atol=1e-5)
        assert np.abs((ns @ l)[m] - img[m]).max() < 1e-5  # measured 1.7e-7: hard data closeness
        assert not ns[~m].any()


def test_single_light_recovers_the_normals(face):
    h, m, n, imgs = face
    for l, img in zip(sfs_lights(), imgs):
        err = np.median(angular_error_deg(sfs_normals(img, l, m), n, m))
        assert err < 2.5  # measured 1.45 degrees at 240x200 (1.47 at 841x701)
        # One oblique light fixes the slope along itself only: the relief correlates partly.
        assert _corr(sfs_relief(img, l, m), face[0], m) > 0.5  # measured 0.617


def test_average_of_the_two_lights_recovers_the_face(face):
    h, m, n, imgs = face
    avg = sfs_average(imgs, sfs_lights(), m)
    assert _corr(avg, h, m) > 0.99  # measured 0.9971 (0.9968 at 841x701)
    scaled = avg * (h[m].max() / avg[m].max())
    assert np.median(angular_error_deg(height_to_normals(scaled), n, m)) < 1.5  # measured 0.85
    assert avg[m].min() >= 0 and avg[m].max() <= W / 50 + 1e-4 and not avg[~m].any()
    # Convexity is not inverted: eye sockets below the brows, the nose above the cheeks' inner sides.
    r = lambda fy, fx: avg[int(fy * H), int(fx * W)]
    assert r(0.40, 0.34) < r(0.32, 0.34) and r(0.40, 0.66) < r(0.32, 0.66)
    assert r(0.52, 0.50) > r(0.52, 0.40)
    assert np.allclose(recover(imgs, sfs_lights(), m, "sfs", width_to_depth=WIDTH_TO_DEPTH), avg)


def test_sphere_cap_is_convex_and_recovered():
    h, m = sphere_cap(H, W, 80, W / 50)
    n = height_to_normals(h)
    avg = sfs_average([lambert(n, l) for l in sfs_lights()], None, m)
    assert _corr(avg, h, m) > 0.99  # measured 0.9984
    assert avg[H // 2, W // 2] > avg[m].mean() + 0.3 * np.ptp(avg[m])  # dome, not bowl


def test_an_arbitrary_light_works():
    h, m = sphere_cap(H, W, 80, W / 50)
    n = height_to_normals(h)
    for l in [unit((0.3, -0.6, 1.0)), unit((0, 0, 1))]:
        ns = sfs_normals(lambert(n, l), l, m)
        assert np.median(angular_error_deg(ns, n, m)) < 4.0  # measured 2.27 and 0.65 degrees


def test_refusals():
    img = np.full((20, 20), 0.5, np.float32)
    with pytest.raises(ConfigError):
        sfs_normals(img, (0, 1, 0), None)  # light behind the image plane
    with pytest.raises(ConfigError):
        sfs_normals(img, (1, 1, 1), np.zeros((20, 20), bool))
    with pytest.raises(ConfigError):
        sfs_average([img], sfs_lights(), None)
    with pytest.raises(ConfigError):
        sfs_normals(img, (1, 1, 1), None, albedo=0)
    with pytest.raises(ConfigError):
        recover([img], [(0, 0, 1)], None, "magic", width_to_depth=WIDTH_TO_DEPTH)
    with pytest.raises(TypeError, match="albedos"):
        sfs_relief(img, (1, 1, 1), None, albedos=1.0)  # a parameter sfs_average does not have


@pytest.mark.slow
def test_cli_sfs_and_ps(tmp_path, face):
    h, m, n, imgs = face
    args = []
    for i, (img, l) in enumerate(zip(imgs, ["1,1,1", "-1,1,1"])):
        imageio.write_png(tmp_path / f"i{i}.png", img)
        args += [str(tmp_path / f"i{i}.png"), "--light", l]
    imageio.write_png(tmp_path / "m.png", m.astype(np.float32))
    out = tmp_path / "out"
    assert main(["shape", *args, "--mask", str(tmp_path / "m.png"), "-o", str(out), "-q"]) == 0
    rel = imageio.read_height(out / "height.tiff")
    assert _corr(rel, h, m) > 0.98  # measured 0.997 (8-bit PNG inputs)
    report = json.loads((out / "report.json").read_text())
    assert report["method"] == "sfs" and len(report["lights"]) == 2 and "shape" in report["timings_s"]
    assert (out / "height.png").exists() and (out / "render.png").exists()
    assert main(["shape", *args, "--method", "ps", "-o", str(tmp_path / "x"), "-q"]) == 2  # needs 3 images
    assert main(["shape", args[0], "-o", str(tmp_path / "x"), "-q"]) == 2  # no light
    assert main(["shape", args[0], "--light", "0,0,1", "--mask", str(tmp_path / "nope.png"), "-o", str(tmp_path / "x"), "-q"]) == 3


# Issue 15: the roundtrip on a held-out ICT relief (seed 5001), exaggerated to a face's depth (10:1)
# so that normal errors mean something, from the neutral ICT template's relief as the prior.
@pytest.fixture(scope="module")
def held_out():
    from basrelief.compress import compress
    from basrelief.heads.models import ict_face
    from basrelief.heads.raster import rasterize
    from support.roundtrip import exaggerate, held_out_relief

    size = (211, 176)
    rel, m = held_out_relief(shape=size)
    t = rasterize(ict_face(), shape=size)
    prior = exaggerate(compress(t.depth, t.mask), t.mask, 10.0)
    return exaggerate(rel, m, 10.0), m, prior, t.mask


def test_variational_sfs_from_a_prior_recovers_a_held_out_relief(held_out):
    from support.roundtrip import exact_images, median_normal_error

    h, m, prior, _ = held_out
    l = unit((0.0, 0.5, 1.0))
    img = exact_images(h, [l])[0]
    before = median_normal_error(height_to_normals(prior), h, m)
    wh = median_normal_error(sfs_normals(img, l, m), h, m)
    ns = sfs_normals(img, l, m, init=prior)
    after = median_normal_error(ns, h, m)
    assert after <= 5.0  # measured 1.46 degrees (prior alone 4.05, Worthington-Hancock 8.2)
    assert after < 0.7 * before and after < 0.5 * wh
    assert np.abs((ns @ l)[m] - img[m]).max() < 1e-5  # still on the cone
    # Concave eye sockets, convex nose: the sign of the smoothed Laplacian agrees with the truth.
    import cv2
    from support.roundtrip import interior

    from basrelief.shape import integrate_normals

    z = integrate_normals(ns, m)
    lap = lambda x: cv2.Laplacian(cv2.GaussianBlur(x.astype(np.float32), (0, 0), 3.0), cv2.CV_32F)
    inner = interior(m, 6)
    assert np.mean(np.sign(lap(h)[inner]) == np.sign(lap(z)[inner])) >= 0.9  # measured 0.921


def test_the_refinement_at_a_reduced_resolution_keeps_its_accuracy(held_out):
    # The pipeline's frame is solved at a quarter of its size (refine_side 200 of a ~640-pixel box);
    # here the 211-pixel box at half its size: the correction is upsampled, the cones give the detail.
    from support.roundtrip import exact_images, median_normal_error

    h, m, prior, _ = held_out
    l = unit((1.0, 1.0, 1.0))
    img = exact_images(h, [l])[0]
    ns = sfs_normals(img, l, m, refine_side=100, init=prior)
    err = median_normal_error(ns, h, m)
    assert err <= 3.0  # measured 1.56 degrees (full resolution 1.38, prior alone 4.05)
    assert err < 0.6 * median_normal_error(height_to_normals(prior), h, m)
    # On the cone, but for the few a cone would tip away from the viewer (laid flat instead).
    assert np.mean(np.abs((ns @ l)[m] - img[m]) < 1e-5) > 0.99


def test_two_lights_from_a_prior_unknown_in_places_make_one_surface_better_than_without(held_out):
    # The template's mask is not the face's: where the prior is NaN it is only a start, filled by its
    # nearest known height. Were it 0 there, the cliff would set the relief's depth (measured at
    # 701x841: the face came out 3x too shallow, 7.7 degrees at 10:1).
    from basrelief.shape import ps_relief
    from support.roundtrip import exact_images, exaggerate, interior, median_normal_error

    h10, m, prior10, known = held_out
    h, prior = exaggerate(h10, m, 50.0), np.where(known, exaggerate(prior10, known, 50.0), np.nan)
    assert (m & ~known).any()  # the case in point
    imgs = exact_images(h, sfs_lights())
    rel = recover(imgs, sfs_lights(), m, "sfs", width_to_depth=WIDTH_TO_DEPTH, init=prior)
    assert np.array_equal(rel, sfs_average(imgs, sfs_lights(), m, init=prior))
    assert np.isfinite(rel).all() and rel[m].min() >= 0 and rel[m].max() <= W / 50 + 1e-4
    inner = interior(m)
    x, y = rel[inner] - rel[inner].mean(), h[inner] - h[inner].mean()
    assert 0.9 < float(x @ y / (x @ x)) < 1.1  # measured 1.00: the depth is the face's
    # One surface fits both images: better than Worthington-Hancock's mean of two, and than one per image.
    err = lambda r: median_normal_error(height_to_normals(exaggerate(r, m, 10.0)), h10, m)
    assert err(rel) < 1.0  # measured 0.48 degrees
    assert err(rel) < 0.8 * err(sfs_average(imgs, sfs_lights(), m))  # measured 0.85
    assert err(rel) < 0.8 * err(sfs_average(imgs, sfs_lights(), m, refine_joint=False, init=prior))  # 1.31
    # PS ignores the start: three lights fix the normals.
    ps_imgs = exact_images(h, [(1, 1, 1), (-1, 1, 1), (0, -1, 1)])
    lights = [(1, 1, 1), (-1, 1, 1), (0, -1, 1)]
    assert np.array_equal(recover(ps_imgs, lights, m, "ps", width_to_depth=WIDTH_TO_DEPTH, init=prior),
                          ps_relief(ps_imgs, lights, m))


def test_refine_settings_are_checked():
    img = np.full((30, 30), 0.5, np.float32)
    for bad in ({"refine_prior": 0}, {"refine_iterations": -1}, {"refine_side": 4}, {"refine_joint": 1}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            sfs_average([img], [(0, 0, 1)], None, init=np.zeros((30, 30)), **bad)
    with pytest.raises(ConfigError):
        sfs_normals(img, (0, 0, 1), None, init=np.full((30, 30), np.nan))  # no prior anywhere
    with pytest.raises(ConfigError):
        sfs_normals(img, (0, 0, 1), None, init=np.zeros((20, 30)))


@pytest.mark.slow
def test_cli_sfs_recovers_a_held_out_relief_from_one_exact_image(tmp_path):
    """Issue 15's roundtrip through the command: a held-out ICT relief at 10:1 (so that angles mean
    something), one exact Lambertian image under the paper's light, ``basrelief shape --method sfs``."""
    from support.roundtrip import exact_images, exaggerate, held_out_relief, median_normal_error

    rel, m = held_out_relief(shape=(421, 351))
    h = exaggerate(rel, m, 10.0)
    img = exact_images(h, [unit((0.0, 0.5, 1.0))])[0]
    import cv2

    cv2.imwrite(str(tmp_path / "i.png"), np.round(np.clip(img, 0, 1) * 65535).astype(np.uint16))  # 16-bit grey
    imageio.write_png(tmp_path / "m.png", m.astype(np.float32))
    errors = {}
    for start in ("dome", "none"):
        out = tmp_path / start
        assert main(["shape", str(tmp_path / "i.png"), "--light", "0,0.5,1", "--mask", str(tmp_path / "m.png"),
                     "--ratio", "10", "--start", start, "-o", str(out), "-q"]) == 0
        got = imageio.read_height(out / "height.tiff")
        errors[start] = median_normal_error(height_to_normals(got), h, m)
        assert json.loads((out / "report.json").read_text())["start"] == start
    assert errors["dome"] <= 5.0  # measured 4.0 degrees
    assert errors["dome"] < 0.6 * errors["none"]  # Worthington-Hancock alone: measured 9.2


def test_the_in_place_projection_is_the_projection_kept_to_the_mask(face):
    from basrelief.shape import sfs

    h, m, n, imgs = face
    l = sfs_lights()[0].astype(np.float32)
    rng = np.random.default_rng(3)
    v = (n + 0.3 * rng.standard_normal(n.shape)).astype(np.float32)
    v[::7, ::5] = l  # on the cone's axis: no azimuth, the fallback's
    cos_t, sin_t = sfs._cone(imgs[0], 1.0)
    fallback = sfs._perp_frame(sfs_lights()[0])
    planes = [np.ascontiguousarray(v[..., k]) for k in range(3)]
    sfs._project_planes(*planes, l, sfs._cos_l(cos_t, l), sin_t, fallback, m.astype(np.float32))
    assert np.array_equal(np.stack(planes, axis=-1), sfs._project(v, l, cos_t, sin_t, fallback) * m[..., None])


def test_the_smoothing_in_the_masks_box_is_the_smoothing_of_the_whole_frame():
    from basrelief.shape import sfs

    hf, mf = face_like(120, 100)
    top = 200 - (np.flatnonzero(mf.any(axis=1))[-1] + 1)
    h, m = np.zeros((200, 230)), np.zeros((200, 230), bool)
    h[top:top + 120, 20:120], m[top:top + 120, 20:120] = hf[:200 - top], mf[:200 - top]  # background on three
    # sides, the frame's edge below the chin
    l = sfs_lights()[1]
    lf = l.astype(np.float32)
    img = lambert(height_to_normals(h), l)
    cos_t, sin_t = sfs._cone(img, 1.0)
    fallback = sfs._perp_frame(l)
    n0 = sfs._initial_normals(img, m, lf, cos_t, sin_t, fallback, 2.0, 0.01)
    args = (lf, cos_t, sin_t, fallback, 4, 1.0, 0.6, 0.3)
    whole = sfs._iterate(n0.copy(), m.astype(np.float32), *args)
    box = mask_box(m, sfs._radius(1.0))
    crop = lambda a: np.ascontiguousarray(a[box])
    part = sfs._iterate(crop(n0), crop(m.astype(np.float32)), lf, crop(cos_t), crop(sin_t), *args[3:])
    outside = np.ones(m.shape, bool)
    outside[box] = False
    assert box[0].stop == 200 and np.array_equal(part, whole[box]) and not whole[outside].any()


def test_the_mean_integrated_once_is_the_mean_of_the_lights_reliefs(face):
    h, m, n, imgs = face
    paper = np.mean([sfs_relief(img, l, m) for img, l in zip(imgs, sfs_lights())], axis=0)
    paper = paper * np.float32((W / WIDTH_TO_DEPTH) / np.ptp(paper[m]))
    paper -= paper[m].min()
    d = (sfs_average(imgs, sfs_lights(), m) - paper)[m]
    assert np.sqrt(np.mean(d * d)) < 0.005 * (W / WIDTH_TO_DEPTH)  # the weights estimated coarsely: measured 0.01 %



def test_the_fused_methods_recovery_on_a_lattice_keeps_the_band_the_fused_relief_takes():
    # The fused relief keeps of the recovery only the band between the Gaussians of 0.0071 and 0.01 of the width
    # (prior.relief.fuse); its preset recovers on every other pixel each way (shape.lattice). A held-out ICT
    # relief's exact images, sampled on the lattice as the strided networks give them.
    from basrelief.prior.relief import masked_lowpass
    from basrelief.shape import heights_from_lattice
    from basrelief.variants import SHAPE_METHODS
    from support.roundtrip import exact_images, held_out_relief

    h, m = held_out_relief(shape=(421, 351))
    imgs = exact_images(h, list(sfs_lights()))
    fused = SHAPE_METHODS["fused"]
    s = fused.stride
    assert s == 2
    lattice = m[::s, ::s]
    coarse = recover([i[::s, ::s] for i in imgs], sfs_lights(), lattice, "sfs", width_to_depth=WIDTH_TO_DEPTH,
                     **fused.recovery_params)
    half = heights_from_lattice(coarse, lattice, m, s, WIDTH_TO_DEPTH)
    full = recover(imgs, sfs_lights(), m, "sfs", width_to_depth=WIDTH_TO_DEPTH,
                   **{**fused.recovery_params, "iterations": 2, "levels": 3})
    assert half.shape == m.shape and half.dtype == np.float32 and not half[~m].any()
    assert half[m].min() >= -1e-4 and abs(np.ptp(half[m]) - m.shape[1] / WIDTH_TO_DEPTH) < 1e-3
    width = m.shape[1]

    def band(z):
        return masked_lowpass(z, m, 0.0071 * width) - masked_lowpass(z, m, 0.01 * width)

    b_half, b_full, b_true = band(half), band(full), band(h)
    assert _corr(b_half, b_full, m) > 0.98  # measured 0.994 (0.999 at 701x841)
    assert _corr(b_half, b_true, m) > _corr(b_full, b_true, m) - 0.02  # measured 0.986 and 0.995 (0.991, 0.993)
    assert 0.9 < b_half[m].std() / b_full[m].std() < 1.1  # measured 0.98 (0.99)


def test_a_lattice_comes_back_to_the_grid_on_its_own_pixels():
    from basrelief.shape import heights_from_lattice, lattice_to_grid

    rows, cols = np.mgrid[0:41, 0:30].astype(np.float32)
    ramp = 0.5 * rows - 0.25 * cols
    back = lattice_to_grid(ramp[::2, ::2], 2, ramp.shape)
    # Bilinear on a plane is the plane, each sample on its own pixel; past the last row and column, replicated.
    np.testing.assert_allclose(back[:41, :29], ramp[:41, :29], atol=1e-5)
    np.testing.assert_array_equal(lattice_to_grid(ramp, 1, ramp.shape), ramp)
    with pytest.raises(ConfigError, match="lattice"):
        lattice_to_grid(ramp[::2, ::2], 3, ramp.shape)
    # A relief on a disc's lattice: every pixel of the full disc gets a height, none reads the background's 0.
    disc = (rows - 20) ** 2 + (cols - 15) ** 2 < 12 ** 2
    dome = np.where(disc, 150.0 - (rows - 20) ** 2 - (cols - 15) ** 2, 0).astype(np.float32)
    h = heights_from_lattice(dome[::2, ::2], disc[::2, ::2], disc, 2, WIDTH_TO_DEPTH)
    assert not h[~disc].any() and abs(np.ptp(h[disc]) - 30 / WIDTH_TO_DEPTH) < 1e-5
    edge = disc & ~cv2.erode(disc.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    scaled = dome * np.float32(h[disc].max() / dome[disc].max())
    assert np.abs(h - scaled)[edge].max() < 0.1 * h[disc].max()  # no dip to 0 at the rim


def test_images_made_on_a_lattice_come_back_without_the_background():
    from basrelief.shape import images_from_lattice

    rows, cols = np.mgrid[0:41, 0:30].astype(np.float32)
    disc = (rows - 20) ** 2 + (cols - 15) ** 2 < 12 ** 2
    shading = np.where(disc, 0.2 + 0.01 * rows, 5.0).astype(np.float32)  # the background far off the images' range
    stack = np.stack([shading[::2, ::2], 1.0 - shading[::2, ::2]])
    back = images_from_lattice(stack, disc[::2, ::2], 2, disc.shape)
    assert back.shape == (2, 41, 30) and back.dtype == np.float32
    # Between the disc's own samples the plane comes back as the plane; at its rim, where a sample outside is the
    # nearest one inside carried out, within a lattice step of it, and no background is read in.
    inner = cv2.erode(disc.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    np.testing.assert_allclose(back[0][inner], (0.2 + 0.01 * rows)[inner], atol=1e-5)
    np.testing.assert_allclose(back[1][inner], (0.8 - 0.01 * rows)[inner], atol=1e-5)
    np.testing.assert_allclose(back[0][disc], (0.2 + 0.01 * rows)[disc], atol=0.02 + 1e-5)
    with pytest.raises(ConfigError, match="lattice"):
        images_from_lattice(stack[0], disc[::2, ::2], 2, disc.shape)
