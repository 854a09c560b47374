"""468 face landmarks with MediaPipe's face-mesh model on LiteRT, and the canonical face mesh.

The model (``face_landmark.tflite``, Apache-2.0; Kartynnik et al. 2019, "Real-time Facial Surface
Geometry from Monocular Video on Mobile GPUs") takes a 192x192 RGB crop in [0, 1], upright (eyes
level), and returns 468 points ``(x, y, z)`` in crop pixels and a face-presence logit. As in MediaPipe's
graphs, the crop is a rotated square 1.5 times the detector's box, turned so that the eye line is
horizontal; a second pass recomputes it from the first pass's landmarks.

Points are image pixels (pixel centres at integers, ``x = col``, ``y = row``); ``z`` is in the same
pixel scale, **larger = nearer the viewer** (MediaPipe's z negated, so it reads like our heights),
relative to the face's centre depth.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import cv2
import numpy as np

from ..core.errors import ConfigError, FaceNotFoundError
from .detect import (MIN_DETECTION_SCORE, NMS_OVERLAP, Detection, _as_rgb_float, _detect_rgb, eye_roll_deg,
                     model_path, run_model, sigmoid)

INPUT_SIZE = 192
N_LANDMARKS = 468

# ---- named landmark indices (MediaPipe face mesh topology); "left"/"right" are the subject's.
NOSE_TIP = 1
NOSE_BRIDGE = 168  # between the eyes
FOREHEAD = 10  # top of the mesh, mid-forehead
CHIN = 152
MOUTH_RIGHT = 61  # mouth corners
MOUTH_LEFT = 291
UPPER_LIP = 13
LOWER_LIP = 14
RIGHT_EYE_OUTER, RIGHT_EYE_INNER = 33, 133
LEFT_EYE_OUTER, LEFT_EYE_INNER = 263, 362
# Eye contours (MediaPipe FACEMESH_LEFT_EYE / FACEMESH_RIGHT_EYE), eyebrows, and the face oval
# (FACEMESH_FACE_OVAL, in order round the face starting at the forehead, clockwise in the image).
LEFT_EYE = (263, 249, 390, 373, 374, 380, 381, 382, 362, 466, 388, 387, 386, 385, 384, 398)
RIGHT_EYE = (33, 7, 163, 144, 145, 153, 154, 155, 133, 246, 161, 160, 159, 158, 157, 173)
LEFT_BROW = (276, 283, 282, 295, 285, 300, 293, 334, 296, 336)
RIGHT_BROW = (46, 53, 52, 65, 55, 70, 63, 105, 66, 107)
# The outer lip contour (MediaPipe FACEMESH_LIPS' outer ring, round the mouth from its right corner).
LIPS = (61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291, 409, 270, 269, 267, 0, 37, 39, 40, 185)
FACE_OVAL = (10, 338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379, 378, 400, 377,
             152, 148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127, 162, 21, 54, 103, 67, 109)


def eye_centres(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (x, y) of the right eye (image left) and the left eye: means of their contours."""
    p = np.asarray(points)[:, :2]
    return p[list(RIGHT_EYE)].mean(0), p[list(LEFT_EYE)].mean(0)


@dataclass(frozen=True)
class Landmarks:
    """468 landmarks ``points`` (468, 3) float32 in image pixels, the ``detection`` they came from,
    and the landmark model's face-presence ``score`` (0 for the whole-image fallback). ``others``: the other
    faces the detector found in the photo (largest first), which the subject's silhouette must leave out."""

    points: np.ndarray
    detection: Detection
    score: float
    others: tuple[Detection, ...] = ()

    @property
    def faces(self) -> int:
        """How many faces the photo has: this one and the others."""
        return 1 + len(self.others)

    @property
    def roll_deg(self) -> float:
        """In-plane turn of the eye line, degrees, counter-clockwise in the image."""
        return eye_roll_deg(*eye_centres(self.points))


@functools.lru_cache(maxsize=None)
def canonical_mesh() -> tuple[np.ndarray, np.ndarray]:
    """MediaPipe's canonical face model: vertices (468, 3) float64 in centimetres (x to the subject's
    left = the image's right, y up, z towards the viewer) and triangles (898, 3) int32.

    Its only boundary is the face oval: eyes and mouth are covered by triangles."""
    verts, faces = [], []
    with open(model_path("canonical_face_model.obj")) as fh:
        for line in fh:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                verts.append([float(t) for t in parts[1:4]])
            elif parts[0] == "f":
                faces.append([int(t.split("/")[0]) - 1 for t in parts[1:4]])
    v, f = np.array(verts, np.float64), np.array(faces, np.int32)
    v.setflags(write=False)
    f.setflags(write=False)
    return v, f


# ------------------------------------------------------------------------------------------ crops

def _rect_affine(centre: np.ndarray, side: float, roll_deg: float) -> np.ndarray:
    """2x3 affine from crop coordinates (edge convention, 0..192) to image pixels (centre convention).

    The crop's x axis runs along the eye line (roll ``roll_deg``, counter-clockwise in the image)."""
    r = np.radians(roll_deg)
    ex = np.array([np.cos(r), -np.sin(r)])  # rows grow downwards, so "up" is -y
    ey = np.array([np.sin(r), np.cos(r)])
    a = (side / INPUT_SIZE) * np.stack([ex, ey], axis=1)
    t = np.asarray(centre, float) - a @ np.array([INPUT_SIZE / 2, INPUT_SIZE / 2])
    return np.hstack([a, t[:, None]])


def _crop(img: np.ndarray, crop_to_img: np.ndarray) -> np.ndarray:
    """The rotated square crop, 192x192, sampled bilinearly; the photo is shrunk first when the crop
    would skip pixels, so a large face is averaged, not aliased. Where the crop runs off the photo its edge
    pixels are carried on (as MediaPipe's own image-to-tensor step does): a black band there, where a face fills
    the photo, made the model spread its points, most of all round the eyes, and by how much changed with the
    light (Extended Yale B, bench/README.md, "A real person under the six lights")."""
    m = crop_to_img.copy()
    m[:, 2] += m[:, :2] @ np.array([0.5, 0.5])  # sample crop pixel centres
    step = float(np.sqrt(abs(np.linalg.det(m[:, :2]))))
    if step > 2.0:
        k = step / 1.5
        small = cv2.resize(img, None, fx=1 / k, fy=1 / k, interpolation=cv2.INTER_AREA)
        fx, fy = small.shape[1] / img.shape[1], small.shape[0] / img.shape[0]
        s = np.diag([fx, fy])
        # image centre-convention p -> small centre-convention (p + 0.5) * f - 0.5
        m = np.hstack([s @ m[:, :2], (s @ (m[:, 2] + 0.5) - 0.5)[:, None]])
        img = small
    return cv2.warpAffine(img, m, (INPUT_SIZE, INPUT_SIZE), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REPLICATE)


# The model's points move with the photo's light and with its crop by a few pixels, and the fitted head
# follows them: the light moves the relief more than anything else does. The mean over crops a little smaller
# and larger, each also mirrored (the model's left-right leanings cancel), of the crop with its contrast
# equalised (CLAHE on the lightness: a side light's dark cheek shows its forms) moves less between the paper's
# six Fig. 11 lights (bench/bench_light.py; bench/README.md, "One face under six lights and six poses").
CROP_SCALES = (1.0, 0.93, 1.07)
CLAHE_CLIP, CLAHE_TILES = 2.0, 4


@functools.lru_cache(maxsize=None)
def mirror_pairs() -> np.ndarray:
    """Each landmark's mirror image across the face's midline: index ``i``'s partner (the canonical model is
    symmetric: its x-mirrored vertex is another of its vertices exactly)."""
    v = canonical_mesh()[0][:N_LANDMARKS]
    d = (((v * [-1.0, 1.0, 1.0])[:, None, :] - v[None, :, :]) ** 2).sum(-1)
    return d.argmin(axis=1)


def _equalised_u8(crop: np.ndarray) -> np.ndarray:
    """:func:`equalised`'s crop as uint8 (0..255), before its scaling to [0, 1]."""
    u8 = (np.clip(crop, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    lab = cv2.cvtColor(u8, cv2.COLOR_RGB2LAB)
    lab[..., 0] = cv2.createCLAHE(CLAHE_CLIP, (CLAHE_TILES, CLAHE_TILES)).apply(lab[..., 0])
    return cv2.cvtColor(lab, cv2.COLOR_LAB2RGB)


def equalised(crop: np.ndarray) -> np.ndarray:
    """The RGB crop with its lightness's contrast equalised locally (CLAHE), its colours kept."""
    return _equalised_u8(crop).astype(np.float32) / np.float32(255.0)


def _model_batch(img: np.ndarray, affines: list[np.ndarray]) -> np.ndarray:
    """The landmark model's input for the crops ``affines``: each equalised crop followed by its mirror image,
    (2 * len(affines), 192, 192, 3) float32 in [0, 1].

    Mirrored as uint8 and scaled once for the whole batch: the same values as :func:`equalised` of each and its
    flipped copy, with less copying."""
    u8 = np.empty((2 * len(affines), INPUT_SIZE, INPUT_SIZE, 3), np.uint8)
    for k, m in enumerate(affines):
        u8[2 * k] = _equalised_u8(_crop(img, m))
        cv2.flip(u8[2 * k], 1, dst=u8[2 * k + 1])
    return np.divide(u8, np.float32(255.0), dtype=np.float32)


def _mirror_mean(raw: np.ndarray, raw_m: np.ndarray) -> np.ndarray:
    """The model's points (crop pixels) on a crop and on its mirror image (mapped back), averaged."""
    pts = raw.reshape(N_LANDMARKS, 3).astype(np.float64)
    mirrored = raw_m.reshape(N_LANDMARKS, 3).astype(np.float64)
    mirrored[:, 0] = INPUT_SIZE - mirrored[:, 0]
    return (pts + mirrored[mirror_pairs()]) / 2


def _run_landmarks(img: np.ndarray, centre: np.ndarray, side: float, roll_deg: float) -> tuple[np.ndarray, float]:
    """The landmarks (image pixels) of the crop ``side`` wide round ``centre``: the mean over
    :data:`CROP_SCALES` of the model's points on the equalised crop and on its mirror image (the model's
    left-right leanings cancel); the face score of the crop as asked (the larger of its and its mirror's).

    All the crops go to the model as one batch (one invocation)."""
    affines = [_rect_affine(centre, side * scale, roll_deg) for scale in CROP_SCALES]
    raw, flags = run_model("face_landmark.tflite", _model_batch(img, affines))
    score = float(sigmoid(max(flags[0].ravel()[0], flags[1].ravel()[0])))
    points = []
    for k, (scale, m) in enumerate(zip(CROP_SCALES, affines)):
        pts = _mirror_mean(raw[2 * k], raw[2 * k + 1])
        xy = pts[:, :2] @ m[:, :2].T + m[:, 2]
        points.append(np.column_stack([xy, -pts[:, 2] * (side * scale / INPUT_SIZE)]))
    return np.mean(points, axis=0).astype(np.float32), score


def _rect_from_points(points: np.ndarray, scale: float) -> tuple[np.ndarray, float, float]:
    """Centre, side and roll of the square around the landmarks, in the frame of their eye line."""
    roll = eye_roll_deg(points[RIGHT_EYE_OUTER, :2], points[LEFT_EYE_OUTER, :2])
    m = _rect_affine(np.zeros(2), INPUT_SIZE, roll)[:, :2]  # unit axes as columns
    local = points[:, :2] @ m  # coordinates along the eye line and across it
    lo, hi = local.min(0), local.max(0)
    centre = m @ ((lo + hi) / 2)
    return centre, float(scale * (hi - lo).max()), roll


# The landmark model's defaults (find_landmarks passes them on to landmarks_for_detection): its face-presence
# threshold; the side of its crop / the face box's side (MediaPipe's 1.5); and a second pass with the crop
# recomputed from the first pass's landmarks.
MIN_FACE_SCORE = 0.5
BOX_TO_CROP = 1.5
REFINE = True


def landmarks_for_detection(rgb: np.ndarray, det: Detection, *, min_face_score: float = MIN_FACE_SCORE,
                            crop_scale: float = BOX_TO_CROP, refine: bool = REFINE) -> Landmarks:
    """The 468 landmarks of one detected face: a first pass on a crop ``crop_scale`` times the detection's
    box, and with ``refine`` a second on the crop recomputed from the first pass's landmarks, kept where its
    face-presence score is ``min_face_score`` or more."""
    return _landmarks_rgb(_as_rgb_float(rgb), det, min_face_score, crop_scale, refine)


def _landmarks_rgb(img: np.ndarray, det: Detection, min_face_score: float, crop_scale: float,
                   refine: bool) -> Landmarks:
    """:func:`landmarks_for_detection` on a photo already made float32 RGB in [0, 1] (by :func:`_as_rgb_float`)."""
    w, h = det.box[2] - det.box[0], det.box[3] - det.box[1]
    side = crop_scale * float(max(w, h))
    pts, score = _run_landmarks(img, det.centre, side, det.roll_deg)
    if refine and score >= min_face_score:
        c2, s2, r2 = _rect_from_points(pts, crop_scale)
        pts2, score2 = _run_landmarks(img, c2, s2, r2)
        if score2 >= min_face_score:
            pts, score = pts2, score2
    return Landmarks(points=pts, detection=det, score=score)


# A face that fills the whole photo (a tight crop: a passport picture, a cropped face database) often goes unseen by
# the detector, which was trained on faces with some of their surroundings; with this share of the photo's longer
# side added round it, in the photo's median colour, it is found. On the cropped Extended Yale B person of ../shared
# the face under the 25-degree side light was missed, and found so (score 0.88); the bundled astronaut cropped to
# 0.7 of her landmarks' extent, likewise.
MARGIN = 0.25


def _with_margin(img: np.ndarray) -> tuple[np.ndarray, int]:
    """``(img with a border of :data:`MARGIN` of its longer side in its median colour, the border's width)``."""
    m = max(1, int(round(MARGIN * max(img.shape[:2]))))
    fill = [float(v) for v in np.median(img.reshape(-1, img.shape[-1]), axis=0)]
    return cv2.copyMakeBorder(np.ascontiguousarray(img), m, m, m, m, cv2.BORDER_CONSTANT, value=fill), m


def _moved(lm: Landmarks, shift: float) -> Landmarks:
    """``lm`` with its points and detections moved by ``shift`` pixels along both axes (0: ``lm`` itself)."""
    if not shift:
        return lm

    def det(d: Detection) -> Detection:
        return replace(d, box=np.asarray(d.box, np.float64) + shift, keypoints=np.asarray(d.keypoints, np.float64) + shift)

    points = np.array(lm.points, np.float32, copy=True)
    points[:, :2] += np.float32(shift)
    return replace(lm, points=points, detection=det(lm.detection), others=tuple(det(o) for o in lm.others))


def find_landmarks(rgb: np.ndarray, face: str | int = "largest", *, source: str = "the photo",
                   min_detection_score: float = MIN_DETECTION_SCORE, nms_overlap: float = NMS_OVERLAP,
                   min_face_score: float = MIN_FACE_SCORE, crop_scale: float = BOX_TO_CROP,
                   refine: bool = REFINE) -> Landmarks:
    """Detect the faces of a photograph and return the 468 landmarks of one of them.

    Parameters
    ----------
    rgb : (H, W, 3) float in [0, 1] (uint8 and grey accepted)
    face : ``"largest"`` (default) or the index of a face in the detections sorted largest first
    source : how error messages name the photo (e.g. its file name)
    min_detection_score, nms_overlap : the detector's, see :func:`~basrelief.face.detect.detect_faces`
    min_face_score : the landmark model's face-presence threshold: a face scoring less is refused
    crop_scale, refine : the landmark crop's, see :func:`landmarks_for_detection`

    Raises
    ------
    FaceNotFoundError
        no face is detected, or the landmark model rejects the face.
    ConfigError
        ``face`` is an index out of range of the faces found (the message says how many there are).
    """
    img = _as_rgb_float(rgb)
    dets = _detect_rgb(img, min_detection_score, nms_overlap)  # the photo converted once for both models
    margin = 0
    if not dets:  # perhaps a face cropped tighter than the detector expects: looked for again with a margin round it
        img, margin = _with_margin(img)
        dets = _detect_rgb(img, min_detection_score, nms_overlap)
    if not dets:
        if float(np.ptp(img)) < 1.5 / 255:  # say why, rather than suggest cropping a blank picture
            raise FaceNotFoundError(f"no face found in {source}: it is blank (every pixel is the same colour)")
        raise FaceNotFoundError(
            f"no face found in {source}: the detector expects a frontal face filling much of the frame "
            "(crop closer to the face)")
    if face == "largest":
        index = 0
    elif isinstance(face, (int, np.integer)) and not isinstance(face, bool):
        index = int(face)
        if not 0 <= index < len(dets):
            # A face was found, only not that one: the index is a bad parameter (exit 2), not "nothing to sculpt".
            raise ConfigError(f"--face {index} asked for, but {source} has {len(dets)} face(s), numbered 0 to "
                              f"{len(dets) - 1} from the largest; pick one of those")
    else:
        raise ConfigError(f"face must be 'largest' or an index, got {face!r}")
    found = _landmarks_rgb(img, dets[index], min_face_score, crop_scale, refine)
    lm = _moved(replace(found, others=tuple(dets[:index] + dets[index + 1:])), -margin)
    if lm.score < min_face_score:
        raise FaceNotFoundError(
            f"no face found in {source}: a face-like region was detected but the landmark model rejects it "
            f"(score {lm.score:.2f} < {min_face_score})")
    return lm
