"""The template head in the canonical face frame, placed so that its eye centres and nose tip fall
where the alignment puts every photo's (paper section 3.2: "images are coarsely aligned using the
tip of the nose and the centers of the eyes"). It is the relighting bootstrap's shape and the fused
method's prior.

The default template is the ICT face model's mean face wearing the Lee Perry-Smith colour map. The
paper's choice, a single scanned head, is ``head="lps"``: it relights held-out faces worse
(bench/relight_accuracy.py; bench/README.md, "Tuning record": ``TEMPLATE_HEAD``) and the scan's shut eyes show
in every relief.

The one bundled asset this needs is ``assets/template/head_landmarks.npz``: for each of the 468
MediaPipe landmarks, the mesh vertex the landmark model finds on a frontal render of the head (for
the Lee Perry-Smith head, ``lps``, and the ICT face model's shared topology, ``ict``). With it every
render at any pose knows its landmarks without running a detector. The normal, albedo and depth maps
are rendered from the bundled mesh on demand (0.15 s at 701x841), which is smaller than storing them.

The one constant every photo's fitted template needs, the mean template's skin as a texture of the ICT
topology at the default frame (:func:`_ict_skin_texture`), is bundled too, as
``assets/template/ict_skin_701x841.npz``: making it loads and renders both heads (0.4-0.5 s of a cold
run), loading it takes a few milliseconds. ``basrelief template`` (this module's :func:`regenerate`)
makes both files again from the models; ``basrelief template --check`` compares them with a fresh
computation, and the tests do too.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from ..config import FRAME_SIZE
from ..core.errors import ConfigError
from ..variants import DEFAULT_REGION
from .bootstrap import N_OBJECTS, Bootstrap, bootstrap_from_maps

HEADS = ("lps", "ict")
TEMPLATE_HEAD = "ict"  # relights held-out faces better than "lps" (bench/relight_accuracy.py), and keeps eyes open
LANDMARK_FILE = Path(__file__).resolve().parent.parent / "assets" / "template" / "head_landmarks.npz"
SKIN_FILE = LANDMARK_FILE.with_name(f"ict_skin_{FRAME_SIZE[0]}x{FRAME_SIZE[1]}.npz")  # at the default frame only


def _mesh(head: str):
    from ..heads.models import ict_face, lee_perry_smith

    if head not in HEADS:
        raise ConfigError(f"template head must be one of {HEADS}, got {head!r}")
    return lee_perry_smith() if head == "lps" else ict_face()


def find_landmark_vertices(head: str) -> np.ndarray:
    """Run the landmark model on a frontal render of ``head``; the nearest visible vertex per landmark."""
    from ..face.landmarks import find_landmarks
    from ..heads.raster import lambert_rgb, rasterize

    mesh = _mesh(head)
    w, h = FRAME_SIZE
    maps = rasterize(mesh, np.eye(3), (h, w))
    points = find_landmarks(lambert_rgb(maps, (0.0, 0.3, 1.0), ambient=0.3), source=f"a render of {head}").points
    cols, rows, z = maps.project(mesh.vertices)
    r = np.clip(np.rint(rows).astype(int), 0, h - 1)
    c = np.clip(np.rint(cols).astype(int), 0, w - 1)
    visible = np.flatnonzero(maps.mask[r, c] & (np.abs(maps.depth[r, c] - z) < 3.0))
    d2 = (cols[visible][None] - points[:, :1]) ** 2 + (rows[visible][None] - points[:, 1:2]) ** 2
    return visible[np.argmin(d2, axis=1)]


@functools.lru_cache(maxsize=4)
def landmark_vertices(head: str = "lps") -> np.ndarray:
    """(468,) vertex index of each landmark on ``head`` (from the bundled file; found afresh if absent)."""
    if LANDMARK_FILE.is_file():
        with np.load(LANDMARK_FILE, allow_pickle=False) as z:
            if head in z.files:
                return z[head].astype(np.int64)
    return find_landmark_vertices(head)


def regenerate(path: str | Path = LANDMARK_FILE, skin_path: str | Path | None = SKIN_FILE) -> list[Path]:
    """Write the landmark-vertex file anew (atomically) from the bundled heads and landmark model, then
    the skin texture (which depends on it; ``skin_path=None`` skips it). Returns the paths written."""
    arrays = {head: find_landmark_vertices(head).astype(np.int32) for head in HEADS}
    _write_npz(path, arrays)
    landmark_vertices.cache_clear()
    _template_maps.cache_clear()
    _template_bootstrap.cache_clear()
    _ict_skin_texture.cache_clear()
    written = [Path(path)]
    if skin_path is not None:
        texture, uv = _render_ict_skin(FRAME_SIZE)
        _write_npz(skin_path, {"texture": texture, "uv": uv})
        _ict_skin_texture.cache_clear()
        written.append(Path(skin_path))
    return written


def check_assets() -> list[str]:
    """What differs between the bundled template files and a fresh computation (empty: none)."""
    problems = []
    if LANDMARK_FILE.is_file():
        with np.load(LANDMARK_FILE, allow_pickle=False) as z:
            for head in HEADS:
                if head not in z.files or not np.array_equal(z[head], find_landmark_vertices(head)):
                    problems.append(f"{LANDMARK_FILE.name}: the {head} landmark vertices differ from a fresh search")
    else:
        problems.append(f"{LANDMARK_FILE.name} is missing")
    bundled = _bundled_skin()
    if bundled is None:
        problems.append(f"{SKIN_FILE.name} is missing")
    else:
        fresh = _render_ict_skin(FRAME_SIZE)
        for name, a, b in zip(("texture", "uv"), bundled, fresh):
            if a.shape != b.shape or not np.array_equal(a, b):
                problems.append(f"{SKIN_FILE.name}: its {name} differs from a fresh render")
    return problems


def _write_npz(path, arrays: dict) -> None:
    from ..core.files import atomic_path

    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)


def _anchors(points: np.ndarray) -> np.ndarray:
    from ..face.landmarks import NOSE_TIP, eye_centres

    return np.stack([*eye_centres(points), points[NOSE_TIP, :2]])


def canonical_placement(mesh, vertex_of_landmark: np.ndarray, rotation: np.ndarray, size: tuple[int, int],
                        zoom: float = 1.0, region: str = DEFAULT_REGION) -> tuple[float, np.ndarray]:
    """Scale (pixels per mesh unit) and head-frame centre for :func:`~basrelief.heads.raster.rasterize`
    that put the rotated head's eye centres and nose tip where the alignment puts a photo's in the frame of
    ``region`` (least squares over scale and shift; ``size = (W, H)``)."""
    from ..face.align import canonical_landmarks

    w, h = size
    cam = mesh.vertices[vertex_of_landmark] @ np.asarray(rotation).T
    src = _anchors(np.column_stack([cam[:, 0], -cam[:, 1]]))
    dst = _anchors(canonical_landmarks((w, h), region=region))
    sc, dc = src - src.mean(0), dst - dst.mean(0)
    s = float(np.sum(sc * dc) / np.sum(sc * sc)) * zoom
    t = dst.mean(0) - s * src.mean(0)  # col = s x + t0, row = -s y + t1
    centre_cam = np.array([((w - 1) / 2 - t[0]) / s, (t[1] - (h - 1) / 2) / s, 0.0])
    return s, np.asarray(rotation).T @ centre_cam


def render_in_frame(mesh, vertex_of_landmark, size: tuple[int, int], rotation=np.eye(3), zoom: float = 1.0,
                    region: str = DEFAULT_REGION):
    """Rasterise ``mesh`` placed on the canonical frame (``size = (W, H)``, the face placed by ``region``); its
    landmarks projected too."""
    from ..heads.raster import rasterize

    w, h = size
    s, centre = canonical_placement(mesh, vertex_of_landmark, rotation, size, zoom, region)
    maps = rasterize(mesh, rotation, (h, w), scale=s, center=centre)
    cols, rows, z = maps.project(mesh.vertices[vertex_of_landmark])
    return maps, np.column_stack([cols, rows, z]).astype(np.float32)


def template_maps(size: tuple[int, int], head: str = TEMPLATE_HEAD, region: str = DEFAULT_REGION):
    """The template head, frontal, on the canonical frame: ``(Maps, landmarks (468, 3))``, placed as
    ``region`` places a face (a name of :data:`~basrelief.variants.REGIONS`: the face's scale in the frame).

    ``"ict"`` (default) is the ICT model's mean face, eyes open (its eyeballs in), wearing the Lee
    Perry-Smith colour map carried over by the shared landmark placement; ``"lps"`` is the scan itself,
    whose eyes are shut - which every relit photo then inherits.
    """
    return _template_maps(tuple(size), head, region)


@functools.lru_cache(maxsize=8)
def _template_maps(size: tuple[int, int], head: str, region: str):
    import dataclasses

    maps, points = render_in_frame(_mesh(head), landmark_vertices(head), tuple(size), region=region)
    if head == "ict":
        lps, _ = render_in_frame(_mesh("lps"), landmark_vertices("lps"), tuple(size), region=region)
        skin = np.where(lps.mask[..., None], lps.albedo, np.median(lps.albedo[lps.mask], axis=0))
        maps = dataclasses.replace(maps, albedo=np.where(maps.mask[..., None], skin, 0.0).astype(np.float32))
    return filled_holes(maps), points


def template_bootstrap(size: tuple[int, int], n_objects: int = N_OBJECTS, seed: int = 0, head: str = TEMPLATE_HEAD,
                       region: str = DEFAULT_REGION) -> Bootstrap:
    """The pipeline's default bootstrap set: the template's normals (placed by ``region``, see
    :func:`template_maps`) with ``n_objects`` albedo variants."""
    return _template_bootstrap(tuple(size), n_objects, seed, head, region)


@functools.lru_cache(maxsize=8)
def _template_bootstrap(size: tuple[int, int], n_objects: int, seed: int, head: str, region: str) -> Bootstrap:
    maps, _ = template_maps(size, head, region)
    return bootstrap_from_maps(maps, n_objects, seed=seed)


def bootstrap_midtone(bootstrap: Bootstrap, mask: np.ndarray) -> float:
    """The bootstrap set's mid-tone: the median over ``mask`` of its mean object lit from the front.

    The NPR image's mid-tone is matched to this (paper section 3.2) so that the quotient compares
    like with like.
    """
    c = bootstrap.light_coefficients(np.array([0.0, 0.0, 1.0])).astype(np.float32)
    mean_object = bootstrap.combine(np.full(bootstrap.n_objects, 1.0 / bootstrap.n_objects))
    frontal = np.clip(np.tensordot(c, mean_object, axes=(0, 0)), 0.0, 1.0)
    m = mask & bootstrap.mask & (frontal > 0)
    return float(np.clip(np.median(frontal[m]), 0.05, 0.95)) if m.any() else 0.5


def warp_bootstrap(bootstrap: Bootstrap, warp) -> Bootstrap:
    """The bootstrap moved by ``warp`` (:func:`~basrelief.face.align.landmark_warp` from the template's
    landmarks to a photo's, in the same frame).

    This is the dense alignment: the photo keeps its own proportions (only the similarity moved it)
    and the template's eyes, nose and mouth are brought onto the photo's, so the quotient compares
    eye with eye and mouth with mouth even for a wide smile.
    """
    basis = np.stack([[warp(image) for image in obj] for obj in bootstrap.basis])  # contiguous (H, W) planes
    mask = warp(bootstrap.mask.astype(np.float32)) > 0.99
    reliable = warp(bootstrap.reliable.astype(np.float32)) > 0.99
    return Bootstrap(basis * mask, bootstrap.lights, mask, reliable, names=bootstrap.names)


@functools.lru_cache(maxsize=4)
def _ict_skin_texture(size: tuple[int, int]):
    """The mean template's skin (the Lee Perry-Smith colour map carried onto the ICT mean face, as
    :func:`template_maps` makes it) as a texture of the ICT topology: ``(texture (H, W, 3), uv (V, 2))``,
    each vertex's uv its frontal projection in the canonical frame. Every ICT face shares the
    topology, so a fitted head wears the same skin at any pose and expression.

    At the default frame it is read from the bundled :data:`SKIN_FILE` (the same arrays, bit for bit:
    the tests compare them with :func:`_render_ict_skin`); at any other frame it is rendered."""
    bundled = _bundled_skin() if tuple(size) == FRAME_SIZE else None
    texture, uv = bundled if bundled is not None else _render_ict_skin(tuple(size))
    texture.flags.writeable = False
    uv.flags.writeable = False
    return texture, uv


def _bundled_skin():
    if not SKIN_FILE.is_file():
        return None
    with np.load(SKIN_FILE, allow_pickle=False) as z:
        return z["texture"], z["uv"]


def _render_ict_skin(size: tuple[int, int]):
    """:func:`_ict_skin_texture` made from the two heads: both loaded and rendered on the frame."""
    mean_face = _mesh("ict")
    maps, _ = render_in_frame(mean_face, landmark_vertices("ict"), tuple(size))
    lps, _ = render_in_frame(_mesh("lps"), landmark_vertices("lps"), tuple(size))
    texture = np.where(lps.mask[..., None], lps.albedo, np.median(lps.albedo[lps.mask], axis=0)).astype(np.float32)
    cols, rows, _ = maps.project(mean_face.vertices)
    w, h = size
    # Clipped: the sampler wraps around, and a vertex off the frame should take the edge's skin, not the far side's.
    uv = np.column_stack([np.clip((cols + 0.5) / w, 0.0, 1.0), np.clip(1.0 - (rows + 0.5) / h, 0.0, 1.0)])
    return texture, uv


def fitted_template_maps(fit, size: tuple[int, int] = FRAME_SIZE):
    """The relighting template that follows the person: the ICT face fitted to the photo's landmarks
    (:func:`~basrelief.prior.fit.fit_face`, in the frame the landmarks are in, of ``size = (W, H)``),
    posed as the fit found it, wearing the mean template's Lee Perry-Smith skin and with its holes (an
    open mouth) filled (:func:`filled_holes`): ``(Maps, landmarks (468, 3))``, the landmarks
    the head's own landmark vertices projected (as :func:`template_maps` gives them).

    Unlike the mean template it needs no dense warp to follow the photo's proportions and
    expression: the fit has them (and the pose, so a turned head is a turned template). It is rasterised at
    :data:`RASTER_FACTOR` of the frame's resolution and enlarged onto the frame.
    """
    import dataclasses

    from ..heads.models import ict_face
    from ..heads.raster import enlarged, posed_maps

    w, h = (int(v) for v in size)
    texture, uv = _ict_skin_texture((w, h))
    mesh = ict_face(fit.identity, fit.expression)  # the fitted head (as prior.fit.fitted_mesh makes it)
    skinned = dataclasses.replace(mesh, uv=uv, tri_uv=mesh.triangles, albedo=texture, _cache={})
    f = RASTER_FACTOR
    maps = filled_holes(posed_maps(skinned, fit.rotation, fit.scale, fit.translation, (w, h), factor=f))
    maps = enlarged(maps, (w, h), f) if f < 1 else maps
    cols, rows, z = maps.project(mesh.vertices[landmark_vertices("ict")])
    return maps, np.column_stack([cols, rows, z]).astype(np.float32)


def filled_holes(maps):
    """The maps with holes in the head's coverage filled (the ICT model has no mouth interior, so a parted
    mouth is a hole; a photo's teeth must get a surface, not a pit): depth, albedo and normals inpainted
    by Navier-Stokes (Bertalmio et al. 2001) from the hole's rim.

    Not Telea's method: OpenCV's ``INPAINT_TELEA`` on float32 images is unstable -- a hole whose rim is one
    constant comes out as a checkerboard far outside the rim's value -- while ``INPAINT_NS`` gives back the
    constant (bench/README.md, "Tuning record"). A parted mouth is the usual hole, and the fitted template has
    one whenever the person's mouth is open."""
    import dataclasses

    import cv2

    from ..face.mask import fill_holes

    full = fill_holes(maps.mask)
    hole = full & ~maps.mask
    if not hole.any():
        return maps
    # Inpainting reads only the known pixels within its radius of the hole: a box that far round the hole gives
    # the whole frame's result, for the cost of the box (a mouth's, a hundredth of the frame) instead of the frame.
    rows, cols = np.nonzero(hole)
    reach = INPAINT_RADIUS + 2
    box = (slice(max(rows.min() - reach, 0), rows.max() + reach + 1),
           slice(max(cols.min() - reach, 0), cols.max() + reach + 1))
    hole_in_box = hole[box].astype(np.uint8)

    def inpaint(a):
        out = np.array(a, np.float32)
        out[box] = cv2.inpaint(np.ascontiguousarray(out[box]), hole_in_box, INPAINT_RADIUS, cv2.INPAINT_NS)
        return out

    nx, ny, nz = (inpaint(maps.normals[..., k]) for k in range(3))
    np.maximum(nz, 0.05, out=nz)  # the background's zero normals become the viewer's direction
    length = np.sqrt(nx * nx + ny * ny + nz * nz)  # on planes: a norm over an interleaved axis is slower
    normals = cv2.merge([np.divide(c, length, out=c) for c in (nx, ny, nz)])  # interleaved in one pass
    albedo = cv2.merge([np.clip(p, 0.0, 1.0, out=p) for p in (inpaint(maps.albedo[..., k]) for k in range(3))])
    return dataclasses.replace(maps, mask=full, depth=inpaint(maps.depth), normals=normals, albedo=albedo)


# The fitted head is rasterised at this fraction of the frame's resolution, its holes filled there, and enlarged
# (heads.raster.enlarged): half the raster's CPU, and the held-out reliefs as good or better (bench/README.md, "Speed
# (issue 30), stop 45").
RASTER_FACTOR = 0.5

# How far round its rim a hole's fill looks (filled_holes), in pixels of the grid it is filled on: the fitted head's
# raster, RASTER_FACTOR of the frame's.
INPAINT_RADIUS = 5
