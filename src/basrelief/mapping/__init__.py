"""The learned mapping from a face image to the image of its bas-relief under the same light (paper
sections 3.1 and 3.3): neighbourhood features, a small numpy-inferred network per light, and its
offline training (:mod:`.train`, which needs scikit-learn and the renderer; not imported here).
"""

import numpy as np

from ..core.errors import ConfigError
from .features import FeatureSpec, fill_background, neighbourhood_features
from .network import (CHUNK, LIGHT_NAMES, MappingNetwork, batchable, default_weights_dir, load_default, named_light,
                      predict_images)


def map_image(image, mask, light_name: str, *, weights_dir=None, chunk: int = CHUNK):
    """The image of the bas-relief under light ``light_name`` estimated from ``image`` (H, W) over ``mask``:
    ``load_default(light_name, weights_dir).predict_image(image, mask, chunk)``.

    Parameters
    ----------
    weights_dir : a folder of ``<light>.npz`` written by ``basrelief train``; None: the shipped weights
        (:func:`~basrelief.mapping.network.default_weights_dir`).
    chunk : foreground pixels evaluated per matmul batch (memory ~ chunk x features x 4 bytes).
    """
    return load_default(light_name, weights_dir).predict_image(image, mask, chunk=chunk)


def map_images(images, mask, light_names, *, weights_dir=None, chunk: int = CHUNK, stride: int = 1) -> np.ndarray:
    """The images of the bas-relief (k, H, W) under lights ``light_names`` from ``images`` (k of (H, W)) over one
    ``mask``: :func:`map_image` of each, but evaluated together where the networks are alike
    (:func:`~basrelief.mapping.network.predict_images`: one batched matmul per box, the mask's features read once),
    one by one where they are not (weights trained with different settings). ``stride``: on the lattice of every
    ``stride``-th pixel only (:func:`~basrelief.mapping.network.predict_images`)."""
    networks = [load_default(name, weights_dir) for name in light_names]
    if len(networks) != len(images):
        raise ConfigError(f"{len(light_names)} lights for {len(images)} images")
    if not networks:
        return np.zeros((0, *np.shape(np.asarray(mask)[::stride, ::stride])), np.float32)
    if batchable(networks):
        return predict_images(networks, list(images), mask, chunk, stride)
    return np.stack([predict_images([net], [image], mask, chunk, stride)[0] for net, image in zip(networks, images)])


__all__ = ["FeatureSpec", "MappingNetwork", "LIGHT_NAMES", "neighbourhood_features", "fill_background",
           "load_default", "default_weights_dir", "named_light", "map_image", "map_images", "predict_images"]
