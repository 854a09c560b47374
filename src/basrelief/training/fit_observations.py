"""Renders of ICT faces with known geometry and what the landmark model reports on them: the training
data of :mod:`basrelief.prior.landmark_response`, and :func:`regenerate_response`, which makes its table.

For each case (an identity, an expression, a yaw, a light) the head is rendered as a photo
(:func:`~basrelief.heads.photo.render_head_photo`, sRGB-encoded as a camera writes it), MediaPipe's 468 landmarks
are found on it, and they are brought back into the head frame with the render's *true* pose, so that what remains
is the landmark model's own error, landmark by landmark, in the face's canonical frame (centimetres). The light is
the one :func:`~basrelief.prior.shading.landmark_light` finds on the photo, as the pipeline will find it.

MediaPipe's z has an arbitrary origin, so its mean offset from the true depth is removed per case.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GAZE_PREFIXES = ("eyeLook", "PupilDilate")  # they turn the eyeballs only: no face shape to learn


def _pair(name: str, value: float) -> dict[str, float]:
    return {name + "_L": value, name + "_R": value}


# The paper's Fig. 10 expressions, in the ICT model's ARKit blend shapes.
FIG10_EXPRESSIONS = {
    "neutral": {},
    "happy": _pair("mouthSmile", 0.8),
    "surprise": {**_pair("browInnerUp", 0.7), "jawOpen": 0.5, **_pair("eyeWide", 0.7)},
    "sad": {**_pair("browInnerUp", 0.7), **_pair("mouthFrown", 0.7)},
    "fear": {**_pair("browInnerUp", 0.7), **_pair("eyeWide", 0.7), **_pair("mouthStretch", 0.7)},
    "anger": {**_pair("browDown", 0.7), **_pair("noseSneer", 0.7), **_pair("mouthPress", 0.5)},
}


@dataclass(frozen=True, eq=False)
class Observations:
    """N cases: ``observed`` (N, 468, 3) the landmarks brought back into the head frame (cm),
    ``true`` (N, 468, 3) the true landmark vertices there, ``identity`` (N, 100), ``expression`` (N, 57),
    ``yaw`` (N,) degrees, ``seed`` (N,), ``light`` (N, 3) the light found on the photo, in the head frame."""

    observed: np.ndarray
    true: np.ndarray
    identity: np.ndarray
    expression: np.ndarray
    yaw: np.ndarray
    seed: np.ndarray
    light: np.ndarray

    def offsets(self) -> np.ndarray:
        """(N, 468, 3) observed minus true landmark positions, head frame, cm."""
        return self.observed - self.true


def random_expression(rng: np.random.Generator, names: list[str]) -> np.ndarray:
    """A sparse random ICT expression (57,): one to three face blend shapes at weights 0.3-1, the
    left/right partner of a sided one mostly at the same weight (faces are mostly symmetric)."""
    face = [i for i, n in enumerate(names) if not n.startswith(GAZE_PREFIXES)]
    e = np.zeros(len(names))
    for j in rng.choice(face, size=int(rng.integers(1, 4)), replace=False):
        v = rng.uniform(0.3, 1.0)
        e[j] = v
        n = names[j]
        if n[-2:] in ("_L", "_R") and rng.random() < 0.7:
            e[names.index(n[:-2] + ("_R" if n.endswith("_L") else "_L"))] = v
    return e


def random_light(rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """``(direction, ambient)`` of a portrait's light: from up to 45 degrees either side and 15 below to 35 above
    (Yale's azimuth and elevation, :func:`~basrelief.core.geometry.yale_light`), with 0.08 to 0.5 of fill."""
    from ..core.geometry import yale_light

    return yale_light(rng.uniform(-45.0, 45.0), rng.uniform(-15.0, 35.0)), float(rng.uniform(0.08, 0.5))


def observe(seed: int, expression: np.ndarray, yaw: float, size: tuple[int, int] = (512, 512),
            light=(0.0, 0.3, 1.0), ambient: float = 0.35):
    """One case: ``(observed, true, light)``, the first two (468, 3) head frame, cm (see the module docstring), the
    light found on the photo (3,) in the head frame, or the frontal (0, 0, 1) where none is found."""
    from ..core.imageio import srgb_encode
    from ..prior.shading import landmark_light
    from ..core.geometry import LUMA
    from ..face.landmarks import find_landmarks
    from ..relight.template import landmark_vertices
    from ..heads.models import ict_face
    from ..heads.photo import render_head_photo

    mesh = ict_face(np.random.default_rng(seed).standard_normal(100), expression)
    photo, maps = render_head_photo(mesh, yaw=yaw, shape=size, light=light, ambient=ambient)
    photo = srgb_encode(photo)
    true = mesh.vertices[landmark_vertices("ict")].astype(np.float64)
    p = np.asarray(find_landmarks(photo).points, np.float64)
    found = landmark_light(photo @ LUMA, p)
    seen = maps.rotation.T @ (np.array([0.0, 0.0, 1.0]) if found is None else found)
    cols, rows, depth = maps.project(true)
    # The camera-frame offsets in pixels (x = col, y = -row), z less its arbitrary per-face origin.
    d = np.column_stack([p[:, 0] - cols, -(p[:, 1] - rows), p[:, 2] - depth])
    d[:, 2] -= d[:, 2].mean()
    return true + (d / maps.scale) @ maps.rotation, true, seen  # camera -> head frame: R^T d


def observed(cases) -> Observations:
    """:func:`observe` each case of ``cases``, an iterable of ``(seed, expression, yaw, light, ambient)``, in turn
    (a generator may draw its random lights as it goes)."""
    out = {k: [] for k in ("observed", "true", "identity", "expression", "yaw", "seed", "light")}
    for seed, e, yaw, light, ambient in cases:
        obs, true, seen = observe(int(seed), e, float(yaw), light=light, ambient=ambient)
        for k, v in (("observed", obs), ("true", true), ("identity", np.random.default_rng(int(seed)).standard_normal(100)),
                     ("expression", e), ("yaw", yaw), ("seed", seed), ("light", seen)):
            out[k].append(v)
    return Observations(**{k: np.asarray(v) for k, v in out.items()})


def collect(seeds, n_random: int = 4, fixed: dict | None = None, yaws=(0.0, 15.0), rng_seed: int = 0) -> Observations:
    """Observe every identity in ``seeds`` wearing the ``fixed`` expressions (name -> {blend shape:
    weight}) and ``n_random`` random ones (:func:`random_expression`), each at every yaw in ``yaws``
    (a negative yaw turns the head the other way), each case under a light of its own (:func:`random_light`)."""
    from ..heads.models import ict_expression_names

    names = ict_expression_names()
    rng = np.random.default_rng(rng_seed)

    def cases():
        for seed in seeds:
            exprs = []
            for ex in (fixed or {}).values():
                e = np.zeros(len(names))
                for k, v in ex.items():
                    e[names.index(k)] = v
                exprs.append(e)
            exprs += [random_expression(rng, names) for _ in range(n_random)]
            for e in exprs:
                for yaw in yaws:
                    yield (seed, e, yaw, *random_light(rng))

    return observed(cases())


def collect_lights(seeds, n_lights: int = 8, yaws=(0.0, 15.0, -15.0), rng_seed: int = 48) -> Observations:
    """Observe every identity in ``seeds``, neutral, at every yaw in ``yaws``, each under ``n_lights`` random lights
    (:func:`random_light`): cases that differ only in their light, for
    :func:`~basrelief.prior.landmark_response.learn_light_noise`."""
    rng = np.random.default_rng(rng_seed)
    return observed((seed, np.zeros(57), yaw, *random_light(rng))
                    for seed in seeds for yaw in yaws for _ in range(n_lights))


def regenerate_light_noise(path=None, seeds=None, n_lights: int = 8):
    """Add the light's noise to the response table (``assets/template/fit_response.npz``, or ``path``), its other
    terms kept: the training faces (as :func:`regenerate_response`'s), neutral, at yaw 0 and either way 15, each
    under ``n_lights`` random lights (:func:`collect_lights`), and
    :func:`~basrelief.prior.landmark_response.learn_light_noise` of them. About 3 minutes on one core."""
    from ..prior.landmark_response import (RESPONSE_FILE, TRAINING_SEEDS, TRAINING_YAWS, landmark_response,
                                           learn_light_noise, save_response)

    response = landmark_response()
    if response is None:
        raise FileNotFoundError(f"{RESPONSE_FILE} is missing: regenerate_response() makes it first")
    obs = collect_lights(TRAINING_SEEDS if seeds is None else seeds, n_lights=n_lights, yaws=TRAINING_YAWS)
    face = obs.seed * 1000.0 + obs.yaw  # one face: an identity at one turn
    return save_response(learn_light_noise(response, obs.offsets(), obs.yaw, obs.light, face),
                         RESPONSE_FILE if path is None else path)


def regenerate_response(path=None, seeds=None, n_random: int = 10):
    """Render the training faces (seeds 0-23 and 1000-1007; the fit's held-out faces are 5000 on),
    each in ``n_random`` random expressions, at yaw 0 and either way 15, each case under a random light; observe
    them (:func:`collect`), learn the landmark response
    (:func:`~basrelief.prior.landmark_response.learn_response`) and write ``assets/template/fit_response.npz``
    (or ``path``). About 4 minutes on one core.

    The paper's Fig. 10 expressions are left out, so that the benchmarks that score them score expressions
    the fit never learned from; the reliefs are no worse for it (bench/README.md, "Tuning record"). The table
    written has no light noise: :func:`regenerate_light_noise` adds it."""
    from ..prior.landmark_response import RESPONSE_FILE, TRAINING_SEEDS, TRAINING_YAWS, learn_response, save_response

    # Both turns: trained at +15 alone, the fit of a face turned the other way was the worse by 0.5-0.9 points of
    # the relief's convexity (the tuning faces 6104-6106 at yaw -12 and -24, bench/README.md, "Tuning record").
    obs = collect(TRAINING_SEEDS if seeds is None else seeds, n_random=n_random, yaws=TRAINING_YAWS)
    return save_response(learn_response(obs.offsets(), obs.yaw, obs.expression, obs.light),
                         RESPONSE_FILE if path is None else path)
