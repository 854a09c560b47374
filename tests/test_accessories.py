"""The accessories as geometry (support.props: hair, glasses, a beard; issue 26's held-out renders): each stands
where it is worn, off the skin it covers, and a render labels its pixels."""

from __future__ import annotations

import numpy as np
import pytest

from support.props import (PARTS, HAIR_ROWS, CAP_AZIMUTHS, RIM_POINTS, TUBE_SIDES, dress, glasses_mesh, hair_mesh, head_measures,
                           scalp_radius, tube)

SEED = 6104  # a tuning identity: the held-out 7001-7003 are the bench's
SHAPE = (360, 360)


@pytest.fixture(scope="module")
def head():
    from basrelief.heads.models import ict_face

    return ict_face(np.random.default_rng(SEED).standard_normal(100))


@pytest.fixture(scope="module")
def renders():
    from support.groundtruth import render_bust_photo

    identity = np.random.default_rng(SEED).standard_normal(100)
    return {w: render_bust_photo(dress(identity, None, worn), shape=SHAPE)
            for w, worn in (("clean", ()), ("glasses", ("glasses",)), ("beard", ("beard",)),
                            ("all", ("hair", "glasses", "beard")))}


def _edge_counts(tris: np.ndarray) -> np.ndarray:
    e = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)[1]


def test_a_closed_tube_is_watertight_and_an_open_one_is_capped():
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = tube(np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], -1), 0.1, closed=True)
    assert np.all(_edge_counts(ring.triangles) == 2)
    rod = tube(np.stack([np.linspace(0, 1, 5), np.zeros(5), np.zeros(5)], -1), 0.1, closed=False)
    assert np.all(_edge_counts(rod.triangles) == 2)
    # Wound outward: the normals point away from the axis.
    p = ring.vertices[ring.triangles]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    c = p.mean(axis=1)
    axis_point = c[:, :2] / np.linalg.norm(c[:, :2], axis=1, keepdims=True)
    out = c - np.concatenate([axis_point, np.zeros((len(c), 1))], 1)
    assert np.mean(np.einsum("ij,ij->i", n, out) > 0) > 0.99


def test_the_hair_stands_above_the_scalp_everywhere_it_covers(head):
    m = head_measures(head)
    hair = hair_mesh(head)
    shell = hair.vertices[:-1].reshape(HAIR_ROWS, CAP_AZIMUTHS, 3)[1:]  # the lip (row 0) tucks under, by design
    p = shell.reshape(-1, 3) - m.skull_centre
    r = np.linalg.norm(p, axis=1)
    az, el = np.arctan2(p[:, 0], p[:, 2]), np.arcsin(p[:, 1] / r)
    off = r - scalp_radius(m, az, el)
    assert off.min() > 0.4 and np.median(off) > 1.5  # cm: a mass, not a cap's cloth
    # The hairline: low behind (below the skull centre), above the brows in front.
    edge = shell[0] - m.skull_centre
    front = shell[0, np.argmin(np.abs(np.arctan2(edge[:, 0], edge[:, 2])))]
    assert shell[0, :, 1].min() < m.skull_centre[1] - 3.0 and front[1] > m.skull_centre[1] + 3.0


def test_the_glasses_stand_in_front_of_the_eyes_clear_of_the_skin(head):
    from scipy.spatial import cKDTree

    from basrelief.face.landmarks import LEFT_EYE, RIGHT_EYE
    from basrelief.relight.template import landmark_vertices

    g = glasses_mesh(head)
    lv = landmark_vertices("ict")
    n = RIM_POINTS * TUBE_SIDES
    for k, eye in enumerate((RIGHT_EYE, LEFT_EYE)):
        ring = head.vertices[lv[list(eye)]]
        c = ring.mean(axis=0)
        near = g.vertices[k * n:(k + 1) * n]  # this eye's rim
        assert len(near) > 100 and near[:, 2].min() > ring[:, 2].max() + 0.6  # cm in front of the eye
        # The rim goes round the eye: glasses above, below, left and right of its centre.
        assert (near[:, 1] > c[1] + 1).any() and (near[:, 1] < c[1] - 1).any()
        assert (near[:, 0] > c[0] + 1.5).any() and (near[:, 0] < c[0] - 1.5).any()
    skin = head_measures(head).vertices
    assert cKDTree(skin).query(g.vertices)[0].min() > 0.1  # cm: nowhere through the skin


def test_a_render_labels_each_accessory_where_it_is_worn(renders):
    truth, parts = renders["all"]
    count = {k: int(np.sum(parts == PARTS.index(k))) for k in ("hair", "glasses", "beard", "face")}
    assert count["hair"] > 0.05 * parts.size and count["beard"] > 0.01 * parts.size and count["glasses"] > 200
    row = lambda k: np.median(np.nonzero(parts == PARTS.index(k))[0])  # noqa: E731 (image rows, top down)
    assert row("hair") < row("glasses") < row("beard")
    # Nothing of the scalp pokes through the hair at the top of the head.
    cols = np.flatnonzero((parts == PARTS.index("hair")).any(axis=0))
    top = parts[np.argmax(parts[:, cols] >= 0, axis=0), cols]
    assert np.mean(top == PARTS.index("hair")) > 0.9
    # Each prop's own albedo: the hair and the beard are browns, the frame near black, all darker than the skin.
    grey = truth.photo.mean(axis=2)
    skin = np.median(grey[parts == PARTS.index("face")])
    for k in ("hair", "glasses", "beard"):
        assert np.median(grey[parts == PARTS.index(k)]) < 0.6 * skin


@pytest.mark.parametrize("wear", ["glasses", "beard"])
def test_the_glasses_and_the_beard_stand_out_of_the_face(renders, wear):
    (clean, _), (worn, parts) = renders["clean"], renders[wear]
    assert np.array_equal(clean.mask.any(axis=0), worn.mask.any(axis=0))  # one camera (same framing)
    own = parts == PARTS.index(wear)
    under = own & clean.mask
    rise = (worn.depth - clean.depth)[under]
    assert np.median(rise) > 2.0  # pixels (~0.5 cm at this scale) towards the camera
    assert np.mean(rise > 0) > 0.95


def test_the_cap_and_the_hair_are_not_worn_together():
    from basrelief.core.errors import ConfigError

    with pytest.raises(ConfigError):
        dress(None, None, ("cap", "hair"))
