"""Shape-recovery timings at the paper's 701x841 on the synthetic face: median of N runs.

    .venv/bin/python bench/bench_shape.py [--runs 5] [--json PATH]
    .venv/bin/python bench/bench_shape.py --roundtrip [--seeds 5001,5002]

``--json PATH`` also writes the rows (bench/stagejson.py) for run_all.py's stage table. The SFS row
"from a prior" runs on a held-out ICT relief (training/roundtrip.py) from the ICT template's relief,
the fused method's prior.

``--roundtrip``: issue 15's roundtrip at 701x841 instead: each held-out relief exaggerated to 10:1 and
5:1, its exact image under each of ``ROUNDTRIP_LIGHTS``, and the median normal error (degrees, mask
interior) of the template prior alone, of Worthington-Hancock SFS, and of the variational SFS from the
prior (``sfs_normals(..., init=prior)``), with the seconds each SFS took.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from basrelief.core.geometry import angular_error_deg, height_to_normals, lambert, ps_lights, sfs_lights, unit
from basrelief.shape import integrate_normals, ps_relief, sfs_average, sfs_normals
from support.roundtrip import (HELD_OUT_SEED, ROUNDTRIP_LIGHTS, exact_images, exaggerate, held_out_relief,
                                          median_normal_error)
from support.synthetic import face_like

import stagejson  # bench/: the --json rows


def _median_time(fn, runs: int) -> tuple[list[float], object]:
    times, out = [], None
    for _ in range(runs):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return times, out


def template_relief(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The neutral ICT template's AHE relief (50:1) and mask at ``shape`` (H, W): the face prior."""
    from basrelief.compress import compress
    from basrelief.heads.models import ict_face
    from basrelief.heads.raster import rasterize

    t = rasterize(ict_face(), shape=shape)
    return compress(t.depth, t.mask), t.mask


def unknown_outside(prior: np.ndarray, known: np.ndarray) -> np.ndarray:
    """The prior with NaN where it is not known: SFS then neither fits nor scales by a cliff to 0 there."""
    return np.where(known, prior, np.nan).astype(np.float32)


def roundtrip(seeds, shape=(841, 701)) -> int:
    """Print issue 15's roundtrip table (module docstring)."""
    tmpl, tmask = template_relief(shape)
    print(f"roundtrip at {shape[1]}x{shape[0]}: median normal error (deg) / seconds per light, "
          "prior alone | Worthington-Hancock | variational from the prior")
    print(f"{'seed':>5s} {'ratio':>5s} {'light':>16s} {'prior':>6s} {'WH':>6s} {'WH s':>5s} {'init':>6s} {'init s':>6s}")
    worst = {}
    for seed in seeds:
        rel, m = held_out_relief(seed, shape=shape)
        for ratio in (10.0, 5.0):
            h, prior = exaggerate(rel, m, ratio), exaggerate(tmpl, tmask, ratio)
            e_prior = median_normal_error(height_to_normals(prior), h, m)
            prior = unknown_outside(prior, tmask)
            for light in ROUNDTRIP_LIGHTS:
                l = unit(light)
                img = exact_images(h, [l])[0]
                (t_wh,), n_wh = _median_time(lambda: sfs_normals(img, l, m), 1)
                (t_init,), n_init = _median_time(lambda: sfs_normals(img, l, m, init=prior), 1)
                e = median_normal_error(n_init, h, m)
                worst[ratio] = max(worst.get(ratio, 0.0), e)
                print(f"{seed:5d} {ratio:4.0f}:1 {str(light):>16s} {e_prior:6.2f} {median_normal_error(n_wh, h, m):6.2f} "
                      f"{t_wh:5.2f} {e:6.2f} {t_init:6.2f}", flush=True)
    print("worst variational: " + ", ".join(f"{r:.0f}:1 {e:.2f} deg" for r, e in worst.items()))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    ap.add_argument("--roundtrip", action="store_true", help="issue 15's roundtrip table instead of the timings")
    ap.add_argument("--seeds", default=f"{HELD_OUT_SEED},{HELD_OUT_SEED + 1}", help="held-out seeds for --roundtrip")
    args = ap.parse_args(argv)
    if args.roundtrip:
        return roundtrip([int(v) for v in args.seeds.split(",")])
    h, m = face_like(841, 701)
    n = height_to_normals(h)
    sfs_imgs = [lambert(n, l) for l in sfs_lights()]
    ps_imgs = [lambert(n, l) for l in ps_lights()]
    corr = lambda a: float(np.corrcoef(a[m], h[m])[0, 1])
    rows = []
    t, out = _median_time(lambda: integrate_normals(n, m), args.runs)
    e = (out - h)[m]
    rows.append(("integrate normals (masked)", t, f"max |err| {np.abs(e - e.mean()).max():.3f} px"))
    t, out = _median_time(lambda: integrate_normals(n), args.runs)
    rows.append(("integrate normals (full frame)", t, f"corr {corr(out):.5f}"))
    t, out = _median_time(lambda: sfs_average(sfs_imgs, sfs_lights(), m), args.runs)
    rows.append(("SFS two lights + integrate + average", t, f"corr {corr(out):.4f}"))
    tmpl, tmask = template_relief(m.shape)
    rel, rm = held_out_relief(shape=m.shape)
    prior_imgs = exact_images(rel, sfs_lights())
    t, out = _median_time(lambda: sfs_average(prior_imgs, sfs_lights(), rm, init=unknown_outside(tmpl, tmask)),
                          args.runs)
    err = median_normal_error(height_to_normals(exaggerate(out, rm, 10.0)), exaggerate(rel, rm, 10.0), rm)
    rows.append(("SFS two lights from a prior (ICT 5001)", t, f"median normal err {err:.2f} deg at 10:1"))
    t, out = _median_time(lambda: ps_relief(ps_imgs, ps_lights(), m), args.runs)
    err = np.median(angular_error_deg(height_to_normals(out * (h[m].max() / out[m].max())), n, m))
    rows.append(("PS + enhance + integrate", t, f"corr {corr(out):.4f}, median normal err {err:.2f} deg"))
    print(f"shape recovery at 701x841 (foreground {m.mean():.0%}), median of {args.runs} runs")
    print(f"{'stage':40s} {'seconds':>8s}  quality")
    for name, t, note in rows:
        print(f"{name:40s} {float(np.median(t)):8.3f}  {note}")
    stagejson.write(args.json, [stagejson.row(name, t, "701x841", note) for name, t, note in rows])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
