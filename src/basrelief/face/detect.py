"""Face detection with MediaPipe's BlazeFace models on LiteRT.

Two models (Apache-2.0), the same head on different inputs and anchors:

* short-range (``face_detection_short_range.tflite``): a 128x128 RGB tensor in [-1, 1], 896 SSD anchors;
  for faces that fill much of the frame (a selfie);
* full-range sparse (``face_detection_full_range_sparse.tflite``): 192x192, 2304 anchors on one 48x48
  grid (stride 4, one anchor per cell); for faces up to about 5 m from the camera, i.e. small in the frame.

Per anchor each regresses a box (centre x, y, width, height) and six keypoints, all in input-pixel
units relative to the anchor, and one logit. The decoding and the weighted non-maximum suppression
follow MediaPipe's ``face_detection_short_range_common`` / ``face_detection_full_range_common`` graphs
(Bazarevsky et al. 2019, "BlazeFace: Sub-millisecond Neural Face Detection on Mobile GPUs").

:func:`detect_faces` tries, cheapest first, until something is found: the short-range model on the
whole photo, the full-range model on the whole photo, both on a contrast-equalised copy (faces lit from
the side or under-exposed), and the full-range model on a pyramid of overlapping tiles (small faces).

Coordinates are image pixels with pixel ``(row, col)``'s centre at ``x = col, y = row`` (OpenCV's
convention; rows grow downwards). "Right" and "left" are the subject's: the right eye is on the image's left.
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass
from importlib import resources

import cv2
import numpy as np

from ..core.concurrency import cores
from ..core.imageio import native_stderr_silenced
from ..core.errors import ConfigError

INPUT_SIZE = 128  # the short-range model's input side
KEYPOINT_NAMES = ("right_eye", "left_eye", "nose_tip", "mouth", "right_ear", "left_ear")
_SCORE_CLIP = 100.0  # MediaPipe clips logits before the sigmoid
# detect_faces' defaults (find_landmarks passes them on): an anchor's score threshold (MediaPipe's default), and
# the intersection over union above which detections merge (weighted non-maximum suppression)
MIN_DETECTION_SCORE = 0.5
NMS_OVERLAP = 0.3


def model_path(name: str) -> str:
    """Path of a bundled face model file (``assets/face-models/NAME``)."""
    return str(resources.files("basrelief") / "assets" / "face-models" / name)


@functools.lru_cache(maxsize=None)
def _interpreter(name: str, batch: int = 1, threads: int = 1):
    """The model's interpreter for inputs of ``batch`` images on ``threads`` threads, with its input and output
    tensor indices (looked up once: the runtime builds their detail dictionaries afresh on each call) and the lock
    a run holds it by (an interpreter is one run at a time: the page's jobs on several workers share it)."""
    from ai_edge_litert.interpreter import Interpreter

    with native_stderr_silenced():  # the runtime prints an INFO line about its CPU delegate
        it = Interpreter(model_path=model_path(name), num_threads=threads)
        inp = it.get_input_details()[0]
        if batch != inp["shape"][0]:
            it.resize_tensor_input(inp["index"], [batch, *inp["shape"][1:]])
        it.allocate_tensors()
    return it, inp["index"], [d["index"] for d in it.get_output_details()], threading.Lock()


def model_ready(name: str, batch: int = 1) -> None:
    """Make the model's interpreter for ``batch`` images now, in the calling thread (nothing once it is made): making
    one silences the process's stderr for a moment (:func:`~basrelief.core.imageio.native_stderr_silenced`), so a
    model about to run in a thread of its own is made first where nothing else writes meanwhile, or an error another
    thread reports then would be lost."""
    _interpreter(name, batch, cores())


def run_model(name: str, tensor: np.ndarray) -> list[np.ndarray]:
    """Run a bundled model on a batch of inputs (the first axis; the interpreter is kept per batch size); its
    outputs, in output-detail order (copies).

    A batch costs the runtime as much as its images one by one and gives the same bits for each; it spares the
    calls in between. The models run first in a relief, the face's beside the person's and nothing else, so
    XNNPACK is given the cores a relief may use (:func:`~basrelief.core.concurrency.cores`): the same bits, the
    landmarks' six crops in 24 ms where one thread takes 32 ms (bench/README.md, "Tuning record": the face models'
    threads)."""
    it, inp, outs, lock = _interpreter(name, int(tensor.shape[0]), cores())
    with lock:  # two threads in one interpreter: the runtime refuses the second, or they overwrite each other's input
        it.set_tensor(inp, np.ascontiguousarray(tensor, dtype=np.float32))
        it.invoke()
        return [it.get_tensor(i).copy() for i in outs]


@dataclass(frozen=True)
class Detection:
    """One face: ``box`` = (x0, y0, x1, y1) image pixels, ``score`` in (0, 1), ``keypoints`` (6, 2) x, y
    in the order of :data:`KEYPOINT_NAMES`."""

    box: np.ndarray
    score: float
    keypoints: np.ndarray

    @property
    def size(self) -> float:
        """Side of the box (geometric mean of its width and height), pixels."""
        w, h = self.box[2] - self.box[0], self.box[3] - self.box[1]
        return float(math.sqrt(max(w, 0.0) * max(h, 0.0)))

    @property
    def centre(self) -> np.ndarray:
        return np.array([(self.box[0] + self.box[2]) / 2, (self.box[1] + self.box[3]) / 2])

    @property
    def roll_deg(self) -> float:
        """In-plane turn of the eye line, degrees, counter-clockwise as seen in the image
        (the sign of ``geometry.head_rotation``'s roll)."""
        return eye_roll_deg(self.keypoints[0], self.keypoints[1])


def eye_roll_deg(right_eye: np.ndarray, left_eye: np.ndarray) -> float:
    """Roll of the line from the right eye (image left) to the left eye, counter-clockwise positive.

    Rows grow downwards, so the image-up component of the eye vector is ``-(dy)``."""
    d = np.asarray(left_eye, float) - np.asarray(right_eye, float)
    return float(math.degrees(math.atan2(-d[1], d[0])))


@dataclass(frozen=True)
class DetectorModel:
    """A BlazeFace variant: its file, square input side, and the SSD anchor options of its MediaPipe graph
    (``strides`` of the feature layers, ``per_layer`` anchors per layer and cell: 2 when the graph's
    ``interpolated_scale_aspect_ratio`` is 1, 1 when it is 0), and ``min_box``: boxes smaller than this
    many input pixels are dropped, because below it the model scores noise as faces."""

    file: str
    input_size: int
    strides: tuple[int, ...]
    per_layer: int
    min_box: float = 0.0


SHORT_RANGE = DetectorModel("face_detection_short_range.tflite", 128, (8, 16, 16, 16), 2)
# min_box: the full-range model still boxes a 13 px face of its 192 right; below about 10 px its best anchors
# sit beside the face with boxes twice its size (bench/README.md, "Tuning record": min_box).
FULL_RANGE = DetectorModel("face_detection_full_range_sparse.tflite", 192, (4,), 1, min_box=12.0)


@functools.lru_cache(maxsize=None)
def ssd_anchors(input_size: int, strides: tuple[int, ...], per_layer: int) -> np.ndarray:
    """Anchor centres (N, 2) in [0, 1], as MediaPipe's ``SsdAnchorsCalculator`` makes them for a
    fixed anchor size (width = height = 1, which the BlazeFace graphs use).

    Consecutive layers of equal stride share one grid, whose cells then carry ``per_layer`` anchors for
    each of those layers; cells are in row-major order, anchor centres at ``(i + 0.5) / grid``."""
    out = []
    i = 0
    while i < len(strides):
        j = i
        while j < len(strides) and strides[j] == strides[i]:
            j += 1
        n = math.ceil(input_size / strides[i])
        c = (np.arange(n) + 0.5) / n
        yy, xx = np.meshgrid(c, c, indexing="ij")
        grid = np.stack([xx.ravel(), yy.ravel()], axis=1)
        out.append(np.repeat(grid, per_layer * (j - i), axis=0))
        i = j
    return np.concatenate(out).astype(np.float32)


def anchors(model: DetectorModel = SHORT_RANGE) -> np.ndarray:
    """The anchor centres of ``model`` (896 for the short-range model, 2304 for the full-range one)."""
    return ssd_anchors(model.input_size, model.strides, model.per_layer)


def sigmoid(x: np.ndarray) -> np.ndarray:
    """Logistic function in float64 (float32 ``exp`` overflows for the clipped logits)."""
    return 1.0 / (1.0 + np.exp(-np.asarray(x, np.float64)))


def _as_rgb_float(img: np.ndarray) -> np.ndarray:
    """A grey or RGB(A) picture, float in [0, 1] or uint8, as float32 RGB (H, W, 3)."""
    a = np.asarray(img)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=-1)
    if a.ndim != 3 or a.shape[-1] not in (3, 4) or min(a.shape[:2]) < 1:
        raise ConfigError(f"a face photo is (H, W) grey or (H, W, 3) RGB with at least one pixel, got shape {a.shape}")
    a = a[..., :3]
    if a.dtype == np.uint8:
        return a.astype(np.float32) / 255.0
    return np.clip(a.astype(np.float32, copy=False), 0.0, 1.0)  # clip makes the copy


def grey_mean(img: np.ndarray) -> np.ndarray:
    """The mean of a float32 (H, W, 3) picture's channels, equal bit for bit to ``img.mean(axis=2)`` (numpy adds a
    three-long axis in order and divides in float64, whose rounding to float32 is the float32 quotient's) at a
    tenth of its cost: numpy reduces so short an axis one pixel at a time."""
    out = np.add(img[..., 0], img[..., 1], dtype=np.float32)
    out += img[..., 2]
    out /= np.float32(3)
    return out


def _letterbox(rgb: np.ndarray, size: int = INPUT_SIZE) -> tuple[np.ndarray, float, float, float]:
    """Pad to a square (keeping the aspect ratio) and resize to the model input of side ``size``.

    Returns the tensor (1, size, size, 3) in [-1, 1], and ``scale, pad_x, pad_y`` such that an image
    point ``p`` (edge convention) is at ``(p + pad) * scale`` in input pixels."""
    h, w = rgb.shape[:2]
    side = max(h, w)
    scale = size / side
    nw, nh = max(1, round(w * scale)), max(1, round(h * scale))
    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    small = cv2.resize(rgb, (nw, nh), interpolation=interp)
    px, py = (size - nw) // 2, (size - nh) // 2
    canvas = np.zeros((size, size, 3), np.float32)  # MediaPipe pads with zero (mid-grey in [-1, 1] is not used)
    canvas[py : py + nh, px : px + nw] = small
    # The actual per-axis scale after rounding, mapped back through the square of side `side`.
    sx = nw / w
    return (canvas * 2.0 - 1.0)[None], sx, px / sx, py / sx


def _iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    x0 = np.maximum(box[0], boxes[:, 0])
    y0 = np.maximum(box[1], boxes[:, 1])
    x1 = np.minimum(box[2], boxes[:, 2])
    y1 = np.minimum(box[3], boxes[:, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area = lambda b: (b[..., 2] - b[..., 0]) * (b[..., 3] - b[..., 1])  # noqa: E731
    return inter / np.maximum(area(box) + area(boxes) - inter, 1e-12)


def weighted_nms(boxes: np.ndarray, keypoints: np.ndarray, scores: np.ndarray, overlap: float):
    """MediaPipe's weighted NMS: each cluster (IoU > ``overlap`` with its best member) becomes the
    score-weighted mean of its boxes and keypoints, with the best member's score.

    The loop runs over clusters (a handful of faces), not over anchors."""
    order = np.argsort(-scores)
    boxes, keypoints, scores = boxes[order], keypoints[order], scores[order]
    alive = np.ones(len(scores), bool)
    out = []
    for i in range(len(scores)):
        if not alive[i]:
            continue
        members = alive & (_iou(boxes[i], boxes) > overlap)
        members[i] = True
        wts = scores[members][:, None]
        box = (boxes[members] * wts).sum(0) / wts.sum()
        kps = (keypoints[members] * wts[:, :, None]).sum(0) / wts.sum()
        out.append((box, kps, float(scores[i])))
        alive &= ~members
    return out


def _candidates(img: np.ndarray, min_score: float, x0: float = 0.0, y0: float = 0.0,
                model: DetectorModel = SHORT_RANGE):
    """Anchors scoring ``min_score`` or more on one (sub)image: boxes (N, 4), keypoints (N, 6, 2) in
    image pixels (pixel-centre convention, shifted by the subimage's origin) and scores (N,)."""
    size = model.input_size
    tensor, s, pad_x, pad_y = _letterbox(img, size)
    reg, logits = run_model(model.file, tensor)
    reg, logits = reg[0], logits[0, :, 0]
    scores = sigmoid(np.clip(logits, -_SCORE_CLIP, _SCORE_CLIP))
    keep = (scores >= min_score) & (np.sqrt(np.abs(reg[:, 2] * reg[:, 3])) >= model.min_box)
    a = anchors(model)[keep]
    r = reg[keep] / size
    centre = a + r[:, 0:2]
    half = r[:, 2:4] / 2
    boxes = np.concatenate([centre - half, centre + half], axis=1)
    kps = a[:, None, :] + r[:, 4:16].reshape(-1, 6, 2)
    # normalised letterbox -> image pixels (edge convention) -> pixel-centre convention
    shift = np.array([x0 - pad_x - 0.5, y0 - pad_y - 0.5])
    boxes = boxes * size / s + np.tile(shift, 2)
    kps = kps * size / s + shift
    return boxes, kps, scores[keep]


PYRAMID_LEVELS = 3  # tile sides 1/2, 1/4, 1/8 of the longer side: faces down to about 1/100 of it
MIN_TILE_SIDE = 128  # pixels; a face in a smaller tile is too few pixels for the landmark model anyway
_FLAT_TILE_STD = 0.02  # grey standard deviation below which a tile (a blank canvas) cannot hold a face


def _tile_positions(length: int, side: int) -> np.ndarray:
    """Starts of tiles of ``side`` along ``length``, overlapping by at least half a tile, so a face up
    to half a tile wide lies whole in one of them."""
    if length <= side:
        return np.zeros(1, int)
    n = math.ceil((length - side) / (side / 2)) + 1
    return np.round(np.linspace(0, length - side, n)).astype(int)


def tile_pyramid(h: int, w: int, levels: int = PYRAMID_LEVELS) -> list[list[tuple[int, int, int]]]:
    """Square tiles (x0, y0, side) per pyramid level, coarse to fine: level ``k`` has tiles of side
    ``max(h, w) / 2**k`` (k = 1..levels) overlapping by half; levels below :data:`MIN_TILE_SIDE` are left out.

    The full-range model finds faces down to about 1/15 of its input (:data:`FULL_RANGE`'s ``min_box``), so each
    halving of the tile halves the smallest face found."""
    out = []
    for k in range(1, levels + 1):
        side = max(h, w) // 2**k
        if side < MIN_TILE_SIDE:
            break
        xs, ys = _tile_positions(w, side), _tile_positions(h, side)
        out.append([(int(x), int(y), side) for y in ys for x in xs])
    return out


def equalised(rgb: np.ndarray) -> np.ndarray:
    """A contrast-equalised copy: CLAHE (Zuiderveld 1994) on the lightness of CIE Lab, colours kept.

    Local equalisation lifts the shadowed half of a face lit from the side, and an under-exposed face,
    to the contrast the detectors were trained on; clipping the histogram keeps noise from being amplified."""
    lab = cv2.cvtColor((np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8), cv2.COLOR_RGB2LAB)
    tiles = max(2, min(8, min(rgb.shape[:2]) // 64))  # tiles of at least 64 px
    lab[..., 0] = cv2.createCLAHE(clipLimit=3.0, tileGridSize=(tiles, tiles)).apply(lab[..., 0])
    return cv2.cvtColor(lab, cv2.COLOR_LAB2RGB).astype(np.float32) / 255.0


def _on_whole_photo(img: np.ndarray, min_score: float):
    """Candidates of the short-range model, or where it finds none, of the full-range model."""
    found = _candidates(img, min_score)
    if len(found[2]) == 0:
        found = _candidates(img, min_score, model=FULL_RANGE)
    return found


def _on_tiles(img: np.ndarray, min_score: float):
    """Candidates of the full-range model on the tile pyramid, from the first (coarsest) level that has any.

    Tiles without contrast are skipped: on a large blank canvas they are most of the pyramid."""
    grey = grey_mean(img)
    for level in tile_pyramid(*img.shape[:2]):
        found = [_candidates(img[y : y + t, x : x + t], min_score, x, y, model=FULL_RANGE) for x, y, t in level
                 if grey[y : y + t, x : x + t].std() >= _FLAT_TILE_STD]
        found = [f for f in found if len(f[2])]
        if found:
            return tuple(np.concatenate(parts) for parts in zip(*found))
    return np.zeros((0, 4)), np.zeros((0, 6, 2)), np.zeros(0)


def detect_faces(rgb: np.ndarray, *, min_detection_score: float = MIN_DETECTION_SCORE,
                 nms_overlap: float = NMS_OVERLAP) -> list[Detection]:
    """Faces in a photograph, largest first.

    Parameters
    ----------
    rgb : (H, W, 3) float in [0, 1] (or uint8, or grey (H, W))
    min_detection_score : an anchor's score threshold, in (0, 1) (MediaPipe's default, 0.5)
    nms_overlap : intersection over union above which detections merge (weighted non-maximum suppression)

    Returns
    -------
    list of :class:`Detection`, in image pixels, sorted by box size, largest first; empty if none.

    The photo is letterboxed to a square so its aspect ratio is kept. Passes, each only when the ones
    before found nothing: (1) the short-range model on the whole photo (a face box of about 1/7 of the
    longer side or more); (2) the full-range model on the whole photo (down to about 1/15); (3) both on
    a CLAHE-equalised copy (faces lit from the side, dark photos); (4) the full-range model on
    overlapping tiles of 1/2, 1/4 and 1/8 of the longer side (faces down to about 1/100 of it).
    """
    return _detect_rgb(_as_rgb_float(rgb), min_detection_score, nms_overlap)


def _detect_rgb(img: np.ndarray, min_detection_score: float, nms_overlap: float) -> list[Detection]:
    """:func:`detect_faces` on a photo already made float32 RGB in [0, 1] (by :func:`_as_rgb_float`)."""
    boxes, kps, scores = _on_whole_photo(img, min_detection_score)
    if len(scores) == 0:
        boxes, kps, scores = _on_whole_photo(equalised(img), min_detection_score)
    if len(scores) == 0:
        boxes, kps, scores = _on_tiles(img, min_detection_score)
    if len(scores) == 0:
        return []
    dets = [Detection(box=b.astype(np.float32), score=sc, keypoints=k.astype(np.float32))
            for b, k, sc in weighted_nms(boxes, kps, scores, nms_overlap)]
    dets.sort(key=lambda d: -d.size)
    return dets
