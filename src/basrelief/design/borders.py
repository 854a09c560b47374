"""A coin's border inside the rim: a ring of beads, of denticles (teeth standing on the rim), or a line.

Each is a height (mm) at points ``xy`` (n, 2; mm from the centre), within the border band
``(inner, outer)`` and ``height_mm`` high, with flanks a die releases.
"""

from __future__ import annotations

import numpy as np

from .profile import SHAPE_DRAFT_DEG, drafted

BEAD_PITCH = 1.6  # bead centre to centre, in bead diameters
TOOTH_PITCH = 2.0  # denticle to denticle, in tooth widths
TOOTH_WIDTH = 0.6  # a denticle's width / the band's width
LINE_WIDTH = 0.3  # a line border's width / the band's width
BEAD_HEIGHT = 0.6  # a bead's height at most, in its radius: a spherical cap, 28 degrees from vertical at its foot


def _angular_slot(xy: np.ndarray, count: int) -> np.ndarray:
    """The polar angle of the nearest of ``count`` evenly spaced slots (the first at the top)."""
    phi = np.arctan2(xy[:, 1], xy[:, 0]) - np.pi / 2
    return np.round(phi / (2 * np.pi / count)) * (2 * np.pi / count) + np.pi / 2


def beads(xy: np.ndarray, band: tuple[float, float], height_mm: float) -> np.ndarray:
    """Spherical caps on the band's middle circle, as many as fit at :data:`BEAD_PITCH`."""
    inner, outer = band
    radius = (outer - inner) / 2
    mid = (inner + outer) / 2
    count = max(8, int(2 * np.pi * mid / (BEAD_PITCH * 2 * radius)))
    psi = _angular_slot(xy, count)
    centre = mid * np.stack([np.cos(psi), np.sin(psi)], axis=1)
    rho2 = np.sum((xy - centre) ** 2, axis=1)
    cap = min(height_mm, BEAD_HEIGHT * radius)
    sphere = (radius ** 2 + cap ** 2) / (2 * cap)  # the sphere through the cap's foot circle and top
    return np.where(rho2 < radius ** 2, np.sqrt(np.maximum(sphere ** 2 - rho2, 0.0)) - (sphere - cap), 0.0)


def denticles(xy: np.ndarray, band: tuple[float, float], height_mm: float) -> np.ndarray:
    """Rectangular teeth standing radially on the band, their outer ends against the rim."""
    inner, outer = band
    width = TOOTH_WIDTH * (outer - inner)
    count = max(8, int(2 * np.pi * inner / (TOOTH_PITCH * width)))
    psi = _angular_slot(xy, count)
    radial = np.stack([np.cos(psi), np.sin(psi)], axis=1)
    along = np.einsum("ij,ij->i", xy, radial)
    across = np.abs(xy[:, 0] * radial[:, 1] - xy[:, 1] * radial[:, 0])
    # a box's signed distance: inside, the nearer side; its outer end runs on into the rim's flank
    inside = np.minimum(width / 2 - across, along - inner)
    return drafted(inside, height_mm, SHAPE_DRAFT_DEG)


def line(xy: np.ndarray, band: tuple[float, float], height_mm: float) -> np.ndarray:
    """A raised ring on the band's outer side."""
    inner, outer = band
    width = LINE_WIDTH * (outer - inner)
    r = np.hypot(xy[:, 0], xy[:, 1])
    return drafted(width / 2 - np.abs(r - (outer - width / 2)), height_mm, SHAPE_DRAFT_DEG)


BORDERS = {"beads": beads, "denticles": denticles, "line": line}
