"""The fitted head's depth refined by the photo's own shading: this person's eyelids, nostrils and lips where
the photo shows them, not where the landmarks put the model's.

A head fitted to 468 landmarks has this face's proportions and expression, but its features sit where
MediaPipe's points say, a few pixels off, and its small forms are the model's. The photo itself shows them.
Under the light the photo was taken in, a Lambertian face is ``I = A (n . l) + B`` (``A`` the albedo times the
light's strength, ``B`` the ambient light times the albedo). The refinement:

1. the light: ``I ~ n0 . v + b`` by least squares over the face, ``n0`` the fitted head's normals, ``l = v / |v|``;
2. the target shading: ``A`` and ``B`` fitted locally (a Gaussian window of ``gain_window``) to the fitted head's
   own shading ``s0 = n0 . l``, ``A`` held near its global value (a ridge of ``gain_ridge``), and the photo
   brought onto that shading, ``(I - B) / A``. What the window holds, the albedo's slow changes and the light's
   error, goes into ``B``; what is finer, the face's small forms, stays in the target;
3. Horn's variational shape from shading (:func:`~basrelief.shape.variational.refine_heights`) from the fitted
   depth, tied to it, on the target inside the face (outside it, the target is the head's own shading, so the
   heights stay);
4. each normal put onto its irradiance cone at full resolution and the excess integrated
   (:func:`~basrelief.shape.sfs.cone_detail`): the detail the photo fixes exactly along the light. Only where the
   head's own shading is lit: a normal facing away from the light has no cone to be put on;
5. of the correction (3 and 4), only the band finer than ``detail_sigma``: one image fixes each normal only along
   its light, so the correction's coarse part is where the light fell as much as the face's form. Under the
   paper's six Fig. 11 lights the whole correction moved the relief 1.3 % of its range between lights, its
   fine band 0.7 %, for 0.01-0.03 of the detail r (the tuning faces, the landmarks held fixed). A narrower band
   spreads less again, for frontal convexity (bench/README.md, "Tuning record"), so it stays at 0.01.

Pixels darker than the ambient light plus ``shadow`` of the direct light (:func:`cast_shadow`: a cap's or the
nose's shadow, a pupil) carry the head's own shading, and the light is estimated again without them; so do the
lips and brows, whose pictures are lipstick, teeth and hair (the caller leaves them out of ``face``). It works on
the true depth (the head's own scale, not the relief's), so the shading is the photo's, not a relief's.

The refinement gives the default fused relief more of the face's detail and convexity, neutral or smiling, and
costs about 0.06 s of CPU at 701x841 (it works on the face's box only). Its weights below are chosen with
``bench/bench_fidelity.py``'s protocol on the tuning faces 6104-6109 (bust, frontal light), never on the held-out
faces bench/README.md reports; each part earns its place there (bench/README.md, "Tuning record": the shading
refinement):

* the cone step (4) and the local window each add detail; the eyes stay in the data;
* the shadow rule, with the light estimated again without the shadows, keeps a cap's shadow on the brow from
  denting the face. In a clean render every dark pixel is shading, so the rule costs a little there; the
  capped bust and real photos are why it stays, at its lowest share;
* the brows and lips are left out although a render scores a little better with them: in real photos they are
  hair and lipstick, and on the astronaut they carve the brows as grooves and twist the smile.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..core.errors import ConfigError
from ..core.geometry import height_to_normals, lambert, mask_box, unit
from ..core.numerics import masked_gaussian
from .masked import zero_outside

_TINY = 1e-6


def estimate_light(photo: np.ndarray, normals: np.ndarray, face: np.ndarray,
                   lit: float) -> tuple[np.ndarray, float, float] | None:
    """The photo's light from the fitted head's ``normals`` over ``face``: ``(unit light, gain, offset)`` of
    ``I ~ gain * (n . l) + offset``, or None where no light in front of the face explains the photo. The gain and
    offset are fitted where the head's shading under that light is above ``lit`` (away from the terminator)."""
    f = np.asarray(face, bool) & (np.einsum("...k,...k->...", normals, normals) > 0.25)  # |n| > 0.5
    if f.sum() < 64:
        return None
    n = normals[f].astype(np.float64)
    i = np.asarray(photo, np.float64)[f]
    v = _least_squares(np.column_stack([n, np.ones(len(n))]), i)
    strength = float(np.linalg.norm(v[:3]))
    if not np.isfinite(strength) or strength < _TINY or v[2] / strength < 0.05:  # dark, flat, or lit from behind
        return None
    light = unit(v[:3])
    shading = lambert(n, light)  # on the face's pixels alone
    where = shading > lit
    if where.sum() < 64:
        return None
    gain, offset = _least_squares(np.column_stack([shading[where], np.ones(int(where.sum()))]), i[where])
    return (light, float(gain), float(offset)) if gain > _TINY else None


# The landmarks whose pictures are not the skin's shading: the eyes, the brows (hair) and the lips (lipstick, teeth).
def _not_skin() -> tuple[int, ...]:
    from ..face.landmarks import LEFT_BROW, LEFT_EYE, LIPS, RIGHT_BROW, RIGHT_EYE

    return tuple(sorted(set(LEFT_EYE + RIGHT_EYE + LEFT_BROW + RIGHT_BROW + LIPS)))


def landmark_normals(points: np.ndarray) -> np.ndarray:
    """Unit normals (468, 3), camera frame (x right, y up, z to the viewer), of MediaPipe's face mesh (its canonical
    triangles) standing on the 468 ``points`` (col, row, z): each vertex's the area-weighted mean of its triangles',
    turned to face the viewer."""
    from ..face.landmarks import canonical_mesh
    from ..heads.mesh import vertex_normals

    p = np.asarray(points, np.float64)
    n = vertex_normals(np.column_stack([p[:, 0], -p[:, 1], p[:, 2]]), canonical_mesh()[1])
    return n * np.where(n[:, 2:] < 0, -1.0, 1.0)


def landmark_light(photo: np.ndarray, points: np.ndarray, *, lit: float = 0.15, blur: float = 0.01,
                   shadow: float = 0.85) -> np.ndarray | None:
    """The direction of the photo's light (a camera-frame unit vector), or None where no light in front explains it,
    from the grey sRGB-encoded ``photo`` at its 468 landmarks ``points`` (col, row, z; the landmark model's own z):
    the face mesh on those points gives each its normal (:func:`landmark_normals`), the photo, decoded to linear
    light and blurred over ``blur`` of the face's width, its brightness, and :func:`estimate_light` the light, on the
    skin's points alone (no eyes, brows or lips); then again without the points darker than the ambient light plus
    ``shadow`` of the direct light the first estimate gives them (a cast shadow: the nose's under a raised light made
    the light look lower).

    It needs no fitted head, so the fit can use it (:mod:`.landmark_response`: the landmark model's points move
    toward the light, a few pixels between the paper's Fig. 11 lights). On renders of the tuning faces 6104-6106 under
    those lights and a hard side light it is 6.7 degrees from the true light (median, 14 at worst; 8.8 without the
    second pass). The fitted head's landmark vertices, whose depth is the model's and not this face's, did worse
    (8.7 against 5.9 on two of those faces, the first pass alone)."""
    from ..core.imageio import srgb_decode

    p = np.asarray(points, np.float64)
    i = np.asarray(photo, np.float32)
    width = float(np.ptp(p[:, 0]))
    smooth = cv2.GaussianBlur(i, (0, 0), max(1.0, blur * width))
    values = cv2.remap(smooth, p[:, 0].astype(np.float32)[None], p[:, 1].astype(np.float32)[None], cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_REPLICATE)[0]
    skin = np.ones(len(p), bool)
    skin[list(_not_skin())] = False
    skin &= (p[:, 0] >= 0) & (p[:, 0] <= i.shape[1] - 1) & (p[:, 1] >= 0) & (p[:, 1] <= i.shape[0] - 1)
    linear, normals = srgb_decode(values), landmark_normals(p)
    found = estimate_light(linear, normals, skin, lit)
    if found is not None:  # a cast shadow (the nose's, under a raised light) is no shading: the light again without
        light, gain, offset = found
        found = estimate_light(linear, normals, skin & (linear > offset + shadow * gain * lambert(normals, light)), lit)
    return None if found is None else found[0]


def _least_squares(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``argmin |a x - b|`` for a tall, narrow ``a`` (N, k) by its normal equations (k x k: 10x quicker than an SVD
    of the N rows; the columns here, normals and a constant, are far from collinear), the SVD's answer where they
    are singular."""
    ata, atb = a.T @ a, a.T @ b
    try:
        x = np.linalg.solve(ata, atb)
    except np.linalg.LinAlgError:
        x = None
    if x is None or not np.all(np.isfinite(x)):
        return np.linalg.lstsq(a, b, rcond=None)[0]
    return x


def cast_shadow(photo: np.ndarray, shading: np.ndarray, gain: float, offset: float, share: float,
                margin: int) -> np.ndarray:
    """Where the photo is darker than the ambient light plus ``share`` of the direct light the head's ``shading``
    would get, ``I < offset + share * gain * shading``, grown by ``margin`` pixels (the penumbra): a cast shadow
    (a cap's peak, the nose's), or what is far darker than skin (a pupil, a brow). Bool (H, W)."""
    dark = (np.asarray(photo, np.float32) < np.float32(offset) + np.float32(share * gain) * shading).astype(np.uint8)
    if margin > 0:
        dark = cv2.dilate(dark, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin + 1, 2 * margin + 1)))
    return dark.astype(bool)


def shading_target(photo: np.ndarray, shading: np.ndarray, weights: np.ndarray, window: float, gain: float,
                   offset: float, ridge: float) -> np.ndarray:
    """The photo brought onto ``shading`` by a local gain and offset: ``(I - B) / A``, clipped to [0, 1].

    ``A`` and ``B`` are the weighted least-squares line of ``I`` on ``shading`` in a Gaussian window of sigma
    ``window`` (pixels), ``A`` pulled toward the global ``gain`` by ``ridge``; ``B`` follows the window's mean.
    Where no weight reaches, the global ``gain`` and ``offset``."""
    w = np.asarray(weights, np.float32)
    i = np.asarray(photo, np.float32)
    s = np.asarray(shading, np.float32)

    def blur(a):
        return cv2.GaussianBlur(a, (0, 0), window, borderType=cv2.BORDER_CONSTANT)

    total = blur(w) + _TINY
    mean_i, mean_s = blur(w * i) / total, blur(w * s) / total
    cov = blur(w * i * s) / total - mean_i * mean_s
    var = blur(w * s * s) / total - mean_s * mean_s
    a = (cov + np.float32(ridge * gain)) / (var + np.float32(ridge))
    reached = total > 1e-3
    b = np.where(reached, mean_i - a * mean_s, np.float32(offset))
    a = np.where(reached, a, np.float32(gain))
    return np.clip((i - b) / np.maximum(a, np.float32(1e-3)), 0.0, 1.0).astype(np.float32)


def _faded(change: np.ndarray, known: np.ndarray, margin: int) -> np.ndarray:
    """A correction made on a box brought to 0 at the box's edge: its level along the edge taken off (the integral's
    free constant), then faded out over ``margin`` pixels, so the refined box meets the depth around it."""
    rim = np.zeros(change.shape, bool)
    rim[:2], rim[-2:], rim[:, :2], rim[:, -2:] = True, True, True, True
    rim &= known
    level = float(np.median(change[rim])) if rim.any() else 0.0
    h, w = change.shape
    rows, cols = np.arange(h, dtype=np.float32)[:, None], np.arange(w, dtype=np.float32)[None, :]
    edge = np.minimum(np.minimum(rows, h - 1 - rows), np.minimum(cols, w - 1 - cols))
    return (change - np.float32(level)) * np.clip(edge / max(margin, 1), 0.0, 1.0)


def shading_refined_depth(depth: np.ndarray, known: np.ndarray, photo: np.ndarray, face: np.ndarray, *,
                          gain_window: float = 0.0157, gain_ridge: float = 0.1, refine_prior: float = 1e-2,
                          refine_smooth: float = 1e-2, refine_iterations: int = 2, refine_scale: float = 0.5,
                          box_margin: float = 0.06, shadow: float = 0.05, shadow_margin: int = 1,
                          light_passes: int = 2, lit: float = 0.15, detail_sigma: float = 0.01) -> np.ndarray:
    """The fitted depth (pixel units, larger = nearer; ``known`` where it is defined) refined by the aligned grey
    ``photo``'s shading inside ``face`` (module docstring): (H, W) float32, 0 off ``known``. The depth as given
    where the photo's light cannot be estimated (a face lit from behind, a black image).

    The work is done on the face's box (grown by ``box_margin``), at ``refine_scale`` of the frame's resolution
    for Horn's solve; the correction fades to nothing at the box's edge.

    Parameters
    ----------
    gain_window : sigma of the local gain's window / frame width (11 px at 701): wide enough to hold the albedo's
        slow changes and the light's error, narrow enough to leave the face's small forms in the target.
    gain_ridge : pull of the local gain ``A`` toward its global value (in units of the shading's local variance).
    refine_prior : Horn's tie to the fitted depth. refine_smooth : the weight of the curvature term.
    refine_iterations : Levenberg-Marquardt steps per level.
    refine_scale : Horn's solve at this fraction of the frame's resolution (the cone step puts the fine detail back).
    box_margin : the face's box is grown by this fraction of the frame width (42 px at 701) before the work.
    shadow : darker than the ambient plus this share of the direct light: no shading (a cast shadow, a pupil, a
        brow); ``shadow_margin`` pixels the shadows are grown by (the penumbra).
    light_passes : the light is estimated again without the shadows the previous estimate finds, this many times
        in all.
    lit : pixels whose fitted shading is below this (near the terminator) do not set the gain.
    detail_sigma : the correction keeps only its band finer than a Gaussian of this sigma / frame width (7 px at
        701); 0 keeps it whole. One image fixes each normal only along its light, so what the correction holds
        coarser than this is where that light fell as much as the face's form, and there the fitted head stays.
    """
    from ..shape.sfs import cone_detail, filled_prior
    from ..shape.variational import refine_heights

    z0 = np.asarray(depth, np.float32)
    k = np.asarray(known, bool)
    i = np.asarray(photo, np.float32)
    if not (z0.shape == k.shape == i.shape == np.shape(face)):
        raise ConfigError(f"depth {z0.shape}, known {k.shape}, photo {i.shape} and face {np.shape(face)} differ in shape")
    out = zero_outside(z0, k)
    f_all = np.asarray(face, bool) & k
    if f_all.sum() < 64:
        return out
    margin = max(2, int(round(box_margin * i.shape[1])))
    box = mask_box(f_all, margin)
    zb, kb, ib, f = z0[box], k[box], i[box], f_all[box]
    normals = height_to_normals(np.where(kb, zb, 0.0))
    found = estimate_light(ib, normals, f, lit)
    for _ in range(light_passes - 1):  # a cast shadow is no shading: the light again without it
        if found is None:
            break
        light, gain, offset = found
        unshadowed = f & ~cast_shadow(ib, lambert(normals, light), gain, offset, shadow, 0)
        found = estimate_light(ib, normals, unshadowed, lit)
    if found is None:
        return out
    light, gain, offset = found
    shading = lambert(normals, light)
    f &= ~cast_shadow(ib, shading, gain, offset, shadow, shadow_margin)
    weights = (f & (shading > lit)).astype(np.float32)
    target = shading.copy()  # off the face the head's own shading: its heights stay
    if f.any():  # the target is read on the face alone, where every weight lies: the blurs need its box only
        fb = mask_box(f, 0)
        target[fb] = np.where(f[fb], shading_target(ib[fb], shading[fb], weights[fb], gain_window * i.shape[1], gain,
                                                    offset, gain_ridge), shading[fb])
    start, _ = filled_prior(np.where(kb, zb, np.nan), kb)  # no cliff at the mask's edge for the slopes to see
    side = max(8, int(round(refine_scale * max(kb.shape))))
    z = refine_heights(target, light, kb, start, smooth=refine_smooth, prior=refine_prior,
                       iterations=refine_iterations, cg_iterations=10, levels=2, side=side)
    change = np.where(kb, cone_detail(z, target, light, kb, where=shading > lit) - zb, 0.0).astype(np.float32)
    if detail_sigma > 0:  # coarser than this, one light's correction is not another's: the fitted head stays
        change = np.where(kb, change - masked_gaussian(change, kb, detail_sigma * i.shape[1]), 0.0).astype(np.float32)
    out[box] = np.where(kb, zb + _faded(change, kb, margin), 0.0)
    return out
