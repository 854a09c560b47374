"""The numerics the stages share: one of each, so that every method solves, differentiates and smooths alike.

* Differences on the pixel grid. :func:`forward_gradient` is the height difference across each edge between
  4-neighbours; :func:`gradient_adjoint` is its exact adjoint ``G^T`` (the negative divergence), so that
  ``G^T G`` (:func:`neg_laplacian`) is the 5-point graph Laplacian with reflecting (Neumann) borders, negated:
  symmetric positive semi-definite. :func:`central_gradient` and :func:`central_gradient_adjoint` are the
  camera-frame central differences the renderer shades with (``np.gradient``'s rule) and their adjoint.
* The Neumann Poisson solve. The type-II DCT diagonalises ``G^T G`` on the full frame (its eigenvalues
  :func:`laplacian_eigenvalues`), and any constant-coefficient operator built from it; :func:`dct_inverse`
  inverts such an operator with one forward and one inverse DCT, :func:`poisson_neumann` is the Poisson case.
  For a masked problem the full-frame inverse is the preconditioner of :func:`conjugate_gradients`, which is
  SciPy's ``cg``. Masks with a zero (Dirichlet) border: :func:`poisson_dirichlet`, directly, or by conjugate
  gradients preconditioned with the box's type-I DST inverse (:func:`dirichlet_inverse`).
* :func:`masked_gaussian`: the Gaussian mean of values over the pixels their weights allow (normalised
  convolution), with :func:`gaussian`'s one border convention; :func:`zero_outside`, a field kept to its mask.

Border convention, one for all: the frame is extended by reflection about its edges, half a pixel outside the
outermost pixel centres (``cba|abcd|dcb``, OpenCV's ``BORDER_REFLECT``): the even extension that the type-II DCT
assumes, and the Neumann border of the difference operators (no edge leaves the frame).

References
----------
.. [1] T. Simchony, R. Chellappa, M. Shao, "Direct analytical methods for solving Poisson equations in computer
   vision problems", IEEE TPAMI 12(5), 435-446, 1990.
.. [2] G. Strang, "The discrete cosine transform", SIAM Review 41(1), 135-147, 1999.
.. [3] M. R. Hestenes, E. Stiefel, "Methods of conjugate gradients for solving linear systems", J. Res. NBS 49(6),
   409-436, 1952; Y. Saad, "Iterative methods for sparse linear systems", 2nd ed., SIAM 2003, algorithm 9.1.
.. [4] A. Chambolle, "An algorithm for total variation minimization and applications", J. Math. Imaging Vis.
   20, 89-97, 2004 (the discrete gradient and the divergence as its negative adjoint).
.. [5] H. Knutsson, C.-F. Westin, "Normalized and differential convolution", CVPR 1993, 515-523.
"""

from __future__ import annotations

import functools
from typing import Callable

import cv2
import numpy as np
import scipy.fft as sfft
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .concurrency import FFT_WORKERS
from .geometry import mask_box

BORDER = cv2.BORDER_REFLECT  # the one border convention of the smoothing (module docstring)
TINY_WEIGHT = 1e-6  # the smoothed weight below which masked_gaussian's mean fades to 0


# --------------------------------------------------------------------------------------------- differences

def smoothstep(t: np.ndarray) -> np.ndarray:
    """Hermite ramp 0 -> 1 on [0, 1], flat at both ends (so a faded relief meets its field without a kink)."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def forward_gradient(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward differences of ``x`` (H, W) across the edges between 4-neighbours.

    Returns
    -------
    gx : (H, W-1) array
        ``x[r, c+1] - x[r, c]`` (column edges).
    gy : (H-1, W) array
        ``x[r+1, c] - x[r, c]`` (row edges, rows pointing down).
    """
    return np.diff(x, axis=1), np.diff(x, axis=0)


def gradient_adjoint(gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """The adjoint ``G^T`` of :func:`forward_gradient`: (H, W) from column edges (H, W-1) and row edges (H-1, W).

    ``<G x, (gx, gy)> = <x, G^T (gx, gy)>`` exactly; ``G^T`` is the negative divergence with no flux through
    the frame's border [4]_, and ``G^T G`` the negated 5-point Laplacian with Neumann borders.
    """
    h, w = gy.shape[0] + 1, gx.shape[1] + 1
    return _add_adjoint(np.zeros((h, w), np.result_type(gx, gy)), gx, gy)


def _add_adjoint(out: np.ndarray, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """``out += G^T (gx, gy)``, in place."""
    out[:, :-1] -= gx
    out[:, 1:] += gx
    out[:-1, :] -= gy
    out[1:, :] += gy
    return out


def neg_laplacian(x: np.ndarray, wx: np.ndarray | None = None, wy: np.ndarray | None = None) -> np.ndarray:
    """``G^T W G x``: the negated 5-point graph Laplacian of ``x`` (H, W), symmetric positive semi-definite.

    ``wx`` (H, W-1) and ``wy`` (H-1, W), in ``x``'s dtype, weight the column and row edges (1 where None);
    weighting an edge 0 cuts it, so a mask's Laplacian is ``neg_laplacian(x, mask[:, :-1] & mask[:, 1:],
    mask[:-1] & mask[1:])`` (as floats).
    """
    out = np.zeros_like(x)  # made before the differences: measured quicker (the allocator reuses their memory)
    gx, gy = forward_gradient(x)
    if wx is not None:
        gx *= wx
    if wy is not None:
        gy *= wy
    return _add_adjoint(out, gx, gy)


def central_gradient(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame central differences ``p = dz/dcol``, ``q = -dz/drow`` (one-sided at the border).

    Bit for bit ``np.gradient``'s rule (that of :func:`basrelief.core.geometry.height_gradients`) in ``z``'s float
    dtype; ``z`` (H, W), H, W >= 2.
    """
    z = np.asarray(z)
    if z.dtype.kind != "f":
        z = z.astype(np.float64)
    p = np.empty_like(z)
    p[:, 1:-1] = 0.5 * (z[:, 2:] - z[:, :-2])
    p[:, 0] = z[:, 1] - z[:, 0]
    p[:, -1] = z[:, -1] - z[:, -2]
    q = np.empty_like(z)
    q[1:-1] = -0.5 * (z[2:] - z[:-2])
    q[0] = -(z[1] - z[0])
    q[-1] = -(z[-1] - z[-2])
    return p, q


def _central_adjoint(y: np.ndarray) -> np.ndarray:
    """The adjoint of the central difference along the first axis of ``y`` (one-sided at the two ends); a
    transposed view gives the other axis."""
    out = np.zeros_like(y)
    half = 0.5 * y[1:-1]
    out[2:] += half
    out[:-2] -= half
    out[1] += y[0]
    out[0] -= y[0]
    out[-1] += y[-1]
    out[-2] -= y[-1]
    return out


def central_gradient_adjoint(gp: np.ndarray, gq: np.ndarray) -> np.ndarray:
    """The adjoint of :func:`central_gradient`: ``D_col^T gp - D_row^T gq``, (H, W) from two (H, W) fields."""
    out = _central_adjoint(gp.T).T
    out -= _central_adjoint(gq)
    return out


# --------------------------------------------------------------------------------------- Neumann Poisson (DCT)

def laplacian_eigenvalues(shape: tuple[int, int]) -> np.ndarray:
    """Eigenvalues (H, W) float64 of ``G^T G`` (:func:`neg_laplacian`) on a frame of ``shape`` in the DCT-II basis.

    ``(2 - 2 cos(pi k / H)) + (2 - 2 cos(pi l / W))`` for the cosine ``(k, l)`` [1]_ [2]_: >= 0, and 0 only at
    ``[0, 0]``, the constant, which the Neumann problem leaves free. A fresh array (the caller may change it);
    the table is made once per shape.
    """
    return _eigenvalue_table(tuple(int(n) for n in shape)).copy()


@functools.lru_cache(maxsize=16)
def _eigenvalue_table(shape: tuple[int, int]) -> np.ndarray:
    """:func:`laplacian_eigenvalues`, kept per shape: a solve asks for its frame's table every time."""
    h, w = shape
    wr = np.pi * np.arange(h)[:, None] / h
    wc = np.pi * np.arange(w)[None, :] / w
    table = (2 - 2 * np.cos(wr)) + (2 - 2 * np.cos(wc))
    table.flags.writeable = False
    return table


# Below this many samples a transform runs on one thread: a second one costs more CPU than it saves (measured at
# 150x136 to 300x288 in float32); above it the two halve the wait.
_THREADED_SIZE = 1 << 18
# Along an axis this short, or of a length pocketfft is slow at (a large prime factor: Bluestein's algorithm, 5x
# the time of a 5-smooth neighbour at 149), the DCT is a product with its matrix (cached per length): the same
# transform to rounding, 3-6x quicker there (75 and 149 samples, float32, one thread).
_MATRIX_SIDE = 96
_MATRIX_SIDE_SLOW = 400


@functools.lru_cache(maxsize=32)
def _dct_matrix(n: int, dtype: str) -> np.ndarray:
    """The orthonormal DCT-II matrix (n, n): row k is ``sqrt(2/n) c_k cos(pi k (2j + 1) / 2n)``, ``c_0 = 1/sqrt 2``;
    its transpose is its inverse (the orthonormal DCT-III)."""
    k = np.arange(n)[:, None]
    j = np.arange(n)[None, :]
    c = np.sqrt(2.0 / n) * np.cos(np.pi * k * (2 * j + 1) / (2 * n))
    c[0] /= np.sqrt(2.0)
    c = c.astype(dtype)
    c.flags.writeable = False
    return c


def _by_matrix(n: int) -> bool:
    return n <= _MATRIX_SIDE or (n <= _MATRIX_SIDE_SLOW and sfft.next_fast_len(n, real=True) != n)


def _dct2(x: np.ndarray, inverse: bool) -> np.ndarray:
    """The orthonormal 2-D DCT-II of ``x`` (its inverse, the DCT-III, with ``inverse``), axis by axis: by the
    matrix where :func:`_by_matrix` says it is quicker, by pocketfft elsewhere."""
    workers = FFT_WORKERS if x.size >= _THREADED_SIZE else 1
    h, w = x.shape
    rows, cols = _by_matrix(h), _by_matrix(w)
    if not (rows or cols):
        f = sfft.idctn if inverse else sfft.dctn
        return f(x, type=2, norm="ortho", workers=workers)
    f1 = sfft.idct if inverse else sfft.dct
    dt = x.dtype.str
    if rows:
        c = _dct_matrix(h, dt)
        x = (c.T if inverse else c) @ x
    else:
        x = f1(x, type=2, norm="ortho", axis=0, workers=workers)
    if cols:
        c = _dct_matrix(w, dt)
        return x @ (c if inverse else c.T)
    return f1(x, type=2, norm="ortho", axis=1, workers=workers)


def dct_inverse(eigenvalues: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """The inverse of the operator whose eigenvalues in the orthonormal DCT-II basis are ``eigenvalues``.

    Such an operator is any polynomial of :func:`neg_laplacian` with reflecting borders (and the approximations
    of one that a preconditioner is made of); its inverse is one forward DCT, a division and one inverse DCT.
    The transforms go axis by axis (:func:`_dct2`): by pocketfft, or along a short or prime-length axis by the
    DCT's matrix, the same transform to rounding.

    Parameters
    ----------
    eigenvalues : (Fh, Fw) array
        In the dtype the solves run in. A zero eigenvalue (the constant of a Neumann Laplacian) is a free
        component: it is left out of the solution (a Poisson solution of mean 0).

    Returns
    -------
    solve : callable
        ``solve(rhs)`` for ``rhs`` (h, w) with ``h <= Fh``, ``w <= Fw``: a smaller ``rhs`` is padded with zeros
        to the frame (a size the FFT is quick at, say) and the solution cropped back to (h, w).
    """
    eig = np.array(eigenvalues, copy=True)
    null = np.flatnonzero(eig == 0)
    eig.reshape(-1)[null] = 1
    frame = eig.shape

    def solve(rhs: np.ndarray) -> np.ndarray:
        shape = rhs.shape
        if shape != frame:
            padded = np.zeros(frame, rhs.dtype)
            padded[: shape[0], : shape[1]] = rhs
            rhs = padded
        c = _dct2(rhs, inverse=False)
        c /= eig
        c.reshape(-1)[null] = 0.0
        x = _dct2(c, inverse=True)
        return x if shape == frame else x[: shape[0], : shape[1]]

    return solve


def poisson_neumann(rhs: np.ndarray) -> np.ndarray:
    """The mean-zero solution ``x`` of ``G^T G x = rhs`` (``-Laplacian x = rhs``, Neumann borders) on the frame.

    Exact to rounding, by one DCT pair [1]_. The least-squares integral of a gradient field ``(gx, gy)`` is
    ``poisson_neumann(gradient_adjoint(gx, gy))``. ``rhs`` (H, W), H, W >= 2; float32 stays float32.
    """
    return dct_inverse(laplacian_eigenvalues(rhs.shape).astype(rhs.dtype))(rhs)


# ------------------------------------------------------------------------------------- conjugate gradients

def conjugate_gradients(apply: Callable[[np.ndarray], np.ndarray], b: np.ndarray, *,
                        precond: Callable[[np.ndarray], np.ndarray] | None = None, x0: np.ndarray | None = None,
                        rtol: float = 1e-5, atol: float = 0.0, maxiter: int | None = None) -> tuple[np.ndarray, int]:
    """Solve ``A x = b`` for a symmetric positive (semi-)definite ``A`` by SciPy's preconditioned ``cg`` [3]_.

    Parameters
    ----------
    apply : callable
        ``x -> A x`` on arrays of ``b``'s shape (matrix-free).
    b : array
        The right-hand side, any shape; the solve runs in its dtype.
    precond : callable, optional
        ``r -> M^-1 r``, an approximate inverse of ``A`` that is symmetric positive definite on the range
        that matters: for a masked Laplacian the full frame's :func:`dct_inverse` (a fictitious-domain
        preconditioner, which differs from the inverse only along the mask's border).
    x0 : array, optional
        The start (zeros by default); a good one, such as ``precond(b)``, saves iterations.
    rtol, atol : float
        Stop once ``||b - A x|| < max(atol, rtol ||b||)`` (``scipy.sparse.linalg.cg``'s test).
    maxiter : int, optional
        At most this many iterations (SciPy's default: ten times the unknowns).

    Returns
    -------
    x : array of ``b``'s shape
    iterations : int
        The iterations taken (each one product with ``A``).
    """
    shape, n = b.shape, b.size
    op = spla.LinearOperator((n, n), matvec=lambda v: apply(v.reshape(shape)).ravel(), dtype=b.dtype)
    m = None if precond is None else spla.LinearOperator(
        (n, n), matvec=lambda v: precond(v.reshape(shape)).ravel(), dtype=b.dtype)
    count = [0]

    def counted(_x):
        count[0] += 1

    x, _ = spla.cg(op, b.ravel(), x0=None if x0 is None else x0.ravel(), M=m, rtol=rtol, atol=atol,
                   maxiter=maxiter, callback=counted)
    return x.reshape(shape), count[0]


# ------------------------------------------------------------------------------------- Dirichlet Poisson

def dirichlet_laplacian(mask: np.ndarray) -> sp.csc_matrix:
    """The negative 5-point Laplacian (unit grid spacing) over ``mask``'s pixels, in row-major order, with
    every pixel outside the mask a fixed 0 (Dirichlet): sparse, symmetric positive-definite."""
    m = np.asarray(mask, bool)
    n = int(m.sum())
    index = -np.ones(m.shape, np.int64)
    index[m] = np.arange(n)
    padded = np.pad(index, 1, constant_values=-1)
    rows, cols = [], []
    centre = padded[1:-1, 1:-1][m]
    for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        nb = padded[1 + dy : padded.shape[0] - 1 + dy, 1 + dx : padded.shape[1] - 1 + dx][m]
        inside = nb >= 0  # a neighbour outside the mask is a Dirichlet zero: it only adds to the diagonal
        rows.append(centre[inside])
        cols.append(nb[inside])
    diag = np.arange(n)
    r, c = np.concatenate(rows + [diag]), np.concatenate(cols + [diag])
    v = np.concatenate([np.full(len(r) - n, -1.0), np.full(n, 4.0)])
    return sp.csc_matrix((v, (r, c)), shape=(n, n))


NEIGHBOURS = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], np.float32)  # the 4-neighbours' sum, as a filter


def dirichlet_inverse(shape: tuple[int, int], dtype=np.float32) -> Callable[[np.ndarray], np.ndarray]:
    """The inverse of the negative 5-point Laplacian (unit spacing) on a box of ``shape`` whose every pixel outside is
    a fixed 0: the type-I DST diagonalises that operator, its eigenvalues ``(2 - 2 cos(pi (k + 1) / (h + 1))) + (2 -
    2 cos(pi (l + 1) / (w + 1)))``; its inverse is one forward DST, a division and one inverse DST, in ``dtype``."""
    h, w = shape
    ky = 2.0 - 2.0 * np.cos(np.pi * np.arange(1, h + 1) / (h + 1))
    kx = 2.0 - 2.0 * np.cos(np.pi * np.arange(1, w + 1) / (w + 1))
    eig = (ky[:, None] + kx[None, :]).astype(dtype)

    def solve(rhs: np.ndarray) -> np.ndarray:
        c = sfft.dstn(rhs, type=1, norm="ortho")
        c /= eig
        return sfft.idstn(c, type=1, norm="ortho")

    return solve


def poisson_dirichlet(rhs: np.ndarray, mask: np.ndarray, *, rtol: float | None = None) -> np.ndarray:
    """``h`` (H, W) float64 with ``-Laplacian(h) = rhs`` on ``mask``'s pixels and ``h = 0`` on every other pixel
    (5-point Laplacian, unit spacing); 0 outside.

    ``rtol`` None: a sparse direct solve over the mask's pixels, exact to rounding. The matrix is symmetric
    positive-definite: SuperLU told so (an ordering of ``A + A^T``, pivots on the diagonal) factors it in two thirds
    of the time of ``spsolve``'s general defaults, to the same solution (measured 2e-14 relative on a portrait's
    silhouette at the prior's 160x192).

    ``rtol`` a float: float32 conjugate gradients [3]_ on the mask's box to that relative residual, preconditioned by
    the box's own inverse (:func:`dirichlet_inverse`, kept to the mask: a fictitious-domain preconditioner, which
    differs from the inverse only along the mask's border). At 1e-4 on the portraits' silhouettes at 160x192 (12-14k
    pixels): 16-18 iterations, 8-10 ms where the direct solve takes 25-32 ms, within 1e-5 of its peak. float32
    reaches no residual much below 1e-6: ask the direct solve for that."""
    if rtol is not None and not 1e-6 <= rtol < 1:
        raise ValueError(f"poisson_dirichlet's rtol must be in [1e-6, 1) or None (the direct solve), got {rtol}")
    m = np.asarray(mask, bool)
    out = np.zeros(m.shape, np.float64)
    if not m.any():
        return out
    if rtol is None:
        lu = spla.splu(dirichlet_laplacian(m), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
        out[m] = lu.solve(np.asarray(rhs, np.float64)[m])
        return out
    box = mask_box(m, 0)
    inside = m[box].astype(np.float32)
    box_inverse = dirichlet_inverse(inside.shape)

    def apply(x):  # the Dirichlet Laplacian on the mask, for x that is 0 off it (a neighbour off the box is 0 too)
        return (np.float32(4.0) * x - cv2.filter2D(x, -1, NEIGHBOURS, borderType=cv2.BORDER_CONSTANT)) * inside

    def precond(r):
        return box_inverse(r) * inside

    b = np.asarray(rhs, np.float32)[box] * inside
    out[box], _ = conjugate_gradients(apply, b, precond=precond, x0=precond(b), rtol=rtol)
    return out


# --------------------------------------------------------------------------------------------- smoothing

def blur_reach(sigma: float) -> int:
    """How far (pixels) OpenCV's float Gaussian of ``sigma`` (:func:`gaussian`'s) reads: half its kernel of
    ``round(8 sigma + 1) | 1`` taps. Work on a mask's box grown by this much gives the whole frame's blur there."""
    return (int(round(8.0 * sigma + 1.0)) | 1) // 2


def gaussian(a: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of ``a`` (H, W), ``sigma`` pixels, with the core's reflecting border (OpenCV's kernel,
    truncated at 4 sigma); float32 stays float32, float64 float64."""
    return cv2.GaussianBlur(a, (0, 0), sigma, borderType=BORDER)


HALF_GRID_SIGMA = 3.0  # px: a blur this wide or wider loses next to nothing made on the half grid (pyramid_blur)


def pyramid_blur(a: np.ndarray, sigma: float, border: int = BORDER) -> np.ndarray:
    """A Gaussian blur of ``sigma`` (> sqrt 2) pixels of a 2-D float32 ``a`` done at half resolution: a pyramid
    step down (OpenCV's 5-tap binomial, which spreads by 1 px^2), the rest of the blur on the half grid, a step
    back up (1 px^2 more). Six times fewer operations than the full blur; a low-pass of 7 px loses next to
    nothing at the half grid's Nyquist frequency (the remaining error is the binomial's and the borders' departure
    from a Gaussian: 0.003 % of the fused relief's range at most, at 5 and 7 px on the astronaut and the camera
    man). Reflecting borders by default; with ``border=cv2.BORDER_CONSTANT``, the blur of ``a`` padded with zeros
    (the pyramid's steps take only reflecting borders: ``a`` is padded with a few zeros for them)."""
    pad = 4 if border == cv2.BORDER_CONSTANT else 0
    if pad:
        a = cv2.copyMakeBorder(a, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
    h, w = a.shape
    small = cv2.pyrDown(a, borderType=BORDER)
    small = cv2.GaussianBlur(small, (0, 0), float(np.sqrt(sigma * sigma - 2.0)) / 2.0, borderType=border)
    out = cv2.pyrUp(small, dstsize=(w, h))
    return out[pad:h - pad, pad:w - pad] if pad else out


def zero_outside(a: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``np.where(mask, a, 0)`` for a 2-D float32 ``a`` (whatever it holds outside the mask, NaN included), as a
    new float32 array; an OpenCV masked copy onto zeros (0.2 ms at 701x841, where ``np.where`` or an assignment
    through the inverted mask takes 1.6-2.7 ms)."""
    a = np.ascontiguousarray(a, np.float32)
    m = np.ascontiguousarray(mask, bool)
    return cv2.copyTo(a, m.view(np.uint8), np.zeros_like(a))


def masked_gaussian(values: np.ndarray, weights: np.ndarray, sigma: float, *,
                    premultiplied: bool = False) -> np.ndarray:
    """The Gaussian mean of ``values`` over ``weights``: ``G*(v w) / G*(w)`` (normalised convolution [5]_).

    Parameters
    ----------
    values : (H, W) array
        Only where ``weights > 0`` are they read: elsewhere they may hold anything (NaN included).
    weights : (H, W) array, >= 0
        A mask (bool) or a certainty per pixel.
    sigma : float
        The Gaussian's standard deviation, pixels; 0 or less: no smoothing (the values where the weight is
        positive, 0 elsewhere).
    premultiplied : bool
        ``values`` already holds ``values * weights`` (for planes that were area-averaged onto a coarser grid
        together, where the product and the averaging do not commute).

    Returns
    -------
    (H, W) array, float64 for float64 values, float32 otherwise
        Each pixel the weighted mean of the values around it: a constant stays that constant wherever any
        weight reaches, up to the mask's edge and beyond it. Where the smoothed weight falls below
        :data:`TINY_WEIGHT` (no weight within reach) the mean fades to 0. The frame's border reflects
        (:data:`BORDER`, the module docstring's convention).
    """
    dtype = np.float64 if np.asarray(values).dtype == np.float64 else np.float32
    w = np.asarray(weights, dtype)
    v = np.asarray(values, dtype)
    if not sigma > 0:
        return np.where(w > 0, v / np.maximum(w, TINY_WEIGHT) if premultiplied else v, 0.0).astype(dtype)
    vw = v if premultiplied else np.where(w > 0, v, 0.0) * w
    return gaussian(vw, sigma) / np.maximum(gaussian(w, sigma), TINY_WEIGHT)
