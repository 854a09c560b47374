"""The bootstrap set of the quotient-image method: N aligned objects of one class, each under 3 lights.

Shashua & Riklin-Raviv (2001) need, for every bootstrap object ``i``, a matrix ``A_i`` whose three
columns are images of that object under three linearly independent lights. Here they are kept as
``basis[i, k]`` (the image of object ``i`` under ``lights[k]``), all in one frame.

Two sources:

* :func:`load_yale_folder` -- an Extended Yale B style folder (one or more persons, many known lights).
  By default the per-pixel Lambertian vector ``b = albedo * normal`` of each person is fitted by least
  squares from all its images with shadow and saturation rejection, and the basis images are
  ``b . l_k`` *without* clamping, so a combination of them is exact for any light direction.
  ``method="pick"`` uses three real photographs instead (chosen by measurement, see below).
* :func:`bootstrap_from_maps` -- a rendered head's normals with N albedo variants, basis images again
  ``albedo * (n . l_k)``. The pipeline's default, :func:`basrelief.relight.template.template_bootstrap`,
  is the template head rendered this way on the working frame.

The frame: bootstrap images and the photographs to relight share one frame, the working frame of the
alignment stage (:data:`basrelief.config.FRAME_SIZE`, 701 x 841 by default, the paper's size) with the
face centred. Everything here takes a ``size=(width, height)`` so the frame can be changed in one place.

Basis images are float32 and may be negative where the unclamped Lambertian model says "attached shadow":
that is what makes the linear combination exact. They are not pictures; relit images are.
"""

from __future__ import annotations

import functools

import os
import re
from itertools import combinations
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from ..core import geometry
from ..core.errors import ConfigError, InputError

YALE_NAME = re.compile(r"^(?P<person>.+?)_P(?P<pose>\d+)A(?P<az>[+-]\d{3})E(?P<el>[+-]\d{2})\.pgm$", re.IGNORECASE)
N_OBJECTS = 8  # objects (albedo variants) of a bootstrap rendered from one head


class Bootstrap:
    """N aligned objects, each as 3 basis images under the same 3 lights.

    Made either from the basis images themselves (``basis``: a photographed set, each object its own shape) or, for
    objects of one shape that differ only in albedo (a rendered head's variants), factored: ``albedos`` and the
    shape's ``shading`` under the lights, ``basis[i, k] = albedos[i] * shading[k]``. The factored form holds
    N + 3 planes instead of 3 N, and what the relighting reads of it (:meth:`combine`, :meth:`samples`) costs
    as much less; ``basis`` is then made when first asked for.

    Attributes
    ----------
    basis : (N, 3, H, W) float32
        ``basis[i, k]`` is object ``i`` under ``lights[k]`` (unclamped Lambertian images may be < 0).
    lights : (3, 3) float64
        The three basis light directions as rows (unit, camera frame of :mod:`basrelief.core.geometry`).
    mask : (H, W) bool
        The foreground of the frame: where the bootstrap objects are.
    reliable : (H, W) bool
        Where the basis is trustworthy for the fit (e.g. not shadowed in a photographed basis).
    names : tuple of str
        One name per object, for reports.
    albedos : (N, H, W) float32, shading : (3, H, W) float32
        The factored form's planes (None for a basis given whole).
    """

    def __init__(self, basis: np.ndarray | None = None, lights=None, mask=None, reliable=None,
                 names: Sequence[str] = (), *, albedos: np.ndarray | None = None, shading: np.ndarray | None = None):
        if (basis is None) == (albedos is None or shading is None):
            raise ConfigError("a bootstrap is its basis images, or its objects' albedos and their shape's shading")
        if basis is not None:
            basis = np.ascontiguousarray(basis, dtype=np.float32)
            if basis.ndim != 4 or basis.shape[1] != 3 or basis.shape[0] < 1:
                raise ConfigError(f"bootstrap basis must be (N, 3, H, W) with N >= 1, got {basis.shape}")
            planes = (basis,)
            n, hw = basis.shape[0], basis.shape[2:]
        else:
            albedos = np.ascontiguousarray(albedos, dtype=np.float32)
            shading = np.ascontiguousarray(shading, dtype=np.float32)
            if albedos.ndim != 3 or albedos.shape[0] < 1 or shading.shape != (3, *albedos.shape[1:]):
                raise ConfigError(f"a factored bootstrap needs albedos (N, H, W) and shading (3, H, W), "
                                  f"got {albedos.shape} and {shading.shape}")
            planes = (albedos, shading)
            n, hw = albedos.shape[0], albedos.shape[1:]
        # One sum per array instead of a mask of its flags: a NaN or an infinity anywhere makes it non-finite, and
        # images' values are far too small to overflow it.
        if not all(np.isfinite(a.sum()) for a in planes):
            raise ConfigError("bootstrap basis holds NaN or infinite values")
        lights = np.stack([geometry.unit(l) for l in np.asarray(lights, dtype=np.float64)])
        if lights.shape != (3, 3) or np.linalg.cond(lights) > 1e3:
            raise ConfigError(f"the 3 bootstrap lights must be linearly independent, got {lights.tolist()}")
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != hw:
            raise ConfigError(f"bootstrap mask is {mask.shape}, the basis frame is {hw}")
        reliable = mask if reliable is None else np.asarray(reliable, dtype=bool) & mask
        if reliable.shape != hw:
            raise ConfigError(f"bootstrap reliable mask is {reliable.shape}, the basis frame is {hw}")
        names = tuple(names) if names else tuple(f"object{i}" for i in range(n))
        if len(names) != n:
            raise ConfigError(f"bootstrap has {n} objects but {len(names)} names")
        self._basis, self.albedos, self.shading = basis, albedos, shading
        self.lights, self.mask, self.reliable, self.names = lights, mask, reliable, names
        self._flat: dict = {}  # what the relighting caches of this bootstrap (quotient._fit_samples)

    def __repr__(self) -> str:
        kind = "factored" if self.factored else "basis"
        return f"Bootstrap({self.n_objects} objects, {self.shape[1]}x{self.shape[0]}, {kind})"

    @property
    def factored(self) -> bool:
        """Whether the objects share one shape and are kept as albedos and shading."""
        return self._basis is None

    @property
    def basis(self) -> np.ndarray:
        """(N, 3, H, W) float32: object ``i`` under ``lights[k]``. A factored bootstrap's is made on first asking
        and kept: from then on the bootstrap is its basis (what writes to it, :func:`extend_bootstrap`, writes there)."""
        if self._basis is None:
            self._basis = self.albedos[:, None] * self.shading[None]
        return self._basis

    @property
    def n_objects(self) -> int:
        return (self.albedos if self.factored else self._basis).shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the frame."""
        return self.mask.shape

    def combine(self, weights) -> np.ndarray:
        """``sum_i weights[i] basis[i]``: the (3, H, W) basis of a virtual object (the factored form: its albedo
        ``sum_i weights[i] albedos[i]`` on the shading), one matrix-vector product."""
        w = np.asarray(weights, np.float32)
        n, (h, wd) = self.n_objects, self.shape
        if self.factored:
            albedo = (w @ self.albedos.reshape(n, h * wd)).reshape(h, wd)
            return albedo[None] * self.shading
        return (w @ self._basis.reshape(n, 3 * h * wd)).reshape(3, h, wd)

    def samples(self, index: np.ndarray) -> np.ndarray:
        """The basis at flat pixel indices ``index``: (N, 3, P) float32."""
        n = self.n_objects
        if self.factored:
            return self.albedos.reshape(n, 1, -1)[:, :, index] * self.shading.reshape(1, 3, -1)[:, :, index]
        return np.ascontiguousarray(self._basis.reshape(n, 3, -1)[:, :, index])

    def light_coefficients(self, light) -> np.ndarray:
        """Coordinates ``s'`` of a camera-frame light ``s`` in the basis of the 3 bootstrap lights.

        For a Lambertian object ``I_k = rho n . l_k``, so ``rho n . s = sum_k s'_k I_k`` with
        ``s = lights.T @ s'``. ``light`` keeps its length (its strength).
        """
        s = np.asarray(light, dtype=np.float64)
        if s.shape != (3,) or not np.all(np.isfinite(s)):
            raise ConfigError(f"a light is three finite numbers, got {light!r}")
        return np.linalg.solve(self.lights.T, s)

    def render(self, i: int, light) -> np.ndarray:
        """Object ``i`` under unit ``light``, attached shadows clamped: a picture (H, W) float32."""
        c = self.light_coefficients(geometry.unit(light)).astype(np.float32)
        if self.factored:
            img = self.albedos[i] * np.tensordot(c, self.shading, axes=(0, 0))
        else:
            img = np.tensordot(c, self._basis[i], axes=(0, 0))
        return np.where(self.mask, np.clip(img, 0.0, 1.0), 0.0).astype(np.float32)


# ------------------------------------------------------------------------------------------ the math

def basis_from_normals(normals: np.ndarray, albedos: np.ndarray, mask: np.ndarray, lights=None,
                       *, clamp: bool = False, names: Sequence[str] = ()) -> Bootstrap:
    """A bootstrap of Lambertian objects from normals and albedos.

    Parameters
    ----------
    normals : (H, W, 3) or (N, H, W, 3)
        Unit normals, shared by all objects (one class shape) or one field per object.
    albedos : (N, H, W)
        One albedo per object.
    mask : (H, W) bool
    lights : (3, 3), optional
        Basis lights as rows; default :func:`geometry.ps_lights` (orthonormal, so perfectly conditioned).
    clamp : bool
        ``True`` stores ``albedo * max(0, n . l)`` (what a camera sees, :func:`geometry.lambert`);
        ``False`` (default) stores the unclamped ``albedo * n . l``, whose combinations are exact.
    """
    lights = geometry.ps_lights() if lights is None else np.stack([geometry.unit(l) for l in np.asarray(lights, float)])
    albedos = np.asarray(albedos, dtype=np.float32)
    if albedos.ndim == 2:
        albedos = albedos[None]
    normals = np.asarray(normals, dtype=np.float32)
    if normals.ndim == 3:
        normals = normals[None]
    if normals.shape[-1] != 3 or normals.shape[1:3] != albedos.shape[1:] or normals.shape[0] not in (1, len(albedos)):
        raise ConfigError(f"normals {normals.shape} and albedos {albedos.shape} do not match")
    mask = np.asarray(mask, dtype=bool)
    if clamp:
        shade = np.stack([np.stack([geometry.lambert(n, l) for l in lights]) for n in normals])
    else:  # (o, k, h, w) = n . l_k: one matmul over the pixels, in the planes' own order
        o, h, w, _ = normals.shape
        flat = normals.reshape(o, h * w, 3) @ lights.T.astype(np.float32)
        shade = np.ascontiguousarray(flat.transpose(0, 2, 1)).reshape(o, len(lights), h, w)
    shade *= mask  # on the few shading planes, not on every object's
    if len(shade) == 1:  # one shape for all: the albedos and the shading, not their products
        return Bootstrap(albedos=albedos, shading=shade[0], lights=lights, mask=mask, names=tuple(names))
    return Bootstrap(albedos[:, None] * shade, lights, mask, names=tuple(names))


def fit_lambertian_basis(images: np.ndarray, lights: np.ndarray, *, dark: float = 0.03, bright: float = 0.98,
                         iterations: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel ``b = albedo * normal`` from k images under known lights, rejecting shadows.

    Least squares ``I_j = b . l_j`` at every pixel, over the images where the pixel is neither dark
    (attached or cast shadow, where the equation does not hold) nor saturated; after the first pass the
    images whose prediction ``b . l_j`` is not clearly positive are dropped too, and residual outliers
    (cast shadows that are not dark, specular highlights) are down-weighted. Vectorised: one batched
    3x3 solve per pass.

    Returns ``b`` (H, W, 3) float32 and the number of images used per pixel (H, W) int.
    """
    I = np.asarray(images, dtype=np.float32)
    L = np.asarray(lights, dtype=np.float64)
    if I.ndim != 3 or L.shape != (I.shape[0], 3):
        raise ConfigError(f"need images (k, H, W) and lights (k, 3), got {I.shape} and {L.shape}")
    k, h, w = I.shape
    Y = I.reshape(k, -1).astype(np.float64)  # (k, P)
    W = ((Y > dark) & (Y < bright)).astype(np.float64)
    outer = np.einsum("ja,jb->jab", L, L).reshape(k, 9)  # l l^T per light
    b = np.zeros((Y.shape[1], 3))
    for it in range(iterations):
        G = (W.T @ outer).reshape(-1, 3, 3) + 1e-6 * np.eye(3)
        rhs = (W * Y).T @ L  # (P, 3)
        b = np.linalg.solve(G, rhs[..., None])[..., 0]
        if it + 1 < iterations:
            pred = L @ b.T  # (k, P)
            resid = np.abs(Y - pred)
            scale = np.median(resid[W > 0]) * 1.4826 + 1e-6
            W = ((Y > dark) & (Y < bright) & (pred > dark)).astype(np.float64) / (1.0 + (resid / (3 * scale)) ** 2)
    used = (W > 0.5).sum(axis=0)
    b[used < 3] = 0.0  # fewer than 3 lit views: no normal can be fitted there
    return b.reshape(h, w, 3).astype(np.float32), used.reshape(h, w)


def smooth_random_albedo(shape: tuple[int, int], rng: np.random.Generator, *, mean: float = 0.65,
                         spread: float = 0.15, scale: float = 0.08) -> np.ndarray:
    """A smooth random albedo field (H, W) float32 in [0.1, 1]: blurred noise at ``scale`` x frame size."""
    h, w = shape
    g = max(4, int(round(1.0 / scale)))
    coarse = rng.standard_normal((g, max(4, int(round(g * w / h))))).astype(np.float32)
    field_ = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)
    field_ = cv2.GaussianBlur(field_, (0, 0), sigmaX=max(1.0, 0.25 * h / g))
    field_ = (field_ - field_.mean()) / (field_.std() + 1e-6)
    return np.clip(mean + spread * field_, 0.1, 1.0).astype(np.float32)


# ------------------------------------------------------------------------------------------ loaders

def parse_yale_name(name: str) -> tuple[str, float, float] | None:
    """``yaleB01_P00A+035E-20.pgm`` -> ``("yaleB01", 35.0, -20.0)``; None for other files (``_Ambient``)."""
    m = YALE_NAME.match(name)
    if m is None:
        return None
    return m.group("person"), float(m.group("az")), float(m.group("el"))


def read_yale_folder(path: str | os.PathLike, size: tuple[int, int] | None = None):
    """Read an Extended Yale B layout folder (searched recursively).

    Returns ``{person: (images (k, H, W) float32, azimuth_elevation (k, 2), lights (k, 3))}``, persons and
    images in name order; ``size=(width, height)`` resizes every image (area interpolation).
    """
    from ..core.imageio import read_image

    root = Path(path)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder (a bootstrap folder in Extended Yale B layout is expected)")
    found: dict[str, list[tuple[float, float, Path]]] = {}
    for f in sorted(root.rglob("*")):
        parsed = parse_yale_name(f.name) if f.is_file() else None
        if parsed is not None:
            found.setdefault(parsed[0], []).append((parsed[1], parsed[2], f))
    if not found:
        raise InputError(f"{root}: no images named like yaleB01_P00A+000E+00.pgm")
    out = {}
    for person, items in sorted(found.items()):
        imgs = []
        for _, _, f in items:
            img = read_image(f)
            if size is not None:
                img = cv2.resize(img, tuple(int(v) for v in size), interpolation=cv2.INTER_AREA)
            imgs.append(img)
        shapes = {im.shape for im in imgs}
        if len(shapes) != 1:
            raise InputError(f"{root}: images of {person} differ in size: {sorted(shapes)}")
        ae = np.array([(a, e) for a, e, _ in items], dtype=np.float64)
        lights = np.stack([geometry.yale_light(a, e) for a, e in ae])
        out[person] = (np.stack(imgs).astype(np.float32), ae, lights)
    if len({v[0].shape[1:] for v in out.values()}) != 1:
        raise InputError(f"{root}: persons' images differ in size; pass size=(width, height)")
    return out


def pick_basis_lights(images: np.ndarray, lights: np.ndarray, *, dark: float = 0.03,
                      max_azimuth_deg: float = 50.0) -> tuple[int, int, int]:
    """Choose 3 of a person's images as a photographed basis: well spread and with few shadows.

    Score of a triple = smallest singular value of its light matrix (spread; 0 for coplanar lights)
    times the fraction of pixels lit in all three images (shadowed basis pixels break the linear model).
    Only lights within ``max_azimuth_deg`` of frontal take part.
    """
    L = np.asarray(lights, dtype=np.float64)
    front = np.flatnonzero(L[:, 2] >= np.cos(np.radians(max_azimuth_deg)))
    if len(front) < 3:
        raise InputError("fewer than 3 near-frontal images to pick a basis from")
    lit = np.asarray(images)[front].reshape(len(front), -1) > dark
    triples = np.array(list(combinations(range(len(front)), 3)))
    sv = np.linalg.svd(L[front][triples], compute_uv=False)[:, -1]
    best, best_score = None, -1.0
    for t in np.argsort(-sv)[:200]:  # only well-spread triples can win; scoring all of them costs seconds
        a, b, c = triples[t]
        score = sv[t] * float(np.mean(lit[a] & lit[b] & lit[c]))
        if score > best_score:
            best, best_score = (front[a], front[b], front[c]), score
    return tuple(int(i) for i in best)


def load_yale_folder(path: str | os.PathLike, size: tuple[int, int] | None = None, *, method: str = "basis",
                     lights=None, exclude: Sequence[tuple[float, float]] = (), dark: float = 0.03) -> Bootstrap:
    """A bootstrap from an Extended Yale B layout folder: every person is one object.

    Parameters
    ----------
    path : folder with files ``<person>_P00A+aaaE+ee.pgm`` (``_Ambient`` files are ignored).
    size : (width, height), optional
        Resize to this frame (the folder's images must already be aligned to each other).
    method : "basis" (default) or "pick"
        "basis": fit ``b = albedo * normal`` per person from all images (:func:`fit_lambertian_basis`)
        and render the unclamped basis under ``lights`` (default :func:`geometry.ps_lights`).
        "pick": use 3 real photographs per person chosen by :func:`pick_basis_lights` on the first person.
    exclude : (azimuth, elevation) pairs left out of the fit (for leave-one-light-out measurements).
    """
    data = read_yale_folder(path, size)
    if method not in ("basis", "pick"):
        raise ConfigError(f"yale bootstrap method must be 'basis' or 'pick', got {method!r}")
    persons = list(data)
    basis, masks, reliable = [], [], []
    chosen = None
    for person in persons:
        imgs, ae, Ls = data[person]
        keep = np.array([not any(abs(a - x) < 1e-6 and abs(e - y) < 1e-6 for x, y in exclude) for a, e in ae])
        imgs, ae, Ls = imgs[keep], ae[keep], Ls[keep]
        if method == "basis":
            b, used = fit_lambertian_basis(imgs, Ls, dark=dark)
            out_lights = geometry.ps_lights() if lights is None else np.stack([geometry.unit(l) for l in np.asarray(lights, float)])
            basis.append(np.einsum("hwc,kc->khw", b, out_lights.astype(np.float32)))
            masks.append(used >= 3)
            reliable.append(used >= 6)
        else:
            if chosen is None:
                chosen = [tuple(ae[i]) for i in pick_basis_lights(imgs, Ls, dark=dark)]
            idx = [int(np.flatnonzero((ae == c).all(axis=1))[0]) for c in chosen]
            out_lights = Ls[idx]
            basis.append(imgs[idx])
            masks.append(np.ones(imgs.shape[1:], bool))
            reliable.append(np.all(imgs[idx] > dark, axis=0))
    mask = np.logical_and.reduce(masks)
    return Bootstrap(np.stack(basis), out_lights, mask, np.logical_and.reduce(reliable), names=tuple(persons))


def albedo_variants(luma: np.ndarray, n_objects: int, *, seed: int = 0) -> tuple[np.ndarray, list[str]]:
    """``n_objects`` albedos (N, H, W) spanning more than one face: ``luma`` itself, then alternately
    ``luma`` times a smooth random field and smooth random skin-like albedos."""
    if n_objects < 1:
        raise ConfigError(f"a bootstrap needs at least one object, got {n_objects}")
    luma = np.asarray(luma, np.float32)
    # Written in place into the (N, H, W) stack: its planes are the bootstrap's largest arrays (8 at 701x841).
    albedos, names = np.empty((n_objects, *luma.shape), np.float32), ["lps"]
    albedos[0] = luma
    for i, field_ in enumerate(_random_albedo_fields(luma.shape, n_objects, seed), start=1):
        if i % 2:
            np.multiply(luma, field_, out=albedos[i])
            names.append(f"lps-variant{i}")
        else:
            albedos[i] = field_
            names.append(f"smooth{i}")
        np.clip(albedos[i], 0.02, 1.0, out=albedos[i])
    return albedos, names


@functools.lru_cache(maxsize=4)
def _random_albedo_fields(shape: tuple[int, int], n_objects: int, seed: int) -> tuple[np.ndarray, ...]:
    """The smooth random fields of :func:`albedo_variants` (a factor on the luma for odd objects, an albedo
    for even ones): they depend on the frame and the seed only, so every photo of one frame size shares them."""
    rng = np.random.default_rng(seed)
    fields = []
    for i in range(1, n_objects):
        if i % 2:
            f = smooth_random_albedo(shape, rng, mean=1.0, spread=0.2, scale=0.1)
        else:
            f = smooth_random_albedo(shape, rng, mean=float(rng.uniform(0.45, 0.8)), spread=0.1, scale=0.06)
        f.setflags(write=False)
        fields.append(f)
    return tuple(fields)


def bootstrap_from_maps(maps, n_objects: int = N_OBJECTS, *, seed: int = 0, lights=None, clamp: bool = False) -> Bootstrap:
    """A bootstrap from one rendered head (:class:`~basrelief.heads.raster.Maps`): its normals with
    :func:`albedo_variants` of its colour map's luma."""
    mask = np.asarray(maps.mask, dtype=bool)
    albedo_rgb = np.asarray(maps.albedo, dtype=np.float32)
    luma = albedo_rgb @ geometry.LUMA if albedo_rgb.ndim == 3 else albedo_rgb
    albedos, names = albedo_variants(luma, n_objects, seed=seed)
    return basis_from_normals(np.asarray(maps.normals, np.float32), albedos, mask, lights, clamp=clamp, names=names)


def extend_bootstrap(bootstrap: Bootstrap, normals: np.ndarray, mask: np.ndarray, *, in_place: bool = False) -> Bootstrap:
    """The bootstrap carried over all of ``mask``: where it has no object (hair, shoulders beyond the
    template head), each object keeps its own typical albedo (its median over its mask) on ``normals``
    (H, W, 3), so the quotient image is defined there too. Those pixels count as reliable for the
    quotient; the caller decides which pixels the light is fitted on. ``in_place``: write into
    ``bootstrap``'s own basis (one the caller made for this alone) instead of a copy of it: the copy of
    eight objects' planes at 701x841 (56 MB of fresh pages) can cost more than the extension itself
    (bench/README.md, "Tuning record")."""
    m = np.asarray(mask, bool)
    n = np.asarray(normals, np.float32)
    if m.shape != bootstrap.shape or n.shape != (*bootstrap.shape, 3):
        raise ConfigError(f"extending a {bootstrap.shape} bootstrap needs a mask and normals of that frame, "
                          f"got {m.shape} and {n.shape}")
    new = m & ~bootstrap.mask
    if not new.any():
        return bootstrap
    # b_k = albedo * (n . l_k) for the 3 lights, so albedo * n = L^-1 b and the albedo is its length.
    inv = np.linalg.inv(bootstrap.lights).astype(np.float32)
    where = np.flatnonzero(new)
    shade = np.tensordot(bootstrap.lights.astype(np.float32), n.reshape(-1, 3)[where], axes=(1, 1))  # (3, P): n . l_k
    # A typical albedo needs no more than every 7th pixel of the object: a median of tens of thousands.
    sample = np.flatnonzero(bootstrap.mask)[::7]
    if bootstrap.factored:  # |L^-1 (a_i s)| = |a_i| |L^-1 s|: one shape, one norm
        length = np.linalg.norm(inv @ np.take(bootstrap.shading.reshape(3, -1), sample, axis=1), axis=0)
        sampled = np.take(bootstrap.albedos.reshape(bootstrap.n_objects, -1), sample, axis=1)
        albedo = np.median(np.abs(sampled) * length, axis=1)
    else:
        albedo = np.median(np.linalg.norm(inv @ bootstrap.samples(sample), axis=1), axis=1)  # (N,): each object's own
    albedo = albedo.astype(np.float32)
    n_obj, mask, reliable = bootstrap.n_objects, bootstrap.mask | m, bootstrap.reliable | new
    if bootstrap.factored:  # each object's albedo and the shared shading written there: N + 3 planes, not 3 N
        albedos = bootstrap.albedos if in_place else bootstrap.albedos.copy()
        shading = bootstrap.shading if in_place else bootstrap.shading.copy()
        albedos.reshape(n_obj, -1)[:, where] = albedo[:, None]
        shading.reshape(3, -1)[:, where] = shade
        return Bootstrap(albedos=albedos, shading=shading, lights=bootstrap.lights, mask=mask, reliable=reliable,
                         names=bootstrap.names)
    basis = bootstrap.basis if in_place else bootstrap.basis.copy()
    flat = basis.reshape(n_obj, 3, -1)  # a view: every object's three planes, pixels flattened
    flat[:, :, where] = albedo[:, None, None] * shade  # all objects in one scatter
    return Bootstrap(basis, bootstrap.lights, mask, reliable, names=bootstrap.names)
