"""Structure-preserving shape from shading (paper section 3.4), in the Worthington-Hancock family.

Under a distant light ``l`` and Lambertian reflectance with albedo ``rho``, a pixel of brightness
``I`` has its normal somewhere on the cone of half-angle ``arccos(I / rho)`` around ``l``: the image
fixes the angle to the light exactly and says nothing about the azimuth around it. Worthington &
Hancock ("New constraints on data-closeness and needle map consistency for shape-from-shading",
IEEE PAMI 21(12), 1999) keep every normal on its cone (hard data-closeness) and let a smoothing
step decide the azimuth: smooth the needle map, project each normal back onto its cone, repeat.
Their robust variant weighs each neighbour by how much it disagrees, so that the smoothing does
not average across a crease, which is what keeps eyes and lips sharp in a relief.

Here the smoothing is a bilateral filter of the needle map itself: a Gaussian in space times a
Gaussian in the difference of normals (OpenCV measures that difference with the L1 norm of the
vector difference, which for small angles is ~1.2x the angle in radians). The range width is
annealed from wide (plain smoothing, which settles the azimuths) to ``kernel_sigma`` (robust,
structure-preserving), coarse to fine over an image pyramid so that the azimuths propagate across
the face in few iterations. The cone is around ``l``, so any light in front of the face works.

Initialisation: on the cone, the normal that faces the viewer most (a relief is shallow), nudged
by Worthington & Hancock's initial azimuth, down the smoothed image gradient, which decides alone
under a frontal light. Under the paper's oblique lights Worthington & Hancock's azimuth at full weight
recovers a synthetic relief far worse (bench/README.md, "Tuning record"), so it only nudges.
"""

from __future__ import annotations

import inspect

import cv2
import numpy as np

from ..core.concurrency import together
from ..config import WIDTH_TO_DEPTH
from ..core.errors import ConfigError
from ..core.geometry import height_to_normals, mask_box, normals_to_gradients, sfs_lights, unit
from .integrate import integrate_gradients, integrate_normals
from .variational import refine_heights
from .scale import scale_to_ratio

_MIN_SIDE = 24  # the pyramid stops before a level this small
_EPS = 1e-6


def _check_inputs(image, light, mask):
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2:
        raise ConfigError(f"shape from shading needs a grey (H, W) image, got shape {img.shape}")
    if not np.all(np.isfinite(img)):
        raise ConfigError("the shading image holds NaN or infinite values")
    l = unit(light)
    if l[2] <= 0.05:
        raise ConfigError(f"the light must be in front of the face (z > 0.05), got {tuple(np.round(l, 3))}")
    if mask is None:
        m = np.ones(img.shape, bool)
    else:
        m = np.asarray(mask, dtype=bool)
        if m.shape != img.shape:
            raise ConfigError(f"the mask is {m.shape} but the image is {img.shape}")
    if not m.any():
        raise ConfigError("the mask is empty: there is no foreground to recover")
    return img, l, m


def _cone(image: np.ndarray, albedo: float) -> tuple[np.ndarray, np.ndarray]:
    """Cosine and sine of each pixel's cone half-angle ``arccos(I / albedo)``."""
    c = np.clip(image / albedo, 0.0, 1.0).astype(np.float32)
    return c, np.sqrt(1.0 - c * c)


def _perp_frame(l: np.ndarray) -> np.ndarray:
    """The unit direction perpendicular to ``l`` that leans most towards the viewer (+z)."""
    e = np.array([0.0, 0.0, 1.0]) - l[2] * l
    if np.linalg.norm(e) < 1e-6:  # frontal light: any perpendicular will do, it is only a fallback
        e = np.array([0.0, 1.0, 0.0])
    return (e / np.linalg.norm(e)).astype(np.float32)


def _project(v: np.ndarray, l: np.ndarray, cos_t: np.ndarray, sin_t: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Nearest point of each pixel's cone to ``v`` (H, W, 3): keep ``v``'s azimuth about ``l``.

    Written plane by plane on contiguous float32 arrays (:func:`_project_planes`): numpy's reductions over an
    interleaved last axis are several times slower.
    """
    planes = cv2.split(np.ascontiguousarray(v, dtype=np.float32))
    _project_planes(*planes, l, _cos_l(cos_t, l), sin_t, fallback)
    return cv2.merge(planes)


def _cos_l(cos_t: np.ndarray, l: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``cos_t * l``, plane by plane: the cone's centre, the same at every iteration."""
    return tuple(cos_t * float(c) for c in l)


def _project_planes(vx, vy, vz, l, cos_l, sin_t, fallback, keep=None) -> None:
    """:func:`_project` in place on the three contiguous float32 planes of ``v``, ``cos_l`` the planes of
    :func:`_cos_l`; with ``keep`` (a 0/1 float32 plane) the normals are multiplied by it, and a pixel it drops
    needs no fallback.

    The arithmetic is :func:`_project`'s, operation for operation (the same roundings), on preallocated planes:
    this runs every iteration, and fresh temporaries and the split and merge cost as much as the sums."""
    lx, ly, lz = (float(c) for c in l)
    a = vx * lx
    t = vy * ly
    a += t
    np.multiply(vz, lz, out=t)
    a += t
    for p, lc in ((vx, lx), (vy, ly), (vz, lz)):  # e = v - (v . l) l, in place
        np.multiply(a, lc, out=t)
        p -= t
    ne2 = a  # a is spent: its plane takes |e|^2
    np.multiply(vx, vx, out=ne2)
    np.multiply(vy, vy, out=t)
    ne2 += t
    np.multiply(vz, vz, out=t)
    ne2 += t
    flat = ne2 < _EPS * _EPS  # no azimuth to keep: take the fallback's
    if keep is not None:
        flat &= keep > 0
    if flat.any():
        vx[flat], vy[flat], vz[flat] = fallback
        ne2[flat] = 1.0
    if keep is not None:  # the flat pixels it drops: finite, not 0 * inf (the others are >= eps^2 already)
        np.maximum(ne2, _EPS * _EPS, out=ne2)
    k = np.sqrt(ne2, out=ne2)
    np.divide(sin_t, k, out=k)
    for p, c in zip((vx, vy, vz), cos_l):  # n = cos_t l + k e
        p *= k
        p += c
    back = vz < 0.0  # a relief faces the viewer: a normal the cone tips backwards is laid flat
    if back.any():
        vz[back] = 0.0
        r = 1.0 / np.sqrt(np.maximum(vx[back] ** 2 + vy[back] ** 2, _EPS * _EPS))
        vx[back] *= r
        vy[back] *= r
    if keep is not None:
        for p in (vx, vy, vz):
            p *= keep


def _initial_normals(image, mask, l, cos_t, sin_t, fallback, sigma: float, convexity: float) -> np.ndarray:
    """Normals on the cone nearest to the viewer, nudged towards the downhill image gradient.

    A bas-relief is shallow: of all the normals its brightness allows, the one facing the viewer
    most is the best guess, and it makes the surfaces recovered under the paper's two diagonal
    lights complementary (each fixes the slope along its own light). Under a frontal light every
    point of the cone faces the viewer equally; the small ``convexity`` nudge then decides, which
    is Worthington & Hancock's initialisation (the surface leans away from the bright side).
    """
    blur = cv2.GaussianBlur(image, (0, 0), sigma) if sigma > 0 else image
    d_row = cv2.Sobel(blur, cv2.CV_32F, 0, 1, ksize=3)
    d_col = cv2.Sobel(blur, cv2.CV_32F, 1, 0, ksize=3)
    norm = np.sqrt(d_row * d_row + d_col * d_col) + _EPS
    v = np.empty(image.shape + (3,), np.float32)
    v[..., 0] = -d_col / norm * convexity  # downhill, in the camera frame (y = -row)
    v[..., 1] = d_row / norm * convexity
    v[..., 2] = 1.0
    n = _project(v, l, cos_t, sin_t, fallback)
    n[~mask] = 0.0
    return n


def _iterate(n, keep, l, cos_t, sin_t, fallback, iterations: int, sigma_space: float, sigma_from: float,
             sigma_to: float) -> np.ndarray:
    """Smooth-then-project, with the range width annealed geometrically from ``sigma_from`` to ``sigma_to``.

    ``n`` (h, w, 3) contiguous float32 normals, 0 where the 0/1 float32 plane ``keep`` is 0, is overwritten with
    the result and returned; the bilateral filter's output and the projection's planes are allocated once.

    Run in the mask's box grown by the filter's reach (:func:`~basrelief.core.geometry.mask_box` with
    :func:`_radius`), it gives the normals it gives on the whole frame, to the bit: the background's normals are
    0 and stay 0, a foreground pixel's filter reads no farther than the reach, and a box smaller than the frame
    keeps a row or column of background (its zeros), so that OpenCV's bilateral filter, which sets its range
    table from the image's least and greatest values, sets the one it sets on the whole frame."""
    d = 2 * _radius(sigma_space) + 1
    cos_l = _cos_l(cos_t, l)
    v = np.empty_like(n)
    planes = tuple(np.empty(n.shape[:2], np.float32) for _ in range(3))
    for k in range(iterations):
        t = k / max(iterations - 1, 1)
        sigma_range = float(sigma_from * (sigma_to / sigma_from) ** t)
        # Background normals are zero vectors: they add nothing to the weighted sum, so the
        # direction of the filtered vector is the masked average (the cone projection drops length).
        cv2.bilateralFilter(n, d, sigma_range, sigma_space, dst=v)
        cv2.split(v, planes)
        _project_planes(*planes, l, cos_l, sin_t, fallback, keep)
        cv2.merge(planes, n)
    return n


def _radius(sigma_space: float) -> int:
    """The reach (pixels) of :func:`_iterate`'s bilateral filter."""
    return int(np.ceil(1.5 * sigma_space))


def _pyramid(image: np.ndarray, mask: np.ndarray, levels: int):
    """Images and masks from fine (index 0) to coarse, halving each level."""
    imgs, masks = [image], [mask]
    for _ in range(levels - 1):
        h, w = imgs[-1].shape
        if min(h, w) // 2 < _MIN_SIDE:
            break
        size = (max(w // 2, 1), max(h // 2, 1))
        imgs.append(cv2.resize(imgs[-1], size, interpolation=cv2.INTER_AREA))
        masks.append(cv2.resize(masks[-1].astype(np.float32), size, interpolation=cv2.INTER_AREA) > 0.5)
    return imgs, masks


def filled_prior(init, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(heights, known)``: ``init`` with each NaN given its nearest known value, and where it was known.

    A prior that stops short of the mask (a template's silhouette, the gap between the lips) must not
    leave a cliff down to 0 there: the cliff's slopes would be fitted, and its depth would set the
    relief's scale. The nearest known height is a flat extension; the refinement, which does not tie
    the heights to the prior there, then shapes the hole from the image."""
    z0 = np.asarray(init, dtype=np.float32)
    if z0.shape != m.shape:
        raise ConfigError(f"the initial heights must be a {m.shape} array like the image, got {z0.shape}")
    known = np.isfinite(z0)
    if not (known & m).any():
        raise ConfigError("the initial heights are NaN (unknown) over the whole mask; pass None to use no prior")
    if not known.all():  # the background too: the solve's box reaches past the mask
        _, nearest = cv2.distanceTransformWithLabels((~known).astype(np.uint8), cv2.DIST_L2, 5,
                                                     labelType=cv2.DIST_LABEL_PIXEL)
        z0 = z0[known][nearest - 1]  # labels number the known pixels in raster order, from 1
    return z0, known


def _refined_heights(images, lights, m, init, s: dict) -> np.ndarray:
    """Horn's variational SFS from the prior heights ``init``, one surface for all ``images`` (the
    caller has divided them by the albedo), solved at a reduced resolution (``refine_side``)."""
    z0, known = filled_prior(init, m)
    if s["refine_iterations"] == 0:
        return np.where(m, z0, 0.0).astype(np.float32)
    return refine_heights(np.stack(images), np.stack(lights), m, z0, smooth=s["refine_smooth"], prior=s["refine_prior"],
                          iterations=s["refine_iterations"], cg_iterations=s["refine_cg"], levels=s["refine_levels"],
                          side=s["refine_side"], known=known)


def _on_cone(z, img, l, m) -> np.ndarray:
    """The normals of ``z`` each put onto its irradiance cone: the image's own detail along ``l``
    at full resolution, which one image fixes exactly, on the shape of ``z``."""
    cos_t, sin_t = _cone(img, 1.0)  # the caller has divided by the albedo
    n = _project(height_to_normals(z), l.astype(np.float32), cos_t, sin_t, _perp_frame(l))
    n[~m] = 0.0
    return n


def _refined(img, l, m, init, s: dict) -> tuple[np.ndarray, np.ndarray]:
    """One image's refined heights and their normals on its cones."""
    z = _refined_heights([img], [l], m, init, s)
    return z, _on_cone(z, img, l, m)


def _slope_excess(n: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What the normals ``n`` add to the heights ``z``'s own slopes, on the edges between pixels, as
    the ``sampling="forward"`` gradients of :func:`integrate_gradients`.

    ``z + integrate_gradients(*_slope_excess(n, z), mask, sampling="forward")`` is the least-squares
    surface of ``n`` (what :func:`integrate_normals` makes: an edge takes the mean of its two ends'
    slopes), because ``z``'s forward differences integrate back to ``z`` exactly. The unknown is then
    only the small fine detail the cones add, so the conjugate gradients start next to the answer,
    and the integral is linear: the excesses of several lights may be averaged and integrated once.
    """
    p, q = normals_to_gradients(n, min_nz=0.05)  # integrate_normals' bound on grazing slopes
    zz = z.astype(np.float64)
    dp = np.zeros_like(p)
    dq = np.zeros_like(q)
    dp[:, :-1] = 0.5 * (p[:, :-1] + p[:, 1:]) - np.diff(zz, axis=1)
    dq[:-1, :] = 0.5 * (q[:-1, :] + q[1:, :]) + np.diff(zz, axis=0)  # q = -dz/drow
    return dp, dq


def cone_detail(z: np.ndarray, image: np.ndarray, light, mask: np.ndarray, where: np.ndarray | None = None) -> np.ndarray:
    """``z`` (heights, pixel units) with the fine detail one unit-albedo ``image`` under ``light`` fixes: each normal
    of ``z`` put onto its irradiance cone at full resolution (:func:`_on_cone`), and what that adds to ``z``'s slopes
    integrated once over ``mask`` (:func:`_slope_excess`). With ``where``, only the slopes of edges that touch it
    change (elsewhere the image says nothing). (H, W) float64, 0 off the mask."""
    m = np.asarray(mask, bool)
    n = _on_cone(np.asarray(z, np.float32), np.asarray(image, np.float32), unit(light).astype(np.float32), m)
    dp, dq = _slope_excess(n, z)
    if where is not None:
        w = np.asarray(where, bool)
        dp[:, :-1] *= w[:, :-1] | w[:, 1:]  # forward differences: the last column and row have no edge
        dq[:-1, :] *= w[:-1, :] | w[1:, :]
    return np.where(m, z + integrate_gradients(dp, dq, m, sampling="forward"), 0.0)


def _refined_relief(images, lights, m, init, s: dict, width_to_depth: float) -> np.ndarray:
    """The relief of ``images`` under ``lights``, refined from ``init``: heights ``z`` and, from each
    image, the fine detail of :func:`_slope_excess` integrated once.

    ``refine_joint`` (default): one ``z`` that fits every image at once (their data terms add
    up, so two lights fix both slopes), each image's excess over it averaged. Otherwise the paper's
    mean of one relief per image (section 3.4), each ``z_i + I(e_i)`` scaled by ``a_i = 1 / ptp(z_i)``
    before the mean; ``I`` is linear, so that mean is ``mean(a_i z_i) + I(mean(a_i e_i))`` (the
    paper scales by the whole relief's ptp: ``z_i`` lacks only the fine detail, which moves the
    weight of one light against another by a few percent). The final scaling sets the depth exactly.
    """
    images = [img / s["albedo"] for img in images]
    if s["refine_joint"]:
        z = _refined_heights(images, lights, m, init, s)
        parts = [(1.0, z, _on_cone(z, img, l, m)) for img, l in zip(images, lights)]
    else:
        parts = []
        for img, l in zip(images, lights):
            z, n = _refined(img, l, m, init, s)
            parts.append((1.0 / max(float(np.ptp(z[m])), _EPS), z, n))
    z_sum, p_sum, q_sum = 0.0, 0.0, 0.0
    for a, z, n in parts:
        dp, dq = _slope_excess(n, z)
        z_sum, p_sum, q_sum = z_sum + a * z.astype(np.float64), p_sum + a * dp, q_sum + a * dq
    k = len(parts)
    h = z_sum / k + integrate_gradients(p_sum / k, q_sum / k, m, sampling="forward")
    return scale_to_ratio(h, m, width_to_depth)


def sfs_normals(image: np.ndarray, light, mask: np.ndarray | None = None, *, init: np.ndarray | None = None,
                **params) -> np.ndarray:
    """Needle map (H, W, 3) float32 of a Lambertian ``image`` lit from ``light`` (camera frame, any z > 0).

    Parameters
    ----------
    image : (H, W) float array in [0, 1]
        Brightness; ``albedo`` is the brightness of a surface facing the light.
    light : three numbers
        Light direction in the camera frame of :mod:`basrelief.core.geometry`; normalised here.
    mask : (H, W) bool, optional
        Foreground. Outside it the normals are 0 and nothing outside influences the inside.
    init : (H, W) heights, optional
        A prior surface in the image's pixel units (e.g. the fused method's face prior at the
        relief's depth), NaN where it is unknown. Given, the normals are those of Horn's variational
        SFS started from it (:mod:`.variational`, the ``refine_*`` parameters) instead of Worthington-Hancock's.
    **params
        The shape-from-shading parameters of :func:`sfs_average`, with its defaults: here ``iterations`` at the
        finest level (each coarser level doubles them), ``levels`` of the pyramid, ``smoothing``, ``kernel_sigma``,
        ``albedo``, ``init_sigma``, ``convexity``, and ``refine_*`` with ``init``.

    Every foreground normal satisfies ``n . l = I / albedo`` (clipped to [0, 1]) exactly, except
    where that would tip the normal away from the viewer.
    """
    s = _settings(params)
    img, l, m = _check_inputs(image, light, mask)
    if init is not None:
        return _refined(img / s["albedo"], l, m, init, s)[1]
    lf = l.astype(np.float32)
    fallback = _perp_frame(l)
    imgs, masks = _pyramid(img, m, s["levels"])
    pad = _radius(s["smoothing"])
    n = None
    for level in range(len(imgs) - 1, -1, -1):
        im, mk = imgs[level], masks[level]
        box = mask_box(mk, pad)  # the level's work in the mask's box alone, with the same result (_iterate)
        keep = np.ascontiguousarray(mk[box], dtype=np.float32)
        iters = s["iterations"] * 2**level
        if n is None:  # the coarsest level: small, initialised on the whole frame (its blur reads past the box)
            cos_t, sin_t = _cone(im, s["albedo"])
            nb = np.ascontiguousarray(_initial_normals(im, mk, lf, cos_t, sin_t, fallback, s["init_sigma"] / 2**level,
                                                       s["convexity"])[box])
            cos_t, sin_t = np.ascontiguousarray(cos_t[box]), np.ascontiguousarray(sin_t[box])
            sigma_from = 4.0  # wider than any difference of unit normals: plain smoothing first
        else:
            cos_t, sin_t = _cone(im[box], s["albedo"])
            up = cv2.resize(n, (im.shape[1], im.shape[0]), interpolation=cv2.INTER_LINEAR)
            planes = cv2.split(up[box])  # OpenCV reads a view of whole pixels in place
            _project_planes(*planes, lf, _cos_l(cos_t, lf), sin_t, fallback, keep)
            nb = cv2.merge(planes)
            sigma_from = 2.0 * s["kernel_sigma"]
        nb = _iterate(nb, keep, lf, cos_t, sin_t, fallback, iters, s["smoothing"], sigma_from, s["kernel_sigma"])
        n = np.zeros(im.shape + (3,), np.float32)
        n[box] = nb
    return n


def sfs_relief(image: np.ndarray, light, mask: np.ndarray | None = None, *, width_to_depth: float = WIDTH_TO_DEPTH,
               init: np.ndarray | None = None, **params) -> np.ndarray:
    """Relief heights (H, W) float32 from one image: SFS normals, integrated (to ``integration_tol``), scaled to
    ``width_to_depth``.

    ``init``: optional prior heights in the image's pixel units, see :func:`sfs_normals`; ``params``: the
    shape-from-shading parameters of :func:`sfs_average`, with its defaults."""
    s = _settings(params)
    img, l, m = _check_inputs(image, light, mask)
    if init is not None:
        return _refined_relief([img], [l], m, init, s, width_to_depth)
    normals = sfs_normals(img, l, m, **s)
    return scale_to_ratio(integrate_normals(normals, m, tol=s["integration_tol"]), m, width_to_depth)


def sfs_average(images, lights=None, mask: np.ndarray | None = None, *, width_to_depth: float = WIDTH_TO_DEPTH,
                init: np.ndarray | None = None, iterations: int = 3, levels: int = 3, smoothing: float = 1.0,
                kernel_sigma: float = 0.3, albedo: float = 1.0, init_sigma: float = 2.0, convexity: float = 0.01,
                integration_tol: float = 1e-5, refine_iterations: int = 2, refine_levels: int = 2,
                refine_smooth: float = 1e-2, refine_prior: float = 1e-3, refine_cg: int = 5, refine_joint: bool = True,
                refine_side: int = 200) -> np.ndarray:
    """The paper's combination (section 3.4): one relief per image, each scaled, then their mean (integrated
    once for all the images, each light's slopes weighted by its relief's depth estimated coarsely:
    :func:`_weighted_slopes`).

    ``lights`` defaults to the paper's (1,1,1) and (-1,1,1). Averaging reduces the artefacts of
    shadows, highlights and the lighting direction. Each relief spans exactly ``W / width_to_depth``;
    their mean, which spans at most that, is scaled once more so that the ratio the user asked for
    holds exactly (the paper leaves the average a little shallower). ``init``: optional prior
    heights in the images' pixel units (NaN where unknown), shared by every light (see
    :func:`sfs_normals`); with ``refine_joint`` (the default) the refinement then fits one surface
    to all the images at once instead of one per image (:func:`_refined_relief`): two lights fix both slopes,
    where one fixes only the slope along itself, so the joint surface is the nearer to the truth
    (bench/README.md, "Tuning record": ``refine_joint``).
    Parameters
    ----------
    iterations : smooth-and-project iterations at the finest level; each coarser level doubles them.
    levels : coarse-to-fine pyramid levels.
    smoothing : spatial sigma (pixels) of the smoothing between projections.
    kernel_sigma : final width of the robust kernel on normal differences (about radians).
    albedo : brightness of a surface facing the light: the cone is ``arccos(I / albedo)``.
    init_sigma : blur (pixels) of the image whose gradient gives the initial azimuths.
    convexity : weight of the downhill-gradient azimuth against "face the viewer" at the start.
    integration_tol : relative residual where the normals' integration stops.
    refine_iterations, refine_levels, refine_smooth, refine_prior, refine_cg, refine_side : with ``init``, Horn's
        variational refinement from it (:func:`~basrelief.shape.variational.refine_heights`): Levenberg-Marquardt
        steps per pyramid level (0: the prior as given), pyramid levels, the weight of the curvature term
        ``sum (Laplacian z)^2``, the weight of the tie to the prior heights (one image fixes only the slope along
        its light: the rest comes from the prior), conjugate-gradient iterations per linear solve, and the solve's
        finest level's longer side at most (pixels; the fine detail comes from the cones at full resolution).
    refine_joint : several images with ``init``: one surface fits them all (else one per image, then the mean).
    """
    s = _settings({name: value for name, value in locals().items() if name in _DEFAULTS})
    imgs = [np.asarray(i) for i in images]
    ls = sfs_lights() if lights is None else [unit(v) for v in lights]
    if len(imgs) == 0 or len(imgs) != len(ls):
        raise ConfigError(f"SFS averaging needs one light per image, got {len(imgs)} images and {len(ls)} lights")
    if init is not None:
        checked = [_check_inputs(i, l, mask) for i, l in zip(imgs, ls)]
        return _refined_relief([c[0] for c in checked], [c[1] for c in checked], checked[0][2], init, s,
                               width_to_depth)
    checked = [_check_inputs(i, l, mask) for i, l in zip(imgs, ls)]
    m = checked[0][2]
    box = mask_box(m)  # the slopes are needed in the mask's box alone
    slopes = together(*[(lambda c=c: _weighted_slopes(sfs_normals(c[0], c[1], m, **s)[box], m[box], s))
                        for c in checked])  # each light's normals on a core of its own
    h = np.zeros(m.shape, np.float32)
    h[box] = integrate_gradients(sum(p for p, _ in slopes), sum(q for _, q in slopes), m[box],
                                 tol=s["integration_tol"])
    return scale_to_ratio(h, m, width_to_depth)


def _weighted_slopes(normals: np.ndarray, m: np.ndarray, s: dict) -> tuple[np.ndarray, np.ndarray]:
    """One light's slopes (as :func:`integrate_normals` takes them) over the depth of their integral, estimated.

    The paper's mean of the lights' reliefs, each scaled to the ratio, is ``sum_i I(g_i) / ptp(I(g_i))`` up to the
    final scaling, ``I`` the integration; ``I`` is linear, so that is ``I(sum_i g_i / ptp_i)``: one integration
    for all the lights instead of one each. The depths ``ptp_i`` come from each light's slopes integrated on a
    grid four times coarser, at a sixteenth of the cost: they set the lights' relative weights, within about 1 %
    of the full-resolution depths on the bundled astronaut and skimage's camera man (the finer detail moves a
    relief's extremes a little), which moves the mean relief by 0.01 % to 0.2 % of its depth (RMS) and the
    fused relief by 0.01 %, for one integration of the two instead of two."""
    p, q = normals_to_gradients(normals, min_nz=0.05)  # integrate_normals' bound on grazing slopes
    depth = _coarse_depth(p, q, m, s["integration_tol"])
    w = 1.0 / depth if depth > _EPS else 0.0  # a flat relief: scale_to_ratio makes it 0, it adds nothing
    return p * w, q * w


def _coarse_depth(p: np.ndarray, q: np.ndarray, m: np.ndarray, tol: float, factor: int = 4) -> float:
    """The depth (peak to peak over ``m``) of the integral of the slopes ``p, q``, on a grid ``factor`` times
    coarser: the slopes area-averaged over the mask and multiplied by ``factor`` (coarse pixels are larger)."""
    size = (max(m.shape[1] // factor, 2), max(m.shape[0] // factor, 2))
    w = cv2.resize(m.astype(np.float32), size, interpolation=cv2.INTER_AREA)
    coarse = w > 0.5
    if not coarse.any():
        coarse = w > 0
    share = np.float32(factor) / np.maximum(w, np.float32(_EPS))
    pc, qc = (cv2.resize(np.where(m, g, 0.0).astype(np.float32), size, interpolation=cv2.INTER_AREA) * share
              for g in (p, q))
    h = integrate_gradients(pc, qc, coarse, tol=tol)
    return float(np.ptp(h[coarse]))


# The shape-from-shading parameters, with their defaults: sfs_average's keywords but the inputs'.
_DEFAULTS = {name: p.default for name, p in inspect.signature(sfs_average).parameters.items()
             if p.kind is p.KEYWORD_ONLY and name not in ("width_to_depth", "init")}


def _settings(params: dict) -> dict:
    """``params`` (names of :data:`_DEFAULTS`) with the defaults for the rest, checked."""
    unknown = sorted(set(params) - set(_DEFAULTS))
    if unknown:
        raise TypeError(f"unexpected shape-from-shading parameter(s): {', '.join(unknown)}")
    s = {**_DEFAULTS, **params}
    for name in ("iterations", "levels", "smoothing", "kernel_sigma", "albedo", "refine_levels", "refine_prior",
                 "refine_cg"):
        if not s[name] > 0:
            raise ConfigError(f"{name} must be positive, got {s[name]}")
    for name in ("init_sigma", "convexity", "refine_smooth"):
        if not s[name] >= 0:
            raise ConfigError(f"{name} must be >= 0, got {s[name]}")
    if not 0 < s["integration_tol"] < 1:
        raise ConfigError(f"integration_tol must be in (0, 1), got {s['integration_tol']}")
    if not (isinstance(s["refine_iterations"], int) and s["refine_iterations"] >= 0):
        raise ConfigError(f"refine_iterations must be a whole number >= 0, got {s['refine_iterations']}")
    if not isinstance(s["refine_joint"], bool):
        raise ConfigError(f"refine_joint must be true or false, got {s['refine_joint']!r}")
    if not (isinstance(s["refine_side"], int) and s["refine_side"] >= 8):
        raise ConfigError(f"refine_side must be a whole number of pixels >= 8, got {s['refine_side']}")
    return s
