"""Offline training of the mapping networks: data synthesis from 3D heads, and the fit (paper section 3.1).

The paper renders one reference head and its algorithmic bas-relief (Sun et al. 2009)
under the same light, abstracts the head's image by NPR, and fits a feedforward network from the
abstracted image's neighbourhoods to the relief image's pixels, once per light. Here the same
recipe runs over many heads, which the paper names as future work: the Lee Perry-Smith scan with its
colour map, and seeded identities of the ICT Face Model with a few expressions and albedo variants,
in several poses and scales. Each head is placed in the pipeline's canonical frame the way a photo is
aligned (its eye centres and nose tip least-squares matched to :func:`face.align.canonical_landmarks`),
and its foreground is the pipeline's face mask of its projected landmarks, so the networks learn
what they will be shown.

Validation never shares an identity, an expression or a pose with training: ICT identities are drawn
from :data:`TRAINING_SEEDS` or :data:`HELD_OUT_SEEDS`, and the held-out sets are recorded in every
weights file so that experiments can pick test faces the networks never saw.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..core import geometry
from ..config import WIDTH_TO_DEPTH
from ..core.errors import ConfigError
from ..core.files import write_json
from ..core.geometry import LUMA
from ..mapping.features import FeatureSpec, features_at, prepare
from ..mapping.network import LIGHT_NAMES, MappingNetwork, named_light
from ..relight.template import canonical_placement, landmark_vertices

# ICT identity seeds: identity weights are ``default_rng(seed).standard_normal(100)``.
TRAINING_SEEDS = tuple(range(0, 24))
HELD_OUT_SEEDS = tuple(range(1000, 1008))

# Expression blend-shape weights (ICT names). Validation uses expressions training never shows.
TRAIN_EXPRESSIONS = {
    "neutral": {},
    "smile": {"mouthSmile_L": 0.7, "mouthSmile_R": 0.7},
    "jaw_open": {"jawOpen": 0.35},
    "brows_up": {"browInnerUp_L": 0.8, "browInnerUp_R": 0.8, "browOuterUp_L": 0.5, "browOuterUp_R": 0.5},
}
HELD_OUT_EXPRESSIONS = {
    "neutral": {},
    "frown": {"browDown_L": 0.7, "browDown_R": 0.7, "mouthFrown_L": 0.5, "mouthFrown_R": 0.5},
    "pucker_blink": {"mouthPucker": 0.6, "eyeBlink_L": 0.8, "eyeBlink_R": 0.8},
}
# (yaw, pitch) in degrees; validation poses lie between and beyond the training ones.
TRAIN_POSES = ((0, 0), (-12, 0), (12, 0), (-6, 6), (6, -6), (0, 10), (0, -10), (8, 8), (-8, -8))
HELD_OUT_POSES = ((0, 0), (-9, 3), (10, -3), (3, 14), (-4, -13))
ALBEDOS = ("constant", "smooth", "lps")
VAL_VIEWS_PER_IDENTITY = 2  # the validation set is fixed, so that its RMSE compares across trainings

CANONICAL_SIZE = (701, 841)  # (W, H), the pipeline's canonical face frame
REGION = "face"  # the region the views are framed by: the shipped networks were trained on faces
DEFAULT_SPEC = FeatureSpec(radius=3, coarse_radius=2, coarse_step=6, mask_context=True)
DEFAULT_HIDDEN = (32,)
# The superset spec the training data are extracted with; every candidate's columns are a subset.
_SUPER = FeatureSpec(radius=4, coarse_radius=2, coarse_step=6, mask_context=True)


@dataclass(frozen=True)
class Scene:
    """One rendered training or validation view."""

    head: str  # "lps" or "ict"
    seed: int = 0  # ICT identity seed
    expression: str = "neutral"
    albedo: str = "constant"
    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0
    zoom: float = 1.0  # scale relative to the canonical alignment
    albedo_seed: int = 0
    photo_light: tuple[float, float] = (0.0, 10.0)  # (azimuth, elevation) degrees, Yale B's convention
    ambient: float = 0.35  # ambient share of the photo's lighting
    background: float = 0.7  # grey of the photo's background


@dataclass(frozen=True)
class TrainSettings:
    """How much data and how long a fit; ``quick`` gives a seconds-long smoke run.

    ``workers`` processes render the views and fit the networks side by side (1 = all in this one).
    """

    size: tuple[int, int] = CANONICAL_SIZE
    n_train_ict: int = 16  # training ICT identities (from TRAINING_SEEDS)
    n_val_ict: int = 4  # validation identities (from HELD_OUT_SEEDS)
    # One view per training identity: a view costs ~1.5 s of rendering and front end, its pixels almost
    # nothing, and more views of fewer pixels each validate no better (bench/README.md, "Tuning record").
    train_views_per_identity: int = 1
    lps_views: int = 2
    samples_per_light: int = 240_000
    val_samples_per_light: int = 60_000
    hidden: tuple[int, ...] = DEFAULT_HIDDEN
    spec: FeatureSpec = DEFAULT_SPEC
    epochs: int = 30
    batch_size: int = 1024
    learning_rate: float = 5e-3  # the peak, with the cosine decay (bench/README.md, "Tuning record")
    patience: int = 5
    alpha: float = 1e-5
    activation: str = "relu"
    workers: int = 2

    def __post_init__(self):
        if not (self.n_train_ict <= len(TRAINING_SEEDS) and self.n_val_ict <= len(HELD_OUT_SEEDS)):
            raise ConfigError("more ICT identities asked for than there are seeds for")
        if self.samples_per_light < 100 or self.val_samples_per_light < 100:
            raise ConfigError("need at least 100 training and 100 validation samples per light")
        if self.train_views_per_identity < 1:
            raise ConfigError(f"need at least one view per training identity, got {self.train_views_per_identity}")
        if self.workers < 1:
            raise ConfigError(f"workers must be at least 1, got {self.workers}")


QUICK = TrainSettings(size=(141, 169), n_train_ict=2, n_val_ict=1, lps_views=1, samples_per_light=3000,
                      val_samples_per_light=1000, hidden=(8,), spec=FeatureSpec(radius=2), epochs=10, batch_size=64,
                      workers=1)


# ------------------------------------------------------------------------------------------ heads

@functools.lru_cache(maxsize=64)
def _mesh(head: str, seed: int, expression: str):
    from ..heads.models import ict_face, lee_perry_smith

    if head == "lps":
        return lee_perry_smith()
    expr = {**TRAIN_EXPRESSIONS, **HELD_OUT_EXPRESSIONS}[expression]
    return ict_face(np.random.default_rng(seed).standard_normal(100), expr or None)


@dataclass
class View:
    """What one scene gives every light: its maps, grey albedo, face mask, eye regions and relief."""

    normals: np.ndarray
    albedo: np.ndarray
    mask: np.ndarray
    eye_mask: np.ndarray
    relief: np.ndarray
    relief_normals: np.ndarray
    points: np.ndarray  # (468, 2) landmarks in the frame
    photo: np.ndarray  # the head as a photograph in the frame: albedo, photo light + ambient, background


def render_view(scene: Scene, size: tuple[int, int] = CANONICAL_SIZE) -> View:
    """Render ``scene`` in a frame of ``size = (W, H)`` and make the bas-relief of its depth."""
    from ..compress import compress
    from ..face.mask import eye_regions, face_mask
    from ..heads.raster import rasterize

    w, h = size
    mesh = _mesh(scene.head, scene.seed, scene.expression)
    lmv = landmark_vertices(scene.head)
    rot = geometry.head_rotation(scene.yaw, scene.pitch, scene.roll)
    s, centre = canonical_placement(mesh, lmv, rot, size, scene.zoom, REGION)
    maps = rasterize(mesh, rot, (h, w), scale=s, center=centre)
    cols, rows, _ = maps.project(mesh.vertices[lmv])
    points = np.column_stack([cols, rows])
    mask = face_mask(points, (w, h)) & maps.mask
    eyes = eye_regions(points, (w, h))
    if mask.sum() < 16:
        raise ConfigError(f"scene {scene} leaves almost no face in the frame")
    relief = compress(maps.depth, maps.mask, width_to_depth=WIDTH_TO_DEPTH)
    albedo = _albedo(scene, maps, size)
    shade = scene.ambient + (1.0 - scene.ambient) * geometry.lambert(maps.normals, geometry.yale_light(*scene.photo_light))
    photo = np.where(maps.mask, albedo * shade, scene.background).astype(np.float32)
    return View(maps.normals, albedo, mask, eyes, relief, geometry.height_to_normals(relief), points, photo)


def _albedo(scene: Scene, maps, size) -> np.ndarray:
    grey = (maps.albedo @ LUMA).astype(np.float32)
    if scene.albedo == "constant" or scene.head == "lps":
        return grey
    h, w = maps.mask.shape
    if scene.albedo == "smooth":
        from ..relight.bootstrap import smooth_random_albedo

        rng = np.random.default_rng(scene.albedo_seed)
        return np.clip(grey * smooth_random_albedo((h, w), rng, mean=1.0, spread=0.18, scale=0.08), 0.02, 1.0)
    if scene.albedo == "lps":
        # The LPS colour map's luma in screen space: both heads are aligned on the same anchors, so its
        # eyebrows, lips and skin texture fall roughly on this face's.
        lps = render_lps_albedo(scene.yaw, scene.pitch, scene.roll, scene.zoom, tuple(size))
        fill = float(np.median(lps[lps > 0])) if np.any(lps > 0) else 0.6
        return np.where(lps > 0, lps, fill).astype(np.float32)
    raise ConfigError(f"unknown albedo variant {scene.albedo!r}; expected one of {ALBEDOS}")


@functools.lru_cache(maxsize=16)
def render_lps_albedo(yaw: float, pitch: float, roll: float, zoom: float, size: tuple[int, int]) -> np.ndarray:
    """The Lee Perry-Smith colour map's luma rendered in the canonical frame at a pose (0 outside)."""
    from ..heads.models import lee_perry_smith
    from ..heads.raster import rasterize

    mesh = lee_perry_smith()
    rot = geometry.head_rotation(yaw, pitch, roll)
    s, centre = canonical_placement(mesh, landmark_vertices("lps"), rot, size, zoom, REGION)
    maps = rasterize(mesh, rot, (size[1], size[0]), scale=s, center=centre, normal_map=False)
    return np.where(maps.mask, maps.albedo @ LUMA, 0.0).astype(np.float32)


def input_images(view: View, lights: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The network inputs for every light and the mask they are valid on.

    The paper abstracts a render of the head under each light; here the rendered head is treated as
    the pipeline treats a photo - NPR abstraction, mid-tone matched to the bootstrap set, quotient-image
    relighting against the (dense-aligned) template to each fixed light - through the front end's
    functions (:mod:`basrelief.relief.frontend`), so the networks learn from exactly the kind of image they are later given, relighting
    errors included.
    """
    import dataclasses

    from ..config import PipelineConfig
    from ..relief.frontend import abstract, face_frame, relight_to

    cfg = PipelineConfig(size=(int(view.mask.shape[1]), int(view.mask.shape[0])), region=REGION)
    frame = face_frame(view.points, cfg, photo=view.photo)
    frame = dataclasses.replace(frame, mask=frame.mask & view.mask)
    toned = abstract(view.photo, frame, cfg)
    names = list(lights)
    relit = relight_to(toned, frame, np.stack([lights[k] for k in names]), cfg)
    return dict(zip(names, relit)), frame.mask


def input_image(view: View, light) -> np.ndarray:
    """The network input for one ``light`` (see :func:`input_images`)."""
    return input_images(view, {"light": np.asarray(light, float)})[0]["light"]


def _npr_config() -> dict:
    """The NPR parameters the inputs were abstracted with (:func:`~basrelief.npr.abstract.abstract_face_stages`'
    defaults, which :func:`input_images` uses), recorded so stale weights can be spotted."""
    import inspect

    from ..npr.abstract import abstract_face_stages

    return {name: p.default for name, p in inspect.signature(abstract_face_stages).parameters.items()
            if p.kind is inspect.Parameter.KEYWORD_ONLY}


def target_image(view: View, light) -> np.ndarray:
    """The network target: the bas-relief under ``light`` with constant albedo 1 (paper section 3.1)."""
    return geometry.lambert(view.relief_normals, light)


# ------------------------------------------------------------------------------------------ scenes

def scenes(split: str, settings: TrainSettings, seed: int = 0) -> list[Scene]:
    """The training or validation scenes: ICT identities x expressions x albedo x poses, plus LPS views.

    Training cycles the identities through the training expressions, albedo variants and poses
    (``settings.train_views_per_identity`` views each, a small random roll and zoom); validation does
    the same with the held-out seeds, expressions and poses, :data:`VAL_VIEWS_PER_IDENTITY` views each.
    LPS (its own colour map) is in training only.
    """
    rng = np.random.default_rng([seed, 0 if split == "train" else 1])
    if split == "train":
        ids, exprs, poses = TRAINING_SEEDS[: settings.n_train_ict], list(TRAIN_EXPRESSIONS), TRAIN_POSES
    elif split == "val":
        ids, exprs, poses = HELD_OUT_SEEDS[: settings.n_val_ict], list(HELD_OUT_EXPRESSIONS), HELD_OUT_POSES
    else:
        raise ConfigError(f"split must be 'train' or 'val', got {split!r}")
    out = []
    k = 0
    for i, sid in enumerate(ids):
        for j in range(settings.train_views_per_identity if split == "train" else VAL_VIEWS_PER_IDENTITY):
            yaw, pitch = poses[k % len(poses)]
            out.append(Scene("ict", int(sid), exprs[k % len(exprs)], ALBEDOS[(i + j) % len(ALBEDOS)],
                             float(yaw), float(pitch), float(rng.uniform(-4, 4)), float(rng.uniform(0.9, 1.1)),
                             int(rng.integers(1 << 30)), *_photo_lighting(rng)))
            k += 1
    if split == "train":
        for v in range(settings.lps_views):
            yaw, pitch = poses[(3 * v) % len(poses)]
            out.append(Scene("lps", 0, "neutral", "constant", float(yaw), float(pitch),
                             float(rng.uniform(-4, 4)), float(rng.uniform(0.9, 1.1)), 0, *_photo_lighting(rng)))
    return out


def _photo_lighting(rng: np.random.Generator) -> tuple[tuple[float, float], float, float]:
    """A portrait's lighting: a key light within 30 degrees of the camera's side and a little above,
    some ambient fill, a plain background."""
    light = (float(rng.uniform(-30, 30)), float(rng.uniform(-10, 35)))
    return light, float(rng.uniform(0.2, 0.5)), float(rng.uniform(0.4, 0.9))


def view_samples(scene: Scene, size: tuple[int, int], lights: dict[str, np.ndarray], n_pixels: int,
                 pick_seed, spec: FeatureSpec) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Features (float16) and targets (float32) of ``n_pixels`` face pixels of one scene, per light.

    The scene is rendered and run through the front end once: the NPR abstraction and the quotient
    fit are the same for every light, only the relit images differ. The pixels, drawn without
    replacement by ``default_rng(pick_seed)``, are the same for all lights.
    """
    view = render_view(scene, size)
    inputs, mask = input_images(view, lights)
    rows, cols = np.nonzero(mask)
    pick = np.random.default_rng(pick_seed).choice(rows.size, size=min(n_pixels, rows.size), replace=False)
    rows, cols = rows[pick], cols[pick]
    xs = {k: features_at(prepare(inputs[k], mask, spec), rows, cols, spec).astype(np.float16) for k in lights}
    ys = {k: target_image(view, light)[rows, cols].astype(np.float32) for k, light in lights.items()}
    return xs, ys


def _view_task(task):
    t0, c0 = time.perf_counter(), time.process_time()
    return view_samples(*task), time.perf_counter() - t0, time.process_time() - c0


def _single_threaded() -> Callable[[], None]:
    """One BLAS and one OpenCV thread in this process, so that the pool's workers share the cores instead of each
    one's threads competing for all of them (the pool initialiser), and so that one process makes the same data as
    they do (see :func:`_pool_map`). Returns what puts the threads back."""
    import cv2

    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        from threadpoolctl import threadpool_limits  # comes with scikit-learn
    except ImportError:  # then BLAS keeps its threads: slower on a busy machine, not wrong
        return lambda: cv2.setNumThreads(threads)
    blas = threadpool_limits(1)

    def restore() -> None:
        blas.restore_original_limits()
        cv2.setNumThreads(threads)

    return restore


def _pool_map(fn, tasks: list, workers: int):
    """``fn`` over ``tasks`` in order: in ``workers`` fresh processes (this one when 1), lazily."""
    import multiprocessing

    if workers <= 1 or len(tasks) <= 1:
        # With the workers' one OpenCV and one BLAS thread here too: with more, a value can round differently
        # (7 float16 features in 75000 by one step, OpenCV 5.1 and NumPy 2.4), and the data must not depend on
        # how many processes made them.
        restore = _single_threaded()
        try:
            yield from map(fn, tasks)
        finally:
            restore()
        return
    # Not fork: a child forked from a process whose OpenCV or BLAS thread pools have run can hang in
    # them. The fork server is a clean process with the package imported once; spawn where there is none.
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if "forkserver" in methods:
        ctx.set_forkserver_preload([__name__])
    with ctx.Pool(min(workers, len(tasks)), initializer=_single_threaded) as pool:
        yield from pool.imap(fn, tasks, chunksize=1)


def synthesize_splits(settings: TrainSettings, lights: dict[str, np.ndarray], seed: int = 0,
                      spec: FeatureSpec | None = None, splits=("train", "val"),
                      progress: Callable[[str], None] | None = None) -> dict[str, dict]:
    """Features and targets per light for each of ``splits``:
    ``{split: {name: (X (N, spec.n_features) float16, y (N,) float32)}}``, and under ``"cpu_s"`` the
    processor seconds the views took in all processes together.

    Pixels are drawn uniformly from each view's face mask, the same count from each view; every view's
    draw has its own seed, so the result does not depend on how the views are shared among the
    ``settings.workers`` processes. ``spec`` defaults to ``settings.spec``.
    """
    spec = spec or settings.spec
    tasks, where = [], []
    for split in splits:
        scs = scenes(split, settings, seed)
        total = settings.samples_per_light if split == "train" else settings.val_samples_per_light
        per_view = max(1, total // len(scs))
        code = 2 if split == "train" else 3
        for n, sc in enumerate(scs):
            tasks.append((sc, tuple(settings.size), lights, per_view, [seed, code, n], spec))
            where.append((split, n, len(scs), sc))
    xs = {split: {k: [] for k in lights} for split in splits}
    ys = {split: {k: [] for k in lights} for split in splits}
    cpu = 0.0
    for (split, n, count, sc), ((x, y), took, used) in zip(where, _pool_map(_view_task, tasks, settings.workers)):
        cpu += used
        for k in lights:
            xs[split][k].append(x[k])
            ys[split][k].append(y[k])
        if progress:
            progress(f"{split} view {n + 1}/{count}: {sc.head} {sc.seed} {sc.expression} {sc.albedo} "
                     f"yaw {sc.yaw:+.0f} pitch {sc.pitch:+.0f} ({took:.1f} s)")
    out = {split: {k: (np.concatenate(xs[split][k]), np.concatenate(ys[split][k])) for k in lights} for split in splits}
    out["cpu_s"] = cpu
    return out


def synthesize(split: str, settings: TrainSettings, lights: dict[str, np.ndarray], seed: int = 0,
               spec: FeatureSpec | None = None, progress: Callable[[str], None] | None = None) -> dict:
    """Features and targets per light for one ``split`` (see :func:`synthesize_splits`)."""
    return synthesize_splits(settings, lights, seed, spec, (split,), progress)[split]


def columns(spec: FeatureSpec, superset: FeatureSpec = _SUPER) -> np.ndarray:
    """Indices of ``spec``'s features among ``superset``'s (same coarse step; radii no larger)."""
    if spec.radius > superset.radius or spec.coarse_radius > superset.coarse_radius or \
            (spec.coarse_radius and spec.coarse_step != superset.coarse_step) or (spec.mask_context and not superset.mask_context):
        raise ConfigError(f"feature spec {spec} is not contained in {superset}")

    def grid(r_sub, r_sup, start):
        k = 2 * r_sup + 1
        d = np.arange(-r_sub, r_sub + 1) + r_sup
        return start + (d[:, None] * k + d[None, :]).ravel()

    parts = [grid(spec.radius, superset.radius, 0)]
    base = (2 * superset.radius + 1) ** 2
    n_c = (2 * superset.coarse_radius + 1) ** 2
    if spec.coarse_radius:
        parts.append(grid(spec.coarse_radius, superset.coarse_radius, base))
        if spec.mask_context:
            parts.append(grid(spec.coarse_radius, superset.coarse_radius, base + n_c))
    return np.concatenate(parts)


# ------------------------------------------------------------------------------------------ fitting

def fit(x: np.ndarray, y: np.ndarray, spec: FeatureSpec, hidden: tuple[int, ...], *, light, name: str = "",
        settings: TrainSettings = TrainSettings(), seed: int = 0, meta: dict | None = None) -> MappingNetwork:
    """Fit the network on standardised features and targets (:func:`.mlp.fit_mlp`, the model of
    scikit-learn's ``MLPRegressor``); return it as a MappingNetwork."""
    from .mlp import fit_mlp

    x = np.asarray(x, np.float32)
    y = np.asarray(y, np.float64)
    x_mean = x.mean(axis=0, dtype=np.float64).astype(np.float32)
    x_scale = np.maximum(x.std(axis=0, dtype=np.float64), 1e-3).astype(np.float32)
    y_mean, y_scale = float(y.mean()), float(max(y.std(), 1e-4))
    net = fit_mlp((x - x_mean) / x_scale, (y - y_mean) / y_scale, tuple(hidden), activation=settings.activation,
                  alpha=settings.alpha, batch_size=settings.batch_size, learning_rate=settings.learning_rate,
                  epochs=settings.epochs, patience=settings.patience, seed=seed)
    meta = dict(meta or {})
    meta["epochs"] = int(net.epochs)
    return MappingNetwork(net.weights, net.biases, settings.activation, spec, x_mean, x_scale, y_mean, y_scale,
                          light=light, name=name, meta=meta)


def _fit_task(task):
    x, y, spec, hidden, light, name, settings, seed, meta = task
    t0, c0 = time.perf_counter(), time.process_time()
    net = fit(x, y, spec, hidden, light=light, name=name, settings=settings, seed=seed, meta=meta)
    return net, time.perf_counter() - t0, time.process_time() - c0


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2)))


def _baseline_rmse(x_tr, y_tr, x_va, y_va, centre: int) -> float:
    """RMSE of the best affine map of the centre pixel alone: what a network must beat."""
    a, b = np.polyfit(x_tr[:, centre].astype(np.float64), y_tr, 1)
    return rmse(a * x_va[:, centre] + b, y_va)


def select_model(options, train: dict, val: dict, light_names=("sfs_1",), settings: TrainSettings = TrainSettings(),
                 seed: int = 0, progress=None) -> list[dict]:
    """Validation RMSE of each ``(FeatureSpec, hidden)`` option on the named lights' data."""
    results = []
    for spec, hidden in options:
        cols = columns(spec)
        row = {"spec": spec.to_dict(), "hidden": list(hidden), "val_rmse": {}}
        t0 = time.perf_counter()
        for name in light_names:
            net = fit(train[name][0][:, cols], train[name][1], spec, hidden, light=named_light(name),
                      settings=settings, seed=seed)
            row["val_rmse"][name] = rmse(net.predict_features(val[name][0][:, cols]), val[name][1])
        row["fit_s"] = time.perf_counter() - t0
        row["mean_val_rmse"] = float(np.mean(list(row["val_rmse"].values())))
        results.append(row)
        if progress:
            progress(f"option r={spec.radius} coarse={spec.coarse_radius} mask={spec.mask_context} hidden={hidden}: "
                     f"val RMSE {row['mean_val_rmse']:.4f} ({row['fit_s']:.0f} s)")
    return results


# Candidates :func:`train_all` compares with ``select=True`` (radius, coarse context, hidden units).
OPTIONS = ((FeatureSpec(2), (32,)), (FeatureSpec(3), (32,)), (FeatureSpec(3, 2, 6), (32,)),
           (FeatureSpec(3, 2, 6, True), (32,)), (FeatureSpec(3, 2, 6, True), (64,)), (FeatureSpec(4, 2, 6, True), (64,)))


def train_all(out_dir, quick: bool = False, seed: int = 0, progress: Callable[[str], None] | None = None,
              settings: TrainSettings | None = None, lights=LIGHT_NAMES, select: bool = False,
              select_samples: int = 80_000) -> dict:
    """Synthesise the data, fit one network per light, write ``<out_dir>/<light>.npz`` and
    ``metrics.json``; return the metrics (validation RMSE per light, against the input and a
    centre-pixel affine baseline, the held-out seeds, timings).

    Views are rendered and the networks fitted in ``settings.workers`` processes. With ``select``,
    first compare :data:`OPTIONS` on the first light's data (``select_samples`` training samples
    each) and train every light with the option of lowest validation RMSE.
    """
    st = settings or (QUICK if quick else TrainSettings())
    out = Path(out_dir)
    t_start = time.perf_counter()
    named = {k: named_light(k) for k in lights}
    say = progress or (lambda _m: None)
    # Without a selection only the chosen spec's columns are extracted: a third less to copy and fit.
    extracted = _SUPER if select else st.spec
    say(f"synthesising training and held-out views ({'quick' if quick else 'full'}, frame {st.size[0]}x{st.size[1]}, "
        f"{st.workers} process{'es' if st.workers > 1 else ''})")
    data = synthesize_splits(st, named, seed, extracted, progress=say)
    train, val = data["train"], data["val"]
    t_data = time.perf_counter() - t_start
    selection = None
    if select:
        first = lights[0]
        sub = {first: (train[first][0][:select_samples], train[first][1][:select_samples])}
        say(f"comparing {len(OPTIONS)} options on {first}")
        selection = select_model(OPTIONS, sub, val, (first,), settings=st, seed=seed, progress=say)
        best = min(selection, key=lambda r: r["mean_val_rmse"])
        st = TrainSettings(**{**st.__dict__, "spec": FeatureSpec.from_dict(best["spec"]), "hidden": tuple(best["hidden"])})
    cols = columns(st.spec, extracted)
    centre = (2 * extracted.radius + 1) ** 2 // 2
    record = {"training_seeds": list(TRAINING_SEEDS[: st.n_train_ict]), "held_out_seeds": list(HELD_OUT_SEEDS),
              "validation_seeds": list(HELD_OUT_SEEDS[: st.n_val_ict]),
              "train_expressions": list(TRAIN_EXPRESSIONS), "held_out_expressions": list(HELD_OUT_EXPRESSIONS),
              "train_poses": [list(p) for p in TRAIN_POSES], "held_out_poses": [list(p) for p in HELD_OUT_POSES],
              "frame": list(st.size), "seed": seed, "quick": bool(quick), "hidden": list(st.hidden),
              "samples": int(len(next(iter(train.values()))[1])), "npr_config": _npr_config()}
    metrics = {"lights": {}, **record, "spec": st.spec.to_dict(), "data_s": t_data, "data_cpu_s": data["cpu_s"],
               "selection": selection,
               "workers": st.workers, "trainer": {"solver": "adam, float32", "epochs": st.epochs,
                                                  "batch_size": st.batch_size, "learning_rate": st.learning_rate,
                                                  "patience": st.patience, "alpha": st.alpha}}
    out.mkdir(parents=True, exist_ok=True)
    t_fit = time.perf_counter()
    tasks = [(train[k][0][:, cols], train[k][1], st.spec, st.hidden, named[k], k, st, seed, record) for k in lights]
    for name, (net, took, used) in zip(lights, _pool_map(_fit_task, tasks, st.workers)):
        x_tr, y_tr = train[name]
        x_va, y_va = val[name]
        m = {"val_rmse": rmse(net.predict_features(x_va[:, cols]), y_va),
             "train_rmse": rmse(net.predict_features(x_tr[:20000, cols]), y_tr[:20000]),
             "input_rmse": rmse(x_va[:, centre], y_va),
             "affine_baseline_rmse": _baseline_rmse(x_tr, y_tr, x_va, y_va, centre),
             "epochs": net.meta["epochs"], "fit_s": took, "fit_cpu_s": used}
        net.meta.update({"val_rmse": m["val_rmse"], "input_rmse": m["input_rmse"]})
        net.save(out / f"{name}.npz")
        metrics["lights"][name] = m
        say(f"{name}: validation RMSE {m['val_rmse']:.4f} (input {m['input_rmse']:.4f}, "
            f"affine baseline {m['affine_baseline_rmse']:.4f}), {m['epochs']} epochs, {m['fit_s']:.1f} s")
    metrics["fit_s"] = time.perf_counter() - t_fit
    metrics["total_s"] = time.perf_counter() - t_start
    write_json(out / "metrics.json", metrics)
    return metrics
