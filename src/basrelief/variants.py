"""The method's variants, one table each: how the shape is recovered, and the outline of the solid.

Everything that offers a choice reads these tables: the command line's ``--method`` and ``--shape``,
the web form and its OpenAPI enums, the batch list's columns, the configs' checks, the pipeline and
the mapping networks. A new shape method is one entry in :data:`SHAPE_METHODS` plus its recovery in
:data:`basrelief.shape.RECOVERIES`; nothing else names methods.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from .core import geometry


@dataclass(frozen=True)
class ShapeMethod:
    """One way from relit photographs to a relief.

    name : what the user types (``--method NAME``).
    label : the method in plain words, for people who make things; ``paper`` is its name in the literature.
    lights : the fixed lights the photo is relit to, (k, 3) unit vectors in the camera frame.
    recovery : the shape recovery that turns the k relief images into heights (a key of
        :data:`basrelief.shape.RECOVERIES`); it also names the mapping networks, ``<recovery>_<i>``.
    prior : the fitted face prior gives the relief's low frequencies, the recovery only its detail.
    relit : the photo goes through the paper's front end (NPR, relighting to ``lights``, the mapping networks);
        False: the recovery takes the aligned grey photo itself (the earlier single-image methods the paper
        compares with, Fig. 13), and ``lights`` are none (image-match takes the run's ``design_lights``).
    whole_frame : the relief is the whole working frame (no subject mask, so no relighting template is built).
    recovery_params : the method's preset of the recovery's keywords (:func:`basrelief.shape.recover`'s ``params``),
        where it differs from the recovery's own defaults.
    stride : the mapping networks and the recovery run on the lattice of every ``stride``-th pixel of the frame
        (:mod:`basrelief.shape.lattice`), the relief brought back to the frame's grid: for a method that keeps no
        band of the recovery finer than the lattice.
    map_stride : the mapping networks alone run on a coarser lattice than the recovery (its ``stride`` 1), their
        relief images interpolated back to the frame's grid (:func:`~basrelief.shape.lattice.images_from_lattice`):
        the networks' outputs are smooth at that spacing. None: the recovery's ``stride``.
    prior_params : how a method with a prior makes it: ``shading`` (the fitted head refined by the photo's own
        shading, :func:`basrelief.prior.shading.shading_refined_depth`, where a face was found) and, optionally,
        ``sfs_start`` (shape from shading starts from the prior's low-pass at this sigma / frame width, a variational
        refinement; none: SFS starts from the images alone).
    """

    name: str
    label: str
    paper: str
    help: str
    lights: Callable[[], np.ndarray]
    recovery: str
    prior: bool = False
    relit: bool = True
    whole_frame: bool = False
    recovery_params: Mapping[str, Any] = field(default_factory=dict)
    stride: int = 1
    prior_params: Mapping[str, Any] = field(default_factory=dict)
    map_stride: int | None = None

    def __post_init__(self):
        if self.map_stride is not None and self.map_stride != self.stride and self.stride != 1:
            raise ValueError(f"{self.name}: the networks' own lattice needs the recovery at every pixel")

    @property
    def mapping_stride(self) -> int:
        """The lattice the mapping networks run on: :attr:`map_stride`, or the recovery's :attr:`stride`."""
        return self.stride if self.map_stride is None else self.map_stride

    @property
    def networks(self) -> tuple[str, ...]:
        """The mapping network of each light, in the order of :attr:`lights` (none for a method that is not relit)."""
        if not self.relit:
            return ()
        return tuple(f"{self.recovery}_{i + 1}" for i in range(len(self.lights())))


def _no_lights() -> np.ndarray:
    return np.zeros((0, 3))


SHAPE_METHODS: dict[str, ShapeMethod] = {m.name: m for m in (
    ShapeMethod("fused", "Best measured", "face prior + NPR + shape from shading",
                "a face prior fitted to the landmarks gives the overall shape, shape from shading the detail "
                "(measured best on shape and detail)", geometry.sfs_lights, "sfs", prior=True,
                # With a prior the recovery gives only the detail: the band between the Gaussians of 5 and 7 px
                # (prior.relief.fuse; the prior's low-pass replaces its own, its finest band the prior's). So the
                # normals are integrated to a looser residual (conjugate gradients settle the low frequencies last),
                # and the networks and the recovery run on every other pixel each way, a lattice that holds that
                # band: the same coarser pyramid levels and iterations as at full resolution, without the finest
                # level, on a quarter of the pixels. The coarsest level stays: without it the face's curvature
                # suffers (bench/README.md, "Tuning record": the fused preset's SFS and its lattice).
                recovery_params={"integration_tol": 1e-2, "iterations": 4, "levels": 2}, stride=2,
                # The photo's own shading puts this person's eyelids, nostrils and lips on the fitted head.
                prior_params={"shading": True}),
    ShapeMethod("sfs", "The paper's method", "NPR + shape from shading (Wu et al.)",
                "shape from shading under two lights, averaged: the paper's method, preferred in 84% of its user study",
                geometry.sfs_lights, "sfs"),
    # Once the quickest; the fused relief, on its lattice, is now quicker (bench/README.md, issue 30's figures). The
    # slopes integrated to a residual of 1e-4: a quarter fewer iterations, the relief within 0.002 % of its depth
    # (bench/README.md, "Tuning record": the ps preset's integration).
    ShapeMethod("ps", "The paper's quick route", "NPR + photometric stereo (Wu et al.)",
                "photometric stereo under three orthogonal lights: quicker than the paper's shape from shading",
                geometry.ps_lights, "ps", recovery_params={"integration_tol": 1e-4},
                # The networks on every other pixel each way, their images interpolated for the full-resolution
                # photometric stereo: a quarter of their work, the held-out figures unchanged (bench/README.md,
                # "Speed (issue 30), stop 44").
                map_stride=2),
    ShapeMethod("image-match", "Picture under one light", "reliefs as images (Alexa & Matusik 2010)",
                "the relief's shading under the design light (--design-light) reproduces the photo's gradients; "
                "any photo, no face needed; looks right under that light only", _no_lights, "image_match",
                relit=False, whole_frame=True),
    ShapeMethod("rubbing", "Rubbing", "restoration from a rubbing (Li et al. 2012)",
                "the photo treated as a rubbing: an edge-preserving base layer as the form, the detail layer's "
                "gradients integrated as the carving; fine, shallow detail", _no_lights, "rubbing", relit=False),
)}
DEFAULT_METHOD = "fused"


@dataclass(frozen=True)
class Outline:
    """The outline of the solid a relief stands on."""

    name: str
    label: str
    help: str


OUTLINES: dict[str, Outline] = {o.name: o for o in (
    Outline("rectangle", "Plaque", "a rectangle; its height follows the relief's aspect"),
    Outline("ellipse", "Medal or cameo", "an ellipse inscribed in the rectangle"),
    Outline("coin", "Coin", "a disc with a raised rim"),
)}
DEFAULT_OUTLINE = "rectangle"


@dataclass(frozen=True)
class Region:
    """How much of the photo the relief holds: the working frame's scale and place of the face, and how
    much of the subject's silhouette is kept (``below_chin``: face heights below the chin; None: all)."""

    name: str
    label: str
    help: str
    face_height: float  # forehead (landmark 10) to chin (152) / frame height
    face_centre_y: float  # the face's vertical centre / frame height
    below_chin: float | None


REGIONS: dict[str, Region] = {r.name: r for r in (
    Region("face", "Face", "the face and forehead only, as the paper's method (the face fills the frame)", 0.50, 0.56,
           0.0),
    Region("head", "Head", "the whole head with its hair and ears, and the top of the neck", 0.40, 0.50, 0.35),
    Region("bust", "Bust", "head, hair, neck and shoulders, as on a medal", 0.30, 0.40, None),
)}
DEFAULT_REGION = "bust"


def network_lights() -> dict[str, np.ndarray]:
    """Every mapping network the methods use, by name, with the light it was trained under."""
    return {name: light for m in SHAPE_METHODS.values() for name, light in zip(m.networks, m.lights())}


def shape_method(name: str) -> ShapeMethod:
    """The table's entry for ``name``; a :class:`~basrelief.core.errors.ConfigError` naming the choices otherwise."""
    from .core.errors import ConfigError

    try:
        return SHAPE_METHODS[name]
    except (KeyError, TypeError):
        raise ConfigError(f"method must be one of {', '.join(SHAPE_METHODS)}, got {name!r}") from None
