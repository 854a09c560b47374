"""The subject's mask: a person's silhouette, or for what is not a person, a salient foreground.

* A person: MediaPipe's selfie segmentation (``selfie_segmentation.tflite``, Apache-2.0; a MobileNetV3
  encoder with a small decoder, 256x256 RGB in [0, 1] in, a person probability per input pixel out).
  Its 256x256 output is upsampled to the photo and refined with He et al.'s guided filter (2013,
  "Guided Image Filtering") so that the silhouette follows the photo's own edges (hair, collar).
* Not a person (an animal, an object): spectral-residual saliency (Hou & Zhang 2007) weighted by a
  centre prior seeds GrabCut (Rother et al. 2004), which grows it into the object by its colours.
* The whole frame only when neither gives a plausible region.

The selfie model also fires on cats and coffee cups (it covers most of the bundled chelsea photo), so "person"
needs a human face too: the landmark model must accept a face, and it must lie inside the silhouette.
A blank or uniform photo has nothing to sculpt and is refused with :class:`FaceNotFoundError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from ..core.errors import FaceNotFoundError
from .detect import _as_rgb_float, grey_mean, run_model
from .mask import fill_holes, own_share

SEGMENTATION_MODEL = "selfie_segmentation.tflite"
SEGMENTATION_SIZE = 256
MIN_PERSON_COVER = 0.02  # a person silhouette covers at least this fraction of the frame
MIN_CONTRAST = 0.02  # grey 1st-to-99th percentile range below which a photo is blank/uniform
SIDE_CUT = 0.1  # a salient region covering more of a frame side than this runs off that side
WORK_SIDE = 200  # longer side, pixels, at which saliency and GrabCut run (the mask is refined after)
MIN_SUBJECT, MAX_SUBJECT = 0.01, 0.97  # a salient region outside these frame fractions is implausible

SubjectKind = Literal["person", "salient", "frame"]
SEARCH = "search"  # subject_mask's ``nose``: look for a face with the landmark model


@dataclass(frozen=True)
class SubjectMask:
    """The subject of a photo: ``mask`` (H, W) bool, ``kind`` how it was found, and ``probability``
    (H, W) float32 in [0, 1], the soft mask it was thresholded from (all ones for ``"frame"``)."""

    mask: np.ndarray
    kind: SubjectKind
    probability: np.ndarray


def refine_to_photo(prob_small: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    """A low-resolution probability map upsampled to ``rgb``'s size and edge-aligned with it.

    The guided filter fits, in each window, the probability as an affine function of the photo's
    colours, so a soft edge moves onto the photo's edge. Its radius covers two low-resolution pixels
    (the upsampling's uncertainty); ``eps`` = 1e-3 lets steps of a few percent count as edges. The guide
    is the photo's luminance: a colour guide costs three times as much (bench/README.md, "Tuning record")."""
    h, w = rgb.shape[:2]
    up = cv2.resize(prob_small.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    radius = max(2, round(2 * max(h, w) / max(prob_small.shape)))
    grey = cv2.cvtColor(np.ascontiguousarray(rgb, np.float32), cv2.COLOR_RGB2GRAY)
    out = cv2.ximgproc.guidedFilter(grey, up, radius, 1e-3)
    return np.clip(out, 0.0, 1.0)


def person_probability(rgb: np.ndarray) -> np.ndarray:
    """Probability (H, W) float32 in [0, 1] that each pixel shows a person (selfie segmentation).

    The photo is resized to the model's 256x256 without letterboxing, as MediaPipe's selfie graph feeds
    it: stretching gives the subject all 256 rows or columns, and letterboxing would hardly change the
    covered fraction (bench/README.md, "Tuning record")."""
    return _person_probability(_as_rgb_float(rgb))


def _person_probability(img: np.ndarray) -> np.ndarray:
    """:func:`person_probability` of a photo already made float32 RGB in [0, 1] (by :func:`_as_rgb_float`)."""
    interp = cv2.INTER_AREA if max(img.shape[:2]) > SEGMENTATION_SIZE else cv2.INTER_LINEAR
    tensor = cv2.resize(img, (SEGMENTATION_SIZE, SEGMENTATION_SIZE), interpolation=interp)[None]
    prob = run_model(SEGMENTATION_MODEL, tensor)[0][0, :, :, 0]  # the model ends in a sigmoid
    return refine_to_photo(prob, img)


def check_something_to_sculpt(rgb: np.ndarray, source: str = "the photo") -> None:
    """Raise :class:`FaceNotFoundError` when the photo is blank or uniform (no contrast anywhere)."""
    _check_contrast(_as_rgb_float(rgb), source)


def _check_contrast(img: np.ndarray, source: str) -> None:
    """:func:`check_something_to_sculpt` of a photo already made float32 RGB in [0, 1]."""
    step = max(1, max(img.shape[:2]) // 512)  # a subsample is enough for percentiles
    grey = grey_mean(img[::step, ::step])
    lo, hi = np.percentile(grey, (1, 99))
    if hi - lo < MIN_CONTRAST:
        raise FaceNotFoundError(f"nothing to sculpt in {source}: the image is blank/uniform "
                                f"(its grey levels span {hi - lo:.3f} of the range); give a photo of a subject")


def _work_copy(img: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    s = min(1.0, WORK_SIDE / max(h, w))
    size = (max(8, round(w * s)), max(8, round(h * s)))
    return cv2.resize(img, size, interpolation=cv2.INTER_AREA)


def saliency_map(rgb_small: np.ndarray) -> np.ndarray:
    """Spectral-residual saliency (Hou & Zhang 2007) in [0, 1], smoothed into blobs and weighted by a
    centre prior (a Gaussian of sigma 0.3 of each side: photographers frame their subject near the
    centre, Judd et al. 2009)."""
    bgr = (np.clip(rgb_small[..., ::-1], 0, 1) * 255 + 0.5).astype(np.uint8)
    _, sal = cv2.saliency.StaticSaliencySpectralResidual_create().computeSaliency(bgr)
    h, w = sal.shape
    sal = cv2.GaussianBlur(sal.astype(np.float32), (0, 0), 0.03 * max(h, w))
    yy = ((np.arange(h) + 0.5) / h - 0.5)[:, None]
    xx = ((np.arange(w) + 0.5) / w - 0.5)[None, :]
    sal = sal * np.exp(-(xx**2 + yy**2) / (2 * 0.3**2)).astype(np.float32)
    return (sal - sal.min()) / max(float(np.ptp(sal)), 1e-12)


def grabcut_from_saliency(rgb_small: np.ndarray, sal: np.ndarray, iterations: int = 5) -> np.ndarray:
    """Foreground (bool) of GrabCut seeded by saliency: the top 5 % sure foreground, above Otsu's threshold
    probable foreground, the rest probable background, and the least salient half of the frame's one-pixel
    border sure background (the subject seldom fills the whole border)."""
    s8 = (sal * 255).astype(np.uint8)
    otsu, _ = cv2.threshold(s8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    seeds = np.where(s8 > otsu, cv2.GC_PR_FGD, cv2.GC_PR_BGD).astype(np.uint8)
    seeds[sal >= np.quantile(sal, 0.95)] = cv2.GC_FGD
    border = np.zeros(sal.shape, bool)
    border[[0, -1], :] = border[:, [0, -1]] = True
    seeds[border & (sal <= np.median(sal[border]))] = cv2.GC_BGD
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    bgr = (np.clip(rgb_small[..., ::-1], 0, 1) * 255 + 0.5).astype(np.uint8)
    # GrabCut starts its colour models by k-means from OpenCV's global random state: seeded here, the same photo
    # gets the same mask whatever ran before in the process (a test suite, a web server's earlier jobs).
    cv2.setRNGSeed(0)
    cv2.grabCut(bgr, seeds, None, bgd, fgd, iterations, cv2.GC_INIT_WITH_MASK)
    return (seeds == cv2.GC_FGD) | (seeds == cv2.GC_PR_FGD)


def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected region of ``mask`` with its holes filled (a subject is one solid piece)."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        return np.zeros_like(mask, bool)
    return fill_holes(labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA])))


def _human_face_inside(img: np.ndarray, silhouette: np.ndarray, nose=SEARCH) -> bool:
    """Whether a face's nose tip (``nose``, (x, y) photo pixels; None: there is no face; :data:`SEARCH`: find
    one with the landmark model) lies inside ``silhouette``."""
    from .landmarks import NOSE_TIP, find_landmarks

    if nose is SEARCH:
        try:
            nose = find_landmarks(img).points[NOSE_TIP, :2]
        except FaceNotFoundError:
            return False
    if nose is None:
        return False
    x, y = np.round(np.asarray(nose, np.float64)).astype(int)
    h, w = silhouette.shape
    return bool(0 <= y < h and 0 <= x < w and silhouette[y, x])


def salient_probability(rgb: np.ndarray, person: np.ndarray | None = None) -> np.ndarray:
    """Soft (H, W) foreground in [0, 1] of a photo's most salient object: GrabCut at :data:`WORK_SIDE`
    seeded by the mean of the saliency map and the segmentation network's probability, its largest
    piece, refined to the photo by the guided filter.

    The selfie network, though trained on people, answers "foreground" for any near, central object
    (the cat's head 1.0, its blurred background 0.4-0.7); spectral-residual saliency alone picks
    small, high-contrast parts (one eye of the cat, a cup's rim). Their mean seeds a whole object."""
    img = _as_rgb_float(rgb)
    small = _work_copy(img)
    cue = saliency_map(small)
    if person is not None:
        cue = 0.5 * cue + 0.5 * cv2.resize(np.asarray(person, np.float32), cue.shape[::-1], interpolation=cv2.INTER_AREA)
    fg = largest_component(grabcut_from_saliency(small, cue))
    return refine_to_photo(fg.astype(np.float32), img)


def _fills_the_frame(mask: np.ndarray) -> bool:
    """Whether a salient region runs off three sides of the frame or more: a close-up (a cat's face, a flower),
    whose subject only the frame bounds. Its outline inside the frame is then no silhouette, but wherever the
    saliency runs out (on the cat, through an eye and an ear), so the frame is the plaque.
    A subject standing on the bottom edge (a cup on its table, a rocket on its pad, a bust) keeps its outline."""
    sides = (mask[0], mask[-1], mask[:, 0], mask[:, -1])
    return sum(float(side.mean()) > SIDE_CUT for side in sides) >= 3


def component_at(mask: np.ndarray, point) -> np.ndarray:
    """The 8-connected region of ``mask`` holding ``point`` ((x, y) pixels), holes filled; the largest region
    when the point lies outside the mask (a nose tip just beyond a ragged silhouette)."""
    x, y = np.round(np.asarray(point, np.float64)).astype(int)
    h, w = mask.shape
    if not (0 <= y < h and 0 <= x < w and mask[y, x]):
        return largest_component(mask)
    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    return fill_holes(labels == labels[y, x])


def subject_mask(rgb: np.ndarray, person: np.ndarray | None = None, *, nose=SEARCH, face=None, others=(),
                 source: str = "the photo") -> SubjectMask:
    """The subject to sculpt: a person's silhouette, else the salient object, else the whole frame.

    Parameters
    ----------
    rgb : (H, W, 3) float in [0, 1] (uint8 and grey accepted)
    person : :func:`person_probability` of ``rgb`` if already computed
    nose : the (x, y) nose tip of the face the caller found, None when it found none, or :data:`SEARCH`
        (the default) to run the landmark model here
    face, others : the caller's face and the photo's other faces, each ``(centre (x, y), size)`` in pixels: the
        other people are left out of a person's silhouette (:func:`~basrelief.face.mask.own_share`), which is
        then the piece holding ``nose``
    source : how the error message names the photo

    Returns
    -------
    :class:`SubjectMask`: ``"person"`` when the person probability (> 0.5) covers at least
    :data:`MIN_PERSON_COVER` of the frame and holds a face the landmark model accepts; otherwise
    ``"salient"`` when saliency-seeded GrabCut gives a region of 1-97 % of the frame that does not run off three
    sides of it (a close-up); otherwise ``"frame"``.

    Raises
    ------
    FaceNotFoundError : the image is blank or uniform.
    """
    img = _as_rgb_float(rgb)  # once, for the checks and models below
    _check_contrast(img, source)
    prob = _person_probability(img) if person is None else np.asarray(person, np.float32)
    silhouette = prob > 0.5
    if silhouette.mean() >= MIN_PERSON_COVER and _human_face_inside(img, silhouette, nose):
        if face is None or not others:
            return SubjectMask(largest_component(silhouette), "person", prob)
        # Touching people are one piece of the selfie model's silhouette: each keeps the part nearest its face.
        own = silhouette & own_share(silhouette.shape, face, list(others))
        return SubjectMask(component_at(own, nose), "person", np.where(own, prob, 0.0).astype(np.float32))
    prob = salient_probability(img, prob)
    mask = largest_component(prob > 0.5)
    if MIN_SUBJECT <= mask.mean() <= MAX_SUBJECT and not _fills_the_frame(mask):
        return SubjectMask(mask, "salient", prob)
    return SubjectMask(np.ones(img.shape[:2], bool), "frame", np.ones(img.shape[:2], np.float32))
