"""Reliefs as images (Alexa & Matusik, SIGGRAPH 2010; ref. [5] of the paper, its Fig. 13 left).

The relief is designed so that its diffuse shading under the given directional light(s) reproduces the
image: not the image's grey values (an unknown albedo and light strength make those meaningless), but
its *gradients*, which is what the eye reads. With ``R_l(h) = k (l_z - l_x p - l_y q)`` the Lambertian
radiance of the height field under light ``l`` (``p, q`` its camera-frame slopes by the central differences
the renderer uses, :func:`basrelief.core.geometry.height_gradients`; ``k = 1 / sqrt(1 + p^2 + q^2)``), the
heights minimise

    sum_l || grad R_l(h) - C(grad I_l) ||^2  +  mu ||h||^2  +  lam ||Lap h||^2

where ``C`` may compress large image gradients (``sign(g) log(1 + a|g|) / a``, as in gradient-domain tone
mapping), the height term keeps the relief low and the Laplacian term smooth (central differences do not
see the highest frequencies: without it they would be free).

The radiance is not linear in ``h``; as in the paper the problem is solved by linearising it (Gauss-Newton)
and solving the sparse linear least-squares problem, matrix-free, by conjugate gradients on the normal
equations. The preconditioner is the same operator for a flat relief (``k = 1``) with reflecting borders,
which one DCT pair inverts (:func:`_symbol`); it is also the start.

The depth bound: a bas-relief is ``W / ratio`` deep. In the small-slope regime of a bas-relief the radiance's
variation is linear in the heights, so the flat relief's solution, scaled to the depth, is the design at
that depth; the depth sets the picture's contrast (faint at 50:1), not its likeness. Further Gauss-Newton
steps (``iterations > 1``) re-linearise at the scaled heights; at 50:1 they spend depth on ramps the light
cannot see and lose likeness (bench/bench_methods.py prints the likeness), so the default is one solve.

What a pixel-grid relief cannot do: a light with ``l_x = 0`` (the paper's gold light) sees only slopes along
y, so a band of the picture that is darker all the way down needs its own ramp, and the cliffs beside the
ramp darken the render. Alexa & Matusik give each pixel four triangles around a free centre vertex, which
lets a pixel darken without a net slope; here a pixel is one height, as every other method of this package
makes, so that the relief lives in the same frame and exports the same way.
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft

from ..config import WIDTH_TO_DEPTH
from ..core.errors import ConfigError
from ..core.geometry import unit
from ..core.numerics import (central_gradient, central_gradient_adjoint, conjugate_gradients, dct_inverse,
                             forward_gradient, gradient_adjoint, laplacian_eigenvalues, neg_laplacian)
from .scale import scale_to_ratio


def compress_gradients(g: np.ndarray, strength: float) -> np.ndarray:
    """``sign(g) log(1 + a|g|) / a``: small gradients kept, large ones (edges) attenuated; a = 0 keeps all."""
    if strength <= 0:
        return g
    return np.sign(g) * np.log1p(strength * np.abs(g)) / strength


def _symbol(shape: tuple[int, int], lights: np.ndarray, mu: float, lam: float) -> np.ndarray:
    """The normal operator with k = 1 and reflecting borders, in the DCT-II basis of a frame of ``shape``.

    The DCT-II is the Fourier basis of the frame mirrored about its edges. There the directional symbol is
    ``(l_x sin wc - l_y sin wr)^2`` (central differences, y = -row); its cross term ``l_x l_y sin wc sin wr``
    is odd along each axis, which the mirrored frame's cosines cannot hold, so the DCT keeps the even part
    ``l_x^2 sin^2 wc + l_y^2 sin^2 wr``: exact for a light in a vertical or horizontal plane (the paper's
    gold light), an approximation, still SPD, otherwise (conjugate gradients make up the difference).
    """
    fh, fw = shape
    wr = np.pi * np.arange(fh)[:, None] / fh
    wc = np.pi * np.arange(fw)[None, :] / fw
    lap = laplacian_eigenvalues(shape)  # -L
    directional = np.zeros((fh, fw))
    for lx, ly, _ in lights:
        directional += (lx * np.sin(wc)) ** 2 + (ly * np.sin(wr)) ** 2
    out = directional * lap + mu + lam * lap**2
    out[0, 0] = 0.0  # the constant: left free, fixed afterwards (the relief stands on its lowest point)
    return out


class _Normal:
    """The normal equations of one linearised problem, matrix-free, and their approximate inverse.

    The linearised radiance change of light i is ``a_p[i] p(d) + a_q[i] q(d)`` for a height change ``d``
    (``a_p = dR/dp``, ``a_q = dR/dq`` at the current heights); with ``k = 1`` and no slope they are
    ``-l_x, -l_y``, and on the mirrored, periodic frame the operator is then one FFT pair to invert:
    the preconditioner, and the first solve.
    """

    def __init__(self, coefficients, lights, mu, lam, shape):
        self.h, self.w = shape
        self.coefficients, self.mu, self.lam = coefficients, mu, lam
        # A prime side (701) makes an FFT slow: the frame is padded (with nothing) to a quick size first.
        fh, fw = (sfft.next_fast_len(n, real=True) for n in shape)
        self.inverse = dct_inverse(_symbol((fh, fw), lights, mu, lam))  # pads to the quick frame, crops back

    def forward(self, x):
        p, q = central_gradient(x)
        return [ap * p + aq * q for ap, aq in self.coefficients]

    def adjoint(self, rs):
        out = np.zeros((self.h, self.w))
        for (ap, aq), r in zip(self.coefficients, rs):
            out += central_gradient_adjoint(ap * r, aq * r)
        return out

    def regulariser(self, x):
        y = self.mu * x
        if self.lam:
            y = y + self.lam * neg_laplacian(neg_laplacian(x))
        return y

    def apply(self, x):
        return self.adjoint([neg_laplacian(r) for r in self.forward(x)]) + self.regulariser(x)


def radiance(h: np.ndarray, light) -> np.ndarray:
    """Lambertian radiance (unclipped) of heights ``h`` under the unit ``light``: the shading the design matches."""
    p, q = central_gradient(h)
    lx, ly, lz = light
    return (lz - lx * p - ly * q) / np.sqrt(1.0 + p * p + q * q)


def _coefficients(h: np.ndarray, lights) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(dR/dp, dR/dq)`` of each light's radiance at the heights ``h`` (the Gauss-Newton linearisation)."""
    p, q = central_gradient(h)
    k = 1.0 / np.sqrt(1.0 + p * p + q * q)
    out = []
    for lx, ly, lz in lights:
        shade = (lz - lx * p - ly * q) * k**3
        out.append((-lx * k - shade * p, -ly * k - shade * q))
    return out


def _step(h, targets, lights, mu, lam, tol, max_iter):
    """One Gauss-Newton step from ``h``: the change ``d`` minimising the linearised energy, by CG."""
    coeffs = _coefficients(h, lights)
    op = _Normal(coeffs, lights, mu, lam, h.shape)
    rhs = -op.regulariser(h)
    for l, (ap, aq), (cc, cr) in zip(lights, coeffs, targets):
        r = radiance(h, l)
        rc, rr = forward_gradient(r)
        g = gradient_adjoint(cc - rc, cr - rr)  # G^T (c - G R(h))
        rhs += central_gradient_adjoint(ap * g, aq * g)
    # From a flat relief the preconditioner's own solve is the start; a later step starts from no change.
    start = op.inverse(rhs) if not h.any() else np.zeros_like(h)
    d, _ = conjugate_gradients(op.apply, rhs, precond=op.inverse, x0=start, rtol=tol, maxiter=max_iter)
    return h + d


def image_match_relief(images, lights, mask: np.ndarray | None = None, *, width_to_depth: float = WIDTH_TO_DEPTH,
                       compress: float = 0.0, height_weight: float = 1e-12, smooth_weight: float = 1e-3,
                       iterations: int = 1, tol: float = 1e-4, max_iter: int = 8) -> np.ndarray:
    """A relief (H, W) float32, pixel units, ``W / width_to_depth`` deep, whose shading under ``lights[i]``
    looks like ``images[i]`` (grey (H, W) in [0, 1]; one image may be given for every light).

    Parameters
    ----------
    mask : the relief's foreground (its heights are scaled over it; the design uses the whole frame,
        as the paper's Fig. 13 shows [5] with its background).
    compress : the image gradients compressed ``sign(g) log(1 + a|g|) / a`` with this ``a`` (0 = off): fewer edges
        spend the depth, at the cost of the likeness.
    height_weight : ``mu`` of ``mu ||h||^2``, per pixel of a frame 701 wide; larger: more contrast, less likeness.
    smooth_weight : weight of ``||Lap h||^2``: no ripples at the frequencies central differences cannot see.
    iterations : linearised solves; more re-linearise the radiance at the last heights (Gauss-Newton), which at
        50:1 spends depth on ramps the light cannot see, so one is the default.
    tol : conjugate gradients' relative residual.
    max_iter : conjugate-gradient iterations per solve (0: the preconditioner's mirrored-frame solve).
    """
    if not (compress >= 0 and height_weight > 0 and smooth_weight >= 0 and 0 < tol < 1):
        raise ConfigError(f"image-match needs compress >= 0, height_weight > 0, smooth_weight >= 0 and tol in (0, 1), "
                          f"got {compress}, {height_weight}, {smooth_weight} and {tol}")
    if not (isinstance(iterations, int) and iterations >= 1 and isinstance(max_iter, int) and max_iter >= 0):
        raise ConfigError(f"image-match's iterations must be a whole number >= 1 and max_iter one >= 0, got "
                          f"{iterations!r} and {max_iter!r}")
    images = [np.asarray(i, np.float64) for i in images]
    if not images or any(i.ndim != 2 or i.shape != images[0].shape for i in images):
        raise ConfigError("image-match needs one or more grey (H, W) images of one size")
    if min(images[0].shape) < 4:
        raise ConfigError(f"image-match needs an image of at least 4x4 pixels, got {images[0].shape}")
    if not all(np.all(np.isfinite(i)) for i in images):
        raise ConfigError("the image holds NaN or infinite values")
    ls = np.stack([unit(l) for l in lights])
    if len(images) == 1 and len(ls) > 1:
        images = images * len(ls)
    if len(images) != len(ls):
        raise ConfigError(f"each image needs its light: got {len(images)} images and {len(ls)} lights")
    if np.any(ls[:, 2] <= 0):
        raise ConfigError("a design light must shine from in front of the relief (z > 0)")
    shape = images[0].shape
    w = shape[1]
    # The weights are per pixel of a frame as wide as the paper's: a wider frame sees the same relief, finer.
    scale = w / 701.0
    mu, lam = height_weight / scale**4, smooth_weight
    targets = [tuple(compress_gradients(g, compress) for g in forward_gradient(img)) for img in images]
    depth = w / width_to_depth
    m = np.ones(shape, bool) if mask is None else np.asarray(mask, bool)
    if m.shape != shape or not m.any():
        raise ConfigError("the image-match mask must have the image's shape and some foreground")

    # The flat relief's step is the linear least-squares problem (k = 1): in the small-slope regime of a
    # bas-relief the radiance's variation is linear in the heights, so its solution, scaled to the depth,
    # is the design at any depth (with the contrast the depth allows).
    h = _step(np.zeros(shape), targets, ls, mu, lam, tol, max_iter)
    span = float(h[m].max() - h[m].min())
    s = depth / span if span > 0 else 1.0
    h *= s
    targets = [(c * s, r * s) for c, r in targets]
    for _ in range(iterations - 1):  # Gauss-Newton: the radiance linearised again at the last heights
        h = _step(h, targets, ls, mu, lam, tol, max_iter)
    return scale_to_ratio(h, m, width_to_depth)
