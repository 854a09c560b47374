"""Locate the subject: find the face (turning a photo that shows one only turned), part the subject's silhouette
from the background, and align the photo into the working frame, with the masks the relief holds.

The first three stages of every method (face, subject, align); what they find (:class:`Located`) is what each
method's route (:mod:`basrelief.relief.pipeline`) builds on.
"""

from __future__ import annotations

from concurrent.futures import Future
from dataclasses import dataclass

import cv2
import numpy as np

from ..config import PipelineConfig
from ..core.concurrency import beside
from ..core.errors import FaceNotFoundError
from ..core.geometry import LUMA
from ..core.numerics import HALF_GRID_SIGMA, pyramid_blur
from ..core.stages import StageRecorder
from ..variants import REGIONS, ShapeMethod


@dataclass
class Located:
    """The subject in the working frame.

    aligned : (H, W) float32 grey photo in the working frame.
    affine : (2, 3) the (upright) photo's pixels to the frame's.
    held : (H, W) bool, what the relief holds (the whole frame for a method of the whole frame).
    landmarks : (468, 3) in the upright photo's pixels, (0, 3) without a face; ``frame_points`` in the frame's
        (None without a face).
    frame : the relit methods' :class:`~basrelief.relief.frontend.Frame` (template, masks, depth); None otherwise.
    abstraction : the NPR abstraction, made beside the rest (relit methods only).
    silhouette : the relief is bounded by the subject's silhouette (its edge is made strikeable).
    turn : quarter turns (counter-clockwise) that made the photo upright; ``photo_shape`` its (H, W) as given.
    parts : the portrait's parts in the frame (:class:`~basrelief.face.parts.Parts`); None without a face.
    glasses : the glasses' frames (whole rims and the bridge), None when none were found.
    """

    aligned: np.ndarray
    affine: np.ndarray
    held: np.ndarray
    landmarks: np.ndarray
    frame_points: np.ndarray | None
    frame: object | None
    abstraction: Future | None
    silhouette: bool
    turn: int
    photo_shape: tuple[int, int]
    parts: object | None = None
    glasses: np.ndarray | None = None


def locate(rgb: np.ndarray, cfg: PipelineConfig, method: ShapeMethod, rec: StageRecorder,
           warnings: list[str], *, painted: bool = False) -> Located:
    """The face, subject and align stages of ``rgb`` (float32 RGB in [0, 1]); warnings are appended to ``warnings``.
    With ``glasses="remove"`` a face found wearing glasses is located again with them painted out
    (:func:`_without_glasses`); ``painted``: this is that photo."""
    photo_shape, said_before = rgb.shape[:2], len(warnings)
    person = _person_beside(rgb, cfg, method)
    with rec.stage("face"):
        lm, turn, no_face = _find_face(rgb, cfg)
        if turn:
            rgb = np.ascontiguousarray(np.rot90(rgb, turn))
            warnings.append(turn_warning(turn))
    with rec.stage("subject"):
        subject = _subject(rgb, lm, cfg, method, None if turn or person is None else person.result())
        if lm is None:
            warnings.append(f"{no_face}; the relief is of the photo's main subject ({subject.kind} mask), "
                            "with no face template")
        elif lm.faces > 1:
            warnings.append(several_faces_warning(lm.faces, cfg.face_index))
    with rec.stage("align"):
        grey = np.ascontiguousarray(rgb @ LUMA, dtype=np.float32)
        if lm is not None:
            located = _face_in_frame(grey, rgb, lm, subject, cfg, method)
        else:
            located = _subject_in_frame(grey, subject, no_face, cfg, method)
        located.turn, located.photo_shape = turn, photo_shape
        rec.keep("input", located.aligned)
        small = magnification_warning(photo_shape, located.affine, cfg.size)
        if small:
            warnings.append(small)
        rec.keep("subject", located.held)
    if cfg.glasses == "remove" and located.glasses is not None and not painted:
        located = _without_glasses(rgb, located, cfg, method, rec, warnings, said_before)
    return located


def _without_glasses(rgb: np.ndarray, located: Located, cfg: PipelineConfig, method: ShapeMethod,
                     rec: StageRecorder, warnings: list[str], said_before: int) -> Located:
    """``glasses="remove"``: the subject located again, from the start, on the photo with the glasses' frames painted
    out (:func:`~basrelief.relief.accessories.painted_out`), so that its landmarks, silhouette, parts, fitted head
    and shading are all without them; its warnings replace the first location's (those after ``said_before``).
    ``rgb`` is the photo as located (turned upright); the first location stands where the painted photo shows no
    face."""
    from .accessories import painted_out

    clean = painted_out(rgb, located.glasses, located.affine)
    if located.turn:  # back as the photo was given: the second location finds the same turn
        clean = np.ascontiguousarray(np.rot90(clean, -located.turn))
    again, said = StageRecorder(rec.names), []
    try:
        second = locate(clean, cfg, method, again, said, painted=True)
    except FaceNotFoundError:
        return located
    if not len(second.landmarks):  # no face on the painted photo: (0, 3)
        return located
    for name, seconds in again.timings.items():
        rec.timings[name] = rec.timings.get(name, 0.0) + seconds
    rec.images.update(again.images)
    warnings[said_before:] = said
    return second


def _find_face(rgb: np.ndarray, cfg: PipelineConfig):
    """``(landmarks or None, turn, why none)``: the face, looked for turned too when the photo shows none upright
    (or one that may be an upside-down face taken for an upright one)."""
    from ..face.landmarks import find_landmarks

    try:
        lm = find_landmarks(rgb, cfg.face_index)
    except FaceNotFoundError as exc:
        # Only now, and so at no cost to an upright photo: an upside-down or sideways one has its face found turned.
        lm, turn = _turned_face(rgb, cfg, TURNS)
        if lm is None and (cfg.require_face or cfg.face_index != "largest"):  # a face asked for by its index
            raise
        return lm, turn, (str(exc) if lm is None else "")
    if lm.detection.score < DOUBTFUL_SCORE:  # perhaps an upside-down face taken for an upright one
        turned, turn = _turned_face(rgb, cfg, (2,), beat=lm.detection.score + TURN_MARGIN)
        if turned is not None:
            return turned, turn, ""
    return lm, 0, ""


def _face_needs_subject(cfg: PipelineConfig, method: ShapeMethod) -> bool:
    """Whether a face's relief wants the subject's silhouette: not when its region holds the face alone, nor for a
    method that designs the whole frame."""
    return REGIONS[cfg.region].below_chin != 0.0 and not method.whole_frame


def _person_beside(rgb: np.ndarray, cfg: PipelineConfig, method: ShapeMethod) -> Future | None:
    """The photo's person probability (:func:`~basrelief.face.segment.person_probability`), begun beside the face's
    search where the subject's silhouette will be wanted with a face found (:func:`_subject`): its model needs no
    face, and the two models' runs are each too short to keep both cores busy. None where it will not be."""
    from ..face.detect import model_ready
    from ..face.segment import SEGMENTATION_MODEL, person_probability

    if not _face_needs_subject(cfg, method):
        return None
    model_ready(SEGMENTATION_MODEL)  # made here: making it silences stderr, which the face's search may write to
    return beside(lambda: person_probability(rgb))


def _subject(rgb: np.ndarray, lm, cfg: PipelineConfig, method: ShapeMethod, person: np.ndarray | None = None):
    """The subject's silhouette in the photo (:func:`~basrelief.face.segment.subject_mask`), or None where the relief
    needs none: the face region holds the face alone, and a method of the whole frame designs it all. ``person``: the
    photo's person probability if already made."""
    from ..face.landmarks import NOSE_TIP
    from ..face.segment import subject_mask

    if lm is not None and not _face_needs_subject(cfg, method):
        return None
    return subject_mask(rgb, person, nose=None if lm is None else lm.points[NOSE_TIP, :2],
                        face=None if lm is None else _face_of(lm.detection),
                        others=() if lm is None else [_face_of(d) for d in lm.others])


def _face_in_frame(grey: np.ndarray, rgb: np.ndarray, lm, subject, cfg: PipelineConfig, method: ShapeMethod) -> Located:
    """A face's photo aligned into the frame (a similarity: it keeps its proportions; the dense alignment warps the
    template onto the photo's 468 landmarks instead), with its parts (the glasses' frames whole:
    :mod:`basrelief.relief.accessories`) and the masks its method needs."""
    from .accessories import glasses_frames
    from ..face.align import align_face
    from ..face.parts import find_spectacles
    from ..face.mask import eye_regions
    from .frontend import face_frame, fitted_head, npr_abstraction, relief_outline

    size, region = cfg.size, REGIONS[cfg.region]
    aligned, affine, frame_points = align_face(grey, lm.points, size, region=cfg.region)
    aligned = np.clip(aligned, 0.0, 1.0).astype(np.float32)
    abstraction = head = None
    if method.relit:  # the abstraction needs only the eyes: made beside everything else the frame needs
        eyes = eye_regions(frame_points, size)
        abstraction = beside(lambda: npr_abstraction(aligned, eyes, cfg))
    spectacles = find_spectacles(rgb, lm.points)  # before the head: glasses move the landmarks it is fitted to
    if method.relit:
        # Here, not in a third thread beside the parts: the abstraction's many short OpenCV calls each wait for the
        # interpreter's lock again, and a third thread of Python holding it slowed them more than the head's fit
        # beside the parts gained (bench/README.md, "Speed (issue 30), stop 45").
        head = fitted_head(frame_points, size, aligned, glasses=spectacles is not None)
    parts = portrait_parts(rgb, lm, subject, affine, size, spectacles)
    glasses = glasses_frames(parts, frame_points, aligned)
    outline = None
    if subject is not None:
        outline = _warp_mask(subject.mask, affine, size) & truncation(frame_points, region, size)
    # A method of the whole frame needs no template or mask: the photo is all it designs from; one that takes the
    # photo as it is (not relit) needs the mask only, not the template behind it.
    frame, held, face_held = None, None, None  # held: the relief's mask; None = the whole frame
    if method.relit:
        frame = face_frame(frame_points, cfg, outline, parts=parts, head=head, photo=aligned)
        held, face_held = frame.mask, frame.face
    elif not method.whole_frame:
        held = face_held = relief_outline(frame_points, cfg, outline)
    if held is not None and face_held.sum() < 64:
        raise FaceNotFoundError("the face is almost entirely outside the working frame; crop the photo around the face")
    held = np.ones(aligned.shape, bool) if held is None else held
    return Located(aligned, affine, held, lm.points, frame_points, frame, abstraction, subject is not None, 0,
                   aligned.shape, parts, glasses)


def portrait_parts(rgb: np.ndarray, lm, subject, affine: np.ndarray, size: tuple[int, int], spectacles=False):
    """The portrait's parts (:func:`~basrelief.face.parts.face_parts`) of the photo, within the subject's
    silhouette, moved into the working frame by the photo-to-frame ``affine``. A method or region that needed no
    silhouette (or found only the whole frame) has the person's found here (the selfie model alone). ``spectacles``:
    the glasses already found on the photo (:func:`~basrelief.face.parts.find_spectacles`; None: none), or False."""
    from ..face.landmarks import NOSE_TIP
    from ..face.parts import face_parts

    if subject is None or subject.kind == "frame":
        from ..face.segment import component_at, person_probability

        silhouette = component_at(person_probability(rgb) > 0.5, lm.points[NOSE_TIP, :2])
    else:
        silhouette = subject.mask
    return face_parts(rgb, lm.points, silhouette, frame=(affine, size), spectacles=spectacles)


def _subject_in_frame(grey: np.ndarray, subject, no_face: str, cfg: PipelineConfig, method: ShapeMethod) -> Located:
    """A photo without a face: its main subject centred in the frame, its silhouette what the relief holds."""
    from .frontend import npr_abstraction, subject_frame

    size = cfg.size
    affine = _subject_affine(subject.mask, size)
    aligned = cv2.warpAffine(grey, affine, size, flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REFLECT_101)
    aligned = np.clip(aligned, 0.0, 1.0).astype(np.float32)
    in_frame = _warp_mask(subject.mask, affine, size)
    if cv2.erode(in_frame.astype(np.uint8), np.ones((5, 5), np.uint8)).sum() < 64:  # thinner than a relief
        raise FaceNotFoundError(f"nothing to sculpt: {no_face}, and the photo's subject is too thin to "
                                "make a relief of")
    abstraction, frame = None, None
    if method.relit:  # no eyes to correct: the abstraction made beside the subject's dome
        abstraction = beside(lambda: npr_abstraction(aligned, np.zeros(aligned.shape, bool), cfg))
        frame = subject_frame(in_frame, cfg)
    held = frame.mask if method.relit else np.ones(aligned.shape, bool) if method.whole_frame else in_frame
    return Located(aligned, affine, held, np.zeros((0, 3), np.float32), None, frame, abstraction, True, 0,
                   aligned.shape)


TURNS = (2, 1, 3)  # quarter turns tried when the photo shows no face upright: upside down first, then either side
# The detector takes an upside-down face for an upright one, and the landmark model fits it so (mouth on the eyes),
# but scores it lower than an upright face (bench/README.md, "Tuning record": the turned face). Below DOUBTFUL_SCORE
# the photo turned 180 degrees is looked at too, and taken when its face scores TURN_MARGIN more; an upright photo
# scoring above it costs nothing more.
DOUBTFUL_SCORE = 0.75
TURN_MARGIN = 0.15
# A face found only in a turned photo had three more orientations' chances to be a false one, and photos are upright
# far more often than not: it must convince the landmark model more than an upright face must (its face score, 0.5
# upright). Real faces turned score 0.96-1.0 (the astronaut and the camera man at 512 and 160 px, each turn); the
# false ones scikit-image's photos gave, a rocket's window turned 90 degrees and a galaxy field turned 180, 0.67 and
# 0.54.
TURNED_FACE_SCORE = 0.9


def _turned_face(rgb: np.ndarray, cfg: PipelineConfig, turns: tuple[int, ...], beat: float = 0.0):
    """``(landmarks, k)`` of the face found in the photo turned ``k`` quarter turns counter-clockwise (``np.rot90``),
    the first of ``turns`` that shows one whose detection scores more than ``beat`` and whose landmarks score at least
    :data:`TURNED_FACE_SCORE`; ``(None, 0)`` when none does."""
    from ..face.landmarks import find_landmarks

    for k in turns:
        try:
            lm = find_landmarks(np.ascontiguousarray(np.rot90(rgb, k)), cfg.face_index)
        except FaceNotFoundError:
            continue
        if lm.detection.score > beat and lm.score >= TURNED_FACE_SCORE:
            return lm, k
    return None, 0


def turn_warning(turn: int) -> str:
    """What a user is told when the face was found only in the photo turned ``turn`` quarter turns."""
    how = {1: "90 degrees counter-clockwise", 2: "180 degrees (it was upside down)", 3: "90 degrees clockwise"}[turn]
    return (f"the face is upright only with the photo turned {how}: the relief is of the turned photo "
            "(report.json's affine and landmarks are still in the photo's own pixels)")


def turn_matrix(turn: int, shape: tuple[int, int]) -> np.ndarray:
    """The 3x3 map from a photo's pixels (x, y) to those of ``np.rot90(photo, turn)``; ``shape`` is the photo's (H, W)."""
    h, w = shape
    return {0: np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1]]),
            1: np.array([[0.0, 1, 0], [-1, 0, w - 1], [0, 0, 1]]),  # (x, y) -> (y, W-1-x)
            2: np.array([[-1.0, 0, w - 1], [0, -1, h - 1], [0, 0, 1]]),  # (x, y) -> (W-1-x, H-1-y)
            3: np.array([[0.0, -1, h - 1], [1, 0, 0], [0, 0, 1]])}[turn % 4]  # (x, y) -> (H-1-y, x)


def in_photo(landmarks: np.ndarray, affine: np.ndarray, turn: int, shape: tuple[int, int]):
    """The landmarks and the photo-to-frame affine of a turned photo, in the pixels of the photo as it was given."""
    if turn == 0:
        return landmarks, affine
    t = turn_matrix(turn, shape)
    back = np.linalg.inv(t)
    points = np.array(landmarks, np.float32, copy=True)
    if len(points):
        xy1 = np.c_[points[:, :2].astype(np.float64), np.ones(len(points))]
        points[:, :2] = (xy1 @ back.T)[:, :2]
    return points, np.asarray(affine, np.float64) @ t


def _face_of(detection) -> tuple[np.ndarray, float]:
    """A detected face as what the subject's silhouette is parted by: its centre and size, photo pixels."""
    return detection.centre, detection.size


def several_faces_warning(faces: int, index) -> str:
    """What a user is told when the photo holds more than one face: which was taken, and how to take another."""
    taken = "face 0, the largest" if index == "largest" else f"face {index}"
    return (f"the photo has {faces} faces; the relief is of {taken} (the others are left out of it); "
            f"pick another with --face N, N from 0 to {faces - 1}, largest first")


# The bundled astronaut (512x512) is magnified 2x into the default frame; past 3x the frame's pixels are mostly
# interpolated ones and the relief shows the photo's pixels as soft steps.
MAX_MAGNIFICATION = 3.0


def magnification(affine: np.ndarray) -> float:
    """How many working-frame pixels one photo pixel becomes along each side (the similarity's scale)."""
    a = np.asarray(affine, np.float64)[:, :2]
    return float(np.sqrt(abs(np.linalg.det(a))))


def magnification_warning(photo_shape: tuple[int, int], affine: np.ndarray, size: tuple[int, int],
                          limit: float = MAX_MAGNIFICATION) -> str | None:
    """A warning when the photo is too small for the working frame (magnified more than ``limit`` times into it),
    naming its size and the size at which it would fill the frame at the frame's own resolution; else None."""
    s = magnification(affine)
    if s <= limit:
        return None
    h, w = photo_shape
    return (f"the photo is only {w}x{h} pixels: the {size[0]}x{size[1]} working frame magnifies it {s:.1f}x, so the "
            f"relief shows its pixels as soft steps; the frame needs a photo of about {round(w * s)}x{round(h * s)} "
            "pixels (give a larger photo, or a smaller --frame-size)")


def _warp_mask(mask: np.ndarray, affine: np.ndarray, size: tuple[int, int], smooth: float = 0.012) -> np.ndarray:
    """A photo's mask moved into the working frame by the photo-to-frame affine, its outline smoothed over
    ``smooth`` of the frame height (a jagged silhouette would stand as ribs on the relief's edge; at 0.004 the
    person model's steps along the astronaut's straps and latch still stood as notches on her shoulder). A blur
    that wide is made on the half grid (:func:`~basrelief.core.numerics.pyramid_blur`): 3.1 ms where the full one
    takes 10.4, and 13 of the astronaut's 299 568 mask pixels on the other side of the threshold."""
    m = cv2.warpAffine(mask.astype(np.float32), affine, size, flags=cv2.INTER_LINEAR)
    sigma = smooth * size[1]
    blurred = pyramid_blur(m, sigma) if sigma >= HALF_GRID_SIGMA else cv2.GaussianBlur(m, (0, 0), max(sigma, 0.5))
    return blurred >= 0.5


# The truncation's margin: the field below the bust's lowest point and beside its widest, a share of the frame's
# height and width, so that the edge's roll (shape.edge.bounded_edge) stands inside the frame, not cut by it.
TRUNCATION_MARGIN = 0.03
# The oval's upper arc: a superellipse's exponent (2, an ellipse; larger, squarer shoulders to the arc, so that
# big hair or a hat near the frame's top corners keeps more of itself).
CROWN_EXPONENT = 3.0


def truncation(frame_points: np.ndarray, region, size: tuple[int, int], margin: float = TRUNCATION_MARGIN) -> np.ndarray:
    """The part of the working frame a region keeps of the subject's silhouette, bool (H, W): the inside of an oval
    round the face's midline, the frame's ``margin`` inside its edges.

    Below the chin, a half-ellipse from the chin's row to the bust's lowest row (``below_chin`` face heights under
    the chin, or the frame's bottom less ``margin``), as wide as the frame less ``margin`` each side (a head's: a face
    height each side at most). Above it, as wide at the chin's row and rising to the frame's top less ``margin``, a
    superellipse of exponent :data:`CROWN_EXPONENT`. The bust ends in that curve under the shoulders, the truncation
    a medallist cuts, not in the frame's straight edge, where a relief stood at full height (a cliff on a plaque, a
    bare strip on a coin); a back, a coat or big hair running off the frame's side or top is cut by the oval's
    upper arc, not by a straight line along the frame."""
    from ..face.landmarks import CHIN, NOSE_TIP
    from ..face.parts import face_axes

    w, h = size
    p = np.asarray(frame_points, np.float64)
    chin_row, centre = float(p[CHIN, 1]), float(p[NOSE_TIP, 0])
    top, side = margin * h, min(centre, w - 1 - centre) - margin * w
    lowest, half_width = h - 1 - margin * h, side
    if region.below_chin is not None:  # a head's neck: cut round under it, a face height either side at most
        face_px = face_axes(p).unit
        lowest, half_width = min(lowest, chin_row + region.below_chin * face_px), min(half_width, face_px)
    rows, cols = np.ogrid[:h, :w]
    inset = (rows >= top) & (cols >= margin * w) & (cols <= w - 1 - margin * w)
    height = chin_row - top
    if side <= 0 or height <= 0:  # a face at the frame's side or top: the frame's straight inset above the chin
        keep = inset & (rows <= chin_row)
    else:
        keep = inset & (rows <= chin_row) & (np.abs((cols - centre) / side) ** CROWN_EXPONENT
                                             + np.abs((chin_row - rows) / height) ** CROWN_EXPONENT <= 1.0)
    depth = lowest - chin_row
    if depth <= 0 or half_width <= 0:  # a face reaching the frame's bottom or side: only the rows above the chin
        return keep
    below = ((cols - centre) / half_width) ** 2 + ((rows - chin_row) / depth) ** 2 <= 1.0
    return keep | (inset & (rows > chin_row) & below)


def _subject_affine(mask: np.ndarray, size: tuple[int, int], fill: float = 0.9) -> np.ndarray:
    """The photo-to-frame similarity that centres a subject's bounding box in the frame, ``fill`` of it."""
    w, h = size
    rows, cols = np.nonzero(mask)
    y0, y1, x0, x1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    s = fill * min(w / (x1 - x0), h / (y1 - y0))
    cx, cy = (x0 + x1 - 1) / 2, (y0 + y1 - 1) / 2
    return np.array([[s, 0.0, (w - 1) / 2 - s * cx], [0.0, s, (h - 1) / 2 - s * cy]])


