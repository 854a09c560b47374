"""The portrait's parts: which part of the subject each pixel shows (face skin, hair, headwear, glasses, beard and
moustache, neck, clothes) or the background.

No part-segmentation model ships inside a package the project may install (the MediaPipe wheels carry the
person/background selfie model only; the face-parsing packages on PyPI fetch their weights at run time), so the
parts are derived from what the bundled models give: the subject's silhouette, the 468 landmarks, and the photo's
colour and texture. Every test is made in units of the face (its height, forehead landmark to chin) and in the
face's own axes (along and across the eye line), so it holds at any scale and roll; and on a crop round the head
resampled to :data:`WORK_UNIT` pixels a face height (the glasses' rings at :data:`GLASSES_UNIT`), so it costs the
same at any size.

* Skin: a colour model from patches on the cheeks and the forehead (landmark discs), robust to a patch that
  shows a fringe, a shadow or a beard. Its colour is Lab's chromaticity, ``a`` and ``b`` over ``L + 16``, which a
  shadow or a highlight on the same skin leaves alone (Lab's three coordinates scale alike with the light's
  strength); its lightness has a wide tolerance, wider towards the dark (shadows), for the same reason.
* Face: inside the landmarks' face oval (eyes, brows, lips and nostrils included), and skin elsewhere above the
  jaw (ears, a bald scalp).
* Hair and headwear: what is not skin above the jaw, within reach of the head, in pieces that meet the face's
  outline above the brows. Headwear is the part of it in a colour hair does not have (blue, green, purple, a
  saturated red), and smooth pieces that border it (a peak, a band) or that meet the forehead along one hard,
  smooth edge, staying above the eyes; the rest is hair. Unsure is hair.
* Glasses: thin dark lines in a ring round each eye (outside the eye, the brows left out), closed enough below
  the eyes, with a bridge over the nose or both outer sides: both eyes must show a rim, so a crease or a shadow
  under one eye is none.
* Beard and moustache: textured pixels darker than the skin or not of its colour, dense over an area, in the
  lower face (below the nose, round the mouth, along and just under the jaw), the lips left out; too small a
  share of the lower face is none (stubble is skin). A moustache is the upper lip, nose to mouth, where such pixels
  cover a share of each half of it (too thin a band for the beard's density test).
* Neck: skin below the jaw, under the chin, that joins the face's lower outline (bare shoulders with it);
  clothes: the rest of the subject (and whatever else it holds).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .landmarks import FACE_OVAL, LEFT_BROW, LEFT_EYE, LIPS, RIGHT_BROW, RIGHT_EYE, eye_centres
from .mask import fill_holes

#: The parts in label order: a label map holds each pixel's index into this tuple.
PART_NAMES = ("background", "face", "hair", "headwear", "glasses", "beard", "neck", "clothes")
BACKGROUND, FACE, HAIR, HEADWEAR, GLASSES, BEARD, NECK, CLOTHES = range(len(PART_NAMES))

# MediaPipe face-mesh landmarks the parts are measured from.
FOREHEAD_TOP, CHIN_POINT, SUBNASALE = 10, 152, 2
# The upper lip's outline from corner to corner, and the nose's base back from one wing to the other (MediaPipe's mesh).
UPPER_LIP_OUTLINE = (61, 185, 40, 39, 37, 0, 267, 269, 270, 409, 291)
NOSE_BASE = (327, 2, 98)
RIGHT_EYE_CORNERS, LEFT_EYE_CORNERS = (33, 133), (263, 362)
JAW_ANGLES = (172, 397)  # the gonions: where the jaw turns up towards the ears
# Skin patches: upper cheeks (under the eyes, above any beard), the cheekbones, the nose's sides and the forehead
# above the brows. The cheeks outnumber the forehead (which a fringe, a hat's peak or its shadow may cover).
SKIN_PATCHES = (50, 280, 101, 330, 117, 346, 36, 266, 151, 108, 337)
PATCH_RADIUS = 0.035  # face heights

WORK_UNIT = 128.0  # pixels a face height at which the parts are found (a crop round the head, resampled)
GLASSES_UNIT = 220.0  # and at which the rings round the eyes are searched for frames (their rims are thin)
# The crop, in face heights about the eyes' mid-point along (u) and across (v, up) the eye line: the head's reach
# (:func:`head_reach`) and the neck down to 0.9 face heights under the chin. Below it all the subject is clothes.
WORK_BOX = ((-1.1, 1.1), (-1.5, 1.8))


@dataclass(frozen=True)
class Parts:
    """A label map of the portrait's parts: ``labels`` (H, W) int8, each pixel's index into ``names``."""

    labels: np.ndarray
    names: tuple[str, ...] = PART_NAMES

    def areas(self) -> dict[str, dict[str, float]]:
        """Each part found: its pixels and its share of the subject (see :func:`part_areas`)."""
        return part_areas(self.labels, self.names)

    def over_skin(self) -> np.ndarray:
        """Where something covers the skin, bool (H, W): hair, headwear, glasses and a beard. Their shading is
        theirs, not the face's form."""
        return np.isin(self.labels, [self.names.index(n) for n in ("hair", "headwear", "glasses", "beard")])

    def moved(self, affine: np.ndarray, size: tuple[int, int]) -> "Parts":
        """The map moved into another frame of ``size = (W, H)`` by the 2x3 ``affine`` (these pixels to that
        frame's), each pixel taking the label of the nearest; background outside."""
        moved = cv2.warpAffine(self.labels.astype(np.uint8), np.asarray(affine, np.float64), tuple(size),
                               flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=BACKGROUND)
        return Parts(moved.astype(np.int8), self.names)


def part_areas(labels: np.ndarray, names: tuple[str, ...] = PART_NAMES) -> dict[str, dict[str, float]]:
    """The parts present in ``labels``, in label order: ``{name: {"pixels": n, "share": s}}``, where ``s`` is the
    part's share of the subject (every pixel not background; for the background, its share of the frame)."""
    counts = np.bincount(np.asarray(labels, np.int64).ravel().clip(0), minlength=len(names))[:len(names)]
    subject = int(counts.sum() - counts[BACKGROUND])
    out = {}
    for k, name in enumerate(names):
        if counts[k] == 0:
            continue
        whole = int(counts.sum()) if k == BACKGROUND else subject
        out[name] = {"pixels": int(counts[k]), "share": round(float(counts[k]) / max(whole, 1), 4)}
    return out


# ------------------------------------------------------------------------------------------ the face's axes

@dataclass(frozen=True)
class FaceAxes:
    """The face's own axes in a frame: ``origin`` the eyes' mid-point, ``right`` along the eye line (image
    right), ``up`` across it towards the forehead, and ``unit`` the face's height in pixels (forehead landmark to
    chin: unlike the eyes' distance it hardly shrinks when the head turns)."""

    origin: np.ndarray
    right: np.ndarray
    up: np.ndarray
    unit: float

    def coords(self, xy: np.ndarray) -> np.ndarray:
        """Points (N, 2) in pixels as (u, v) in face heights: u to the image's right, v up."""
        d = np.asarray(xy, np.float64) - self.origin
        return np.stack([d @ self.right, d @ self.up], axis=-1) / self.unit

    def pixels(self, uv: np.ndarray) -> np.ndarray:
        """(u, v) in face heights back to pixels (x, y)."""
        uv = np.asarray(uv, np.float64)
        return self.origin + self.unit * (uv[..., :1] * self.right + uv[..., 1:2] * self.up)

    def grid(self, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """(u, v) of every pixel of a frame of ``shape``, float32 (H, W) each."""
        h, w = shape
        dx = np.arange(w, dtype=np.float32)[None, :] - np.float32(self.origin[0])
        dy = np.arange(h, dtype=np.float32)[:, None] - np.float32(self.origin[1])
        s = np.float32(1.0 / self.unit)
        u = dx * np.float32(self.right[0] * s) + dy * np.float32(self.right[1] * s)
        v = dx * np.float32(self.up[0] * s) + dy * np.float32(self.up[1] * s)
        return u, v


def face_axes(points: np.ndarray) -> FaceAxes:
    """The face's axes from its landmarks (see :class:`FaceAxes`)."""
    p = np.asarray(points, np.float64)[:, :2]
    re, le = eye_centres(p)
    d = le - re
    right = d / max(float(np.hypot(*d)), 1e-9)
    up = np.array([right[1], -right[0]])  # the eye line turned towards image-up (rows grow downwards)
    unit = max(float(np.hypot(*(p[FOREHEAD_TOP] - p[CHIN_POINT]))), 1.0)
    return FaceAxes((re + le) / 2, right, up, unit)


# ------------------------------------------------------------------------------------------ small mask tools

def _polygon(points_xy: np.ndarray, shape: tuple[int, int], convex: bool = False) -> np.ndarray:
    """A filled polygon (bool (H, W)); vertices at 1/16 pixel."""
    m = np.zeros(shape, np.uint8)
    pts = np.round(np.asarray(points_xy, np.float64) * 16).astype(np.int32).reshape(-1, 1, 2)
    if convex:
        pts = cv2.convexHull(pts)
    cv2.fillPoly(m, [pts], 1, lineType=cv2.LINE_8, shift=4)
    return m.astype(bool)


def _disc(radius: float) -> np.ndarray:
    r = max(1, int(round(radius)))
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def _dilate(mask: np.ndarray, radius: float) -> np.ndarray:
    return cv2.dilate(mask.astype(np.uint8), _disc(radius)).astype(bool) if radius >= 0.5 else mask.astype(bool)


def _erode(mask: np.ndarray, radius: float) -> np.ndarray:
    return cv2.erode(mask.astype(np.uint8), _disc(radius)).astype(bool) if radius >= 0.5 else mask.astype(bool)


def _open(mask: np.ndarray, radius: float) -> np.ndarray:
    if radius < 0.5:
        return mask.astype(bool)
    return cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, _disc(radius)).astype(bool)


def _close(mask: np.ndarray, radius: float) -> np.ndarray:
    if radius < 0.5:
        return mask.astype(bool)
    return cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, _disc(radius)).astype(bool)


def _touching(mask: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """The 8-connected pieces of ``mask`` that hold a pixel of ``seeds``."""
    n, lab = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    hit = np.zeros(n, bool)
    hit[np.unique(lab[seeds & mask])] = True
    hit[0] = False
    return hit[lab]


def _without_small_pieces(mask: np.ndarray, min_area: float) -> np.ndarray:
    """``mask`` less its 8-connected pieces of fewer than ``min_area`` pixels."""
    # The labels alone, their areas counted after: OpenCV's statistics (boxes, centroids) cost twice the labelling.
    n, lab = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    keep = np.bincount(lab.ravel(), minlength=n) >= min_area
    keep[0] = False
    return keep[lab]


def _box(xy: np.ndarray, shape: tuple[int, int], margin: float = 0.0) -> tuple[int, int, int, int]:
    """The bounding box (y0, y1, x0, x1) of points grown by ``margin`` pixels, clipped to the frame."""
    h, w = shape
    lo, hi = np.min(xy, axis=0) - margin, np.max(xy, axis=0) + margin
    return (int(np.clip(np.floor(lo[1]), 0, h)), int(np.clip(np.ceil(hi[1]) + 1, 0, h)),
            int(np.clip(np.floor(lo[0]), 0, w)), int(np.clip(np.ceil(hi[0]) + 1, 0, w)))


# ------------------------------------------------------------------------------------------ colour and texture

def lab_image(rgb: np.ndarray) -> np.ndarray:
    """The photo (H, W, 3) RGB in [0, 1] in CIE Lab (float32; L in [0, 100])."""
    return cv2.cvtColor(np.ascontiguousarray(np.clip(rgb, 0, 1), np.float32), cv2.COLOR_RGB2Lab)


def chromaticity(lab: np.ndarray) -> np.ndarray:
    """(..., 2) Lab's ``a`` and ``b`` over ``L + 16``, times 100: what a shadow leaves alone (under a change of
    the light's strength, Lab's ``L + 16``, ``a`` and ``b`` all scale by its cube root)."""
    return lab[..., 1:] * (100.0 / (lab[..., :1] + 16.0))


@dataclass(frozen=True)
class SkinModel:
    """The face's skin colour: the robust mean ``chroma`` (2,) and inverse covariance ``chroma_inv`` (2, 2) of
    its :func:`chromaticity`, and its lightness ``lightness`` (median) with spread ``lightness_sd``; ``grey``
    when the photo has no colour (then only the lightness tells skin)."""

    chroma: np.ndarray
    chroma_inv: np.ndarray
    lightness: float
    lightness_sd: float
    grey: bool


CHROMA_FLOOR = 2.0  # chromaticity units: the least spread a skin model has (JPEG's chroma noise, make-up)
LIGHTNESS_FLOOR = 8.0  # L units
GREY_PHOTO = 1.5  # a photo whose a and b stay under this (99th percentile, L units) is black and white


def skin_samples(lab: np.ndarray, points: np.ndarray, unit: float) -> np.ndarray:
    """The Lab pixels (N, 3) of the skin patches (:data:`SKIN_PATCHES`, discs :data:`PATCH_RADIUS` face heights
    of ``unit`` pixels)."""
    h, w = lab.shape[:2]
    r = max(1, int(round(PATCH_RADIUS * unit)))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    inside = xx ** 2 + yy ** 2 <= r * r
    out = []
    for i in SKIN_PATCHES:
        x, y = np.round(np.asarray(points)[i, :2]).astype(int)
        ys, xs = y + yy[inside], x + xx[inside]
        ok = (ys >= 0) & (ys < h) & (xs >= 0) & (xs < w)
        out.append(lab[ys[ok], xs[ok]])
    return np.concatenate(out)


def skin_model(lab: np.ndarray, points: np.ndarray, unit: float) -> SkinModel:
    """The skin model of the face (see :class:`SkinModel`): the patches' pixels within 2.5 robust deviations
    (median absolute deviation) of their median in lightness and in chromaticity, so a patch under a fringe, a
    peak's shadow or a beard drops out, then their mean and covariance, floored at :data:`CHROMA_FLOOR`."""
    px = skin_samples(lab, points, unit).astype(np.float64)
    grey = bool(np.percentile(np.abs(lab[::4, ::4, 1:]), 99) < GREY_PHOTO)
    if len(px) < 8:
        return SkinModel(np.zeros(2), np.eye(2) / CHROMA_FLOOR ** 2, 60.0, 20.0, grey)
    feat = np.column_stack([px[:, 0], chromaticity(px)])
    med = np.median(feat, axis=0)
    mad = 1.4826 * np.median(np.abs(feat - med), axis=0)
    floor = np.array([LIGHTNESS_FLOOR, CHROMA_FLOOR, CHROMA_FLOOR]) / 2
    keep = np.all(np.abs(feat - med) <= 2.5 * np.maximum(mad, floor), axis=1)
    kept = feat[keep] if keep.sum() >= 8 else feat
    cov = np.cov(kept[:, 1:].T) + np.eye(2) * CHROMA_FLOOR ** 2
    return SkinModel(kept[:, 1:].mean(axis=0), np.linalg.inv(cov), float(np.median(kept[:, 0])),
                     max(float(np.std(kept[:, 0])), LIGHTNESS_FLOOR), grey)


CHROMA_LIMIT = 3.0  # Mahalanobis distance of a skin pixel's chromaticity (chi-square, 2 dof: 98.9 %)
# A shadowed skin pixel keeps at least this share of the lit skin's L: a cast shadow under the chin keeps about 0.4
# (measured on the renders: 28 against 73), so the neck's test takes 0.33; hair's takes half, since dark hair of
# the skin's own hue (brown) is darker than that and the skin round the forehead is seldom in so deep a shadow.
SHADOW_LIMIT = 0.33
HAIR_SHADOW_LIMIT = 0.5
LIGHT_LIMIT = 2.5  # a lit skin pixel exceeds the skin's L by at most this many of its deviations (a highlight)


def chroma_distance(lab: np.ndarray, model: SkinModel) -> np.ndarray:
    """Mahalanobis distance (H, W) float32 of each pixel's chromaticity from the skin's (0 in a grey photo)."""
    if model.grey:
        return np.zeros(lab.shape[:2], np.float32)
    d = chromaticity(lab) - model.chroma.astype(np.float32)
    m = model.chroma_inv.astype(np.float32)
    d2 = m[0, 0] * d[..., 0] ** 2 + 2 * m[0, 1] * d[..., 0] * d[..., 1] + m[1, 1] * d[..., 1] ** 2
    return np.sqrt(np.maximum(d2, 0))


def skin_likeness(lab: np.ndarray, model: SkinModel, chroma: np.ndarray | None = None,
                  shadow: float = SHADOW_LIMIT) -> tuple[np.ndarray, np.ndarray]:
    """``(skin, strict)``, bool (H, W) each: ``skin`` the skin's chromaticity (``chroma``: its
    :func:`chroma_distance`, computed when None) at any lightness from a shadow's (``shadow`` times the skin's L)
    to a highlight's; ``strict`` also within two deviations of its lightness (against what differs from skin in
    lightness only: a beard, dark hair of the skin's hue). A grey photo has lightness only, so a narrower range."""
    L = lab[..., 0]
    mu, sd = model.lightness, model.lightness_sd
    if model.grey:
        skin = (L >= mu - 2.0 * sd) & (L <= mu + 2.0 * sd)
        return skin, skin & (np.abs(L - mu) <= 1.5 * sd)
    near = (chroma_distance(lab, model) if chroma is None else chroma) <= CHROMA_LIMIT
    skin = near & (L >= shadow * mu) & (L <= mu + LIGHT_LIMIT * sd)
    return skin, skin & (np.abs(L - mu) <= 2.0 * sd)


def shadowed_skin(lab: np.ndarray, model: SkinModel, chroma: np.ndarray, fine: np.ndarray) -> np.ndarray:
    """Skin in a deep shadow, bool (H, W): the skin's chromaticity (any in a grey photo) darker than hair's shadow
    limit, and smooth: its :func:`texture` brought up to the lit skin's lightness (a shadow dims texture as it dims
    the light) under :data:`SMOOTH`. A hard side light leaves half a bald head this dark; hair of the skin's own
    hue is as dark but has strands."""
    L = lab[..., 0]
    hue = np.ones(L.shape, bool) if model.grey else chroma <= CHROMA_LIMIT
    dark = L < HAIR_SHADOW_LIMIT * model.lightness
    lifted = fine * ((model.lightness + 16.0) / (L + 16.0))
    return hue & dark & (lifted < SMOOTH)


def texture(lightness: np.ndarray, scale: float) -> np.ndarray:
    """Fine texture (H, W) float32: the local RMS, over ``2 * scale`` pixels, of the lightness's detail finer than
    ``scale`` pixels (hair strands, a beard; smooth skin, cloth and plastic have little)."""
    L = np.asarray(lightness, np.float32)
    s = max(float(scale), 0.5)
    detail = L - cv2.GaussianBlur(L, (0, 0), s)
    return np.sqrt(cv2.GaussianBlur(detail * detail, (0, 0), 2.0 * s))


# ------------------------------------------------------------------------------------------ regions from landmarks

def face_oval(points: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Inside the landmarks' face oval, bool (H, W)."""
    return _polygon(np.asarray(points)[list(FACE_OVAL), :2], shape)


def above_jaw(points: np.ndarray, axes: FaceAxes, shape: tuple[int, int]) -> np.ndarray:
    """The head's side of the jaw line, bool (H, W): the oval's lower outline from one jaw angle round the chin to
    the other, continued outwards level with the angles, and everything above it."""
    oval = list(FACE_OVAL)
    a, b = oval.index(JAW_ANGLES[1]), oval.index(JAW_ANGLES[0])  # 397 comes before 172 round the oval
    jaw = axes.coords(np.asarray(points, np.float64)[oval[a:b + 1], :2])  # image-right angle, chin, image-left one
    far = 20.0  # face heights: off any frame
    outline = np.vstack([[[far, jaw[0, 1]]], jaw, [[-far, jaw[-1, 1]], [-far, far], [far, far]]])
    return _polygon(axes.pixels(outline), shape)


def head_reach(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Where a head's hair or hat can be, bool (H, W) from the face coordinates ``u``, ``v``: an ellipse 1.9 face
    heights wide and 2.5 tall round a point half a face height above the eyes (big hair, a top hat's crown)."""
    return (u / 0.95) ** 2 + ((v - 0.5) / 1.25) ** 2 <= 1.0


NECK_REACH = ((0.45, 0.0), (1.1, 0.6))  # (half-width, face heights under the chin): a neck, widening to shoulders


def neck_reach(points: np.ndarray, axes: FaceAxes, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Where a bare neck (and lower down bare shoulders) can be, bool (H, W): under the chin, :data:`NECK_REACH`
    wide, not beside the face (a hand or a camera held to it is no neck)."""
    cu, cv = axes.coords(np.asarray(points, np.float64)[CHIN_POINT:CHIN_POINT + 1, :2])[0]
    (w0, _), (w1, d1) = NECK_REACH
    depth = np.clip((cv + 0.3 - v) / d1, 0.0, 1.0)
    return (v <= cv + 0.3) & (np.abs(u - cu) <= w0 + (w1 - w0) * depth)


def lips_region(points: np.ndarray, shape: tuple[int, int], grow: float) -> np.ndarray:
    """The mouth (its outer lip contour's hull, teeth and all), grown by ``grow`` pixels."""
    return _dilate(_polygon(np.asarray(points)[list(LIPS), :2], shape, convex=True), grow)


# ------------------------------------------------------------------------------------------ glasses

RIM_LINE = 0.05  # face heights: the widest line (a rim seen from the front) the dark-line filter keeps
RIM_CONTRAST = 8.0  # L units: a rim at least this much darker than what is round it
RIM_BAND = (0.6, 1.45)  # the ring round an eye, in eye widths from its centre (lenses a quarter wider than tall)
RIM_SECTORS = 24
LOWER_RIM, SIDE_RIM = 0.6, 0.5  # shares of the ring's lower sectors, and of its outer side's, holding a line
BRIDGE_SHARE = 0.5  # share of the columns across the nose's bridge holding a line
RIM_ARC = 0.4  # eye widths: the least extent of a piece of a rim


def dark_lines(lightness: np.ndarray, width: float) -> np.ndarray:
    """How much darker (L units, float32) each pixel is than a disc ``width`` pixels wide round it allows: the
    morphological black-hat, which keeps lines and dots thinner than ``width`` (a frame's rim, a lash) and drops
    broad shading (a socket's shadow)."""
    return cv2.morphologyEx(np.asarray(lightness, np.float32), cv2.MORPH_BLACKHAT, _disc(width / 2))


def _ring_cover(lines: np.ndarray, blocked: np.ndarray, centre: np.ndarray, width: float, axes: FaceAxes,
                outer_sign: float) -> tuple[float, float, np.ndarray]:
    """For one eye (``centre``, ``width`` pixels corner to corner): the shares of its ring's lower sectors and of
    its outer sectors that hold a line pixel, and the ring's line pixels. Sectors wholly ``blocked`` (the brows)
    are left out of the counts."""
    h, w = lines.shape
    u, v = axes.grid((h, w))
    c = axes.coords(centre[None])[0]
    du, dv = (u - c[0]) * (axes.unit / width), (v - c[1]) * (axes.unit / width)
    rho = np.hypot(du, dv / 0.8)
    band = (rho >= RIM_BAND[0]) & (rho <= RIM_BAND[1]) & ~blocked
    hit = band & lines
    sector = ((np.arctan2(dv, du * outer_sign) + np.pi) / (2 * np.pi) * RIM_SECTORS).astype(int) % RIM_SECTORS
    has = np.bincount(sector[hit], minlength=RIM_SECTORS) > 0
    open_ = np.bincount(sector[band], minlength=RIM_SECTORS) > 0
    angle = (np.arange(RIM_SECTORS) + 0.5) / RIM_SECTORS * 2 * np.pi - np.pi
    lower = open_ & (np.sin(angle) < -0.35)
    outer = open_ & (np.cos(angle) > 0.5)
    share = lambda sel: float(has[sel].mean()) if sel.any() else 0.0  # noqa: E731
    return share(lower), share(outer), hit


def _bridge(lines: np.ndarray, points: np.ndarray, axes: FaceAxes) -> tuple[float, np.ndarray]:
    """The share of the columns of the middle half between the eyes' inner corners that hold a line between the
    corners' level and a fifth of a face height above it (a frame's bridge over the nose), and those pixels."""
    u, v = axes.grid(lines.shape)
    inner = axes.coords(np.asarray(points, np.float64)[[RIGHT_EYE_CORNERS[1], LEFT_EYE_CORNERS[1]], :2])
    u0, u1 = np.sort(inner[:, 0])
    mid, half = (u0 + u1) / 2, (u1 - u0) / 4
    v0 = float(inner[:, 1].mean()) - 0.03
    inside = (np.abs(u - mid) <= half) & (v >= v0) & (v <= v0 + 0.2)
    hit = inside & lines
    cols = np.clip(((u - (mid - half)) / (2 * half) * 16).astype(int), 0, 15)
    return float((np.bincount(cols[hit], minlength=16) > 0).mean()), hit


def glasses_mask(lightness: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Spectacle frames, bool (H, W), in a picture of the eyes (``lightness``, L units; the face's landmarks
    ``points`` in its pixels): dark lines (:func:`dark_lines`) in a ring round each eye, the eyes themselves and
    the brows left out. Found only when both rings are closed enough below the eyes (:data:`LOWER_RIM`) and the
    bridge over the nose holds a line or both rings' outer sides do (:data:`SIDE_RIM`): a crease or a shadow
    under the eyes is no frame. Rimless glasses are not found."""
    shape = lightness.shape
    p = np.asarray(points, np.float64)[:, :2]
    axes = face_axes(p)
    dark = dark_lines(lightness, RIM_LINE * axes.unit)
    lines = dark > max(RIM_CONTRAST, 3.0 * 1.4826 * float(np.median(dark)))
    # The eyes (lashes, lids, the iris) and the brows (dark lines above the eyes) are no frame.
    eyes = _polygon(p[list(RIGHT_EYE)], shape, convex=True) | _polygon(p[list(LEFT_EYE)], shape, convex=True)
    brows = _polygon(p[list(RIGHT_BROW)], shape, convex=True) | _polygon(p[list(LEFT_BROW)], shape, convex=True)
    blocked = _dilate(eyes | brows, 0.03 * axes.unit)
    found, sides, widths = np.zeros(shape, bool), [], []
    for eye, corners, sign in ((RIGHT_EYE, RIGHT_EYE_CORNERS, -1.0), (LEFT_EYE, LEFT_EYE_CORNERS, 1.0)):
        width = float(np.hypot(*(p[corners[0]] - p[corners[1]])))
        lower, outer, px = _ring_cover(lines, blocked, p[list(eye)].mean(axis=0), width, axes, sign)
        sides.append((lower, outer))
        widths.append(width)
        found |= px
    bridge, bridge_px = _bridge(lines, p, axes)
    rings = all(lower >= LOWER_RIM for lower, _ in sides)
    sided = all(outer >= SIDE_RIM for _, outer in sides)
    if not (rings and (bridge >= BRIDGE_SHARE or sided)):
        return np.zeros(shape, bool)
    # The rims as lines: the ring's line pixels in pieces as long as a rim's arc (:data:`RIM_ARC`: not a
    # lash, a crease at the eye's corner, a strand of hair at the temple), slightly widened.
    n, pieces, stats, _ = cv2.connectedComponentsWithStats((found | bridge_px).astype(np.uint8), connectivity=8)
    long = np.hypot(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]) >= RIM_ARC * float(np.mean(widths))
    long[0] = False
    return _dilate(long[pieces], 0.005 * axes.unit)


# ------------------------------------------------------------------------------------------ beard and moustache

BEARD_TEXTURE = 2.0  # L units of fine texture (:func:`texture`) above which a pixel may be a beard's
BEARD_DARKER = 1.5  # or this many of the skin's lightness deviations darker than it, with half that texture
BEARD_DENSITY = 0.6  # share of such pixels round a pixel (a disc of 0.03 face heights) that makes it a beard's
MOUSTACHE_SHARE = 0.3  # share of each half of the upper lip holding beard-like pixels that makes a moustache
BEARD_SHARE = 0.08  # share of the lower face a beard or moustache must cover to be one (stubble is skin)


def lower_face(points: np.ndarray, axes: FaceAxes, oval: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Where a beard or moustache grows, bool (H, W): the face oval below the nose's base, grown by a tenth of a
    face height (along and under the jaw)."""
    base = float(axes.coords(np.asarray(points, np.float64)[SUBNASALE:SUBNASALE + 1, :2])[0, 1])
    return _dilate(oval, 0.1 * axes.unit) & (v <= base + 0.02)


def beard_mask(lab: np.ndarray, model: SkinModel, strict_skin: np.ndarray, fine: np.ndarray, points: np.ndarray,
               unit: float, zone: np.ndarray, oval: np.ndarray) -> np.ndarray:
    """A beard or moustache, bool (H, W): in ``zone`` (:func:`lower_face`), the mouth left out, pixels that are not
    skin (``strict_skin``) and textured (``fine`` above :data:`BEARD_TEXTURE`, or darker than the skin), dense
    (:data:`BEARD_DENSITY`) over a disc; none unless they cover :data:`BEARD_SHARE` of the zone's part in the
    face ``oval``."""
    shape = zone.shape
    where = zone & ~lips_region(points, shape, 0.03 * unit)
    darker = lab[..., 0] < model.lightness - BEARD_DARKER * model.lightness_sd
    like = ~strict_skin & ((fine > BEARD_TEXTURE) | (darker & (fine > 0.5 * BEARD_TEXTURE)))
    seed = where & like
    moustache = moustache_mask(like, points, zone)
    r = 0.03 * unit
    k = _disc(r).astype(np.float32)
    density = cv2.filter2D(seed.astype(np.float32), -1, k / k.sum(), borderType=cv2.BORDER_CONSTANT)
    beard = _open(where & (density >= BEARD_DENSITY), 0.5 * r)
    beard = _without_small_pieces(beard, 0.01 * where.sum())
    # Most of a beard is on the face: what lies under the jaw (a collar, a dark coat, the jaw's shadow) is one only
    # where it grows on from the face's own.
    on_face = beard & oval
    if on_face.sum() < BEARD_SHARE * max(int((where & oval).sum()), 1) or not _beard_like(on_face, points, unit,
                                                                                           where & oval):
        return moustache
    return _touching(beard, on_face) | moustache


def upper_lip(points: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Where a moustache grows, bool (H, W): between the nose's base (its wings and the subnasale) and the upper lip's
    outline, corner to corner, the lips themselves left out."""
    p = np.asarray(points, np.float64)[:, :2]
    outline = p[list(UPPER_LIP_OUTLINE) + list(NOSE_BASE)]
    return _polygon(outline, shape) & ~_polygon(p[list(LIPS)], shape, convex=True)


def moustache_mask(like: np.ndarray, points: np.ndarray, zone: np.ndarray) -> np.ndarray:
    """A moustache, bool (H, W): the upper lip (:func:`upper_lip`, within ``zone``) when beard-like pixels (``like``:
    not skin, and textured or dark) cover :data:`MOUSTACHE_SHARE` of it on both sides of the philtrum; the band is
    too thin for the beard's density test, which a disc of 0.03 face heights, the mouth grown by as much left out,
    cannot pass there."""
    band = upper_lip(points, zone.shape) & zone
    if band.sum() < 16:
        return np.zeros(zone.shape, bool)
    mid = float(np.asarray(points, np.float64)[SUBNASALE, 0])
    cols = np.arange(zone.shape[1])[None, :]
    halves = [band & (cols < mid), band & (cols >= mid)]
    if min(h.sum() for h in halves) < 8 or min(like[h].mean() for h in halves) < MOUSTACHE_SHARE:
        return np.zeros(zone.shape, bool)
    return band


def _beard_like(beard: np.ndarray, points: np.ndarray, unit: float, grows: np.ndarray) -> bool:
    """Whether ``beard`` lies as a beard or a moustache does on the face where one ``grows`` (the lower face, the
    mouth left out): over the middle of the chin or of the upper lip (half of such pixels of a disc of a twentieth
    of a face height there, at one of two places on the chin), and on both sides of the face's midline (the lesser
    side's share of where a beard grows on it at least a third of the greater's: shares, so that a face turned away,
    which shows less of one side, does not fail). A shadow under one side of the jaw, a hand, a scarf held to the
    chin are not."""
    p = np.asarray(points, np.float64)[:, :2]
    h, w = beard.shape
    r = max(1, int(round(0.05 * unit)))
    yy, xx = np.mgrid[0:h, 0:w]
    covered = []
    # the chin below the lip (half and three quarters of the way from the lower lip's landmark to the chin's: the
    # landmark model may put an open mouth's lower lip low), the philtrum
    lip, chin = p[17], p[CHIN_POINT]
    for centre in (0.5 * lip + 0.5 * chin, 0.25 * lip + 0.75 * chin, (p[SUBNASALE] + p[0]) / 2):
        disc = ((xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= r * r) & grows
        covered.append(beard[disc].mean() if disc.any() else 0.0)
    if max(covered) < 0.5:
        return False
    # The midline through the nose's base and the chin: which side of it each pixel is on.
    a, b = p[SUBNASALE], p[CHIN_POINT]
    side = (b[0] - a[0]) * (yy - a[1]) - (b[1] - a[1]) * (xx - a[0])
    shares = [beard[grows & half].sum() / max(int((grows & half).sum()), 1) for half in (side > 0, side < 0)]
    return min(shares) >= max(shares) / 3


# ------------------------------------------------------------------------------------------ hair and headwear

HAIR_HUES = (15.0, 110.0)  # degrees of Lab hue: reds, browns and blonds (black, grey and white hair have no hue)
HUED = 25.0  # chromaticity (:func:`chromaticity`'s magnitude) above which a colour has a hue: a navy cap in shadow
HAIR_CHROMA = 45.0  # Lab chroma above which no hair is (a bright red or orange)
HEADWEAR_AREA = 0.03  # face heights squared: the least headwear there is
SMOOTH = 1.2  # L units of fine texture under which cloth, felt or plastic is smooth (hair is not)


def not_hair_colour(lab: np.ndarray) -> np.ndarray:
    """Colours no hair has, bool (...) of Lab pixels (..., 3): a hue outside :data:`HAIR_HUES` (blue, green,
    purple, pink), or more chroma than any hair (:data:`HAIR_CHROMA`). Hue is judged by chromaticity, so a dark navy
    has one; the ``chroma > 3`` floor keeps the near-black pixels' noise out."""
    a, b = lab[..., 1], lab[..., 2]
    chroma = np.hypot(a, b)
    hued = chroma * (100.0 / (lab[..., 0] + 16.0)) > HUED
    hue = np.degrees(np.arctan2(b, a)) % 360.0
    off_hue = (hue < HAIR_HUES[0]) | (hue > HAIR_HUES[1])
    return (hued & off_hue & (chroma > 3.0)) | (chroma > HAIR_CHROMA)


def hair_and_headwear(lab: np.ndarray, skin: np.ndarray, fine: np.ndarray, candidates: np.ndarray,
                      rim: np.ndarray, u: np.ndarray, v: np.ndarray, unit: float) -> tuple[np.ndarray, np.ndarray]:
    """``(hair, headwear)``, bool (H, W) each: of the ``candidates`` (the subject above the jaw that is neither
    skin nor the face below the brows), the pieces that meet ``rim`` (the face's outline above the brows), split
    by colour and texture (see the module's docstring). ``skin`` is the skin at hair's shadow limit, ``fine``
    the :func:`texture`, ``u`` and ``v`` the face coordinates, ``unit`` pixels a face height."""
    head = _touching(_open(candidates, 0.01 * unit), rim)
    area = HEADWEAR_AREA * unit ** 2
    off_colour = np.zeros_like(head)
    off_colour[head] = not_hair_colour(lab[head])
    headwear = _without_small_pieces(_open(off_colour, 0.01 * unit), area)
    # The rest is hair unless a piece of it is smooth and either crosses the forehead beside the coloured
    # headwear (a peak, a band: hair under a hat shows at the sides) or meets the forehead along one hard, smooth
    # edge without coming down beside the face below the eyes (a brim, a helmet's rim; hair that frames the face
    # comes down the temples).
    n, pieces, stats, _ = cv2.connectedComponentsWithStats((head & ~headwear).astype(np.uint8), connectivity=8)
    near_hat = _dilate(headwear, 0.02 * unit)
    beside_face = (np.abs(u) > 0.3) & (v < 0.0)
    middle = np.abs(u) <= 0.25
    found = headwear.copy()
    for k in range(1, n):  # a loop over the pieces (a few); each test is vectorised
        size = stats[k, cv2.CC_STAT_AREA]
        piece = pieces == k
        if size < 0.2 * area:  # a sliver: the headwear's own edge (its colour blended with the background's), or hair
            if (piece & near_hat).any():
                found |= piece
            continue
        if float(np.median(fine[piece])) >= SMOOTH:
            continue
        if (piece & near_hat).any():
            hat_part = _crosses(piece & middle, u) >= 0.6
        else:
            framing = np.sum(piece & beside_face) > 0.05 * size
            hat_part = not framing and _hard_edge(piece, skin, lab[..., 0], u, v, unit)
        if hat_part:
            found |= piece
    return head & ~found, found


def _crosses(mask: np.ndarray, u: np.ndarray, columns: int = 20) -> float:
    """The share of ``columns`` bins of ``u`` across the face's middle (a quarter face height either side of the
    midline) that hold a pixel of ``mask``."""
    bins = np.clip(((u[mask] + 0.25) / 0.5 * columns).astype(int), 0, columns - 1)
    return float((np.bincount(bins, minlength=columns) > 0).mean())


def _hard_edge(piece: np.ndarray, skin: np.ndarray, lightness: np.ndarray, u: np.ndarray, v: np.ndarray,
               unit: float) -> bool:
    """Whether ``piece`` meets the forehead's skin along one hard, smooth edge across the face's middle, as a
    hat's brim does: in the columns within a quarter face height of the midline, skin lies just under its lowest
    pixel in 80 % of them, that edge fits a parabola within 0.02 face heights, and it steps by 20 L units."""
    ys, xs = np.nonzero(piece & (np.abs(u) <= 0.25))
    if len(ys) < 20:
        return False
    col = np.round(u[ys, xs] * 40).astype(int)
    order = np.lexsort((v[ys, xs], col))  # by column, then lowest first
    col, ys, xs = col[order], ys[order], xs[order]
    first = np.r_[True, col[1:] != col[:-1]]
    col, ys, xs = col[first], ys[first], xs[first]
    if len(col) < 12:
        return False
    h, w = skin.shape
    by = np.clip(ys + max(1, round(0.03 * unit)), 0, h - 1)  # just under the edge (the crop is upright)
    on_skin = skin[by, xs]
    if on_skin.mean() < 0.8:
        return False
    edge = v[ys, xs]
    fit = np.polyval(np.polyfit(col / 40.0, edge, 2), col / 40.0)
    jump = np.median(np.abs(lightness[by, xs] - lightness[ys, xs]))
    return bool(np.sqrt(np.mean((edge - fit) ** 2)) <= 0.02 and jump >= 20.0)


# ------------------------------------------------------------------------------------------ the whole map

def _labels(rgb: np.ndarray, points: np.ndarray, silhouette: np.ndarray, texture_scale: float) -> np.ndarray:
    """The label map (H, W) int8 of a crop round the head (see :func:`face_parts`), but for the glasses."""
    shape = rgb.shape[:2]
    p = np.asarray(points, np.float64)
    axes = face_axes(p)
    u, v = axes.grid(shape)
    lab = lab_image(rgb)
    model = skin_model(lab, p, axes.unit)
    chroma = chroma_distance(lab, model)
    skin, strict = skin_likeness(lab, model, chroma)
    fine = texture(lab[..., 0], texture_scale)
    oval = face_oval(p, shape)
    head_side = above_jaw(p, axes, shape)
    sil = silhouette
    labels = np.where(sil, CLOTHES, BACKGROUND).astype(np.int8)
    # The neck: skin below the jaw, under the chin, joined to the face's lower outline.
    below = sil & ~head_side & ~oval & neck_reach(p, axes, u, v)
    jaw_band = _dilate(oval, 0.03 * axes.unit) & ~head_side
    neck = _touching(_open(below & skin, 0.01 * axes.unit), jaw_band)
    # Its speckles (a shadow's pixels that fail the skin's test) are its too: closed over, within reach.
    labels[sil & below & (fill_holes(neck) | _close(neck, 0.02 * axes.unit))] = NECK
    # The face: the oval, and skin above the jaw joined to it (the ears, a bald scalp; not the pale rim where the
    # hair's outline blends into a light background).
    # Opened, so that no thread of skin-like pixels leads into the hair's pale highlights; an ear, which in a turned
    # head the hair may part from the oval, is a piece of skin of its size beside the face at the ear's height.
    bare = sil & head_side & skin & ~oval
    joined = _touching(_open(bare, 0.015 * axes.unit), _dilate(oval, 2))
    ears = _without_small_pieces(bare & (v < 0.15) & (v > -0.45), 0.005 * axes.unit ** 2)
    labels[sil & (oval | joined | ears)] = FACE
    # Hair and headwear: not skin, above the jaw, within the head's reach; over the oval only above the brows.
    brow_v = float(axes.coords(p[list(LEFT_BROW + RIGHT_BROW), :2])[:, 1].max())
    upper = v > brow_v + 0.03
    hair_skin = skin_likeness(lab, model, chroma, HAIR_SHADOW_LIMIT)[0] | shadowed_skin(lab, model, chroma, fine)
    reach = sil & head_side & head_reach(u, v)
    candidates = reach & ~hair_skin & (~oval | upper)
    grow = max(1.0, 0.04 * axes.unit)
    rim = _dilate(oval, grow) & ~_erode(oval, grow) & upper
    hair, headwear = hair_and_headwear(lab, hair_skin, fine, candidates, rim, u, v, axes.unit)
    # A peak or a fringe may come down over the forehead to the brows: what is not skin (a shadow under the peak is)
    # between the brows' top and the eyes, joined to it, is its too; the brows themselves are the face's.
    brows = _polygon(p[list(RIGHT_BROW)], shape, convex=True) | _polygon(p[list(LEFT_BROW)], shape, convex=True)
    low = sil & oval & ~upper & (v > 0.05) & ~skin & ~_dilate(brows, 0.02 * axes.unit)
    for mask in (headwear, hair):
        mask |= _touching(low | mask, mask) & low
    # Their small holes (a highlight of the skin's colour, inside the oval too) are theirs, an ear is not a hole; and
    # so is what is left of the head beside them (their ragged edges, a pale highlight that is neither skin nor dark).
    for part, mask in ((HAIR, hair), (HEADWEAR, headwear)):
        if mask.any():
            holes = fill_holes(mask) & ~mask  # small: a fleck of skin's colour in a fringe is the fringe's too
            holes &= ~_without_small_pieces(holes, 0.005 * axes.unit ** 2)
            # and what is neither skin nor anything else inside the part's outline, or in a notch of it, at any size:
            # a highlight on the crown (the astronaut's bob left a pit in its mass there)
            holes |= fill_holes(_close(mask, 0.06 * axes.unit)) & ~mask & ~oval & (labels == CLOTHES)
            edge = _dilate(mask, 0.05 * axes.unit) & reach & ~oval & (labels == CLOTHES)
            labels[mask | holes | edge] = part
    labels[beard_mask(lab, model, strict, fine, p, axes.unit, lower_face(p, axes, oval, v) & sil, oval)] = BEARD
    return labels


def _crop_scales(box: tuple[int, int, int, int], scale: float) -> tuple[tuple[int, int], np.ndarray]:
    """The size (w, h) of ``img[box]`` resampled by about ``scale``, and the 2x3 affine from the photo's pixels to
    the resampled crop's (pixel centres; each axis scaled exactly, as the resampling does)."""
    y0, y1, x0, x1 = box
    size = (max(1, round((x1 - x0) * scale)), max(1, round((y1 - y0) * scale)))
    sx, sy = size[0] / (x1 - x0), size[1] / (y1 - y0)
    return size, np.array([[sx, 0.0, (0.5 - x0) * sx - 0.5], [0.0, sy, (0.5 - y0) * sy - 0.5]])


def _resampled(img: np.ndarray, box: tuple[int, int, int, int], size: tuple[int, int]) -> np.ndarray:
    """``img[box]`` resampled to ``size`` (w, h), area-averaged when shrinking (a bool mask as float32)."""
    y0, y1, x0, x1 = box
    crop = np.ascontiguousarray(img[y0:y1, x0:x1], np.float32)
    if size == (x1 - x0, y1 - y0):
        return crop
    return cv2.resize(crop, size, interpolation=cv2.INTER_AREA if size[0] < x1 - x0 else cv2.INTER_LINEAR)


def _moved(points: np.ndarray, affine: np.ndarray) -> np.ndarray:
    return np.asarray(points, np.float64)[:, :2] @ affine[:, :2].T + affine[:, 2]


def _into(labels: np.ndarray, crop_to_out: np.ndarray, size: tuple[int, int], outside: int) -> np.ndarray:
    """A crop's label map (uint8) brought into the output frame of ``size`` (w, h) by ``crop_to_out``, each pixel
    the nearest label, ``outside`` off the crop."""
    return cv2.warpAffine(labels.astype(np.uint8), crop_to_out, size, flags=cv2.INTER_NEAREST,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=outside)


def _compose(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """The 2x3 affine ``outer`` after ``inner``."""
    o, i = np.vstack([outer, [0, 0, 1]]), np.vstack([inner, [0, 0, 1]])
    return (o @ i)[:2]


def _inverse(affine: np.ndarray) -> np.ndarray:
    return cv2.invertAffineTransform(np.asarray(affine, np.float64))


def _work_box(axes: FaceAxes, shape: tuple[int, int]) -> tuple[int, int, int, int]:
    (u0, u1), (v0, v1) = WORK_BOX
    corners = axes.pixels(np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]]))
    return _box(corners, shape, 1.0)


def face_parts(rgb: np.ndarray, points: np.ndarray, silhouette: np.ndarray | None = None, *,
               magnification: float = 1.0, frame: tuple[np.ndarray, tuple[int, int]] | None = None,
               spectacles: Spectacles | None | bool = False) -> Parts:
    """The portrait's parts (:class:`Parts`) of a photo ``rgb`` (H, W, 3) in [0, 1] (grey (H, W) accepted) whose
    face has the 468 landmarks ``points`` (in its pixels), within the subject's ``silhouette`` (bool (H, W);
    None: the whole photo is the subject). ``magnification``: how many of ``rgb``'s pixels one pixel of the photo
    it was resampled from became: texture finer than that is not the photo's. ``frame = (affine, (W, H))``: the
    map in that frame (the photo's pixels moved by the 2x3 ``affine``, as the working frame's are) instead of the
    photo's pixels.

    Found on a crop round the head and neck (:data:`WORK_BOX`) at :data:`WORK_UNIT` pixels a face height (the
    glasses on one round the eyes at :data:`GLASSES_UNIT`), its labels then brought into the output's pixels (the
    nearest) and cut by the silhouette there; the subject outside the crop is clothes. Later labels win over earlier
    ones: clothes, neck, face, hair, headwear, beard, glasses. ``spectacles``: :func:`find_spectacles` of this photo
    and these points when the caller has it (None: none found), else False: looked for here."""
    img = np.asarray(rgb, np.float32)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=-1)
    shape = img.shape[:2]
    sil = np.ones(shape, bool) if silhouette is None else np.asarray(silhouette, bool)
    p = np.asarray(points, np.float64)[:, :2]
    axes = face_axes(p)
    to_out, size = (np.eye(2, 3), shape[::-1]) if frame is None else (np.asarray(frame[0], np.float64), tuple(frame[1]))
    out_sil = sil if frame is None else _into(sil, to_out, size, 0).astype(bool)
    labels = np.where(out_sil, CLOTHES, BACKGROUND).astype(np.int8)
    box = _work_box(axes, shape)
    if box[1] - box[0] < 8 or box[3] - box[2] < 8:
        return Parts(labels)
    crop_size, to_crop = _crop_scales(box, min(1.0, WORK_UNIT / axes.unit))
    small = _resampled(img, box, crop_size)
    # The silhouette a little wider at the crop's scale: brought back, the photo's own silhouette cuts it.
    small_sil = _resampled(sil, box, crop_size) > 0.25
    texture_scale = max(0.006 * WORK_UNIT, 0.8 * float(magnification) * to_crop[0, 0])
    found = _labels(small, _moved(p, to_crop), small_sil, texture_scale)
    back = _into(found, _compose(to_out, _inverse(to_crop)), size, 255)  # 255: off the crop
    inside = out_sil & (back != 255) & (back != BACKGROUND)
    labels[inside] = back[inside]
    if spectacles is False:
        spectacles = find_spectacles(img, p)
    if spectacles is not None:
        labels[spectacles.in_frame(to_out, size) & out_sil] = GLASSES
    return Parts(labels)


@dataclass(frozen=True)
class Spectacles:
    """Glasses found on a photo (:func:`find_spectacles`): their frames' pixels ``found`` (bool) on a crop round the
    eyes, and ``to_crop``, the 2x3 affine from the photo's pixels to the crop's."""

    found: np.ndarray
    to_crop: np.ndarray

    def in_frame(self, to_out: np.ndarray, size: tuple[int, int]) -> np.ndarray:
        """The frames' pixels in an output frame of ``size`` (w, h), ``to_out`` the photo's pixels to its."""
        return _into(self.found, _compose(to_out, _inverse(self.to_crop)), size, 0).astype(bool)


def find_spectacles(rgb: np.ndarray, points: np.ndarray) -> Spectacles | None:
    """:func:`glasses_mask` of a photo ``rgb`` (H, W, 3) in [0, 1] whose face has the landmarks ``points`` (its
    pixels), on a crop round the eyes at :data:`GLASSES_UNIT` pixels a face height; None where it finds none. A
    few milliseconds: the face's fit asks it before the parts are found (the landmark model's points of the eyes and
    brows move onto the rims, :func:`~basrelief.prior.fit.fit_face`'s ``glasses``)."""
    img = np.asarray(rgb, np.float32)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=-1)
    p = np.asarray(points, np.float64)[:, :2]
    axes = face_axes(p)
    box = _box(p[list(RIGHT_EYE + LEFT_EYE + RIGHT_BROW + LEFT_BROW)], img.shape[:2], 0.3 * axes.unit)
    if box[1] - box[0] < 8 or box[3] - box[2] < 8:
        return None
    crop_size, to_crop = _crop_scales(box, min(1.0, GLASSES_UNIT / axes.unit))
    found = glasses_mask(lab_image(_resampled(img, box, crop_size))[..., 0], _moved(p, to_crop))
    return Spectacles(found, to_crop) if found.any() else None
