"""The paper's method, stage after stage: photo -> face frame -> NPR -> relit images -> relief images ->
shape -> height field. Each stage is a function of the sub-packages; this module only composes them,
times them and keeps their pictures (Wu et al., Fig. 1b).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from . import geometry
from .concurrency import beside, together
from .config import WIDTH_TO_DEPTH, PipelineConfig
from .errors import ConfigError, FaceNotFoundError
from .geometry import LUMA
from .stages import Progress, StageRecorder
from .variants import REGIONS, shape_method

STAGES = ("face", "subject", "align", "npr", "relight", "mapping", "shape")
# With a prior the recovery gives only the detail (the prior's low-pass replaces its own), and conjugate gradients
# settle the low frequencies last: integrating the normals to a relative residual of 1e-2 instead of 1e-5 takes 3
# iterations instead of 10 and leaves the detail band within 0.3 % (rms) of the converged one (astronaut, 701x841).
DETAIL_ONLY_TOL = 1e-2
# For the same reason shape from shading runs two smooth-and-project iterations at its finest level, not three (a
# fifth less of its work; held-out faces, tuning seeds 6101-6103, bench_portrait.py's measures with --region face:
# face curvature 0.838 -> 0.837). Its coarsest level stays: without it that curvature fell to 0.832.
DETAIL_ONLY_ITERATIONS = 2


@dataclass
class Relief:
    """Everything a run produced: the height field and what it was made from.

    heights : (H, W) float32, pixel units, 0 on the background, ``W / width_to_depth`` at its highest.
    normals : (H, W, 3) float32 unit normals of ``heights``.
    mask : (H, W) bool, what the relief holds: the face, or the whole subject (head, hair, shoulders, an animal).
    images : each stage's picture by name (grey (H, W) in [0, 1], or a stack (k, H, W) for the lights).
    lights : (k, 3) the light of each relit / relief image.
    landmarks : (468, 3) in input-photo pixels ((0, 3) when no face was found); ``affine`` (2x3) maps
        input-photo pixels to height-map pixels.
    """

    heights: np.ndarray
    normals: np.ndarray
    mask: np.ndarray
    images: dict[str, np.ndarray]
    lights: np.ndarray
    timings: dict[str, float]
    landmarks: np.ndarray
    affine: np.ndarray
    config: PipelineConfig
    warnings: list[str] = field(default_factory=list)

    @property
    def depth(self) -> float:
        return float(self.heights[self.mask].max()) if self.mask.any() else 0.0


def _as_rgb(image: np.ndarray) -> np.ndarray:
    try:
        a = np.asarray(image, dtype=np.float32)
    except (TypeError, ValueError):
        raise ConfigError("an image must be an array of numbers in [0, 1]") from None
    if a.ndim == 2:
        return np.repeat(a[..., None], 3, axis=-1)
    if a.ndim == 3 and a.shape[-1] == 3:
        return a
    raise ConfigError(f"an image is (H, W) grey or (H, W, 3) colour, got shape {a.shape}")


def _grey(rgb: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(rgb @ LUMA, dtype=np.float32)


def make_relief(image: np.ndarray, config: PipelineConfig | None = None, progress: Progress | None = None) -> Relief:
    """Make the bas-relief of a photograph (float in [0, 1], grey or RGB): of its face, head or bust
    (``config.face.region``), or of its main subject when it shows no face.

    Raises :class:`~basrelief.errors.FaceNotFoundError` when there is nothing to sculpt (a blank image),
    or when no face is found and ``config.require_face`` is set.

    The caller's thread settings are its own: the doors (``basrelief make``, the batch's workers, the web page's
    jobs) hold BLAS to one thread around it (:func:`~basrelief.concurrency.parts_own_the_cores`), a library
    caller may do the same.
    """
    return _make_relief(image, config, progress)


def _make_relief(image: np.ndarray, config: PipelineConfig | None, progress: Progress | None) -> Relief:
    from .face.align import align_face
    from .face.landmarks import NOSE_TIP, find_landmarks
    from .face.segment import subject_mask
    from .face.mask import eye_regions
    from .frontend import face_frame, match_tone, npr_abstraction, relief_outline, relight_to, subject_frame
    from .mapping import map_image
    from .shape import recover

    cfg = config or PipelineConfig()
    method = shape_method(cfg.method)
    region = REGIONS[cfg.face.region]
    rgb = np.clip(np.nan_to_num(_as_rgb(image)), 0.0, 1.0)
    rec = StageRecorder(list(STAGES), progress)
    warnings: list[str] = []
    size = cfg.face.size
    lights = method.lights()

    photo_shape = rgb.shape[:2]
    turn = 0  # quarter turns (counter-clockwise) that made the photo upright
    with rec.stage("face"):
        try:
            lm = find_landmarks(rgb, cfg.face_index, cfg.face)
            if lm.detection.score < DOUBTFUL_SCORE:  # perhaps an upside-down face taken for an upright one
                turned, turn = _turned_face(rgb, cfg, (2,), beat=lm.detection.score + TURN_MARGIN)
                lm = turned or lm
        except FaceNotFoundError as exc:
            # Only now, and so at no cost to an upright photo: an upside-down or sideways one has its face found turned.
            lm, turn = _turned_face(rgb, cfg, TURNS)
            if lm is None:
                if cfg.require_face or cfg.face_index != "largest":  # a face asked for by its index must be there
                    raise
                no_face = str(exc)
        if turn:
            rgb = np.ascontiguousarray(np.rot90(rgb, turn))
            warnings.append(turn_warning(turn))

    with rec.stage("subject"):
        # Everything but the face region sculpts the subject's silhouette; without a face, the subject is all.
        subject = None
        if lm is None or (region.below_chin != 0.0 and not method.whole_frame):
            subject = subject_mask(rgb, nose=None if lm is None else lm.points[NOSE_TIP, :2],
                                   face=None if lm is None else _face_of(lm.detection),
                                   others=() if lm is None else [_face_of(d) for d in lm.others])
        if lm is None:
            warnings.append(f"{no_face}; the relief is of the photo's main subject ({subject.kind} mask), "
                            "with no face template")
        elif lm.faces > 1:
            warnings.append(several_faces_warning(lm.faces, cfg.face_index))

    with rec.stage("align"):
        grey = _grey(rgb)
        if lm is not None:
            # The photo moves by a similarity only (it keeps its proportions); the dense alignment warps
            # the template onto the photo's 468 landmarks instead.
            aligned, affine, frame_points = align_face(grey, lm.points, size, config=cfg.face)
            aligned = np.clip(aligned, 0.0, 1.0).astype(np.float32)
            if method.relit:  # the abstraction needs the eyes, not the template: made beside the template's fit
                eyes = eye_regions(frame_points, size, cfg.face)
                abstraction = beside(lambda: npr_abstraction(aligned, eyes, cfg))
            if subject is not None:
                subject_in_frame = _warp_mask(subject.mask, affine, size) & _below_chin_cut(frame_points, region, size)
            # A method of the whole frame needs no template or mask: the photo is all it designs from; one that
            # takes the photo as it is (not relit) needs the mask only, not the template behind it.
            outline = None if subject is None else subject_in_frame
            frame, held = None, None  # held: the relief's mask; None = the whole frame
            if method.relit:
                frame = face_frame(frame_points, cfg, outline)
                held, face_held = frame.mask, frame.face
            elif not method.whole_frame:
                held = face_held = relief_outline(frame_points, cfg, outline)
            if held is not None and face_held.sum() < 64:
                raise FaceNotFoundError("the face is almost entirely outside the working frame; crop the photo around the face")
            landmarks = lm.points
        else:
            affine = _subject_affine(subject.mask, size)
            aligned = cv2.warpAffine(grey, affine, size, flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REFLECT_101)
            aligned = np.clip(aligned, 0.0, 1.0).astype(np.float32)
            in_frame = _warp_mask(subject.mask, affine, size)
            if cv2.erode(in_frame.astype(np.uint8), np.ones((5, 5), np.uint8)).sum() < 64:  # thinner than a relief
                raise FaceNotFoundError(f"nothing to sculpt: {no_face}, and the photo's subject is too thin to "
                                        "make a relief of")
            if method.relit:  # no eyes to correct: the abstraction made beside the subject's dome
                abstraction = beside(lambda: npr_abstraction(aligned, np.zeros(aligned.shape, bool), cfg))
            frame = subject_frame(in_frame, cfg) if method.relit else None
            held = frame.mask if method.relit else None if method.whole_frame else in_frame
            landmarks, frame_points = np.zeros((0, 3), np.float32), None
        rec.keep("input", aligned)
        small = magnification_warning(photo_shape, affine, size)
        if small:
            warnings.append(small)
        held = np.ones(aligned.shape, bool) if held is None else held
        rec.keep("subject", held)

    if not method.relit:  # the earlier single-image methods (paper Fig. 13): the aligned photo as it is
        heights, mask, lights = _photo_method(method, aligned, held, subject is not None, cfg, rec)
        rec.done()
        landmarks, affine = _in_photo(landmarks, affine, turn, photo_shape)
        return Relief(heights=heights, normals=geometry.height_to_normals(heights), mask=mask, images=rec.images,
                      lights=lights, timings=rec.timings, landmarks=landmarks, affine=affine, config=cfg,
                      warnings=warnings)

    # The prior's compression needs only the frame: it is made beside the relighting, the mapping and the recovery.
    prior_made = beside(lambda: _prior(frame, frame_points, aligned, cfg)) if method.prior else None

    with rec.stage("npr"):  # begun beside the align stage: what is timed here is what was left of it
        toned = match_tone(abstraction.result(), frame)
        rec.keep("npr", toned)

    with rec.stage("relight"):
        relit = relight_to(toned, frame, lights, cfg)
        rec.keep("relit", relit)

    with rec.stage("mapping"):
        if cfg.mapping.enabled:
            weights = cfg.mapping.weights or None
            mapped = np.stack(together(*[
                (lambda img=img, name=name: map_image(img, frame.mask, name, weights, cfg.mapping.chunk))
                for img, name in zip(relit, method.networks)]))
        else:
            mapped = relit
        rec.keep("relief_images", mapped)

    with rec.stage("shape"):
        shape_cfg = cfg.sfs if method.recovery == "sfs" else cfg.ps
        if method.prior and method.recovery == "sfs":
            shape_cfg = replace(shape_cfg, integration_tol=max(shape_cfg.integration_tol, DETAIL_ONLY_TOL),
                                iterations=min(shape_cfg.iterations, DETAIL_ONLY_ITERATIONS))
        start = None
        # The face prior (and for a portrait, the dome of the silhouette) gives the low frequencies, the
        # recovery the detail; with ``prior.sfs_start`` shape from shading also starts from it, so waits for it.
        if method.prior and cfg.prior.sfs_start and method.recovery == "sfs":
            from .shape.prior import masked_lowpass

            prior, known = prior_made.result()
            # The start is the prior's low frequencies (its finer kinks - the compression's bins - are no
            # detail to keep), at the paper's 50:1 the relief images stand for, whatever the ratio asked for.
            low = masked_lowpass(prior, known, cfg.prior.sigma * size[0])
            start = np.where(known, low * np.float32(cfg.width_to_depth / WIDTH_TO_DEPTH), np.nan)
        heights = recover(list(mapped), lights, frame.mask, method.recovery, shape_cfg,
                          width_to_depth=cfg.width_to_depth, init=start)
        if method.prior:
            from .shape.prior import fuse

            prior, known = prior_made.result()
            heights, detail = fuse(heights, prior, frame.mask, cfg.prior, prior_mask=known,
                                   width_to_depth=cfg.width_to_depth)
            rec.keep("prior", prior)  # height fields (pixel units), not greys
            rec.keep("detail", detail)
        if subject is not None:
            heights = _strikeable(heights, frame.mask, cfg)
        normals = geometry.height_to_normals(heights)
    rec.done()
    landmarks, affine = _in_photo(landmarks, affine, turn, photo_shape)
    return Relief(heights=heights, normals=normals, mask=frame.mask, images=rec.images, lights=lights,
                  timings=rec.timings, landmarks=landmarks, affine=affine, config=cfg, warnings=warnings)


def _prior(frame, frame_points, aligned: np.ndarray, cfg: PipelineConfig) -> tuple[np.ndarray, np.ndarray]:
    """The prior relief and where it is known: the subject's depth or the fitted head's, compressed, when the
    frame has one (the fitted head first refined by the ``aligned`` photo's shading); else the template's relief
    warped onto the landmarks."""
    from .shape.prior import prior_relief, subject_prior

    if frame.depth is not None:
        depth = frame.depth
        if cfg.prior.photo_refined and frame_points is not None:
            from .face.mask import painted_regions
            from .prior.shading import shading_refined_depth

            # The lips' and brows' pictures are colour more than shading: there the head's own forms stay.
            skin = frame.face & ~painted_regions(frame_points, cfg.face.size)
            depth = shading_refined_depth(depth, frame.depth_mask, aligned, skin)
        return (subject_prior(depth, frame.depth_mask, width_to_depth=cfg.width_to_depth),
                frame.mask & frame.depth_mask)
    return prior_relief(frame_points, frame.mask, cfg.prior, warp=frame.warp, face=cfg.face,
                        width_to_depth=cfg.width_to_depth)


def _photo_method(method, aligned: np.ndarray, subject: np.ndarray, has_silhouette: bool, cfg: PipelineConfig,
                  rec: StageRecorder):
    """The relief of a method that takes the aligned photo itself: ``(heights, mask, lights)``.

    image-match designs the whole frame (``subject`` is all of it), as the paper's Fig. 13 shows [5] (with its
    background): its shading under the design lights is the photo. rubbing restores what the relief holds.
    The stage pictures stand in for the relit and relief images: the target and what the relief shows.
    """
    from .shape import recover
    from .shape.image_match import radiance
    from .shape.rubbing import rubbing_layers

    with rec.stage("npr"):
        rec.keep("npr", aligned)  # no NPR: these methods take the photograph as it is
    if method.recovery == "image_match":
        lights = np.stack([geometry.unit(l) for l in cfg.image_match.lights])
        mask = subject
        with rec.stage("relight"):
            rec.keep("relit", np.stack([aligned] * len(lights)))  # the picture each design light is to show
        with rec.stage("shape"):
            heights = recover([aligned] * len(lights), lights, mask, "image_match", cfg.image_match,
                              width_to_depth=cfg.width_to_depth)
        rec.keep("relief_images", np.stack([np.clip(radiance(heights.astype(np.float64), l), 0, 1) for l in lights]
                                           ).astype(np.float32))
        return heights, mask, lights
    lights = np.zeros((0, 3))
    with rec.stage("shape"):
        layers = rubbing_layers(aligned, subject, cfg.rubbing)
        rec.keep("relit", np.stack([layers.base, np.clip(layers.detail * 2.0 + 0.5, 0, 1)]))  # the two layers
        heights = recover([aligned], lights, subject, "rubbing", cfg.rubbing, width_to_depth=cfg.width_to_depth)
        if has_silhouette:
            heights = _strikeable(heights, subject, cfg)
    rec.keep("relief_images", rec.images["relit"])
    return heights, subject, lights


TURNS = (2, 1, 3)  # quarter turns tried when the photo shows no face upright: upside down first, then either side
# The detector takes an upside-down face for an upright one, and the landmark model fits it so (mouth on the eyes),
# but scores it lower: measured 0.52-0.64 upside down against 0.79-0.96 upright (the astronaut: colour, grey, cropped,
# 128 px; the camera man). Below DOUBTFUL_SCORE the photo turned 180 degrees is looked at too, and taken when its face
# scores TURN_MARGIN more; an upright photo scoring above it costs nothing more.
DOUBTFUL_SCORE = 0.75
TURN_MARGIN = 0.15


def _turned_face(rgb: np.ndarray, cfg: PipelineConfig, turns: tuple[int, ...], beat: float = 0.0):
    """``(landmarks, k)`` of the face found in the photo turned ``k`` quarter turns counter-clockwise (``np.rot90``),
    the first of ``turns`` that shows one whose detection scores more than ``beat``; ``(None, 0)`` when none does."""
    from .face.landmarks import find_landmarks

    for k in turns:
        try:
            lm = find_landmarks(np.ascontiguousarray(np.rot90(rgb, k)), cfg.face_index, cfg.face)
        except FaceNotFoundError:
            continue
        if lm.detection.score > beat:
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


def _in_photo(landmarks: np.ndarray, affine: np.ndarray, turn: int, shape: tuple[int, int]):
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


def _warp_mask(mask: np.ndarray, affine: np.ndarray, size: tuple[int, int], smooth: float = 0.004) -> np.ndarray:
    """A photo's mask moved into the working frame by the photo-to-frame affine, its outline smoothed over
    ``smooth`` of the frame height (a jagged silhouette would stand as ribs on the relief's edge)."""
    m = cv2.warpAffine(mask.astype(np.float32), affine, size, flags=cv2.INTER_LINEAR)
    return cv2.GaussianBlur(m, (0, 0), max(smooth * size[1], 0.5)) >= 0.5


def _below_chin_cut(frame_points: np.ndarray, region, size: tuple[int, int]) -> np.ndarray:
    """The rows a region keeps of the silhouette: all (bust), or down to ``below_chin`` face heights under the chin."""
    w, h = size
    keep = np.ones((h, w), bool)
    if region.below_chin is not None:
        from .face.landmarks import CHIN, FOREHEAD

        p = np.asarray(frame_points, np.float64)
        face_px = float(np.hypot(*(p[CHIN, :2] - p[FOREHEAD, :2])))
        keep[int(np.ceil(p[CHIN, 1] + region.below_chin * face_px)):] = False
    return keep


def _subject_affine(mask: np.ndarray, size: tuple[int, int], fill: float = 0.9) -> np.ndarray:
    """The photo-to-frame similarity that centres a subject's bounding box in the frame, ``fill`` of it."""
    w, h = size
    rows, cols = np.nonzero(mask)
    y0, y1, x0, x1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    s = fill * min(w / (x1 - x0), h / (y1 - y0))
    cx, cy = (x0 + x1 - 1) / 2, (y0 + y1 - 1) / 2
    return np.array([[s, 0.0, (w - 1) / 2 - s * cx], [0.0, s, (h - 1) / 2 - s * cy]])


def _strikeable(heights: np.ndarray, mask: np.ndarray, cfg: PipelineConfig) -> np.ndarray:
    """The relief meeting the flat field with a bounded slope (no cliff at the silhouette: a die can strike
    it), at the exact width:depth ratio again."""
    from .prior.inflate import bounded_edge
    from .shape.scale import scale_to_ratio

    return scale_to_ratio(bounded_edge(heights, mask, cfg.edge_slope, roll=cfg.edge_roll), mask, cfg.width_to_depth)
