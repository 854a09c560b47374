"""The learned mapping from a face image to the image of its bas-relief under the same light (paper
sections 3.1 and 3.3): neighbourhood features, a small numpy-inferred network per light, and its
offline training (:mod:`.train`, which needs scikit-learn and the renderer; not imported here).
"""

from .features import FeatureSpec, fill_background, neighbourhood_features
from .network import CHUNK, LIGHT_NAMES, MappingNetwork, default_weights_dir, load_default, named_light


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


__all__ = ["FeatureSpec", "MappingNetwork", "LIGHT_NAMES", "neighbourhood_features", "fill_background",
           "load_default", "default_weights_dir", "named_light", "map_image"]
