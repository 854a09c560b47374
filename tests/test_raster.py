"""The rasteriser against analytic ground truth (a sphere), and the bundled heads' conventions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from basrelief.core import geometry
from basrelief.core.errors import ConfigError, InputError
from basrelief.heads import models as head
from basrelief.heads import mesh as meshes
from basrelief.heads import obj, raster
from basrelief.heads.mesh import Mesh


def uv_sphere(radius=1.0, n_lat=96, n_lon=192) -> Mesh:
    """A UV sphere wound counter-clockwise seen from outside, with the poles on the y axis."""
    th = np.linspace(0, np.pi, n_lat + 1)  # polar angle from +y
    ph = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    t, p = np.meshgrid(th, ph, indexing="ij")
    v = radius * np.stack([np.sin(t) * np.sin(p), np.cos(t), np.sin(t) * np.cos(p)], -1).reshape(-1, 3)
    i = np.arange(n_lat)[:, None] * n_lon
    j = np.arange(n_lon)[None, :]
    a, b = i + j, i + (j + 1) % n_lon
    c, d = a + n_lon, b + n_lon
    tris = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    tris = tris[(tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2])]
    m = Mesh(v, tris, name="sphere")
    assert head._signed_volume(m.vertices, m.triangles) > 0  # outward winding, so culling keeps the front
    return m


@pytest.fixture(scope="module")
def sphere_maps():
    # Scale 100 px per unit, centred: a sphere of radius 100 px in a 256x256 frame.
    return raster.rasterize(uv_sphere(), shape=(256, 256), scale=100.0, center=(0, 0, 0))


@pytest.fixture(scope="module")
def lps():
    return head.lee_perry_smith()


@pytest.fixture(scope="module")
def lps_maps(lps):
    return raster.rasterize(lps, shape=(420, 350))


def test_sphere_area_depth_normals(sphere_maps):
    m = sphere_maps
    r = 100.0
    # The polygonal silhouette (192 segments) is inside the circle by r(1-cos(pi/192)) ~ 0.013 px.
    area = m.mask.sum()
    assert abs(area - np.pi * r * r) / (np.pi * r * r) < 0.002  # measured: 0.013 %
    rows, cols = np.nonzero(m.mask)
    x, y = cols - 127.5, -(rows - 127.5)
    inner = x * x + y * y < (0.95 * r) ** 2
    true_z = np.sqrt(np.maximum(r * r - x * x - y * y, 0))
    # Depth is measured from the farthest point (z = -r) -> the sphere's front is true_z + r.
    err = np.abs(m.depth[rows, cols] - (true_z + r))
    assert err[inner].max() < 0.2  # measured 0.079 px (chordal error of the 96x192 facets)
    n_true = np.stack([x, y, true_z], -1) / r
    ang = geometry.angular_error_deg(m.normals[rows, cols], n_true)
    assert np.median(ang[inner]) < 0.05  # measured 0.008 degrees
    assert np.percentile(ang[inner], 99) < 0.2  # measured 0.033 degrees
    assert np.all(m.depth[~m.mask] == 0) and np.all(m.normals[m.mask][:, 2] >= 0)


def test_sphere_project_roundtrip(sphere_maps):
    m = sphere_maps
    cols, rows, depth = m.project(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    np.testing.assert_allclose(cols, [127.5, 227.5, 127.5])
    np.testing.assert_allclose(rows, [127.5, 127.5, 27.5])  # +y is up: a smaller row
    np.testing.assert_allclose(depth[0], 200.0, atol=1e-6)
    p = m.unproject(cols, rows, depth)
    np.testing.assert_allclose(p, [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-12)


def test_a_half_resolution_render_enlarged_is_the_full_render():
    """The fitted head is rasterised at half the frame's resolution and enlarged (issue 30): on the analytic sphere,
    posed off-centre in an odd-sized frame, the enlarged maps keep the full render's silhouette, depth and normals
    to a fraction of a pixel and a degree, and its camera projects points where the full render's does."""
    sphere = uv_sphere()
    size, scale, move = (161, 137), 50.0, np.array([83.0, -61.0, 0.0])  # (W, H); the centre at (83, 61)
    full = raster.posed_maps(sphere, np.eye(3), scale, move, size)
    half = raster.enlarged(raster.posed_maps(sphere, np.eye(3), scale, move, size, factor=0.5), size, 0.5)
    assert half.shape == full.shape == (137, 161)
    # The silhouette within half a pixel: the half grid places it to its own pixel, the full one to its own.
    assert abs(int(half.mask.sum()) - int(full.mask.sum())) < 0.5 * np.pi * 2 * scale  # measured: 31 px of 7829
    rows, cols = np.nonzero(half.mask)
    assert abs(cols.mean() - 83.0) < 0.2 and abs(rows.mean() - 61.0) < 0.2  # measured 0.10 px
    rows, cols = np.nonzero(half.mask & full.mask)
    inner = np.hypot(cols - 83.0, rows - 61.0) < 0.9 * scale
    assert np.abs(half.depth - full.depth)[rows, cols][inner].max() < 0.25  # measured 0.13 px
    ang = geometry.angular_error_deg(half.normals[rows, cols], full.normals[rows, cols])
    assert np.median(ang[inner]) < 0.1 and ang[inner].max() < 1.0  # measured 0.02 and 0.13 degrees
    assert np.all(half.depth[~half.mask] == 0) and np.all(half.normals[~half.mask] == 0)
    points = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    np.testing.assert_allclose(np.stack(half.project(points)), np.stack(full.project(points)), atol=1e-9)
    with pytest.raises(ConfigError):
        raster.posed_maps(sphere, np.eye(3), scale, move, size, factor=0.0)


def test_culling_and_no_cull_agree_on_closed_mesh():
    s = uv_sphere(n_lat=24, n_lon=48)
    a = raster.rasterize(s, shape=(96, 96), scale=40.0, center=(0, 0, 0))
    b = raster.rasterize(s, shape=(96, 96), scale=40.0, center=(0, 0, 0), cull=False)
    assert np.array_equal(a.mask, b.mask)
    np.testing.assert_allclose(a.depth, b.depth, atol=1e-4)


def test_lps_conventions(lps, lps_maps):
    m = lps_maps
    assert np.all(np.isfinite(m.depth)) and np.all(np.isfinite(m.normals)) and np.all(np.isfinite(m.albedo))
    norms = np.linalg.norm(m.normals[m.mask], axis=1)
    assert np.abs(norms - 1).max() < 1e-3
    assert m.normals[m.mask][:, 2].min() >= 0
    import cv2

    n_lab, labels, stats, _ = cv2.connectedComponentsWithStats(m.mask.astype(np.uint8), connectivity=8)
    big = np.sort(stats[1:, cv2.CC_STAT_AREA])[::-1]
    assert big[0] > 0.3 * m.mask.size and (len(big) == 1 or big[1] < 20)  # one blob (measured: 1 component)
    # Upright: the nearest point (the nose tip) lies in the middle third across, below the image centre
    # row of the chin-to-crown framing, and the crown (top of the mask) is at the top.
    r, c = np.unravel_index(np.argmax(m.depth), m.depth.shape)
    h, w = m.shape
    assert w / 3 < c < 2 * w / 3 and h / 2 < r < 0.8 * h  # measured on 420x350: row 254, col 174
    top = np.flatnonzero(m.mask.any(axis=1))[0]
    assert top < 0.1 * h
    # The nose projects where the nose vertex does.
    vc, vr, vd = m.project(lps.vertices[np.argmax(lps.vertices[:, 2])])
    assert abs(vc - c) < 3 and abs(vr - r) < 3 and abs(vd - m.depth[r, c]) < 2
    # Texture on the geometry: the lips (the reddest skin) are in the lower face, under the nose.
    alb = m.albedo
    red = np.where(m.mask, alb[..., 0] - 0.5 * (alb[..., 1] + alb[..., 2]), -1)
    rr, rc = np.unravel_index(np.argmax(red[: int(0.9 * h)]), red.shape)
    assert r < rr < r + 0.2 * h and abs(rc - c) < 0.1 * w  # measured: lips 46 rows below the nose tip


def test_yaw_moves_nose_right(lps):
    a = raster.rasterize(lps, shape=(200, 200), scale=400.0, center=(0, 0, 0))
    b = raster.rasterize(lps, geometry.head_rotation(yaw=30), shape=(200, 200), scale=400.0, center=(0, 0, 0))
    ca = np.unravel_index(np.argmax(a.depth), a.shape)[1]
    cb = np.unravel_index(np.argmax(b.depth), b.shape)[1]
    # The nose tip sits ~0.13 units in front of the head's centre: sin(30) * 0.13 * 400 ~ 27 px.
    assert cb - ca > 15  # measured 25 px


def test_normal_map_adds_detail_but_keeps_shape(lps):
    a = raster.rasterize(lps, shape=(300, 250))
    b = raster.rasterize(lps, shape=(300, 250), normal_map=False)
    ang = geometry.angular_error_deg(a.normals, b.normals, a.mask)
    # Tangent-space detail: a few degrees typically (measured median 2.2, 99th percentile 12.8).
    assert 0.5 < np.median(ang) < 8
    assert np.array_equal(a.mask, b.mask)


def test_lambert_sides_and_shadows(lps_maps):
    m = lps_maps
    right = raster.lambert_image(m, (1, 1, 1))
    left = raster.lambert_image(m, (-1, 1, 1))
    half = m.shape[1] // 2
    assert right.dtype == np.float32 and 0 <= right.min() and right.max() <= 1
    assert right[:, half:].mean() > left[:, half:].mean() and left[:, :half].mean() > right[:, :half].mean()
    shadow = raster.lambert_image(m, (1, 1, 1), cast_shadows=True)
    assert np.all(shadow <= right + 1e-6)
    darker = (shadow < right - 0.02) & m.mask
    # Cast shadows exist (nose, ear, jaw on the neck) but are a minority: measured 4.5 % of the mask.
    assert 0.01 < darker.sum() / m.mask.sum() < 0.3
    # The nose's shadow falls to its lower left (the light is above right).
    r, c = np.unravel_index(np.argmax(m.depth), m.shape)
    vis = raster.shadow_visibility(m, (1, 1, 1))
    assert not vis[r + 8 : r + 20, c - 20 : c - 4].all()
    assert vis[r - 30 : r - 15, c + 5 : c + 20].mean() > 0.9
    rgb = raster.lambert_rgb(m, (1, 1, 1), ambient=0.2)
    assert rgb.shape == m.albedo.shape and np.all(rgb[~m.mask] == 0)


def test_heightfield_shadows_match_mesh_shadows(lps_maps):
    m = lps_maps
    a = raster.shadow_visibility(m, (1, 1, 1))
    b = raster.shadow_visibility(dataclasses.replace(m, mesh=None), (1, 1, 1))
    assert (a == b)[m.mask].mean() > 0.97  # measured 0.990


def test_ict_random_identity_and_expression():
    rng = np.random.default_rng(3)
    w = rng.standard_normal(100)
    neutral = head.ict_face()
    face = head.ict_face(w, {"jawOpen": 0.7, "mouthSmile_L": 0.5, "mouthSmile_R": 0.5})
    assert len(face.vertices) == len(neutral.vertices) and not np.allclose(face.vertices, neutral.vertices)
    m = raster.rasterize(face, shape=(200, 170))
    assert 0.3 < m.mask.mean() < 0.95
    assert np.all(np.isfinite(m.normals)) and np.all(m.normals[m.mask][:, 2] >= 0)
    r, c = np.unravel_index(np.argmax(m.depth), m.shape)
    assert 60 < c < 110  # the nose near the middle (measured col 84)
    no_eyes = head.ict_face(eyeballs=False)
    assert len(no_eyes.vertices) < len(neutral.vertices)
    with pytest.raises(Exception, match="unknown ICT expression"):
        head.ict_face(expression={"smile": 1.0})


def test_load_obj_forms_and_errors(tmp_path):
    p = tmp_path / "quad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                 "f 1/1 2/2 3/3 4/4\nf -5//1 -4//1 -1//1\nf 2 3 5\n")
    with pytest.raises(InputError, match="mix corner forms"):
        obj.load_obj(p)
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt .5 .5\n"
                 "f 1/1/1 2/2/1 3/3/1 4/4/1\nf -5/-5/1 -4/-4/1 -1/-1/1\n")
    m = obj.load_obj(p)
    np.testing.assert_array_equal(m.triangles, [[0, 1, 2], [0, 2, 3], [0, 1, 4]])
    np.testing.assert_array_equal(m.tri_uv, [[0, 1, 2], [0, 2, 3], [0, 1, 4]])
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\n\tf 1 2 3 \n")
    assert obj.load_obj(p).triangles.shape == (1, 3)
    for bad, msg in [("v 0 0 x\nf 1 1 1\n", "not a number"), ("v 0 0 0\nv 1 0 0\nf 1 2 9\n", "does not exist"),
                     ("v 0 0\nf 1 1 1\n", "needs 3 numbers"), ("hello\n", "not an OBJ mesh"),
                     ("v 0 0 0\nv 1 0 0\nf 1 2\n", "at least 3 corners"), ("v 0 0 0\nf 0 1 1\n", "index 0")]:
        p.write_text(bad)
        with pytest.raises(InputError, match=msg):
            obj.load_obj(p)
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError):
        obj.load_obj(p)
    with pytest.raises(InputError, match="no such file"):
        obj.load_obj(tmp_path / "missing.obj")


def test_tangent_frames_follow_uv():
    # A flat square in the x-y plane with u along +x and v along +y: T = +x, B = N x T = +y.
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    t = np.array([[0, 1, 2], [0, 2, 3]])
    uv = v[:, :2].copy()
    T, s = meshes.tangent_frames(v, t, uv, t)
    np.testing.assert_allclose(T, np.tile([1, 0, 0], (4, 1)), atol=1e-12)
    np.testing.assert_array_equal(s, 1)
    # Mirrored u flips the handedness.
    uv2 = uv * [-1, 1]
    T2, s2 = meshes.tangent_frames(v, t, uv2, t)
    np.testing.assert_allclose(T2, np.tile([-1, 0, 0], (4, 1)), atol=1e-12)
    np.testing.assert_array_equal(s2, -1)
