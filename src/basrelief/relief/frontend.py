"""The front end of the method, between the aligned photo and the relit images (paper section 3.2):
the working frame's relighting template and masks, the NPR abstraction with its mid-tone matched to
the template's, and quotient-image relighting to the method's fixed lights.

For the portrait regions the frame holds the whole subject, not only the face: the template head is
carried over the subject's silhouette by the portrait depth (:mod:`basrelief.prior.portrait`: the head
where the template reaches, a dome of the silhouette for hair, neck and shoulders), so relighting,
the mapping and shape recovery all run over the whole portrait. A photo without a face gets the same
front end on the dome alone, with no human template anywhere.

The pipeline runs these on every photo, and the offline training runs the very same functions on its
rendered heads, so that the mapping networks learn from what they will be given.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..core import geometry
from ..core.concurrency import together
from ..config import PipelineConfig
from ..core.errors import ConfigError
from ..relight.bootstrap import Bootstrap

DOME_HEIGHT = 0.06  # the subject dome's peak / frame width: shoulders and hair stay below the face


@dataclass(frozen=True)
class Frame:
    """A subject in the working frame: what relighting, the mapping, shape recovery and the prior need.

    bootstrap : the relighting template (warped onto the face's landmarks with dense alignment, and carried
        over the subject's silhouette in the portrait regions).
    mask : what the relief holds: the face region, or the whole subject. face : where the light is fitted
        and the mid-tone measured (the skin of the face; the whole subject when there is no face).
    eyes : the eye regions (NPR's eye correction; empty without a face).
    warp : the template-to-face warp (None with similarity alignment or without a face).
    depth : the subject's depth (:func:`~basrelief.prior.portrait.portrait_depth`); in the face region the fitted
        head's depth (:func:`face_frame`'s ``source="fitted"``), else None (the mean template's relief is warped
        instead).
    depth_mask : where ``depth`` is known (the subject, or the whole fitted head): what it is compressed over.
    """

    bootstrap: Bootstrap
    mask: np.ndarray
    face: np.ndarray
    eyes: np.ndarray
    warp: Callable[[np.ndarray], np.ndarray] | None
    depth: np.ndarray | None = None
    depth_mask: np.ndarray | None = None


def fitted_head(frame_points: np.ndarray, size: tuple[int, int], photo: np.ndarray | None = None,
                glasses: bool = False):
    """The ICT head fitted to ``frame_points`` (:func:`~basrelief.prior.fit.fit_face`) and rendered in the frame of
    ``size`` (:func:`~basrelief.relight.template.fitted_template_maps`): its maps, the frame's relighting template
    and depth. With the grey ``photo`` in the frame, the fit is told the photo's light as its landmarks show it
    (:func:`~basrelief.prior.shading.landmark_light`), so that it takes off how the points move with the light.
    ``glasses``: the photo shows them (the fit then trusts the eyes' and brows' points less)."""
    from ..prior.fit import fit_face
    from ..prior.shading import landmark_light
    from ..relight.template import fitted_template_maps

    light = None if photo is None or np.shape(frame_points)[1] < 3 else landmark_light(photo, frame_points)
    return fitted_template_maps(fit_face(frame_points, light=light, glasses=glasses), size)[0]


def face_frame(frame_points: np.ndarray, cfg: PipelineConfig, subject: np.ndarray | None = None, *,
               source: str = "fitted", parts=None, head=None, photo: np.ndarray | None = None) -> Frame:
    """The relighting template and the masks for a face whose landmarks are ``frame_points`` in the
    working frame. With dense alignment the template is warped onto the landmarks; the face region is
    what the template covers of the face oval. With a ``subject`` silhouette (the portrait regions) the
    template is carried over all of it and the relief holds all of it.

    ``source`` is the head: "fitted", the ICT face fitted to this person's landmarks, posed, for the relighting
    and (its depth the frame's) the prior; "template", the mean template head warped onto the landmarks.
    ``parts`` (:class:`~basrelief.face.parts.Parts` in the working frame) gives the subject's depth the masses of
    hair, headwear and a beard the template lacks (:func:`~basrelief.prior.masses.part_masses`). ``head``: the
    "fitted" source's :func:`fitted_head` of these landmarks and size, when the caller has made it; else it is made
    here. ``photo``, the grey photo in the frame, when given: it tells the fit its light (a head made
    here) and the masses how tall a cap's peak is."""
    from ..face.align import landmark_warp
    from ..face.mask import eye_regions, face_mask
    from ..relight.template import template_bootstrap, template_maps, warp_bootstrap

    if source not in ("fitted", "template"):
        raise ConfigError(f"the frame's head must be 'fitted' or 'template', got {source!r}")
    size = cfg.size
    oval = face_mask(frame_points, size)
    # What needs no head: the parts' masses, and the dome of the silhouette with the whole face oval (the depth's
    # silhouette unless the template leaves a part of the oval outside it).
    mass = dome = drape = scalp = None
    if subject is not None:
        mass = _masses(parts, frame_points, photo)
        drape = _drape(parts, frame_points)
        scalp = _scalp(parts)
        dome = _dome(np.asarray(subject, bool) | oval, cfg)
    warp = None
    if source == "fitted":  # this person's head, posed: no warp needed to follow the photo
        from ..relight.bootstrap import bootstrap_from_maps

        if head is None:  # made here: told of the glasses the parts found
            from ..face.parts import GLASSES

            maps = fitted_head(frame_points, size, photo,
                               parts is not None and bool(np.any(np.asarray(parts.labels) == GLASSES)))
        else:
            maps = head
        known = np.asarray(maps.mask, bool)
        make_bootstrap = lambda: bootstrap_from_maps(maps)  # noqa: E731
        made_here = True  # the objects are this call's own: extended in place
    else:
        bootstrap = template_bootstrap(size, region=cfg.region)
        maps, template_points = template_maps(size, region=cfg.region)
        if cfg.alignment == "dense":
            warp = landmark_warp(template_points, frame_points, size)
            bootstrap = warp_bootstrap(bootstrap, warp)
        known = bootstrap.mask
        make_bootstrap = lambda: bootstrap  # noqa: E731
        made_here = False  # the warped template's objects, or the cached template's own
    face = oval & known
    eyes = eye_regions(frame_points, size)
    if subject is None:
        bootstrap = make_bootstrap()
        if source == "fitted":  # the whole head is compressed, as the truth is, not the face alone
            return Frame(bootstrap, face, face, eyes, warp, maps.depth, maps.mask)
        return Frame(bootstrap, face, face, eyes, warp)
    subject = np.asarray(subject, bool) | face
    dome = dome[1] if np.array_equal(dome[0], subject) else None  # else made again for the silhouette it is
    moved = warp if warp is not None else (lambda a: np.asarray(a, np.float32))
    # The template's objects and the subject's depth do not depend on each other: made side by side.
    bootstrap, depth = together(make_bootstrap,
                                lambda: _subject_depth(subject, np.where(known, moved(maps.depth), 0.0), known, cfg,
                                                       mass, dome, drape, scalp))
    from ..relight.bootstrap import extend_bootstrap

    # The extension reads the normals only where the template has no object (``known`` is its mask): the depth's.
    bootstrap = extend_bootstrap(bootstrap, geometry.height_to_normals(depth), subject, in_place=made_here)
    return Frame(bootstrap, subject & bootstrap.mask, face, eyes, warp, depth, subject)


def relief_outline(frame_points: np.ndarray, cfg: PipelineConfig, subject: np.ndarray | None = None) -> np.ndarray:
    """What a relief of this face holds, without the template behind it (for the methods that take the photo
    as it is): the face oval, and with a ``subject`` silhouette (the portrait regions) all of that too.
    :func:`face_frame`'s mask, less its trimming to where the template reaches."""
    from ..face.mask import face_mask

    face = face_mask(frame_points, cfg.size)
    return face if subject is None else np.asarray(subject, bool) | face


def subject_frame(subject: np.ndarray, cfg: PipelineConfig) -> Frame:
    """The front end of a photo without a face: the subject's dome is the relighting template (its normals,
    with albedo variants), over the whole subject; no eyes, no warp."""
    from ..relight.bootstrap import bootstrap_from_maps

    s = np.asarray(subject, bool)
    depth = _subject_depth(s, None, None, cfg)
    normals = geometry.height_to_normals(depth)
    albedo = np.where(s, np.float32(0.7), np.float32(0.0))  # a grey the albedo variants spread around
    maps = _DomeMaps(normals=np.where(s[..., None], normals, 0.0).astype(np.float32), albedo=albedo, mask=s)
    bootstrap = bootstrap_from_maps(maps)
    return Frame(bootstrap, s, s, np.zeros(s.shape, bool), None, depth, s)


@dataclass(frozen=True)
class _DomeMaps:
    """What :func:`~basrelief.relight.bootstrap.bootstrap_from_maps` reads of a render, for the dome."""

    normals: np.ndarray
    albedo: np.ndarray
    mask: np.ndarray


def _subject_depth(subject, template_depth, template_mask, cfg: PipelineConfig, mass=None, dome=None,
                   drape=None, scalp=None) -> np.ndarray:
    from ..prior.portrait import portrait_depth

    return portrait_depth(subject, template_depth, template_mask, dome_height=DOME_HEIGHT * cfg.size[0], mass=mass,
                          dome=dome, drape=drape, scalp=scalp)


def _dome(silhouette: np.ndarray, cfg: PipelineConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(silhouette, its dome)``: :func:`~basrelief.prior.portrait.subject_dome` at the frame's dome height."""
    from ..prior.portrait import subject_dome

    return silhouette, subject_dome(silhouette, DOME_HEIGHT * cfg.size[0])


def _drape(parts, frame_points: np.ndarray) -> np.ndarray | None:
    """Where the subject's depth hangs from the face above it (a beard: :func:`~basrelief.prior.masses.draped`), or
    None."""
    if parts is None:
        return None
    from ..prior.masses import beard_region

    return beard_region(parts.labels, frame_points)


def _scalp(parts) -> np.ndarray | None:
    """What stands on the scalp, hair and headwear (``scalp`` of :func:`~basrelief.prior.portrait.portrait_depth`:
    the skull is grown out under it), or None."""
    if parts is None:
        return None
    from ..face.parts import HAIR, HEADWEAR

    over = np.isin(np.asarray(parts.labels), (HAIR, HEADWEAR))
    return over if over.any() else None


def _masses(parts, frame_points: np.ndarray, photo: np.ndarray | None = None) -> np.ndarray | None:
    """The masses of the parts the template lacks (hair, headwear, a beard), or None without a parts map; ``photo``,
    the grey photo in the frame, shows where a cap's peak meets its crown."""
    if parts is None:
        return None
    from ..prior.masses import part_masses

    return part_masses(parts.labels, frame_points, photo=photo)


def abstract(aligned: np.ndarray, frame: Frame, cfg: PipelineConfig) -> np.ndarray:
    """NPR abstraction of an aligned grey face (skipped when ``cfg.use_npr`` is off), its mid-tone then
    matched to the template's (paper section 3.2, "to ensure comparability of image intensities")."""
    return match_tone(npr_abstraction(aligned, frame.eyes, cfg), frame)


def npr_abstraction(aligned: np.ndarray, eyes: np.ndarray, cfg: PipelineConfig) -> np.ndarray:
    """The NPR abstraction alone (the aligned photo when ``cfg.use_npr`` is off): it needs only the eyes, not the
    template, so the pipeline makes it beside the template's fit and render."""
    from ..npr.abstract import abstract_face_stages

    return abstract_face_stages(aligned, eyes).final if cfg.use_npr else aligned


def match_tone(abstracted: np.ndarray, frame: Frame) -> np.ndarray:
    """The abstraction's mid-tone matched to the relighting template's over the face."""
    from ..npr.abstract import match_midtone
    from ..relight.template import bootstrap_midtone

    return match_midtone(abstracted, bootstrap_midtone(frame.bootstrap, frame.face), frame.face)


def relight_to(toned: np.ndarray, frame: Frame, lights: np.ndarray, cfg: PipelineConfig) -> np.ndarray:
    """Quotient-image relighting to the fixed ``lights`` at unit strength: (k, H, W), the light fitted on
    the face, the quotient made for everything the relief holds."""
    from ..relight.quotient import relight_many

    return relight_many(toned, frame.bootstrap, lights, frame.mask, strength=1.0, fit_mask=frame.face)
