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

from ..core.errors import ConfigError, InputError
from ..core.geometry import unit
from ..variants import network_lights
from .features import FeatureSpec, _check_inputs, features_at, prepare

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
        ``chunk`` at a time (memory ~ chunk x n_features x 4 bytes); background pixels keep the
        input's value, so the result still reads as a picture.
        """
        image, mask = _check_inputs(image, mask)
        if chunk < 1:
            raise ConfigError(f"chunk must be positive, got {chunk}")
        out = image.copy()
        rows, cols = np.nonzero(mask)
        if rows.size == 0:
            return out
        planes = prepare(image, mask, self.spec)
        values = np.empty(rows.size, np.float32)
        for start in range(0, rows.size, chunk):
            sl = slice(start, start + chunk)
            values[sl] = self.predict_features(features_at(planes, rows[sl], cols[sl], self.spec))
        out[rows, cols] = np.clip(values, 0.0, 1.0)
        return out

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
