"""Measures of a relief against its ground truth: the true relief moved into the pipeline's frame, normal and
height error, the landmark convexity checks, the sign of the smoothed Laplacian and band-passed detail.

The photos with their true reliefs are rendered by :mod:`basrelief.heads.photo`; the tests and the quality
benchmarks score what the pipeline makes of them here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from basrelief.core import geometry
from basrelief.config import WIDTH_TO_DEPTH
from basrelief.heads.photo import render_head_photo


@dataclass(frozen=True)
class TruthPhoto:
    """A rendered photo (H, W, 3) with the true relief (H, W) and its mask in the photo's pixels, and the
    head's raw depth (H, W, pixel units, 0 off the mask) that the relief compresses."""

    photo: np.ndarray
    relief: np.ndarray
    mask: np.ndarray
    depth: np.ndarray | None = None


def render_photo(mesh, *, width_to_depth: float = WIDTH_TO_DEPTH, **how) -> TruthPhoto:
    """``mesh`` rendered as a photograph (:func:`basrelief.heads.photo.render_head_photo` takes ``how``), with its
    true relief: the head's depth compressed (Sun et al. AHE) to ``width_to_depth``."""
    from basrelief.compress import compress

    photo, maps = render_head_photo(mesh, **how)
    relief = compress(maps.depth, maps.mask, width_to_depth=width_to_depth)
    depth = np.where(maps.mask, maps.depth, 0.0).astype(np.float32)
    return TruthPhoto(photo, relief, maps.mask, depth)


def truth_in_frame(truth: TruthPhoto, affine: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The true relief and mask moved into the pipeline's frame by its photo-to-frame ``affine``
    (``size = (W, H)``); heights scale with the affine so slopes are preserved."""
    return heights_in_frame(truth.relief, affine, size), mask_in_frame(truth.mask, affine, size)


def mask_in_frame(mask: np.ndarray, affine: np.ndarray, size: tuple[int, int], inverse: bool = False) -> np.ndarray:
    """A mask moved like :func:`heights_in_frame` (without the height scaling): the pixels wholly inside it."""
    import cv2

    flags = cv2.INTER_LINEAR | (cv2.WARP_INVERSE_MAP if inverse else 0)
    return cv2.warpAffine(np.asarray(mask, np.float32), np.asarray(affine, np.float64), tuple(size), flags=flags,
                          borderValue=0) > 0.99


def heights_in_frame(heights: np.ndarray, affine: np.ndarray, size: tuple[int, int], inverse: bool = False) -> np.ndarray:
    """A height field (pixel units) moved by a photo-to-frame ``affine`` into a (W, H) ``size`` frame, or
    with ``inverse`` from the frame back into a photo of that size; heights scale with the affine, so
    slopes are kept."""
    import cv2

    from basrelief.face.align import affine_scale

    a = np.asarray(affine, np.float64)
    flags = cv2.INTER_LINEAR | (cv2.WARP_INVERSE_MAP if inverse else 0)
    moved = cv2.warpAffine(np.asarray(heights, np.float32), a, tuple(size), flags=flags, borderValue=0)
    return (moved * (1.0 / affine_scale(a) if inverse else affine_scale(a))).astype(np.float32)


def _interior(mask: np.ndarray, margin: int = 3) -> np.ndarray:
    import cv2

    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin + 1, 2 * margin + 1))
    return cv2.erode(mask.astype(np.uint8), k).astype(bool)


def compare(heights: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> dict:
    """Shape figures of a recovered relief against the truth over ``mask``.

    ``median_normal_error_deg``: the median angle between the two surfaces' normals, both scaled to the
    same depth first (the pipeline's scaling to the width:depth ratio is a choice, not an error);
    ``height_correlation``: Pearson's r of the heights; ``rms_height_error``: RMS difference after a
    best-fitting offset, as a fraction of the relief's depth.
    """
    m = _interior(mask)
    t = np.asarray(truth, np.float64)
    r = np.asarray(heights, np.float64)
    depth_t = np.ptp(t[m]) if m.any() else 0.0
    depth_r = np.ptp(r[m]) if m.any() else 0.0
    if depth_t <= 0 or depth_r <= 0:
        return {"median_normal_error_deg": float("nan"), "height_correlation": float("nan"), "rms_height_error": float("nan")}
    r_scaled = (r - r[m].min()) * (depth_t / depth_r) + t[m].min()
    err = geometry.angular_error_deg(geometry.height_to_normals(r_scaled), geometry.height_to_normals(t), m)
    diff = r_scaled[m] - t[m]
    return {
        "median_normal_error_deg": float(np.median(err)),
        "height_correlation": float(np.corrcoef(r[m], t[m])[0, 1]),
        "rms_height_error": float(np.sqrt(np.mean((diff - diff.mean()) ** 2)) / depth_t),
    }


# Landmark regions whose convexity a relief must get right (paper section 6.2: "convex and concave in
# the same areas as in the original 3D shape"). Each: (region, landmarks of the region, landmarks of its
# surround, sign: +1 = the region stands above its surround).
CONVEXITY_CHECKS = (
    ("nose tip above the cheeks", (1, 4), (205, 425), +1),
    ("eye sockets below the brow", (159, 386), (105, 334), -1),
    ("nose tip above the eye sockets", (1,), (159, 386), +1),
    ("lips above the mouth corners' cheeks", (13, 14), (216, 436), +1),
    ("brow above the eye sockets", (105, 334), (145, 374), +1),
)


def convexity(heights: np.ndarray, points: np.ndarray, radius: int = 4) -> dict[str, bool]:
    """For each of :data:`CONVEXITY_CHECKS`, whether the relief has the right sign there
    (mean height in small discs around the landmarks ``points`` (468, 2+) in the relief's pixels)."""
    h, w = heights.shape

    def level(idx) -> float:
        vals = []
        for i in idx:
            c, r = int(round(points[i, 0])), int(round(points[i, 1]))
            vals.append(heights[max(r - radius, 0):min(r + radius + 1, h), max(c - radius, 0):min(c + radius + 1, w)].mean())
        return float(np.mean(vals))

    return {name: bool(sign * (level(region) - level(around)) > 0) for name, region, around, sign in CONVEXITY_CHECKS}


# ------------------------------------------------------------------ measures that compression keeps
# A bas-relief is not the depth map: Sun et al.'s AHE relief of the true depth scores ~1 degree of normal error
# against the depth itself. These measures do not change under such a compression, so a relief is compared with
# the raw depth on them. Every blur is a normalised (masked) one: a height field is 0 off its mask, and a plain
# blur would carry that cliff into every pixel near the silhouette, the eyes and an open mouth.

def masked_blur(h: np.ndarray, valid: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of ``h`` over ``valid`` pixels only (normalised convolution,
    :func:`~basrelief.core.numerics.masked_gaussian`): (H, W) float32."""
    from basrelief.core.numerics import masked_gaussian

    return masked_gaussian(np.asarray(h, np.float32), valid, sigma)


def curvature_agreement(h, h_valid, truth, truth_valid, region, sigma: float = 4.0) -> float:
    """Convexity: the share of ``region`` pixels where the sign of the smoothed Laplacian of ``h`` agrees
    with the truth's, where the truth's is clearly non-zero (> 0.25 of its standard deviation there)."""
    import cv2

    lh = cv2.Laplacian(masked_blur(h, h_valid, sigma), cv2.CV_32F)
    lt = cv2.Laplacian(masked_blur(truth, truth_valid, sigma), cv2.CV_32F)
    m = np.asarray(region, bool)
    if not m.any():
        return float("nan")
    sure = m & (np.abs(lt) > 0.25 * np.std(lt[m]))
    return float(np.mean(np.sign(lh[sure]) == np.sign(lt[sure]))) if sure.any() else float("nan")


DETAIL_BAND = (2.0, 6.0)  # px at the 701-px frame: eyelids, nostrils, lip lines, creases


def band_pass(h, valid, band: tuple[float, float] = DETAIL_BAND) -> np.ndarray:
    """Detail: the difference of two masked Gaussians (sigmas ``band``)."""
    return masked_blur(h, valid, band[0]) - masked_blur(h, valid, band[1])


def detail_correlation(h, h_valid, truth, truth_valid, region, band: tuple[float, float] = DETAIL_BAND) -> float:
    """Pearson's r of the band-passed heights with the truth's over ``region``."""
    m = np.asarray(region, bool)
    if m.sum() <= 10:
        return float("nan")
    return float(np.corrcoef(band_pass(h, h_valid, band)[m], band_pass(truth, truth_valid, band)[m])[0, 1])


def render_bust_photo(bust, *, yaw: float = 0.0, light=(0.25, 0.35, 1.0), shape: tuple[int, int] = (720, 720),
                      chest: float = 2.0) -> tuple[TruthPhoto, np.ndarray]:
    """A dressed bust (:func:`support.props.dressed_bust`) as a portrait photo with its truth (as
    :func:`render_photo`), framed from the cap's top to ``chest`` chin-to-crown heights below the chin
    (:func:`~support.props.bust_framing`; the torso runs out of the frame's bottom), and the part of
    every pixel (:data:`~support.props.PARTS` index, -1 off the bust) in the photo's pixels."""
    from .props import bust_framing, part_map
    from basrelief.heads.raster import rasterize

    rot = geometry.head_rotation(yaw, 0.0, 0.0)
    framing = bust_framing(bust, rot, shape, chest=chest)
    truth = render_photo(bust.mesh, yaw=yaw, light=light, shape=shape, framing=framing)
    maps = rasterize(bust.mesh, rot, shape, scale=framing[0], center=framing[1])
    return truth, part_map(bust, maps.face)


def convex_share(h, h_valid, truth, truth_valid, region, sigma: float = 4.0) -> float:
    """Where the truth is clearly convex over ``region`` (its smoothed Laplacian below -0.25 of its standard
    deviation there: a dome, a ridge), the share of those pixels where ``h`` is convex too (see
    :func:`curvature_agreement`, which counts both signs)."""
    import cv2

    lh = cv2.Laplacian(masked_blur(h, h_valid, sigma), cv2.CV_32F)
    lt = cv2.Laplacian(masked_blur(truth, truth_valid, sigma), cv2.CV_32F)
    m = np.asarray(region, bool)
    if not m.any():
        return float("nan")
    convex = m & (lt < -0.25 * np.std(lt[m]))
    return float(np.mean(lh[convex] < 0)) if convex.any() else float("nan")


# ------------------------------------------------------------------ the portrait's parts against a bust's
# The dressed bust's parts (support.props.PARTS) as the portrait's (basrelief.face.parts.PART_NAMES): its bare
# skin above the jaw (the ears, the scalp under the cap) is the face's, the cap with its peak headwear, the collar
# and the shoulders clothes.
TRUE_PART = {"face": "face", "scalp": "face", "neck": "neck", "cap": "headwear", "collar": "clothes", "hair": "hair",
             "shoulders": "clothes", "glasses": "glasses", "beard": "beard"}


def bust_parts_in_frame(parts: np.ndarray, affine: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A render's true part map (:func:`render_bust_photo`'s, -1 off the bust) as portrait-part labels (indices of
    ``PART_NAMES``, 0 the background) in the pipeline's frame, by its photo-to-frame ``affine`` (nearest pixel)."""
    import cv2

    from basrelief.face.parts import PART_NAMES
    from .props import PARTS

    table = np.array([PART_NAMES.index(TRUE_PART[name]) for name in PARTS] + [0], np.uint8)  # -1 -> background
    labels = table[np.where(np.asarray(parts) < 0, len(PARTS), parts)]
    return cv2.warpAffine(labels, np.asarray(affine, np.float64), tuple(size), flags=cv2.INTER_NEAREST,
                          borderValue=0)


def part_scores(found: np.ndarray, truth: np.ndarray, names) -> dict[str, dict[str, float]]:
    """Per part of ``names`` present in either label map: intersection over union, precision (of ``found``) and
    recall (of ``truth``)."""
    out = {}
    for k, name in enumerate(names):
        a, b = found == k, truth == k
        if not (a.any() or b.any()):
            continue
        both = float(np.sum(a & b))
        out[name] = {"iou": both / max(float(np.sum(a | b)), 1.0), "precision": both / max(float(a.sum()), 1.0),
                     "recall": both / max(float(b.sum()), 1.0)}
    return out


def located_parts(photo: np.ndarray, size: tuple[int, int] = (701, 841), region: str = "bust"):
    """The portrait's parts of ``photo`` as the pipeline finds them (its face, subject and align stages, for a
    method that takes the photo as it is), and the photo-to-frame affine."""
    from basrelief.config import PipelineConfig
    from basrelief.core.stages import StageRecorder
    from basrelief.relief.locate import locate
    from basrelief.variants import shape_method

    rgb = np.asarray(photo, np.float32)
    if rgb.ndim == 2:  # grey, as the pipeline takes it
        rgb = np.repeat(rgb[..., None], 3, axis=-1)
    cfg = PipelineConfig(size=tuple(size), region=region, method="rubbing")
    where = locate(rgb, cfg, shape_method("rubbing"),
                   StageRecorder(["face", "subject", "align"]), [])
    return where.parts, where.affine


VISOR_BAND = (2, 8)  # frame pixels from the cap's lower edge over the face: the bands either side of it


def visor_bands(cap: np.ndarray, face: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where a cap's peak lies over the eyes, in the frame: the cap's pixels with the face :data:`VISOR_BAND` rows
    below them (the peak's front), and the face's with the cap that far above (the brow under the peak, in its
    shadow), both in the middle half of the face's columns (over the eyes, not the temples)."""
    lo, hi = VISOR_BAND
    cols = np.nonzero(face)[1]
    middle = np.zeros_like(face)
    if cols.size:
        a, b = np.percentile(cols, [25, 75]).astype(int)
        middle[:, a:b + 1] = True

    def within(mask, rows):  # pixels with ``mask`` somewhere ``rows`` rows away (positive: below)
        out = np.zeros_like(mask)
        for k in rows:
            out |= np.roll(mask, -k, axis=0)
        return out

    return (middle & cap & within(face, range(lo, hi + 1)) & ~within(face, range(1, lo)),
            middle & face & within(cap, range(-hi, -lo + 1)) & ~within(cap, range(-lo + 1, 0)))


def visor_step(h: np.ndarray, valid: np.ndarray, above: np.ndarray, below: np.ndarray) -> float:
    """How far the cap stands out over the face at its edge: the median height of the cap's band less the median of
    the face's band under it (pixel units; NaN if either is empty)."""
    a, b = above & valid, below & valid
    if a.sum() < 10 or b.sum() < 10:
        return float("nan")
    return float(np.median(h[a]) - np.median(h[b]))
