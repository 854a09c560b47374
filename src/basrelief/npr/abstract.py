"""Face abstraction for bas-reliefs (paper section 4, after Rosin & Lai's face rendering, NPAR 2010).

Rosin & Lai draw a face in three tones: black lines on the dark side of edges (FDoG of the image),
white lines on the bright side (FDoG of the inverted image), and a flat mid-grey elsewhere; the
paper keeps this and drops their region ("block") stage. Per pyramid level (full, 1/2, 1/4):
edge tangent flow, FDoG lines of both polarities, then set-morphological filtering of each line
drawing, which deletes small fragments (clutter, skin texture) with an area closing and fills
small holes inside strokes with an area opening; thresholds are in full-resolution pixels and
shrink by 4 per level. The levels are upsampled and averaged ("rather flat in tone, with lines of
various strengths and scales"). In the eye regions the lines are extracted again with lower
thresholds, since fragmented eye lines would otherwise be deleted, and drawn directly over the
average (section 4.3): drawing them after averaging keeps them black, where averaging would turn a
line found at one level only into mid-grey. Last the result is averaged 50:50 with the input for
continuous tone. The mid-grey is the "mid-tone used in NPR" that section 3.2 sets to the bootstrap
set's (``midtone``); by default it is the input's median, so the mix keeps its brightness.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..core.errors import ConfigError
from ..core.geometry import mask_box
from .flow import edge_tangent_flow_planes
from .lines import fdog_line_pair
from .setmorph import large_components

# Eye lines are refiltered on a crop around the mask with this margin (full-resolution pixels), so
# strokes that leave the mask are still measured whole.
_EYE_MARGIN = 24


@dataclass
class NPRResult:
    """The abstraction and the pictures of its stages, for the stage sheet."""

    final: np.ndarray  # (H, W) the abstracted face: the NPR image mixed with the input's tone
    npr: np.ndarray  # (H, W) averaged, eye-corrected three-tone image, before the mix
    midtone: float = 0.5  # the flat grey of the NPR image
    lines: list[np.ndarray] = field(default_factory=list)  # raw dark FDoG lines (0 = line), per level
    light_lines: list[np.ndarray] = field(default_factory=list)  # raw light lines (0 = line), per level
    filtered: list[np.ndarray] = field(default_factory=list)  # per level three-tone image after filtering
    flows: list[np.ndarray] = field(default_factory=list)  # (h, w, 2) tangents, per level
    eye_lines: np.ndarray | None = None  # (H, W) eye-region three-tone overlay, NaN outside the mask


def clean_lines(lines: np.ndarray, close_area: float, open_area: float, connectivity: int = 2) -> np.ndarray:
    """Delete line fragments (0) under ``close_area`` pixels, then fill holes (1) under ``open_area``.

    The area closing then opening of :mod:`~basrelief.npr.setmorph` on the binary drawing, each as
    one labelling of the set it filters (the lines, then what is white after).
    """
    white = np.asarray(lines) >= 0.5
    if close_area > 1:  # the closing: white where a line's component is too small
        white = ~large_components(~white, close_area, connectivity) if white.size >= close_area else \
            np.ones_like(white)  # an image under the threshold: skimage's closing leaves no line
    if open_area > 1:  # the opening: white only in components large enough
        white = large_components(white, open_area, connectivity) if white.size >= open_area else \
            np.zeros_like(white)  # an image under the threshold: skimage's opening leaves nothing white
    return white.astype(np.float32)


def three_tone(dark: np.ndarray, light: np.ndarray, midtone: float) -> np.ndarray:
    """Rosin & Lai's rendering: black where ``dark`` has a line, white where ``light`` has, grey else."""
    out = np.where(light < 0.5, np.float32(1), np.float32(midtone))
    return np.where(dark < 0.5, np.float32(0), out).astype(np.float32, copy=False)


def _pyramid(image: np.ndarray, levels: int) -> list[np.ndarray]:
    out = [image]
    for _ in range(1, levels):
        if min(out[-1].shape) < 16:
            break
        out.append(cv2.pyrDown(out[-1]))
    return out


def _upsample(img: np.ndarray, shapes: list[tuple[int, int]]) -> np.ndarray:
    """Back up the pyramid with pyrUp, whose Gaussian keeps coarse strokes smooth, not stair-stepped."""
    for h, w in reversed(shapes):
        img = cv2.pyrUp(img, dstsize=(w, h))
    return img


def _level_lines(image: np.ndarray, *, flow_sigma: float, pre_sigma: float, flow_method: str, sigma_c: float,
                 rho: float, sigma_m: float, flow_step: float, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    flow, fx, fy = edge_tangent_flow_planes(image, flow_sigma, pre_sigma=pre_sigma, method=flow_method)
    dark, light = fdog_line_pair(image, flow, tau=tau, sigma_c=sigma_c, rho=rho, sigma_m=sigma_m, flow_step=flow_step,
                                 planes=(fx, fy))
    return flow, dark, light


def _clean_level(dark: np.ndarray, light: np.ndarray, scale: float, midtone: float, *, close_area: float,
                 open_area: float, connectivity: int) -> np.ndarray:
    close_area, open_area = close_area * scale, open_area * scale
    return three_tone(clean_lines(dark, close_area, open_area, connectivity),
                      clean_lines(light, close_area, open_area, connectivity), midtone)


def _eye_overlay(dark: np.ndarray, light: np.ndarray, eye_mask: np.ndarray, scale: float, **clean) -> np.ndarray:
    """Full-resolution three-tone eye lines at the lower thresholds: NaN where nothing is drawn."""
    out = np.full(dark.shape, np.nan, dtype=np.float32)
    box = mask_box(eye_mask, _EYE_MARGIN)
    crop = _clean_level(dark[box], light[box], scale, np.nan, **clean)
    out[box] = np.where(eye_mask[box], crop, np.float32(np.nan))
    return out


def _blend_weight(mask: np.ndarray) -> np.ndarray:
    """A slightly feathered mask, so overlaid eye lines have no hard edge at the mask's border."""
    return cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 1.5) * mask


def _draw_eyes(npr: np.ndarray, eyes: np.ndarray, eye_mask: np.ndarray) -> None:
    """Draw the eye lines over ``npr`` in place, feathered at the mask's border.

    Only the eye box changes: outside the mask the weight is 0, and the box's margin (far wider
    than the feathering blur's 6-pixel reach) keeps the blur inside the mask as in the whole frame.
    """
    box = mask_box(eye_mask, _EYE_MARGIN)
    sub, base = eyes[box], npr[box]
    drawn = ~np.isnan(sub)
    weight = _blend_weight(eye_mask[box]) * drawn
    npr[box] = base + weight * (np.where(drawn, sub, base) - base)


def match_midtone(image: np.ndarray, target_midtone: float, mask: np.ndarray | None = None) -> np.ndarray:
    """Gamma-adjust ``image`` so that its median (over ``mask`` if given) becomes ``target_midtone``.

    A power law keeps 0 and 1 fixed and the order of tones, so lines stay dark and highlights
    white while the overall brightness moves to that of the bootstrap set (paper section 3.2).
    """
    img = np.clip(np.asarray(image, dtype=np.float32), 0.0, 1.0)
    if not 0 < target_midtone < 1:
        raise ValueError(f"target_midtone must be in (0, 1), got {target_midtone}")
    values = img[mask] if mask is not None else img.ravel()
    if values.size == 0:
        return img.copy()
    median = float(np.clip(np.median(values), 1e-3, 1 - 1e-3))
    gamma = np.log(target_midtone) / np.log(median)
    return np.power(img, np.float32(gamma)).astype(np.float32)


def _check_parameters(*, levels: int, flow_method: str, flow_sigma: float, pre_sigma: float, sigma_c: float,
                      rho: float, sigma_m: float, flow_step: float, tau: float, close_area: float, open_area: float,
                      eye_area_scale: float, connectivity: int, tone_sigma: float, mix: float,
                      midtone: float | None) -> None:
    """Refuse, naming it, a parameter of :func:`abstract_face_stages` outside its range."""
    problems = [
        (1 <= levels <= 6, f"NPR levels must be 1 to 6, got {levels}"),
        (flow_method in ("tensor", "etf"), f"flow_method must be 'tensor' or 'etf', got {flow_method!r}"),
        *((value > 0, f"{name} must be positive, got {value}") for name, value in
          (("flow_sigma", flow_sigma), ("sigma_c", sigma_c), ("sigma_m", sigma_m), ("flow_step", flow_step))),
        (pre_sigma >= 0 and tone_sigma >= 0, "pre_sigma and tone_sigma must be >= 0"),
        (0 < rho <= 1, f"rho must be in (0, 1], got {rho}"),
        (0 < tau < 2, f"tau must be in (0, 2), got {tau}"),
        (close_area >= 0 and open_area >= 0, "close_area and open_area must be >= 0"),
        (0 < eye_area_scale <= 1, f"eye_area_scale must be in (0, 1], got {eye_area_scale}"),
        (connectivity in (1, 2), f"connectivity must be 1 or 2, got {connectivity}"),
        (0 <= mix <= 1, f"mix must be in [0, 1], got {mix}"),
        (midtone is None or 0 < midtone < 1, f"midtone must be in (0, 1), got {midtone}"),
    ]
    for ok, message in problems:
        if not ok:
            raise ConfigError(message)


def abstract_face_stages(image: np.ndarray, eye_mask: np.ndarray | None = None, *, levels: int = 3,
                         flow_method: str = "tensor", flow_sigma: float = 3.0, pre_sigma: float = 1.0,
                         sigma_c: float = 1.0, rho: float = 0.99, sigma_m: float = 3.0, flow_step: float = 1.0,
                         tau: float = 0.995, close_area: float = 60.0, open_area: float = 12.0,
                         eye_area_scale: float = 0.25, connectivity: int = 2, tone_sigma: float = 4.0,
                         mix: float = 0.5, midtone: float | None = None) -> NPRResult:
    """The paper's NPR abstraction of a grey face image, with every intermediate picture kept (:class:`NPRResult`;
    its ``final`` is :func:`abstract_face`'s result).

    Parameters
    ----------
    image : (H, W) float array in [0, 1]
    eye_mask : (H, W) bool, optional
        The eye regions (from the face landmarks); lines there are kept at lower thresholds.
    levels : pyramid levels (full, 1/2, 1/4...), averaged; 1 to 6.
    flow_method : "tensor" (smoothed structure tensor) or "etf" (Kang's iterated ETF); see
        :func:`~basrelief.npr.flow.edge_tangent_flow`.
    flow_sigma : coherence scale of the flow (pixels of each level).
    pre_sigma : pre-smoothing before the gradient.
    sigma_c, rho, sigma_m, flow_step, tau : the FDoG's line width, noise rejection, coherence along the flow, Euler
        step and threshold (:func:`~basrelief.npr.lines.fdog_lines`); ``tau`` was tuned on three faces and the cat.
    close_area : full-resolution pixels: dark line fragments smaller than this are removed.
    open_area : full-resolution pixels: white holes inside lines smaller than this are filled.
    eye_area_scale : eye regions filter with thresholds this much lower (paper section 4.3).
    connectivity : 2 (8-neighbour components, so diagonal strokes stay whole) or 1.
    tone_sigma : bilateral smoothing (pixels) of the tonal half against skin texture (0: the raw input).
    mix : weight of the NPR image against the input (paper: 50:50).
    midtone : the NPR image's flat grey, the target median of the result (paper section 3.2); None: the
        input's median, so the mix keeps its brightness.

    References
    ----------
    .. [1] Wu, J., Martin, R. R., Rosin, P. L., Sun, X.-F., Lai, Y.-K., Liu, Y.-H., & Wallraven, C.
           Use of non-photorealistic rendering and photometric stereo in making bas-reliefs from
           photographs. Graphical Models (2014), section 4.
    .. [2] Rosin, P. L., & Lai, Y.-K. (2010). Towards artistic minimal rendering. NPAR, 119-127.
    """
    _check_parameters(levels=levels, flow_method=flow_method, flow_sigma=flow_sigma, pre_sigma=pre_sigma,
                      sigma_c=sigma_c, rho=rho, sigma_m=sigma_m, flow_step=flow_step, tau=tau, close_area=close_area,
                      open_area=open_area, eye_area_scale=eye_area_scale, connectivity=connectivity,
                      tone_sigma=tone_sigma, mix=mix, midtone=midtone)
    line_params = dict(flow_sigma=flow_sigma, pre_sigma=pre_sigma, flow_method=flow_method, sigma_c=sigma_c, rho=rho,
                       sigma_m=sigma_m, flow_step=flow_step, tau=tau)
    clean = dict(close_area=close_area, open_area=open_area, connectivity=connectivity)
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2:
        raise ValueError(f"abstract_face needs a grey (H, W) image, got shape {img.shape}")
    if eye_mask is not None:
        eye_mask = np.asarray(eye_mask, dtype=bool)
        if eye_mask.shape != img.shape:
            raise ValueError(f"eye_mask must have the image's shape {img.shape}, got {eye_mask.shape}")
    img = np.fmin(np.fmax(img, np.float32(0)), np.float32(1))  # NaN (which fmax drops) to 0, infinities to 0 and 1
    midtone = float(np.median(img)) if midtone is None else float(midtone)
    result = NPRResult(final=img, npr=img, midtone=midtone)
    pyramid = _pyramid(img, levels)
    acc = np.zeros_like(img)
    for k, level in enumerate(pyramid):
        flow, dark, light = _level_lines(level, **line_params)
        filtered = _clean_level(dark, light, 0.25 ** k, midtone, **clean)  # areas scale with resolution squared
        result.flows.append(flow)
        result.lines.append(dark)
        result.light_lines.append(light)
        result.filtered.append(filtered)
        acc += _upsample(filtered, [p.shape for p in pyramid[:k]])
    npr = acc / np.float32(len(pyramid))
    if eye_mask is not None and eye_mask.any():
        eyes = _eye_overlay(result.lines[0], result.light_lines[0], eye_mask, eye_area_scale, **clean)
        _draw_eyes(npr, eyes, eye_mask)
        result.eye_lines = eyes
    tone = img
    if tone_sigma > 0:
        # Bilateral: smooths skin texture but not across the contours the lines mark.
        tone = cv2.bilateralFilter(img, -1, 0.1, tone_sigma)
    final = np.multiply(npr, mix, dtype=np.float32)
    final += np.multiply(tone, 1.0 - mix, dtype=np.float32)
    result.npr = npr
    result.final = np.clip(final, 0.0, 1.0, out=final)
    return result


def abstract_face(image: np.ndarray, eye_mask: np.ndarray | None = None, **params) -> np.ndarray:
    """The paper's NPR abstraction of a grey face image: (H, W) float32 in [0, 1].

    Parameters
    ----------
    image : (H, W) float array in [0, 1]
    eye_mask : (H, W) bool, optional
        The eye regions (from the face landmarks); lines there are kept at lower thresholds.
    **params
        The keyword parameters of :func:`abstract_face_stages` (levels, tau, mix...), with their defaults there.
    """
    return abstract_face_stages(image, eye_mask, **params).final
