"""The ICT face model fitted to landmarks (issue 15): depth error against the truth, expressions, speed.

    .venv/bin/python bench/bench_fit.py [--seeds 5000,5001] [--runs 30] [--json bench/out/fit.json]
    .venv/bin/python bench/bench_fit.py --tune          # the parameter sweep, on training seeds only

Held-out faces: ICT identities ``ict_face(default_rng(seed).standard_normal(100))`` with seeds >= 5000
(the landmark response table was learned on seeds 0-23 and 1000-1007, the defaults of
:func:`~basrelief.prior.fit.fit_face` chosen by ``--tune``: response from 0-23, scored on 1000-1003), each wearing
the expressions of the paper's Fig. 10 (:data:`EXPRESSIONS`), at yaw 0 and 15 degrees, rendered as a
512x512 photo (:func:`support.groundtruth.render_photo`); the landmark model runs on the render; the
points are moved into the 701x841 working frame by the alignment's similarity and fitted.

Figures per case: ``base`` the RMS depth error (px, mean offset removed, over the face oval less the
mouth, :mod:`support.fit_truth`) of the mean face placed by the landmarks (the same fit with no
identity and no expression modes and the points at face value: pose only, :data:`MEAN_FACE`), ``base_r``
the mean face posed with the learned landmark response (pose only), ``old`` the fit before the learned
response (:data:`OLD_FIT`), ``fit`` the default fit, ``ratio`` fit / base, ``expr`` the fitted weights of
the expression's own blend shapes (their mean; truth in brackets).
Speed: median of ``--runs`` fits of one face's landmarks, single-threaded BLAS (what fit_face uses).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from basrelief.training.fit_observations import FIG10_EXPRESSIONS as EXPRESSIONS

FRAME = (701, 841)
# fit_face's keyword arguments of each fit compared ({}: its defaults)
MEAN_FACE = dict(n_identity=0, n_expression=0, learned_response=False, oval_weight=0.5)
MEAN_FACE_RESPONSE = dict(n_identity=0, n_expression=0)
OLD_FIT = dict(learned_response=False, identity_prior=1.0, oval_weight=0.5, expression_l1=0.1)


def make_case(seed: int, expression: dict, yaw: float, size=(512, 512)):
    """Landmarks in the working frame, the true head rendered there, and the photo's light as the pipeline finds it
    (:func:`~basrelief.prior.shading.landmark_light`), for one face, expression and pose."""
    from basrelief.core import geometry
    from basrelief.face.align import similarity_from_landmarks, transform_points
    from basrelief.face.landmarks import find_landmarks
    from support.groundtruth import render_photo
    from support.fit_truth import truth_in_frame
    from basrelief.heads.models import ict_face
    from basrelief.heads.raster import default_framing, rasterize
    from basrelief.prior.shading import landmark_light

    mesh = ict_face(np.random.default_rng(seed).standard_normal(100), expression)
    photo = render_photo(mesh, yaw=yaw, shape=size)
    rot = geometry.head_rotation(yaw)
    scale, centre = default_framing(mesh, rot, size, fill=0.75)  # as render_photo frames it
    photo_maps = rasterize(mesh, rot, size, scale=scale, center=centre)
    points = find_landmarks(photo.photo).points
    affine = similarity_from_landmarks(points, FRAME)
    light = landmark_light(photo.photo @ geometry.LUMA, points)
    return (transform_points(points, affine).astype(np.float32), truth_in_frame(mesh, photo_maps, affine, FRAME),
            light)


def score(points, truth, params: dict, light=None) -> tuple[float, object]:
    from support.fit_truth import depth_error, face_region
    from basrelief.prior.fit import fit_face, fitted_maps

    fit = fit_face(points, light=light, **params)
    return depth_error(fitted_maps(fit, FRAME), truth, face_region(points, FRAME)), fit


def quality(seeds, params: dict) -> list[dict]:
    from basrelief.heads.models import ict_expression_names

    names = ict_expression_names()
    rows = []
    for seed in seeds:
        for label, expression in EXPRESSIONS.items():
            for yaw in (0.0, 15.0):
                points, truth, light = make_case(seed, expression, yaw)
                base, _ = score(points, truth, MEAN_FACE)
                base_r, _ = score(points, truth, MEAN_FACE_RESPONSE, light)
                old, _ = score(points, truth, OLD_FIT)
                err, fit = score(points, truth, params, light)
                own = [names.index(k) for k in expression]
                got = float(np.mean(fit.expression[own])) if own else float("nan")
                want = float(np.mean(list(expression.values()))) if own else float("nan")
                top = sorted(fit.expression_weights().items(), key=lambda kv: -kv[1])[:3]
                rows.append(dict(seed=seed, expression=label, yaw=yaw, base=base, base_r=base_r, old=old, fit=err,
                                 ratio=err / base, old_ratio=old / base,
                                 expr=got, expr_true=want, residual_px=fit.residual,
                                 top=", ".join(f"{k} {v:.2f}" for k, v in top)))
                r = rows[-1]
                print(f"{seed} {label:9s} yaw {yaw:4.0f}  base {base:6.2f}  base_r {base_r:6.2f}  old {old:6.2f}  "
                      f"fit {err:6.2f}  ratio {r['ratio']:.3f}  "
                      f"expr {got:.2f} ({want:.2f})  resid {fit.residual:.2f} px  top: {r['top']}", flush=True)
    return rows


def summary(rows) -> None:
    print("\nmean over seeds (ratios: mean of per-case ratios to base):")
    print(f"{'expression':10s} {'yaw':>4s} {'base px':>8s} {'base_r':>7s} {'old px':>7s} {'fit px':>7s} "
          f"{'old/base':>8s} {'fit/base':>8s} {'own coef':>9s}")

    def line(label, yaw, r):
        print(f"{label:10s} {yaw:>4s} {np.mean([x['base'] for x in r]):8.2f} {np.mean([x['base_r'] for x in r]):7.2f} "
              f"{np.mean([x['old'] for x in r]):7.2f} {np.mean([x['fit'] for x in r]):7.2f} "
              f"{np.mean([x['old_ratio'] for x in r]):8.3f} {np.mean([x['ratio'] for x in r]):8.3f} "
              f"{np.mean([x['expr'] for x in r]):9.2f}")

    for label in EXPRESSIONS:
        for yaw in (0.0, 15.0):
            line(label, f"{yaw:.0f}", [x for x in rows if x["expression"] == label and x["yaw"] == yaw])
    for yaw in (0.0, 15.0):
        line("all", f"{yaw:.0f}", [x for x in rows if x["yaw"] == yaw])
    line("all", "both", rows)


def speed(runs: int) -> dict:
    from basrelief.prior.fit import fit_face

    points, _, _ = make_case(5000, EXPRESSIONS["happy"], 0.0)
    fit_face(points)  # the landmark sub-bases are built once, on the first call
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fit_face(points)
        times.append(time.perf_counter() - t0)
    out = {"runs": runs, "frame": f"{FRAME[0]}x{FRAME[1]}", "median_ms": 1e3 * float(np.median(times)),
           "min_ms": 1e3 * float(np.min(times))}
    print(f"fit_face: median {out['median_ms']:.1f} ms, min {out['min_ms']:.1f} ms over {runs} runs "
          f"(468 landmarks in the {out['frame']} frame)")
    return out


def tune() -> None:
    """Sweep on training faces only: the response learned from seeds 0-23, scored on 1000-1003."""
    import basrelief.prior.fit as fit_module
    from basrelief.prior import landmark_response as lr
    from basrelief.training.fit_observations import collect

    obs = collect(range(0, 24), n_random=10, yaws=lr.TRAINING_YAWS)  # as the shipped table: no Fig. 10 expressions
    lr.save_response(lr.learn_response(obs.offsets(), obs.yaw, obs.expression, obs.light), Path("bench/out/tune_response.npz"))
    lr.RESPONSE_FILE = Path("bench/out/tune_response.npz")  # this process only: the shipped table saw 1000-1007
    lr.landmark_response.cache_clear()
    fit_module._landmark_model.cache_clear()
    cases = [make_case(seed, ex, yaw) for seed in (1000, 1001, 1002, 1003) for ex in EXPRESSIONS.values() for yaw in (0.0, 15.0)]
    base = np.array([score(p, t, MEAN_FACE)[0] for p, t, _ in cases])
    truths = [e for _ in (1000, 1001, 1002, 1003) for e in EXPRESSIONS.values() for _ in (0.0, 15.0)]
    print(f"mean face: {base.mean():.2f} px")
    for name, cfg in [("old fit", OLD_FIT), ("default", {})] + [
            (f"identity_prior {p}", dict(identity_prior=p)) for p in (0.1, 0.5, 1.0)] + [
            (f"z_weight {z}", dict(z_weight=z)) for z in (0.2, 0.5)] + [
            (f"expression_l1 {a} l2 {b}", dict(expression_l1=a, expression_l2=b))
            for a, b in ((0.1, 0.1), (0.03, 0.1), (0.0, 0.1), (0.1, 0.03), (0.03, 0.03))]:
        scored = [score(p, t, cfg, light) for p, t, light in cases]
        err = np.array([e for e, _ in scored])
        expr_r = [expression_recovery(fit.expression, want) for (_, fit), want in zip(scored, truths) if want]
        print(f"{name:26s}: {err.mean():.2f} px, ratio {np.mean(err / base):.3f}, expression r {np.mean(expr_r):.3f}")


def expression_recovery(fitted: np.ndarray, true: dict) -> float:
    """Pearson's r of the face's displacement by the fitted expression weights with its displacement by the
    true ones (the ICT model is linear, so the expression's own part of the shape), over the vertices any
    expression moves."""
    from basrelief.heads.models import ict_expression_names, ict_model

    modes = ict_model()["expression_modes"]  # (57, V, 3)
    names = ict_expression_names()
    want = np.zeros(len(names))
    for k, v in true.items():
        want[names.index(k)] = v
    moving = np.abs(modes).max(axis=(0, 2)) > 0.01
    a = np.tensordot(fitted, modes[:, moving], 1).ravel()
    b = np.tensordot(want, modes[:, moving], 1).ravel()
    return float(np.corrcoef(a, b)[0, 1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="5000,5001")
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--tune", action="store_true")
    args = ap.parse_args()
    if args.tune:
        tune()
        return
    rows = quality([int(s) for s in args.seeds.split(",")], {})
    summary(rows)
    timing = speed(args.runs)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"cases": rows, "speed": timing}, indent=1))


if __name__ == "__main__":
    main()
