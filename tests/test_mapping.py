"""The learned mapping: features, numpy inference against scikit-learn, shipped weights, training."""

from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest

from basrelief.core.errors import ConfigError, InputError
from basrelief.mapping import LIGHT_NAMES, FeatureSpec, MappingNetwork, load_default, named_light, neighbourhood_features
from basrelief.mapping.features import fill_background

pytestmark = pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")


def _naive(image, mask, r):
    """Reference features: explicit loops over pixels and offsets, reflect padding."""
    h, w = image.shape
    pad = np.pad(image, r, mode="reflect")
    out = []
    for row in range(h):
        for col in range(w):
            if mask[row, col]:
                out.append([pad[row + r + dr, col + r + dc] for dr in range(-r, r + 1) for dc in range(-r, r + 1)])
    return np.array(out, np.float32)


def test_features_match_naive_window_order():
    rng = np.random.default_rng(1)
    img = rng.random((9, 11)).astype(np.float32)
    mask = np.ones_like(img, bool)
    mask[0, 3] = mask[5, 5] = False  # background pixels are skipped...
    for r in (1, 2):
        f = neighbourhood_features(img, np.ones_like(mask), r)
        np.testing.assert_array_equal(f, _naive(img, np.ones_like(mask), r))
        assert f.shape == (img.size, (2 * r + 1) ** 2)
    # ...and rows follow np.nonzero order; background is read as its fill, not its value
    f = neighbourhood_features(img, mask, 1)
    np.testing.assert_array_equal(f, _naive(fill_background(img, mask), mask, 1))
    assert f.shape == (mask.sum(), 9)
    np.testing.assert_array_equal(f[:, 4], img[mask])  # the centre column is the pixel itself


def test_coarse_features_sample_the_blurred_image_on_a_strided_grid():
    rng = np.random.default_rng(2)
    img = rng.random((40, 30)).astype(np.float32)
    mask = np.ones_like(img, bool)
    spec = FeatureSpec(radius=1, coarse_radius=1, coarse_step=4, mask_context=True)
    f = neighbourhood_features(img, mask, spec)
    assert f.shape == (img.size, spec.n_features) == (1200, 9 + 9 + 9)
    blur = np.pad(cv2.GaussianBlur(img, (0, 0), 2.0, borderType=cv2.BORDER_REFLECT), 4, mode="reflect")
    row, col = 20, 13
    k = row * 30 + col
    expect = [blur[row + 4 + 4 * dr, col + 4 + 4 * dc] for dr in (-1, 0, 1) for dc in (-1, 0, 1)]
    np.testing.assert_allclose(f[k, 9:18], expect, atol=1e-6)
    np.testing.assert_allclose(f[k, 18:], 1.0, atol=1e-5)  # deep inside an all-foreground mask


def test_background_content_does_not_change_foreground_features():
    rng = np.random.default_rng(3)
    img = rng.random((50, 40)).astype(np.float32)
    mask = np.zeros_like(img, bool)
    mask[10:40, 8:30] = True
    spec = FeatureSpec(radius=3, coarse_radius=2, coarse_step=6)
    other = np.where(mask, img, 1.0 - img * 0.3).astype(np.float32)
    np.testing.assert_array_equal(neighbourhood_features(img, mask, spec), neighbourhood_features(other, mask, spec))


def test_bad_inputs_are_refused():
    with pytest.raises(ConfigError):
        neighbourhood_features(np.zeros((5, 5, 3)), np.ones((5, 5), bool), 1)
    with pytest.raises(ConfigError):
        neighbourhood_features(np.zeros((5, 5)), np.ones((4, 5), bool), 1)
    with pytest.raises(ConfigError):
        FeatureSpec(radius=-1)
    with pytest.raises(ConfigError):
        named_light("sfs_3")


@pytest.mark.parametrize("activation,hidden", [("relu", (16,)), ("tanh", (12, 6))])
def test_numpy_inference_equals_sklearn(tmp_path, activation, hidden):
    from sklearn.neural_network import MLPRegressor

    rng = np.random.default_rng(4)
    spec = FeatureSpec(radius=1)
    x = rng.random((600, spec.n_features)).astype(np.float32)
    y = np.sin(3 * x[:, 4]) + x[:, 0] * x[:, 8]
    model = MLPRegressor(hidden_layer_sizes=hidden, activation=activation, max_iter=30, random_state=0).fit(x, y)
    net = MappingNetwork.from_sklearn(model, spec, np.zeros(9), np.ones(9), light=(1, 1, 1))
    np.testing.assert_allclose(net.predict_features(x), model.predict(x), atol=1e-5)
    net.save(tmp_path / "n.npz")
    back = MappingNetwork.load(tmp_path / "n.npz")
    np.testing.assert_allclose(back.predict_features(x), model.predict(x), atol=1e-5)
    np.testing.assert_allclose(back.light, np.ones(3) / np.sqrt(3))
    # normalisation: y = mlp((x - m) / s) * ys + ym
    m, s = x.mean(0), x.std(0)
    net2 = MappingNetwork.from_sklearn(model, spec, m, s, y_mean=0.5, y_scale=0.1)
    np.testing.assert_allclose(net2.predict_features(x), model.predict((x - m) / s) * 0.1 + 0.5, atol=1e-5)


def test_predict_image_is_chunk_independent_and_keeps_background():
    from sklearn.neural_network import MLPRegressor

    rng = np.random.default_rng(5)
    spec = FeatureSpec(radius=2, coarse_radius=1, coarse_step=3)
    model = MLPRegressor(hidden_layer_sizes=(8,), max_iter=5, random_state=0).fit(
        rng.random((200, spec.n_features)), rng.random(200) * 0.2 + 0.4)
    net = MappingNetwork.from_sklearn(model, spec, np.zeros(spec.n_features), np.ones(spec.n_features))
    img = rng.random((30, 25)).astype(np.float32)
    mask = np.zeros_like(img, bool)
    mask[5:25, 4:20] = True
    a = net.predict_image(img, mask)
    b = net.predict_image(img, mask, chunk=7)
    np.testing.assert_allclose(a, b, atol=1e-6)  # BLAS blocking may differ in the last bit
    np.testing.assert_array_equal(a[~mask], img[~mask])
    assert a.dtype == np.float32 and a.shape == img.shape and a.min() >= 0 and a.max() <= 1


def test_load_refuses_garbage(tmp_path):
    p = tmp_path / "bad.npz"
    p.write_bytes(b"not a zip")
    with pytest.raises(InputError):
        MappingNetwork.load(p)
    with pytest.raises(InputError):
        MappingNetwork.load(tmp_path / "missing.npz")


@pytest.mark.slow
def test_shipped_weights_map_a_held_out_face_towards_its_relief():
    """A held-out ICT identity (never in training or validation), a held-out expression and pose.

    Measured with the shipped weights (seed 1007, frown, yaw -9 pitch 3): predicted-vs-target RMSE
    sfs_1 0.030 / ps_3 0.018, input-vs-target 0.22 / 0.47, the best affine map of the input fitted on
    this very image 0.039 / 0.028; the asserts leave a margin of about 15 % on the affine ratio.
    """
    from basrelief.training import mapping as T

    seed = T.HELD_OUT_SEEDS[-1]
    for name in LIGHT_NAMES:
        net = load_default(name)
        assert net.meta["held_out_seeds"] == list(T.HELD_OUT_SEEDS)
        assert seed not in net.meta["training_seeds"] and seed not in net.meta["validation_seeds"]
        np.testing.assert_allclose(net.light, named_light(name))
    view = T.render_view(T.Scene("ict", seed, "frown", "smooth", yaw=-9, pitch=3, albedo_seed=7))
    m = view.mask
    for name in ("sfs_1", "ps_3"):
        light = named_light(name)
        inp = T.input_image(view, light)
        target = T.target_image(view, light)
        pred = load_default(name).predict_image(inp, m)
        e_pred = T.rmse(pred[m], target[m])
        e_in = T.rmse(inp[m], target[m])
        a, b = np.polyfit(inp[m].astype(np.float64), target[m], 1)
        e_affine = T.rmse(a * inp[m] + b, target[m])
        assert e_pred < 0.5 * e_in, (name, e_pred, e_in)
        assert e_pred < 0.9 * e_affine, (name, e_pred, e_affine)


def test_quick_training_runs_end_to_end(tmp_path, capsys):
    from basrelief.cli import main

    assert main(["train", "-o", str(tmp_path), "--quick", "-q", "--seed", "3"]) == 0
    out = capsys.readouterr()
    assert "sfs_1" in out.out and out.err == ""
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics["lights"]) == set(LIGHT_NAMES)
    for name in LIGHT_NAMES:
        net = MappingNetwork.load(tmp_path / f"{name}.npz")
        assert net.meta["quick"] and net.meta["held_out_seeds"]
        assert np.isfinite(metrics["lights"][name]["val_rmse"])
        img = np.full((20, 20), 0.5, np.float32)
        assert net.predict_image(img, np.ones((20, 20), bool)).shape == (20, 20)


def test_train_command_needs_a_destination(capsys):
    from basrelief.cli import main

    assert main(["train", "--quick"]) == 2
    assert "-o DIR" in capsys.readouterr().err


@pytest.mark.slow
def test_wide_fill_matches_the_full_size_normalised_convolution_where_features_look():
    """The wide pass runs on a 4x coarser grid; within the coarse context's reach (24 px) of the face it
    must agree with the full-size 190-pixel blur it replaces."""
    from basrelief.training import mapping as T

    view = T.render_view(T.Scene("ict", T.HELD_OUT_SEEDS[-1], "frown", "smooth", yaw=-9, pitch=3, albedo_seed=7))
    img, m = T.input_image(view, named_light("sfs_1")), view.mask
    fg = img * m
    todo = ~m & (cv2.GaussianBlur(m.astype(np.float32), (0, 0), 4.0, borderType=cv2.BORDER_REFLECT) <= 1e-3)
    near = todo & cv2.dilate(m.astype(np.uint8), np.ones((49, 49), np.uint8)).astype(bool)
    assert near.sum() > 1000  # the wide pass does fill pixels the features read
    with np.errstate(invalid="ignore", divide="ignore"):  # far corners: 0 / 0, never compared
        full = cv2.GaussianBlur(fg, (0, 0), 32.0, borderType=cv2.BORDER_REFLECT) / \
            cv2.GaussianBlur(m.astype(np.float32), (0, 0), 32.0, borderType=cv2.BORDER_REFLECT)
    filled = fill_background(img, m)
    np.testing.assert_array_equal(filled[m], img[m])
    assert np.abs(filled[near] - full[near]).max() < 2e-3


def test_adam_fit_learns_a_nonlinear_map_keeps_its_best_epoch_and_repeats():
    from basrelief.training.mlp import fit_mlp, predict

    rng = np.random.default_rng(6)

    def target(x):
        return np.sin(2 * x[:, 0]) + np.abs(x[:, 1]) - 0.5 * x[:, 2] * x[:, 3]

    x = rng.standard_normal((6000, 5)).astype(np.float32)
    xv = rng.standard_normal((2000, 5)).astype(np.float32)  # unseen inputs of the same function
    y, yv = target(x), target(xv)
    a = fit_mlp(x, y, (32,), batch_size=128, epochs=25, seed=1)
    b = fit_mlp(x, y, (32,), batch_size=128, epochs=25, seed=1)
    for wa, wb in zip(a.weights + a.biases, b.weights + b.biases):
        np.testing.assert_array_equal(wa, wb)  # the seed fixes the fit
    assert a.history[a.best_epoch - 1] == min(a.history)
    design = np.column_stack([xv, np.ones(len(xv))])
    e_linear = np.sqrt(np.mean((design @ np.linalg.lstsq(design, yv, rcond=None)[0] - yv) ** 2))
    e_mlp = np.sqrt(np.mean((predict(xv, a.weights, a.biases) - yv) ** 2))
    assert e_mlp < 0.35 * e_linear, (e_mlp, e_linear)
    with pytest.raises(ConfigError):
        fit_mlp(x, y, (4,), activation="logistic")


@pytest.mark.slow
def test_training_data_do_not_depend_on_the_number_of_processes():
    from basrelief.training import mapping as T

    lights = {k: named_light(k) for k in ("sfs_1", "ps_3")}
    one = T.synthesize_splits(T.QUICK, lights, seed=5)
    two = T.synthesize_splits(dataclasses.replace(T.QUICK, workers=2), lights, seed=5)
    for split in ("train", "val"):
        for k in lights:
            np.testing.assert_array_equal(one[split][k][0], two[split][k][0])
            np.testing.assert_array_equal(one[split][k][1], two[split][k][1])
    n_views = len(T.scenes("train", T.QUICK, 5))
    assert len(one["train"]["sfs_1"][1]) == n_views * (T.QUICK.samples_per_light // n_views)


def test_training_and_validation_scenes_share_no_identity_expression_or_pose():
    from basrelief.training import mapping as T

    st = T.TrainSettings()
    train, val = T.scenes("train", st), T.scenes("val", st)
    ict = [s for s in train if s.head == "ict"]
    assert {s.seed for s in ict} == set(T.TRAINING_SEEDS[: st.n_train_ict])
    assert not {s.seed for s in ict} & {s.seed for s in val}
    assert {s.expression for s in ict} == set(T.TRAIN_EXPRESSIONS)  # every expression still shown
    assert {s.albedo for s in ict} == set(T.ALBEDOS)
    assert {(s.yaw, s.pitch) for s in val} - {(0.0, 0.0)} <= {tuple(map(float, p)) for p in T.HELD_OUT_POSES}
    assert not ({(s.yaw, s.pitch) for s in ict} & {(s.yaw, s.pitch) for s in val}) - {(0.0, 0.0)}
    assert not {s.expression for s in val} - {"neutral"} & set(T.TRAIN_EXPRESSIONS)
    assert len(val) == st.n_val_ict * T.VAL_VIEWS_PER_IDENTITY


def _small_net(rng, spec, hidden, activation="relu"):
    from sklearn.neural_network import MLPRegressor

    model = MLPRegressor(hidden_layer_sizes=hidden, activation=activation, max_iter=5, random_state=0).fit(
        rng.random((200, spec.n_features)), rng.random(200) * 0.2 + 0.4)
    return MappingNetwork.from_sklearn(model, spec, rng.random(spec.n_features), 0.5 + rng.random(spec.n_features),
                                       y_mean=0.1, y_scale=1.5)


def test_networks_evaluated_together_match_each_on_its_own_features():
    """The batched boxes (whole-rectangle features, the mask's read once, bias and output scale folded into the
    layers) give what each network's own matmuls give on the per-pixel gathered features."""
    from basrelief.mapping import predict_images

    rng = np.random.default_rng(11)
    spec = FeatureSpec(radius=2, coarse_radius=1, coarse_step=3, mask_context=True)
    h, w = 45, 38
    yy, xx = np.mgrid[:h, :w]
    mask = ((yy - 22) / 18.0) ** 2 + ((xx - 17) / 14.0) ** 2 < 1  # an oval: boxes hold background pixels too
    images = [rng.random((h, w)).astype(np.float32) for _ in range(3)]
    for hidden, activation in (((8,), "relu"), ((6, 5), "tanh")):
        nets = [_small_net(rng, spec, hidden, activation) for _ in range(3)]
        for chunk in (65536, 7):
            got = predict_images(nets, images, mask, chunk=chunk)
            for net, image, out in zip(nets, images, got):
                expect = np.clip(net.predict_features(neighbourhood_features(image, mask, spec)), 0, 1)
                np.testing.assert_allclose(out[mask], expect, atol=2e-6)
                np.testing.assert_array_equal(out[~mask], image[~mask])


def test_networks_on_a_lattice_give_the_lattice_of_their_images():
    """With a stride the networks are evaluated on every stride-th pixel only, each still reading its
    neighbourhood at the image's resolution: the full images' values there, the background the input's."""
    from basrelief.mapping import map_images, predict_images

    rng = np.random.default_rng(14)
    spec = FeatureSpec(radius=2, coarse_radius=1, coarse_step=3, mask_context=True)
    h, w = 47, 38
    yy, xx = np.mgrid[:h, :w]
    mask = ((yy - 23) / 19.0) ** 2 + ((xx - 17) / 14.0) ** 2 < 1
    images = [rng.random((h, w)).astype(np.float32) for _ in range(2)]
    nets = [_small_net(rng, spec, (8,)) for _ in range(2)]
    whole = predict_images(nets, images, mask)
    for stride in (2, 3):
        for chunk in (65536, 7):
            got = predict_images(nets, images, mask, chunk=chunk, stride=stride)
            assert got.shape == (2, -(-h // stride), -(-w // stride))
            np.testing.assert_allclose(got, whole[:, ::stride, ::stride], atol=2e-6)
    with pytest.raises(ConfigError, match="stride"):
        predict_images(nets, images, mask, stride=0)
    assert map_images([], mask, (), stride=2).shape == (0, 24, 19)


def test_mask_boxes_hold_every_foreground_pixel_once_within_the_size():
    from basrelief.mapping.features import mask_boxes

    rng = np.random.default_rng(12)
    mask = rng.random((50, 41)) > 0.6
    mask[:5] = False
    for most in (1, 7, 300, 10**6):
        seen = np.zeros(mask.shape, int)
        for r0, r1, c0, c1 in mask_boxes(mask, most):
            assert (r1 - r0) * (c1 - c0) <= max(most, 1)
            seen[r0:r1, c0:c1] += 1
        assert seen.max() == 1 and np.all(seen[mask] == 1)


def test_map_images_takes_unlike_networks_one_by_one(tmp_path):
    from basrelief.mapping import map_images
    from basrelief.mapping import network as N

    rng = np.random.default_rng(13)
    nets = [_small_net(rng, FeatureSpec(radius=1), (4,)), _small_net(rng, FeatureSpec(radius=2), (4,))]
    for name, net in zip(("sfs_1", "sfs_2"), nets):
        net.save(tmp_path / f"{name}.npz")
    images = [rng.random((20, 24)).astype(np.float32) for _ in nets]
    mask = np.zeros((20, 24), bool)
    mask[3:17, 5:20] = True
    assert not N.batchable(nets)
    with pytest.raises(ConfigError):
        N.predict_images(nets, images, mask)
    got = map_images(images, mask, ("sfs_1", "sfs_2"), weights_dir=tmp_path)
    for net, image, out in zip(nets, images, got):
        np.testing.assert_allclose(out, net.predict_image(image, mask), atol=1e-6)


def test_mask_interior_and_its_runs():
    """The interior is only pixels whose every coarse mask sample is 1, and its runs re-cut the boxes without
    losing or repeating a pixel."""
    import cv2

    from basrelief.mapping.features import interior_runs, mask_boxes, mask_interior, prepare

    spec = FeatureSpec(radius=1, coarse_radius=2, coarse_step=3, mask_context=True)
    mask = np.zeros((130, 110), np.uint8)
    cv2.ellipse(mask, (55, 65), (50, 60), 0, 0, 360, 1, -1)
    cv2.circle(mask, (55, 65), 6, 0, -1)  # a hole: some boxes' interior columns come in two runs
    mask = mask.astype(bool)
    plane = prepare(np.zeros(mask.shape, np.float32), mask, spec)[-1]
    inner = mask_interior(plane, spec.coarse_radius, spec.coarse_step)
    assert inner.shape == mask.shape and 0 < inner.sum() < mask.sum()
    reach = 2 * spec.coarse_radius * spec.coarse_step
    for r, c in zip(*np.nonzero(inner)):
        assert np.all(plane[r:r + reach + 1:spec.coarse_step, c:c + reach + 1:spec.coarse_step] == 1.0)
    boxes = mask_boxes(mask, 1600)
    runs = interior_runs(boxes, inner)
    seen = np.zeros(mask.shape, int)
    for r0, r1, c0, c1, flag in runs:
        seen[r0:r1, c0:c1] += 1
        assert not flag or inner[r0:r1, c0:c1].all()
    covered = np.zeros(mask.shape, int)
    for r0, r1, c0, c1 in boxes:
        covered[r0:r1, c0:c1] += 1
    np.testing.assert_array_equal(seen, covered)
    assert any(flag for *_, flag in runs)
