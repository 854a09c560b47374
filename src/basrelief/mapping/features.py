"""Per-pixel input features of the learned mapping: the intensities in a neighbourhood of each pixel.

Wu et al. (paper section 3.1) learn the map "under the assumption that the intensity of each
foreground pixel in the bas-relief image is determined by the intensities in a neighborhood around
the same pixel in the corresponding 3D model image". The neighbourhood here is the full-resolution
``(2r+1)^2`` window, optionally followed by a coarser context: a ``(2R+1)^2`` grid of samples ``step``
pixels apart on a Gaussian-blurred copy of the image (the relief compression of Sun et al. works on
windows of 16-128 pixels, far wider than a 9x9 window sees) and the same grid on the blurred mask
(so the network knows where the silhouette is).

Background pixels are never looked at as they are: before windowing they are filled by a smooth
extension of the foreground (normalised convolution), so what lies outside the face - black in a
render, a wall in a photograph - does not change the prediction inside it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import hashlib
import threading

import cv2
import numpy as np

from ..core.errors import ConfigError


@dataclass(frozen=True)
class FeatureSpec:
    """Which neighbourhood a network reads; stored with its weights so inference matches training.

    ``radius``: the full-resolution window is ``(2*radius+1)^2``.
    ``coarse_radius``: the coarse grid is ``(2*coarse_radius+1)^2`` samples (0 = no coarse context).
    ``coarse_step``: pixels between coarse samples; the image is blurred with sigma ``coarse_step/2`` first.
    ``mask_context``: also read the blurred mask on the coarse grid.
    """

    radius: int = 3
    coarse_radius: int = 0
    coarse_step: int = 6
    mask_context: bool = False

    def __post_init__(self):
        if not (isinstance(self.radius, (int, np.integer)) and 0 <= self.radius <= 15):
            raise ConfigError(f"neighbourhood radius must be an integer in 0..15, got {self.radius!r}")
        if not (0 <= self.coarse_radius <= 10):
            raise ConfigError(f"coarse radius must be in 0..10, got {self.coarse_radius!r}")
        if not (1 <= self.coarse_step <= 64):
            raise ConfigError(f"coarse step must be in 1..64, got {self.coarse_step!r}")

    @property
    def n_features(self) -> int:
        k = (2 * self.radius + 1) ** 2
        if self.coarse_radius > 0:
            k += (2 * self.coarse_radius + 1) ** 2 * (2 if self.mask_context else 1)
        return k

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "FeatureSpec":
        return cls(radius=int(d["radius"]), coarse_radius=int(d.get("coarse_radius", 0)),
                   coarse_step=int(d.get("coarse_step", 6)), mask_context=bool(d.get("mask_context", False)))


def _check_inputs(image: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    image = np.asarray(image, dtype=np.float32)
    mask = np.asarray(mask, dtype=bool)
    if image.ndim != 2:
        raise ConfigError(f"the mapping reads a grey image (H, W), got shape {image.shape}")
    if mask.shape != image.shape:
        raise ConfigError(f"mask shape {mask.shape} does not match image shape {image.shape}")
    if not np.all(np.isfinite(image)):
        raise ConfigError("the image holds NaN or infinite values")
    return image, mask


def fill_background(image: np.ndarray, mask: np.ndarray, sigma: float = 4.0) -> np.ndarray:
    """``image`` with background pixels replaced by a smooth extension of the foreground.

    Normalised convolution at ``sigma`` then at 8x ``sigma``; what neither reaches gets the
    foreground mean. Foreground pixels are returned unchanged. The wide pass runs on a grid a
    quarter the size (:func:`_wide_fill`): it is the same smooth field to within a few thousandths
    and a twentieth of the work.
    """
    image, mask = _check_inputs(image, mask)
    out = image.copy()
    if mask.all():
        return out
    if not mask.any():
        return np.zeros_like(out)
    fg = image * mask.astype(np.float32)
    todo = ~mask
    num = cv2.GaussianBlur(fg, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)
    den = _blurred_mask(mask, sigma, cv2.BORDER_REFLECT)
    # Divisions written in place where wanted, rather than gathered and scattered through boolean indexing: the same
    # quotients, in two passes over the frame fewer each.
    ok = todo & (den > 1e-3)
    np.divide(num, den, out=out, where=ok)
    todo &= ~ok
    if todo.any():
        num, den = _wide_fill(fg, mask, 8.0 * sigma)
        ok = todo & (den > 1e-3)
        np.divide(num, den, out=out, where=ok)
        todo &= ~ok
    if todo.any():  # the foreground's mean (a gather of every foreground pixel) only where it is wanted
        np.copyto(out, np.float32(image[mask].mean()), where=todo)
    return out


_WIDE_FACTOR = 4  # the wide pass's grid is this many times coarser


def _wide_fill(fg: np.ndarray, mask: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of the normalised convolution at a wide ``sigma``, at full size.

    Both are area-averaged onto a grid :data:`_WIDE_FACTOR` times coarser, blurred there at
    ``sigma / factor`` and bilinearly enlarged back: a Gaussian that wide has nothing left at the
    scale of the coarse grid, so nothing is lost but the cost of a 190-pixel kernel at full size.
    """
    h, w = fg.shape
    k = _WIDE_FACTOR
    if min(h, w) < 16 * k:
        num = cv2.GaussianBlur(fg, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)
        return num, _blurred_mask(mask, sigma, cv2.BORDER_REFLECT)
    small = (max(1, round(w / k)), max(1, round(h / k)))  # OpenCV's (width, height)

    def shrink_blur_grow(plane: np.ndarray) -> np.ndarray:
        low = cv2.resize(plane, small, interpolation=cv2.INTER_AREA)
        low = cv2.GaussianBlur(low, (0, 0), sigma / k, borderType=cv2.BORDER_REFLECT)
        return cv2.resize(low, (w, h), interpolation=cv2.INTER_LINEAR)

    key = (_mask_key(mask), "wide", float(sigma))
    den = _MASK_BLURS.get(key)
    if den is None:
        den = _remember(key, shrink_blur_grow(mask.astype(np.float32)))
    return shrink_blur_grow(fg), den


_MASK_BLURS: dict = {}
_MASK_BLURS_LOCK = threading.Lock()


def _mask_key(mask: np.ndarray) -> tuple:
    return hashlib.blake2b(np.packbits(mask).tobytes(), digest_size=16).digest(), mask.shape


def _remember(key, value: np.ndarray) -> np.ndarray:
    value.setflags(write=False)
    with _MASK_BLURS_LOCK:  # one light's network may run beside another's
        if len(_MASK_BLURS) >= 12:
            _MASK_BLURS.pop(next(iter(_MASK_BLURS)))
        _MASK_BLURS[key] = value
    return value


def _blurred_mask(mask: np.ndarray, sigma: float, border: int) -> np.ndarray:
    """The mask blurred at ``sigma``, remembered for the last few masks: every light of one photo shares
    its mask, so the later networks reuse the first one's blurs (a third of their filtering)."""
    key = (_mask_key(mask), float(sigma), border)
    out = _MASK_BLURS.get(key)
    if out is None:
        out = _remember(key, cv2.GaussianBlur(mask.astype(np.float32), (0, 0), sigma, borderType=border))
    return out


def prepare(image: np.ndarray, mask: np.ndarray, spec: FeatureSpec) -> tuple[np.ndarray, ...]:
    """The padded planes :func:`features_at` samples from (computed once per image)."""
    image, mask = _check_inputs(image, mask)
    filled = fill_background(image, mask)
    r = spec.radius
    planes = [np.pad(filled, r, mode="reflect")]
    if spec.coarse_radius > 0:
        s = spec.coarse_step
        pad = spec.coarse_radius * s
        blurred = cv2.GaussianBlur(filled, (0, 0), s / 2.0, borderType=cv2.BORDER_REFLECT)
        planes.append(np.pad(blurred, pad, mode="reflect"))
        if spec.mask_context:
            planes.append(np.pad(_blurred_mask(mask, s / 2.0, cv2.BORDER_CONSTANT), pad, mode="constant"))
    return tuple(planes)


def features_at(planes: tuple[np.ndarray, ...], rows: np.ndarray, cols: np.ndarray, spec: FeatureSpec) -> np.ndarray:
    """Features (P, spec.n_features) float32 of the pixels ``(rows, cols)`` from :func:`prepare`'s planes.

    One feature at a time, for all pixels: a gather from the flattened plane at the pixels' indices plus the
    offset's, into a row of a (n_features, P) array returned transposed (the matmul that follows reads either
    order). Gathering whole windows per pixel would cost twice as much, in copies."""
    rows = np.asarray(rows, np.intp)
    cols = np.asarray(cols, np.intp)
    groups = plane_groups(planes, spec)
    out = np.empty((sum((2 * r + 1) ** 2 for _, r, _ in groups), rows.size), np.float32)
    index = np.empty(rows.size, np.intp)
    k = 0
    for plane, radius, step in groups:
        width = plane.shape[1]
        flat = plane.ravel()
        corner = rows * width + cols  # a pixel's window starts at its own index: the planes are padded by r*step
        steps = np.arange(2 * radius + 1) * step
        for offset in (steps[:, None] * width + steps[None, :]).ravel():  # row-major
            np.add(corner, offset, out=index)
            np.take(flat, index, out=out[k])
            k += 1
    return out.T


def plane_groups(planes: tuple[np.ndarray, ...], spec: FeatureSpec) -> list[tuple[np.ndarray, int, int]]:
    """``(plane, radius, step)`` of each of :func:`prepare`'s planes, in the order their features come."""
    return [(planes[0], spec.radius, 1)] + [(p, spec.coarse_radius, spec.coarse_step) for p in planes[1:]]


def group_sizes(spec: FeatureSpec) -> tuple[int, ...]:
    """How many features each of :func:`prepare`'s planes gives, in order (they sum to ``spec.n_features``)."""
    sizes = [(2 * spec.radius + 1) ** 2]
    if spec.coarse_radius > 0:
        sizes += [(2 * spec.coarse_radius + 1) ** 2] * (2 if spec.mask_context else 1)
    return tuple(sizes)


def box_features(groups: list[tuple[np.ndarray, int, int]], box: tuple[int, int, int, int],
                 out: np.ndarray, stride: int = 1) -> np.ndarray:
    """The features of every pixel of the box ``(r0, r1, c0, c1)`` (rows ``r0:r1``, columns ``c0:c1``), foreground
    or not, into ``out`` (n_features of ``groups``, box area), pixels row-major, in :func:`features_at`'s order.
    With ``stride``, the box is on the lattice of every ``stride``-th pixel each way: its pixel ``(r, c)`` is the
    image's ``(stride * r, stride * c)``.

    A feature of a whole box is one rectangle of its padded plane, shifted by the feature's offset. All of a plane's
    rectangles are one strided view of it (window row, window column, box row, box column: numpy's
    ``sliding_window_view``, made directly, which costs a hundredth of the call), copied in one call into the
    features' rows, rather than one call per feature: the same strided copy of whole rows without a hundred calls'
    overhead per box. The rectangle of offset 0 starts at the box's own corner: the planes are padded by
    ``radius * step``."""
    r0, r1, c0, c1 = box
    h, w = r1 - r0, c1 - c0
    k = 0
    for plane, radius, step in groups:
        side = 2 * radius + 1
        plane = np.ascontiguousarray(plane)  # prepare's planes are: no copy
        s0, s1 = plane.strides
        windows = np.ndarray((side, side, h, w), plane.dtype, buffer=plane, offset=stride * (r0 * s0 + c0 * s1),
                             strides=(step * s0, step * s1, stride * s0, stride * s1))
        target = out[k:k + side * side].view()
        target.shape = (side, side, h, w)  # raises rather than copy, so the features land in ``out``
        np.copyto(target, windows)
        k += side * side
    return out


def mask_interior(plane: np.ndarray, radius: int, step: int) -> np.ndarray:
    """(H, W) bool: the pixels whose every coarse mask sample (``plane`` the padded blurred mask of
    :func:`prepare`, read on the grid of ``radius`` and ``step``) is exactly 1, deep inside the foreground.

    Conservative: the whole square the grid spans must be 1 (an erosion by a square, which OpenCV does in a few
    passes), a little less than every sample being 1. There the mask's features are the same for every pixel and
    every network, so their share of a first layer is a constant (:func:`~.network.predict_images`)."""
    reach = 2 * radius * step
    full = (plane >= 1.0).view(np.uint8)
    eroded = cv2.erode(full, np.ones((reach + 1, reach + 1), np.uint8), anchor=(0, 0),
                       borderType=cv2.BORDER_CONSTANT, borderValue=0)
    h, w = plane.shape[0] - reach, plane.shape[1] - reach
    return eroded[:h, :w].view(bool)


def interior_runs(boxes: list[tuple[int, int, int, int]],
                  interior: np.ndarray) -> list[tuple[int, int, int, int, bool]]:
    """``boxes`` cut at the columns where their every row is in ``interior`` (:func:`mask_interior`):
    ``(r0, r1, c0, c1, inner)``, the longest such run of each box with ``inner`` True, the rest of the box beside it
    with ``inner`` False. Together they hold the same pixels as ``boxes``."""
    out = []
    for r0, r1, c0, c1 in boxes:
        whole = np.flatnonzero(np.diff(np.concatenate(([0], interior[r0:r1, c0:c1].all(axis=0).view(np.int8), [0]))))
        if whole.size == 0:
            out.append((r0, r1, c0, c1, False))
            continue
        starts, stops = whole[0::2], whole[1::2]
        i = int(np.argmax(stops - starts))
        a, b = c0 + int(starts[i]), c0 + int(stops[i])
        if a > c0:
            out.append((r0, r1, c0, a, False))
        out.append((r0, r1, a, b, True))
        if b < c1:
            out.append((r0, r1, b, c1, False))
    return out


BAND_ROWS = 16  # rows per box of mask_boxes: the boxes of a face's mask hold 3 % more pixels than it, at 701x841


def mask_boxes(mask: np.ndarray, most: int) -> list[tuple[int, int, int, int]]:
    """Boxes ``(r0, r1, c0, c1)`` that together hold every foreground pixel of ``mask`` once, each of at most
    ``most`` pixels: bands of :data:`BAND_ROWS` rows cut to their foreground's rows and columns (then into pieces
    when wider than ``most`` allows). A face or a bust fills its bands' spans almost whole, so the boxes can be
    evaluated whole, background pixels and all, for little more than the foreground's cost."""
    band = max(1, min(BAND_ROWS, most))
    width = max(1, most // band)
    rows_used = mask.any(axis=1)
    boxes = []
    for top in range(0, mask.shape[0], band):
        rows = np.flatnonzero(rows_used[top:top + band])
        if rows.size == 0:
            continue
        r0, r1 = top + int(rows[0]), top + int(rows[-1]) + 1
        cols = np.flatnonzero(mask[r0:r1].any(axis=0))
        c0, c1 = int(cols[0]), int(cols[-1]) + 1
        boxes += [(r0, r1, c, min(c + width, c1)) for c in range(c0, c1, width)]
    return boxes


def neighbourhood_features(image: np.ndarray, mask: np.ndarray, radius: int | FeatureSpec,
                           pixels: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Neighbourhood features of the foreground pixels of ``image``.

    Parameters
    ----------
    image : (H, W) float array, grey in [0, 1].
    mask : (H, W) bool, the foreground.
    radius : int or FeatureSpec. An int ``r`` gives the plain ``(2r+1)^2`` window of the paper.
    pixels : optional ``(rows, cols)`` to compute instead of every foreground pixel.

    Returns
    -------
    (P, n_features) float32. Rows follow ``np.nonzero(mask)`` (row-major pixel order). Columns: the
    window ``image[row+dr, col+dc]`` for ``dr`` in ``-r..r`` (outer) and ``dc`` in ``-r..r`` (inner),
    so column ``(dr+r)*(2r+1) + (dc+r)``; then the coarse image grid and the coarse mask grid, in the
    same order. Outside the image the window reflects (``numpy.pad(mode="reflect")``); background
    pixels read the smooth fill of :func:`fill_background`.
    """
    spec = radius if isinstance(radius, FeatureSpec) else FeatureSpec(radius=int(radius))
    image, mask = _check_inputs(image, mask)
    rows, cols = np.nonzero(mask) if pixels is None else (np.asarray(pixels[0]), np.asarray(pixels[1]))
    return features_at(prepare(image, mask, spec), rows, cols, spec)
