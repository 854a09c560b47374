"""Set-morphological (area) opening and closing on connected components (paper section 4.2), for binary images.

Unlike ordinary morphology there is no structuring element: an area opening keeps only the connected
components of the image's foreground whose area reaches the threshold (Vincent 1993, whose set morphology the
paper cites; on a grey image it does so at every level of ``{image >= t}``). A closing does the same to the
inverted image, so it fills holes smaller than the threshold. The NPR stage filters line drawings, which are
binary (:func:`~basrelief.npr.abstract.clean_lines`), so only binary images are taken: their component tree
(Najman & Couprie 2006) has two levels, and the opening is one connected-components labelling.

The result equals :func:`skimage.morphology.area_opening` / ``area_closing`` on the same binary image exactly
(same default connectivity, same quirks, the output in the input's dtype), at a fraction of the time.

References
----------
.. [1] Vincent, L. (1993). Grayscale area openings and closings, their efficient implementation
       and applications. Proc. EURASIP Workshop on Mathematical Morphology and its Applications
       to Signal Processing, 22-27.
.. [2] Najman, L., & Couprie, M. (2006). Building the component tree in quasi-linear time.
       IEEE Transactions on Image Processing, 15(11), 3531-3539.
"""

from __future__ import annotations

import cv2
import numpy as np


def large_components(mask: np.ndarray, area_threshold: float, connectivity: int = 1) -> np.ndarray:
    """The pixels of ``mask`` (bool) in connected components of at least ``area_threshold`` pixels: bool.

    The area opening of a binary image is this of its foreground, for images of at least
    ``area_threshold`` pixels (:func:`area_opening` keeps skimage's answer for smaller ones).
    """
    # The labels alone, their areas counted after: OpenCV's statistics (boxes, centroids) cost more
    # than the labelling, and only the areas are needed.
    n, labels = cv2.connectedComponents(np.asarray(mask, dtype=bool).view(np.uint8),
                                        connectivity=4 if connectivity == 1 else 8, ltype=cv2.CV_32S)
    keep = np.bincount(labels.ravel(), minlength=n) >= area_threshold
    keep[0] = False  # label 0 is the background of the mask
    return np.take(keep, labels)


def _opening_two_valued(image: np.ndarray, low, high, area_threshold: float, connectivity: int) -> np.ndarray:
    """Area opening of an image holding exactly the two values ``low < high``: one labelling of ``{image == high}``.

    By threshold decomposition a pixel's output is ``high`` where its component of that set has at
    least ``area_threshold`` pixels, ``low`` elsewhere (the set ``{image >= low}`` is the whole
    image, which the caller has already checked is large enough).
    """
    return np.where(large_components(image == high, area_threshold, connectivity), high, low).astype(image.dtype)


def _invert(image: np.ndarray) -> np.ndarray:
    """Grey-level inversion with skimage's conventions (so closings match it to the last bit)."""
    if image.dtype == bool:
        return ~image
    if np.issubdtype(image.dtype, np.unsignedinteger):
        return np.subtract(np.iinfo(image.dtype).max, image, dtype=image.dtype)
    if np.issubdtype(image.dtype, np.signedinteger):
        return np.subtract(-1, image, dtype=image.dtype)
    return np.subtract(1, image, dtype=image.dtype)


def _check(image: np.ndarray, connectivity: int) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 2:
        raise ValueError(f"area opening/closing works on 2D images, got shape {image.shape}")
    if connectivity not in (1, 2):
        raise ValueError(f"connectivity must be 1 (4-neighbours) or 2 (8-neighbours), got {connectivity}")
    if image.dtype == bool or (image.dtype in (np.uint8, np.uint16) and (image.size == 0 or image.max() <= 1)):
        return image  # bytes and words are never negative: at most 1 is 0 or 1, in one pass
    other = ~((image == 0) | (image == 1))
    if other.any():
        raise ValueError(f"area opening/closing takes a binary image (bool, or only 0 and 1), got a value "
                         f"{image[other].flat[0]!r} of dtype {image.dtype}; threshold a grey image first")
    return image


def _area_opening(image: np.ndarray, area_threshold: float, connectivity: int) -> np.ndarray:
    if image.size == 0:
        return image.copy()
    if image.size < area_threshold:
        # skimage's max-tree sets the root to 0 when even the whole image is too small.
        return np.zeros_like(image)
    if area_threshold <= 1:
        return image.copy()
    low, high = image.min(), image.max()  # the closing's inversion makes 0 and 1 other pairs: 255 and 254...
    if low == high:
        return image.copy()  # one level: nothing can be removed
    return _opening_two_valued(image, low, high, area_threshold, connectivity)


def area_opening(image: np.ndarray, area_threshold: float = 64, connectivity: int = 1) -> np.ndarray:
    """Remove foreground (1) components of area below ``area_threshold``: scikit-image's result, faster.

    Parameters
    ----------
    image : (H, W) ndarray
        Binary: boolean, or any real dtype holding only 0 and 1 (anything else is a ValueError).
    area_threshold : number
        Foreground components with fewer pixels than this are removed.
    connectivity : {1, 2}
        1: 4-neighbours (skimage's default), 2: 8-neighbours.

    Returns
    -------
    (H, W) ndarray of the input's dtype, equal to
    ``skimage.morphology.area_opening(image, area_threshold, connectivity)``.
    """
    image = _check(image, connectivity)
    return _area_opening(image, area_threshold, connectivity)


def area_closing(image: np.ndarray, area_threshold: float = 64, connectivity: int = 1) -> np.ndarray:
    """Fill background (0) components of area below ``area_threshold``: scikit-image's result, faster.

    The dual of :func:`area_opening` (the opening of the inverted image, inverted back), with the
    same parameters; equals ``skimage.morphology.area_closing(image, area_threshold, connectivity)``.
    """
    image = _check(image, connectivity)
    return _invert(_area_opening(_invert(image), area_threshold, connectivity))
