"""Edge tangent flow: at every pixel, the unit direction along which the image does not change.

Two estimators of the same field are offered:

``"tensor"`` (the default)
    The minor eigenvector of the Gaussian-smoothed structure tensor (Brox et al. 2006; the flow of
    Kyprianidis & Doellner's flow-based abstraction). Gradient outer products are averaged, so
    strong edges dominate weak ones, which is what the magnitude weight of Kang's filter does,
    and opposite gradients (the two sides of a thin line) reinforce rather than cancel, which is
    what Kang's sign flip does. Three Gaussian blurs, in bands of rows: ~8 ms at 701x841.
``"etf"``
    Kang, Lee & Chui's edge tangent flow (Coherent Line Drawing, NPAR 2007, eq. 1-4): tangents
    iteratively averaged with a bilateral kernel of magnitude weight ``(1 + tanh(g(y) - g(x))) / 2``
    and direction weight ``|t(x).t(y)|`` with sign alignment, vectorised as whole-image shifts and
    run separably (along rows, then columns, as Kang et al. 2009 do). It keeps corners slightly
    sharper but costs ~10x more; at the pyramid's sizes the line drawings of the two are hard to
    tell apart, so the tensor is the default.

Directions are in image-plane pixel coordinates, ``[..., 0]`` along columns (x, to the right) and
``[..., 1]`` along rows (downwards): the order ``cv2.remap`` takes offsets in.
"""

from __future__ import annotations

import cv2
import numpy as np


def _gradients(image: np.ndarray, pre_sigma: float) -> tuple[np.ndarray, np.ndarray]:
    img = np.asarray(image, dtype=np.float32)
    if pre_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), pre_sigma, borderType=cv2.BORDER_REFLECT)
    gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3, scale=0.125, borderType=cv2.BORDER_REFLECT)
    gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3, scale=0.125, borderType=cv2.BORDER_REFLECT)
    return gx, gy


def _blur_radius(sigma: float) -> int:
    """The reach in pixels of ``cv2.GaussianBlur(a, (0, 0), sigma)`` on a float image (its kernel: 8 sigma + 1)."""
    return (int(round(sigma * 8 + 1)) | 1) // 2 if sigma > 0 else 0


def _tensor(gx: np.ndarray, gy: np.ndarray, sigma: float, rows: slice = slice(None)):
    """The gradients' structure tensor ``(exx, exy, eyy)`` smoothed by a Gaussian of ``sigma``, on ``rows``."""
    def blur(a):
        return cv2.GaussianBlur(a, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)[rows]

    return blur(gx * gx), blur(gx * gy), blur(gy * gy)


def _tensor_tangents(gx: np.ndarray, gy: np.ndarray, sigma: float, rows: slice = slice(None),
                     out: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The tangents (x and y planes) of the gradients' smoothed structure tensor, on its ``rows`` only (a band's
    own rows, the rows about them only feeding the blur), written into ``out`` if given."""
    exx, exy, eyy = _tensor(gx, gy, sigma, rows)
    # Angle of the major eigenvector (the smoothed gradient); the tangent is perpendicular to it.
    theta = 0.5 * np.arctan2(2.0 * exy, exx - eyy)
    tx, ty = (np.empty_like(theta), np.empty_like(theta)) if out is None else out
    np.negative(np.sin(theta, out=tx), out=tx)
    np.cos(theta, out=ty)
    return tx, ty


def flow_and_coherence(image: np.ndarray, sigma: float, pre_sigma: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The structure tensor's tangent planes (x, y) of a grey ``image``, as :func:`edge_tangent_flow` finds them
    (``"tensor"``), and its coherence ``(l1 - l2) / (l1 + l2)`` in [0, 1] from its eigenvalues: near 1 where the
    image runs one way (combed hair, a fold), near 0 where it runs every way or not at all (a smooth patch, noise).
    Whole-frame passes: for the small boxes that want the coherence too (:mod:`basrelief.prior.strands`)."""
    exx, exy, eyy = _tensor(*_gradients(image, pre_sigma), sigma)
    theta = 0.5 * np.arctan2(2.0 * exy, exx - eyy)
    coherence = np.sqrt((exx - eyy) ** 2 + 4.0 * exy * exy) / np.maximum(exx + eyy, np.float32(1e-12))
    return -np.sin(theta), np.cos(theta), np.clip(coherence, 0.0, 1.0).astype(np.float32)


# Rows per band of the tensor flow, about 128k pixels at the paper's width: a band's dozen buffers
# stay in cache, where whole-frame passes would stream each from memory (about 2x faster).
_BAND_PIXELS = 1 << 17


def _tensor_flow_banded(image: np.ndarray, sigma: float, pre_sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The structure tensor's tangents of :func:`_gradients`, band of rows after band, equal to the whole frame's:
    (H, W, 2) and its two planes.

    Each band is filtered with enough rows about it that the blurs and the derivative, whose reach
    adds up, never see where it was cut; at the frame's own top and bottom the reflected border is
    the same as the whole frame's.
    """
    h, w = image.shape
    reach = _blur_radius(pre_sigma) + 1 + _blur_radius(sigma) + 1  # + 1: Sobel's, then one spare
    rows = max(16, _BAND_PIXELS // max(w, 1))
    tx, ty = np.empty((h, w), dtype=np.float32), np.empty((h, w), dtype=np.float32)
    for r0 in range(0, h, rows):
        r1 = min(r0 + rows, h)
        top, bottom = max(r0 - reach, 0), min(r1 + reach, h)
        # The angles and their sines only on the band's own rows, straight into the planes.
        _tensor_tangents(*_gradients(image[top:bottom], pre_sigma), sigma, slice(r0 - top, r1 - top),
                         out=(tx[r0:r1], ty[r0:r1]))
    t = cv2.merge([tx, ty]) if tx.size else np.empty((h, w, 2), dtype=np.float32)  # one interleaving pass
    return t, tx, ty


def _shift(a: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """``a`` sampled at (row + dy, col + dx), edges replicated."""
    h, w = a.shape[:2]
    rows = np.clip(np.arange(h) + dy, 0, h - 1)
    cols = np.clip(np.arange(w) + dx, 0, w - 1)
    return a[rows][:, cols]


def _etf_pass(t: np.ndarray, mag: np.ndarray, radius: int, axis: int, eta: float) -> np.ndarray:
    acc = np.zeros_like(t)
    tx, ty = t[..., 0], t[..., 1]
    for d in range(-radius, radius + 1):
        dy, dx = (d, 0) if axis == 0 else (0, d)
        ts = _shift(t, dy, dx)
        dot = tx * ts[..., 0] + ty * ts[..., 1]
        w_m = 0.5 * (1.0 + np.tanh(eta * (_shift(mag, dy, dx) - mag)))
        w = np.sign(dot) * np.abs(dot) * w_m  # phi * w_d * w_m, with phi = sign(t(x).t(y))
        acc += ts * w[..., None]
    norm = np.sqrt(acc[..., 0] ** 2 + acc[..., 1] ** 2)
    keep = norm > 1e-12
    out = t.copy()  # where every neighbour is orthogonal or flat, keep the old tangent
    out[keep] = acc[keep] / norm[keep][:, None]
    return out


def _kang_etf(gx: np.ndarray, gy: np.ndarray, radius: int, iterations: int) -> np.ndarray:
    mag = np.sqrt(gx * gx + gy * gy)
    mag = mag / max(float(mag.max()), 1e-12)
    t = np.stack([-gy, gx], axis=-1)
    norm = np.sqrt(t[..., 0] ** 2 + t[..., 1] ** 2)
    flat = norm < 1e-12
    t[flat] = (1.0, 0.0)
    norm[flat] = 1.0
    t = (t / norm[..., None]).astype(np.float32)
    for _ in range(iterations):
        t = _etf_pass(t, mag, radius, axis=1, eta=1.0)
        t = _etf_pass(t, mag, radius, axis=0, eta=1.0)
    return t


def edge_tangent_flow(
    image: np.ndarray,
    sigma: float = 3.0,
    *,
    pre_sigma: float = 1.0,
    method: str = "tensor",
    etf_radius: int = 5,
    etf_iterations: int = 3,
) -> np.ndarray:
    """Unit edge tangents (H, W, 2) of a grey image, as ``(d_col, d_row)``.

    Parameters
    ----------
    image : (H, W) float array in [0, 1]
    sigma : float
        ``"tensor"``: scale (pixels) of the structure tensor's smoothing, the flow's coherence.
    pre_sigma : float
        Gaussian pre-smoothing before differentiation, against pixel noise.
    method : {"tensor", "etf"}
        Smoothed structure tensor, or Kang et al.'s iterated bilateral edge tangent flow.
    etf_radius, etf_iterations : int
        ``"etf"``: kernel radius (pixels) and number of (separable) iterations; Kang uses 5 and 2-3.

    Returns
    -------
    (H, W, 2) float32 unit vectors, perpendicular to the (smoothed) intensity gradient. A tangent
    has no sign: t and -t are the same flow.

    References
    ----------
    .. [1] Kang, H., Lee, S., & Chui, C. K. (2007). Coherent line drawing. NPAR, 43-50.
    .. [2] Brox, T., Weickert, J., Burgeth, B., & Mrazek, P. (2006). Nonlinear structure tensors.
           Image and Vision Computing, 24(1), 41-55.
    """
    return edge_tangent_flow_planes(image, sigma, pre_sigma=pre_sigma, method=method, etf_radius=etf_radius,
                                    etf_iterations=etf_iterations)[0]


def edge_tangent_flow_planes(image: np.ndarray, sigma: float = 3.0, *, pre_sigma: float = 1.0, method: str = "tensor",
                             etf_radius: int = 5, etf_iterations: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`edge_tangent_flow` (same parameters), and its two planes ``[..., 0]`` and ``[..., 1]`` as
    contiguous arrays: what the FDoG filters read, made here without splitting the flow again."""
    image = np.asarray(image, dtype=np.float32)
    if image.ndim != 2:
        raise ValueError(f"edge_tangent_flow needs a grey (H, W) image, got shape {image.shape}")
    if method == "tensor":
        return _tensor_flow_banded(image, sigma, pre_sigma)
    if method == "etf":
        t = _kang_etf(*_gradients(image, pre_sigma), etf_radius, etf_iterations)
        return (t, *cv2.split(t))
    raise ValueError(f"method must be 'tensor' or 'etf', got {method!r}")
