"""A float32 mini-batch Adam fit of a small multilayer perceptron with a linear output (regression).

The same model and loss as scikit-learn's ``MLPRegressor`` (squared error with an L2 penalty
``alpha``, Glorot-uniform initial weights, Adam of Kingma & Ba 2015), written as a handful of
float32 matmuls per batch. scikit-learn runs the same fit in float64 with small batches and its
per-batch overhead dominates for a network this small: the five mapping networks take a few seconds here,
minutes there (bench/README.md, "Tuning record"). The learning rate follows a cosine from ``learning_rate`` down to a
hundredth of it, so that a fixed, short epoch budget still ends in a settled minimum; the weights
kept are those of the epoch with the lowest error on the held-back samples (early stopping).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.errors import ConfigError

ACTIVATIONS = ("relu", "tanh")


@dataclass
class FittedMLP:
    """Weights ``(n_in, n_out)`` and biases per layer (the :class:`MappingNetwork` layout), the epoch the
    kept weights come from, and the held-back RMSE after every epoch."""

    weights: list[np.ndarray]
    biases: list[np.ndarray]
    epochs: int
    best_epoch: int
    history: list[float] = field(default_factory=list)


def _glorot(rng: np.random.Generator, sizes: list[int], activation: str) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """scikit-learn's initialisation: uniform in +-sqrt(6 / (fan_in + fan_out))."""
    weights, biases = [], []
    for n_in, n_out in zip(sizes[:-1], sizes[1:]):
        bound = np.sqrt(6.0 / (n_in + n_out))
        weights.append(rng.uniform(-bound, bound, (n_in, n_out)).astype(np.float32))
        biases.append(rng.uniform(-bound, bound, n_out).astype(np.float32))
    return weights, biases


def _forward(x: np.ndarray, weights, biases, activation: str) -> list[np.ndarray]:
    """Activations of every layer, the input first and the linear output last."""
    acts = [x]
    for i, (w, b) in enumerate(zip(weights, biases)):
        z = acts[-1] @ w
        z += b
        if i < len(weights) - 1:
            z = np.maximum(z, 0.0, out=z) if activation == "relu" else np.tanh(z, out=z)
        acts.append(z)
    return acts


def predict(x: np.ndarray, weights, biases, activation: str = "relu", chunk: int = 65536) -> np.ndarray:
    """The network's output (N,) float32 for inputs ``x`` (N, n_in), ``chunk`` rows at a time."""
    x = np.asarray(x, np.float32)
    out = np.empty(len(x), np.float32)
    for s in range(0, len(x), chunk):
        out[s:s + chunk] = _forward(x[s:s + chunk], weights, biases, activation)[-1][:, 0]
    return out


def fit_mlp(x: np.ndarray, y: np.ndarray, hidden: tuple[int, ...], *, activation: str = "relu", alpha: float = 1e-5,
            batch_size: int = 1024, learning_rate: float = 3e-3, epochs: int = 20, patience: int = 5,
            held_back: float = 0.1, seed: int = 0) -> FittedMLP:
    """Fit ``y ~ mlp(x)`` by mini-batch Adam in float32; ``x`` and ``y`` should be standardised.

    Parameters
    ----------
    x : (N, n_in) float array. y : (N,) float array.
    hidden : hidden layer widths. activation : "relu" or "tanh" (hidden layers; the output is linear).
    alpha : L2 penalty, scaled per sample as in scikit-learn (``0.5 * alpha * |W|^2 / batch``).
    batch_size, learning_rate : Adam's mini-batch and peak step; the step decays by a cosine over ``epochs``.
    patience : stop after this many epochs without a lower held-back error.
    held_back : fraction of the samples (drawn at random) kept out of the fit to pick the epoch.
    seed : the initial weights, the held-back draw and the batch order.
    """
    if activation not in ACTIVATIONS:
        raise ConfigError(f"activation must be one of {ACTIVATIONS}, got {activation!r}")
    x = np.ascontiguousarray(x, dtype=np.float32)
    y = np.asarray(y, np.float32).reshape(-1, 1)
    if x.ndim != 2 or len(x) != len(y) or len(x) < 20:
        raise ConfigError(f"need (N, n_in) inputs and N targets with N >= 20, got {x.shape} and {y.shape}")
    if not (0.0 < held_back < 0.5 and epochs >= 1 and batch_size >= 1 and learning_rate > 0):
        raise ConfigError("held_back must be in (0, 0.5); epochs, batch_size and learning_rate positive")
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(x))
    n_back = max(1, int(round(held_back * len(x))))
    back, fit_idx = order[:n_back], order[n_back:]
    x_fit, y_fit = x[fit_idx], y[fit_idx]
    x_back, y_back = x[back], y[back]
    weights, biases = _glorot(rng, [x.shape[1], *hidden, 1], activation)
    params = [*weights, *biases]
    m = [np.zeros_like(p) for p in params]
    v = [np.zeros_like(p) for p in params]
    beta1, beta2, eps = 0.9, 0.999, 1e-8
    n_layers = len(weights)
    steps_per_epoch = max(1, len(x_fit) // batch_size)
    total = epochs * steps_per_epoch
    best = (np.inf, 0, [p.copy() for p in params])
    history = []
    t = 0
    for epoch in range(epochs):
        perm = rng.permutation(len(x_fit))
        for k in range(steps_per_epoch):
            idx = perm[k * batch_size:(k + 1) * batch_size]
            acts = _forward(x_fit[idx], weights, biases, activation)
            n = np.float32(len(idx))
            delta = (acts[-1] - y_fit[idx]) / n  # d(0.5 mean squared error)/d(output)
            grads_w, grads_b = [None] * n_layers, [None] * n_layers
            for i in range(n_layers - 1, -1, -1):
                grads_w[i] = acts[i].T @ delta + (alpha / n) * weights[i]
                grads_b[i] = delta.sum(axis=0)
                if i:
                    delta = delta @ weights[i].T
                    delta *= (acts[i] > 0) if activation == "relu" else (1.0 - acts[i] * acts[i])
            t += 1
            # The cosine schedule: a full step early, a hundredth of it by the last batch.
            lr = learning_rate * (0.01 + 0.99 * 0.5 * (1.0 + np.cos(np.pi * min(t / total, 1.0))))
            step = lr * np.sqrt(1.0 - beta2**t) / (1.0 - beta1**t)
            for p, g, mi, vi in zip(params, [*grads_w, *grads_b], m, v):
                mi *= beta1
                mi += (1.0 - beta1) * g
                vi *= beta2
                vi += (1.0 - beta2) * (g * g)
                p -= np.float32(step) * mi / (np.sqrt(vi) + eps)
        err = float(np.sqrt(np.mean((predict(x_back, weights, biases, activation) - y_back[:, 0]) ** 2)))
        history.append(err)
        if err < best[0]:
            best = (err, epoch + 1, [p.copy() for p in params])
        elif epoch + 1 - best[1] >= patience:
            break
    kept = best[2]
    return FittedMLP(kept[:n_layers], kept[n_layers:], len(history), best[1], history)
