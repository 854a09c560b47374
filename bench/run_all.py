"""Every benchmark and figure in one command: speed per stage (bench_pipeline), each stage on its own
(the bench_<stage>.py scripts of STAGES), growth with size (scaling), relighting against ground truth
(relight_accuracy) and quality/robustness with the paper's figures (experiments); their JSON merged into
bench/results.json and their tables into bench/README.md.

    .venv/bin/python bench/run_all.py [--quick] [--reuse] [--out bench/out]

``--quick``: fewer runs and sizes, and no bench_export / bench_batch / bench_bigphoto (the slow stage benches).
``--reuse`` skips the runs whose JSON is already in OUT (OUT/stages/<name>.json for the stage benches) and
only rebuilds results.json and README.md.
The README's hand-written reading of the numbers (between the notes markers) survives a rebuild.
The machine is shared and busy: run this once, at the end, in the background.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent
PAPER_TRAIN_S = 3 * 3600.0  # offline training (paper section 6.5, citing its CAD 2013 method)
PAPER = {"sfs": {"total": 300.0, "shape": 240.0, "npr": 30.0}, "ps": {"total": 60.0, "shape": 6.0, "npr": 30.0}}
PAPER["fused"] = PAPER["sfs"]  # fused runs the paper's SFS and adds the prior: compared with its SFS figures

#: The stage benches, in the README's order: (name, extra arguments, slow). Each writes its rows
#: (bench/stagejson.py) with ``--json OUT/stages/<name>.json``; --quick asks for QUICK_RUNS runs and skips
#: the slow ones.
STAGES = (("shape", [], False), ("compress", [], False), ("raster", [], False), ("npr", [], False),
          ("relight", [], False), ("face", [], False), ("mapping", [], False), ("methods", [], False),
          ("export", [], True), ("batch", ["--photos", "4"], True), ("bigphoto", [], True), ("web", [], True),
          ("coldstart", [], False), ("design", [], False))
QUICK_RUNS = 2


def stage_steps(out: Path, quick: bool) -> list[tuple[str, list[str], Path]]:
    """One step per stage bench: ``stages/<name>``, its command and its JSON."""
    rows = []
    for name, extra, slow in STAGES:
        if quick and slow:
            continue
        produced = out / "stages" / f"{name}.json"
        rows.append((f"stages/{name}", [sys.executable, str(BENCH / f"bench_{name}.py"), *extra,
                                        *(["--runs", str(QUICK_RUNS)] if quick else []), "--json", str(produced)],
                     produced))
    return rows


def steps(out: Path, quick: bool) -> list[tuple[str, list[str], Path]]:
    py = sys.executable
    return [
        ("pipeline", [py, str(BENCH / "bench_pipeline.py"), "--runs", "1" if quick else "5",
                      "--json", str(out / "pipeline.json")],
         out / "pipeline.json"),
        *stage_steps(out, quick),
        ("scaling", [py, str(BENCH / "scaling.py"), "--json", str(out / "scaling.json")]
         + (["--megapixels", "0.25,0.5", "--methods", "sfs"] if quick else []), out / "scaling.json"),
        ("relight", [py, str(BENCH / "relight_accuracy.py"), "--json", str(out / "relight_accuracy.json")],
         out / "relight_accuracy.json"),
        ("quality", [py, str(BENCH / "experiments.py"), "--out", str(out)] + (["--quick"] if quick else []),
         out / "quality.json"),
        ("methods", [py, str(BENCH / "experiments.py"), "--only-methods", "--out", str(out)], out / "methods.json"),
        ("portrait", [py, str(BENCH / "bench_portrait.py"), "--json", str(out / "portrait.json")]
         + (["--seeds", "5001", "--size", "351x421"] if quick else []), out / "portrait.json"),
        ("capped_bust", [py, str(BENCH / "bench_capped_bust.py"), "--json", str(out / "capped_bust.json")]
         + (["--seeds", "5101", "--size", "351x421"] if quick else []), out / "capped_bust.json"),
        ("fidelity", [py, str(BENCH / "bench_fidelity.py"), "--json", str(out / "fidelity.json"),
                      "--figure", str(BENCH / "figures" / "fig10_expressions_side_by_side.png")]
         + (["--seeds", "7001", "--methods", "fused"] if quick else ["--lps"]), out / "fidelity.json"),
    ]


def _load(p: Path):
    return json.loads(p.read_text()) if p.is_file() else None


def speed_md(pipeline: list[dict], train_s: float | None) -> str:
    lines = ["| method | stage | ours median s (min-max) | paper s | paper / ours |", "|---|---|---|---|---|"]
    for res in pipeline:
        paper = PAPER[res["method"]]
        for stage, s in res["stages"].items():
            p = paper.get(stage)
            ratio = f"{p / s['median']:.0f}x" if p else ""
            lines.append(f"| {res['method']} | {stage} | {s['median']:.3f} ({s['min']:.3f}-{s['max']:.3f}) | "
                         f"{p if p else ''} | {ratio} |")
        lines.append(f"| {res['method']} | peak RSS | {res['peak_rss_mb']:.0f} MB | | |")
    if train_s:
        lines.append(f"| training | `basrelief train` | {train_s:.0f} | {PAPER_TRAIN_S:.0f} | {PAPER_TRAIN_S / train_s:.0f}x |")
    return "\n".join(lines) + "\n"


def stages_md(stages: list[dict]) -> str:
    """The stage benches' rows as a table: command | stage | size | median s (min-max).

    ``stages``: one ``{"command", "rows"}`` per bench, ``rows`` what it wrote with --json (bench/stagejson.py).
    """
    lines = ["| command | stage | size | median s (min-max) |", "|---|---|---|---|"]
    for bench in stages:
        for i, r in enumerate(bench["rows"]):
            med = r["median_s"]
            digits = min(5, max(1, 2 - math.floor(math.log10(med)))) if med > 0 else 3  # 3 significant figures
            stage = (r["stage"] + (f"; {r['note']}" if r.get("note") else "")).replace("|", "\\|")
            times = f"{med:.{digits}f} " + (f"({r['min_s']:.{digits}f}-{r['max_s']:.{digits}f})" if r["runs"] > 1
                                            else "(one run)")
            command = f"`{bench['command']}`" if i == 0 else ""
            lines.append(f"| {command} | {stage} | {r['size']} | {times} |")
    return "\n".join(lines) + "\n"


def stages_intro(stages: list[dict]) -> str:
    rows = [r for b in stages for r in b["rows"]]
    runs = sorted({r["runs"] for r in rows})
    loads = [r["load"] for r in rows if "load" in r]
    text = ("Each stage on its own, from the stage benchmarks' `--json` rows: the median of "
            + (f"{runs[0]}" if len(runs) == 1 else f"{runs[0]}-{runs[-1]}") + " timed runs a row (min-max in brackets)")
    if loads:
        text += f", 1-min load {min(loads):.1f}-{max(loads):.1f} while they ran"
    return text + ". Sizes are W x H; 701x841 is the paper's frame. Inputs: see each script's docstring."


def relight_md(rel: dict) -> str:
    lines = ["| alignment | median | max | n | by photo light (az, el) |", "|---|---|---|---|---|"]
    for k in ("similarity", "dense", "fitted"):
        if k in rel:
            r = rel[k]
            lines.append(f"| {k} | {r['median']:.3f} | {r['max']:.3f} | {r['n']} | "
                         + ", ".join(f"{a}: {v:.3f}" for a, v in r["median_by_light_A"].items()) + " |")
    if "yale" in rel:
        lines.append("| Yale B01, leave-one-out to (0,0) | | | | "
                     + ", ".join(f"{tuple(r['light_A'])}: {r['error']:.3f}" for r in rel["yale"]) + " |")
    return "\n".join(lines) + "\n"


def readme(res: dict, commands: list[str], notes: str) -> str:
    sys.path.insert(0, str(BENCH))
    import bench_capped_bust
    import bench_fidelity
    import bench_portrait
    import experiments
    import scaling

    parts = ["# Benchmarks and the paper's figures", "",
             "Generated by `.venv/bin/python bench/run_all.py` (" + res["meta"]["when"] + ", "
             + res["meta"]["machine"] + "). Raw numbers: `bench/results.json`; figures: `bench/figures/`.", "",
             "Commands, in the order run_all runs them:", "", "```"] + commands + ["```", ""]
    if res.get("pipeline"):
        parts += ["## Speed per stage at 701x841 (paper section 6.5)", "",
                  "Ours: this machine (shared, loaded; see above). Paper: MATLAB 7.9 on a 2.13 GHz Xeon. "
                  "The machines, languages and loads differ, so the ratios say 'orders of magnitude', no more. "
                  "Input: the bundled astronaut photo.", "", speed_md(res["pipeline"], res["meta"].get("train_total_s"))]
    if res.get("stages"):
        parts += ["## Stage benchmarks", "", stages_intro(res["stages"]), "", stages_md(res["stages"])]
    if res.get("scaling"):
        parts += ["## Growth with the working frame", "",
                  "Fresh subprocess per size. The networks are trained at 701x841, so only speed is measured here.", "",
                  scaling.markdown(res["scaling"])]
    if res.get("portrait"):
        parts += ["## The portrait regions against ground truth", "",
                  f"Held-out ICT heads (seeds of `bench/bench_portrait.py`, neutral and smiling, yaw 0 and 15) at "
                  f"{res['portrait']['size']}, medians; see the script's docstring for the measures. 'head' is the "
                  "whole render (face, scalp, ears, neck), 'face' the inner face oval.", "",
                  bench_portrait.markdown(res["portrait"]["summary"]), ""]
    if res.get("capped_bust"):
        parts += ["## A capped, uniformed bust against ground truth", "",
                  f"Held-out ICT heads (seeds of `bench/bench_capped_bust.py`) in a procedural peaked cap, uniform "
                  f"shoulders and collar (`tests/support/props.py`), frontal and yaw 15, `--region bust` at "
                  f"{res['capped_bust']['size']}, medians per part; see the script's docstring for the measures.", "",
                  bench_capped_bust.markdown(res["capped_bust"]["summary"]), ""]
    if res.get("fidelity"):
        parts += ["## This person's face: held-out identities and the six expressions (issue 15's protocol)", "",
                  f"ICT identities {', '.join(map(str, sorted({r['seed'] for r in res['fidelity']['rows']})))} "
                  f"(in no training, validation or fitting set), the six Fig. 10 expressions, frontal light, "
                  f"{res['fidelity']['size']}, region '{res['fidelity']['region']}', medians over the identities. "
                  "Convexity and detail are against the raw true depth (compression does not change them), the "
                  "normal error against the ideal relief; see `bench/bench_fidelity.py` for the measures.", "",
                  bench_fidelity.markdown(res["fidelity"]["summary"]), "",
                  "![the six expressions](figures/fig10_expressions_side_by_side.png)", "",
                  "Rows of the picture: the ideal relief, the prior (the fitted head refined by the photo's shading), the default relief; columns: "
                  + ", ".join(bench_fidelity.EXPRESSIONS) + ".", ""]
        if res["fidelity"].get("lps"):
            parts += ["The Lee Perry-Smith scan (a real head with its own skin, brows and lips; a training head for the "
                      "networks, but not fitted by the model) under the six Fig. 11 lights, neutral and frontal, "
                      "convexity / detail r:", "", bench_fidelity.lps_markdown(res["fidelity"]["lps"]), ""]
    if res.get("relight"):
        parts += ["## Relighting against ground truth", "", "Relative RMS of the relit image against the true "
                  "render under the SFS lights (lower is better); held-out ICT identities.", "", relight_md(res["relight"])]
    if res.get("quality"):
        parts += ["## Quality and robustness against ground truth (paper section 6)", "", experiments.markdown(res["quality"])]
        parts += ["### The paper's figures, regenerated", ""]
        parts += [f"![{Path(p).stem}](figures/{Path(p).name})" for p in res["quality"].get("figures", [])] + [""]
    if res.get("methods"):
        parts += ["## The earlier single-image methods (paper section 6.4, Fig. 13)", "",
                  experiments.methods_markdown(res["methods"], (res.get("quality") or {}).get("summary")),
                  *[f"![{Path(p).stem}](figures/{Path(p).name})" for p in res["methods"].get("figures", [])], ""]
    parts += ["## What the numbers say", "", NOTES_START, notes or "(to be written after reading the tables)", NOTES_END, ""]
    return "\n".join(parts)


NOTES_START, NOTES_END = "<!-- notes: hand-written, kept by run_all -->", "<!-- /notes -->"


def kept_notes(readme_path: Path) -> str:
    """The hand-written reading of the numbers in the current README, which a rerun keeps."""
    text = readme_path.read_text() if readme_path.is_file() else ""
    if NOTES_START in text and NOTES_END in text:
        return text.split(NOTES_START, 1)[1].split(NOTES_END, 1)[0].strip()
    return ""


def _shown(arg: str) -> str:
    """A command's argument as the README shows it: paths under the checkout relative to it."""
    return str(Path(arg).relative_to(ROOT)) if arg.startswith(str(ROOT)) else arg


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--reuse", action="store_true", help="keep the JSON already in OUT; only assemble")
    ap.add_argument("--out", type=Path, default=BENCH / "out")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    commands, wall, stages = [], {}, []
    for name, cmd, produced in steps(a.out, a.quick):
        commands.append(" ".join([".venv/bin/python"] + [_shown(c) for c in cmd[1:]]))
        if name.startswith("stages/"):
            stages.append((produced, " ".join(_shown(c) for c in cmd[1:cmd.index("--json")])))
        if a.reuse and produced.is_file():
            continue
        t0 = time.perf_counter()
        print(f"run_all: {name} ...", file=sys.stderr, flush=True)
        subprocess.run(cmd, check=True, env=env, cwd=ROOT)
        wall[name] = time.perf_counter() - t0
    quality = _load(a.out / "quality.json")
    res = {"meta": {"when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                    "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
                               f"{platform.python_version()}, 1-min load {os.getloadavg()[0]:.1f} when assembled",
                    "wall_s": wall, "train_total_s": (quality or {}).get("train_total_s")},
           "pipeline": _load(a.out / "pipeline.json"), "scaling": _load(a.out / "scaling.json"),
           "relight": _load(a.out / "relight_accuracy.json"), "quality": quality,
           "portrait": _load(a.out / "portrait.json"), "capped_bust": _load(a.out / "capped_bust.json"),
           "fidelity": _load(a.out / "fidelity.json"),
           "methods": _load(a.out / "methods.json"),
           "stages": [{"command": command, "rows": _load(p)} for p, command in stages if p.is_file()]}
    if res["meta"]["train_total_s"] is None:
        m = ROOT / "src" / "basrelief" / "assets" / "weights" / "metrics.json"
        res["meta"]["train_total_s"] = (_load(m) or {}).get("total_s")
    (BENCH / "results.json").write_text(json.dumps(res, indent=1))
    notes = kept_notes(BENCH / "README.md")
    (BENCH / "README.md").write_text(readme(res, commands, notes))
    print(f"run_all: wrote {BENCH / 'results.json'} and {BENCH / 'README.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
