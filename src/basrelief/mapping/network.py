"""The small feedforward network of the mapping (paper section 3.1), and its numpy-only inference.

Trained with scikit-learn's ``MLPRegressor`` (:mod:`basrelief.training.mapping`), shipped as ``.npz``
files of plain arrays, and evaluated here with matmuls over all foreground pixels at once, in
chunks, so that using the package needs neither scikit-learn nor pickles.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..core.concurrency import cores, together
from ..core.errors import ConfigError, InputError
from ..core.geometry import unit
from ..variants import network_lights
from .features import (FeatureSpec, _check_inputs, box_features, group_sizes, interior_runs, mask_boxes, mask_interior,
                       plane_groups, prepare)

ACTIVATIONS = ("relu", "tanh", "logistic", "identity")
# The shipped networks, one per light of the methods' table: the paper's two SFS lights and three PS lights.
LIGHT_NAMES = tuple(network_lights())
FORMAT_VERSION = 1
CHUNK = 65536  # foreground pixels evaluated per matmul batch (memory ~ chunk x features x 4 bytes)


def named_light(name: str) -> np.ndarray:
    """The unit light direction a shipped network was trained for: ``sfs_1`` = (1,1,1), ``sfs_2`` =
    (-1,1,1) (normalised, :func:`geometry.sfs_lights`), ``ps_1..3`` = the rows of :func:`geometry.ps_lights`."""
    lights = network_lights()
    if name not in lights:
        raise ConfigError(f"unknown mapping light {name!r}; expected one of {', '.join(lights)}")
    return lights[name].copy()


def _act(name: str, z: np.ndarray) -> np.ndarray:
    if name == "relu":
        return np.maximum(z, 0.0, out=z)
    if name == "tanh":
        return np.tanh(z, out=z)
    if name == "logistic":
        return 1.0 / (1.0 + np.exp(-z))
    return z


@dataclass
class MappingNetwork:
    """A multilayer perceptron from neighbourhood features to one relief-image intensity.

    ``y = (mlp((x - x_mean) / x_scale)) * y_scale + y_mean`` where ``mlp`` has hidden layers with
    ``activation`` and a linear output (scikit-learn's ``MLPRegressor``). ``light`` is the unit
    direction the network was trained under; ``meta`` holds the training record (seeds, metrics).
    """

    weights: list[np.ndarray]
    biases: list[np.ndarray]
    activation: str
    spec: FeatureSpec
    x_mean: np.ndarray
    x_scale: np.ndarray
    y_mean: float = 0.0
    y_scale: float = 1.0
    light: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    name: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.activation not in ACTIVATIONS:
            raise ConfigError(f"activation must be one of {ACTIVATIONS}, got {self.activation!r}")
        if len(self.weights) != len(self.biases) or not self.weights:
            raise ConfigError("a network needs as many bias vectors as weight matrices, at least one")
        self.weights = [np.asarray(w, dtype=np.float32) for w in self.weights]
        self.biases = [np.asarray(b, dtype=np.float32).reshape(-1) for b in self.biases]
        self.x_mean = np.asarray(self.x_mean, dtype=np.float32).reshape(-1)
        self.x_scale = np.asarray(self.x_scale, dtype=np.float32).reshape(-1)
        n_in = self.weights[0].shape[0]
        if n_in != self.spec.n_features or self.x_mean.size != n_in or self.x_scale.size != n_in:
            raise ConfigError(f"the network reads {n_in} inputs but its feature spec gives {self.spec.n_features}")
        for a, b in zip(self.weights[:-1], self.weights[1:]):
            if a.shape[1] != b.shape[0]:
                raise ConfigError(f"layer shapes do not chain: {a.shape} then {b.shape}")
        if self.weights[-1].shape[1] != 1:
            raise ConfigError("the mapping network has one output")
        self.light = unit(self.light)
        # The input normalisation folded into the first layer, (x - m) / s @ W = x @ (W / s) - (m / s) @ W: two
        # passes over every pixel's features fewer (a third of the inference).
        first = self.weights[0] / self.x_scale[:, None]
        self._folded_weights = [first.astype(np.float32), *self.weights[1:]]
        self._folded_biases = [(self.biases[0] - (self.x_mean / self.x_scale) @ self.weights[0]).astype(np.float32),
                               *self.biases[1:]]

    # --------------------------------------------------------------------------------- inference

    def predict_features(self, x: np.ndarray) -> np.ndarray:
        """Network output (P,) float32 for features ``x`` (P, n_features)."""
        z = np.asarray(x, dtype=np.float32)
        for i, (w, b) in enumerate(zip(self._folded_weights, self._folded_biases)):
            z = z @ w
            z += b
            if i < len(self.weights) - 1:
                z = _act(self.activation, z)
        return (z[:, 0] * np.float32(self.y_scale) + np.float32(self.y_mean)).astype(np.float32)

    def predict_image(self, image: np.ndarray, mask: np.ndarray, chunk: int = CHUNK) -> np.ndarray:
        """The image of the bas-relief (H, W) float32 in [0, 1] estimated from ``image`` (paper section 3.3).

        ``image`` is the (NPR-abstracted, relit) face under this network's light, in the canonical
        frame the network was trained in; ``mask`` its foreground. Foreground pixels are predicted
        in boxes of at most ``chunk`` pixels (memory ~ chunk x n_features x 4 bytes); background pixels
        keep the input's value, so the result still reads as a picture. :func:`predict_images` with one network.
        """
        return predict_images([self], [image], mask, chunk)[0]

    # --------------------------------------------------------------------------------- storage

    @classmethod
    def from_sklearn(cls, model, spec: FeatureSpec, x_mean, x_scale, y_mean=0.0, y_scale=1.0,
                     light=(0.0, 0.0, 1.0), name: str = "", meta: dict | None = None) -> "MappingNetwork":
        """Wrap a fitted ``sklearn.neural_network.MLPRegressor`` (trained on normalised x and y)."""
        return cls(weights=[w.copy() for w in model.coefs_], biases=[b.copy() for b in model.intercepts_],
                   activation=model.activation, spec=spec, x_mean=x_mean, x_scale=x_scale,
                   y_mean=float(y_mean), y_scale=float(y_scale), light=light, name=name, meta=dict(meta or {}))

    def save(self, path: str | os.PathLike) -> Path:
        """Write the network as a compressed ``.npz`` of plain arrays (no pickles), atomically."""
        from ..core.files import atomic_path

        arrays = {f"w{i}": w for i, w in enumerate(self.weights)}
        arrays.update({f"b{i}": b for i, b in enumerate(self.biases)})
        header = {"format": FORMAT_VERSION, "layers": len(self.weights), "activation": self.activation,
                  "spec": self.spec.to_dict(), "y_mean": float(self.y_mean), "y_scale": float(self.y_scale),
                  "light": [float(v) for v in self.light], "name": self.name, "meta": self.meta}
        path = Path(path)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez_compressed(f, x_mean=self.x_mean, x_scale=self.x_scale,
                                    header=np.array(json.dumps(header, default=_json_default)), **arrays)
        os.chmod(path, 0o644)  # mkstemp's 0600 would make shipped weights unreadable to other users
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "MappingNetwork":
        """Read a network written by :meth:`save`; a missing or malformed file is an ``InputError``."""
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: no such mapping weights file")
        try:
            with np.load(path, allow_pickle=False) as z:
                header = json.loads(str(z["header"]))
                n = int(header["layers"])
                weights = [z[f"w{i}"] for i in range(n)]
                biases = [z[f"b{i}"] for i in range(n)]
                x_mean, x_scale = z["x_mean"], z["x_scale"]
        except (OSError, KeyError, ValueError) as exc:
            raise InputError(f"{path}: not a basrelief mapping weights file ({exc})") from None
        if header.get("format") != FORMAT_VERSION:
            raise InputError(f"{path}: mapping weights format {header.get('format')}, this version reads {FORMAT_VERSION}")
        return cls(weights=weights, biases=biases, activation=header["activation"],
                   spec=FeatureSpec.from_dict(header["spec"]), x_mean=x_mean, x_scale=x_scale,
                   y_mean=header["y_mean"], y_scale=header["y_scale"], light=header["light"],
                   name=header.get("name", ""), meta=header.get("meta", {}))


def batchable(networks: list[MappingNetwork]) -> bool:
    """Whether ``networks`` can be evaluated as one (:func:`predict_images`): one feature spec, activation and
    set of layer shapes."""
    first = networks[0]
    return all(n.spec == first.spec and n.activation == first.activation
               and [w.shape for w in n.weights] == [w.shape for w in first.weights] for n in networks)


@dataclass(frozen=True)
class _Stacked:
    """The layers of k networks of one shape as batched matrices, transposed to act on features as columns.

    ``first`` (k, h1, n_features + 1): the first layer with its bias as a last column (the features get a row of
    ones), so that the bias costs no pass of its own over the hidden values. ``weights`` (k, h_next, h) and
    ``biases`` (k, h_next, 1) of each later layer, the last one's scaled by the output's ``y_scale`` and its bias
    shifted by ``y_mean``. ``n_shared``: how many of the features, the last before the ones, do not depend on the
    image (the blurred mask's, with ``mask_context``). ``inner`` (k, h1, n_features + 1 - n_shared): ``first`` for
    the pixels whose shared features are all 1 (:func:`~.features.mask_interior`), their columns summed into the
    bias's (None without shared features)."""

    first: np.ndarray
    inner: np.ndarray | None
    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    n_shared: int
    activation: str


def _stacked(networks: list[MappingNetwork]) -> _Stacked:
    """The networks' folded layers stacked (:class:`_Stacked`)."""
    spec = networks[0].spec
    f32 = np.float32
    first = np.stack([np.vstack([n._folded_weights[0], n._folded_biases[0][None, :]]).T for n in networks])
    weights = [np.stack([n._folded_weights[i].T for n in networks]) for i in range(1, len(networks[0].weights))]
    biases = [np.stack([n._folded_biases[i][:, None] for n in networks]) for i in range(1, len(networks[0].weights))]
    if not weights:  # one layer: the scale and shift go on the first, as a matrix of no hidden layer
        first = first * np.array([n.y_scale for n in networks], f32)[:, None, None]
        first[:, :, -1] += np.array([n.y_mean for n in networks], f32)[:, None]
    else:
        scale = np.array([n.y_scale for n in networks], f32)[:, None, None]
        weights[-1] = weights[-1] * scale
        biases[-1] = biases[-1] * scale + np.array([n.y_mean for n in networks], f32)[:, None, None]
    n_shared = group_sizes(spec)[-1] if spec.mask_context and spec.coarse_radius > 0 else 0
    inner = None
    if n_shared:
        own = first.shape[2] - 1 - n_shared
        inner = np.concatenate([first[:, :, :own], first[:, :, own:].sum(axis=2, keepdims=True)], axis=2)
        inner = np.ascontiguousarray(inner, f32)
    return _Stacked(first=np.ascontiguousarray(first, f32), inner=inner,
                    weights=tuple(np.ascontiguousarray(w, f32) for w in weights),
                    biases=tuple(np.ascontiguousarray(b, f32) for b in biases), n_shared=n_shared,
                    activation=networks[0].activation)


def _predict_boxes(layers: _Stacked, groups: list[list], shared: list, boxes: list, mask: np.ndarray,
                   out: np.ndarray, stride: int = 1) -> None:
    """Evaluate the stacked networks over ``boxes`` ``(r0, r1, c0, c1, inner)`` (:func:`~.features.interior_runs`),
    writing their foreground pixels into ``out`` (k, H, W).

    ``groups[i]`` are network i's image planes (:func:`~.features.plane_groups`), ``shared`` the mask planes every
    network reads: their features are copied from a box once, into the first network's rows, and from there to the
    others' (a plain copy instead of a strided one). In an ``inner`` box they are all 1 and not copied at all: the
    first layer is ``layers.inner``, whose bias holds their share. One feature buffer serves every box: the boxes
    are at most ``chunk`` pixels. With ``stride``, the boxes, ``mask`` and ``out`` are on the lattice of every
    ``stride``-th pixel of the planes' image (:func:`~.features.box_features`)."""
    k, _, n_in = layers.first.shape
    n_shared = layers.n_shared
    own = n_in - 1 - n_shared  # the rows of each network's features its own image gives
    most = max((r1 - r0) * (c1 - c0) for r0, r1, c0, c1, _ in boxes)
    buf = np.empty(k * n_in * most, np.float32)
    for r0, r1, c0, c1, inner in boxes:
        box = (r0, r1, c0, c1)
        n = (r1 - r0) * (c1 - c0)
        rows = own + 1 if inner else n_in
        x = buf[:k * rows * n].reshape(k, rows, n)
        for i in range(k):
            box_features(groups[i], box, x[i, :own], stride)
        if n_shared and not inner:
            box_features(shared, box, x[0, own:own + n_shared], stride)
            x[1:, own:own + n_shared] = x[0, own:own + n_shared]
        x[:, -1] = 1.0  # the bias's row
        z = np.matmul(layers.inner if inner else layers.first, x)  # (k, h1, n): every network's first layer at once
        for w, b in zip(layers.weights, layers.biases):
            z = np.matmul(w, _act(layers.activation, z))
            z += b
        y = z[:, 0, :]  # (k, n): already scaled and shifted to the relief image's range
        np.clip(y, 0.0, 1.0, out=y)
        np.copyto(out[:, r0:r1, c0:c1], y.reshape(k, r1 - r0, c1 - c0), where=mask[r0:r1, c0:c1])


def _split(boxes: list, parts: int) -> list[list]:
    """``boxes`` in at most ``parts`` runs of about equal area, for as many threads."""
    areas = np.cumsum([(box[1] - box[0]) * (box[3] - box[2]) for box in boxes])
    cuts = np.searchsorted(areas, areas[-1] * np.arange(1, parts) / parts)
    edges = [0, *sorted(set(int(c) for c in cuts)), len(boxes)]
    return [boxes[a:b] for a, b in zip(edges[:-1], edges[1:]) if b > a]


def predict_images(networks: list[MappingNetwork], images: list[np.ndarray], mask: np.ndarray,
                   chunk: int = CHUNK, stride: int = 1) -> np.ndarray:
    """The relief images (k, H, W) float32 of networks ``networks[i]`` on ``images[i]``, over one ``mask``: each
    :meth:`MappingNetwork.predict_image`, computed together. With ``stride`` s, only on the lattice of every s-th
    pixel each way, from pixel (0, 0): (k, ceil(H / s), ceil(W / s)), the lattice's values of the full images
    (each network still reads its neighbourhoods at the image's own resolution, as it was trained), for a
    caller that needs no band finer than the lattice (the fused method's recovery).

    The networks must be :func:`batchable`. The foreground is cut into boxes (:func:`~.features.mask_boxes`) whose
    features are copied as whole rectangles, every network's layer is one batched matmul per box, and the features
    of the blurred mask, which every network reads alike, are gathered once, and not at all deep inside the mask
    where they are all 1 (their share of the first layer is then a constant); the boxes are shared among the cores.
    Each output equals the network's own to float32 rounding (the sums run in another order)."""
    if len(networks) != len(images) or not networks:
        raise ConfigError(f"{len(networks)} networks for {len(images)} images")
    if not batchable(networks):
        raise ConfigError("networks of different features or layers cannot be evaluated together")
    if chunk < 1:
        raise ConfigError(f"chunk must be positive, got {chunk}")
    if not (isinstance(stride, (int, np.integer)) and stride >= 1):
        raise ConfigError(f"the mapping's stride must be a positive integer, got {stride!r}")
    checked = [_check_inputs(image, mask) for image in images]
    mask = checked[0][1]
    lattice = mask[::stride, ::stride]
    out = np.stack([image[::stride, ::stride] for image, _ in checked])  # background pixels keep the input's value
    if not lattice.any():
        return out
    spec = networks[0].spec
    planes = together(*[(lambda image=image: prepare(image, mask, spec)) for image, _ in checked])
    groups = [plane_groups(p, spec) for p in planes]
    layers = _stacked(networks)
    boxes = mask_boxes(lattice, chunk)
    if layers.n_shared:  # the mask's planes read once, by all: out of each network's own groups
        shared = groups[0][-1:]
        groups = [g[:-1] for g in groups]
        boxes = interior_runs(boxes, mask_interior(*shared[0])[::stride, ::stride])
    else:
        shared = []
        boxes = [(*box, False) for box in boxes]
    together(*[(lambda part=part: _predict_boxes(layers, groups, shared, part, lattice, out, stride))
               for part in _split(boxes, cores())])
    return out


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    raise TypeError(f"cannot store {type(o).__name__} in a weights header")


def default_weights_dir() -> Path:
    """The folder of the shipped weights, ``basrelief/assets/weights``."""
    return Path(str(resources.files("basrelief") / "assets" / "weights"))


_CACHE: dict[tuple[str, str], MappingNetwork] = {}


def load_default(light_name: str, weights_dir: str | os.PathLike | None = None) -> MappingNetwork:
    """The network for light ``light_name`` (one of :data:`LIGHT_NAMES`), from the shipped weights
    or from ``weights_dir`` (a folder written by ``basrelief train``). Loaded once, then cached."""
    named_light(light_name)  # validates the name
    folder = Path(weights_dir) if weights_dir else default_weights_dir()
    key = (str(folder.resolve()), light_name)
    if key not in _CACHE:
        path = folder / f"{light_name}.npz"
        if not path.is_file():
            raise InputError(f"{path}: no mapping weights for light {light_name}; run `basrelief train` "
                             f"(or `basrelief train --install`) to make them")
        _CACHE[key] = MappingNetwork.load(path)
    return _CACHE[key]
