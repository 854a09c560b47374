"""A fresh process's start: ``--help`` imports no command, ``make`` only what it uses, the constant
work is bundled (and equals what it replaces), and the report shows the start-up and each file's time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from basrelief.commands import COMMANDS, load

SRC = Path(__file__).resolve().parent.parent / "src"
# What `make` has no use for: the batch cluster, the web server, the mesh library and the quadric decimator.
NOT_FOR_MAKE = ("dask", "distributed", "fastapi", "uvicorn", "starlette", "trimesh", "fast_simplification",
                "basrelief.web", "basrelief.batch", "basrelief.training")


def _python(code: str, cwd) -> str:
    env = {**os.environ, "PYTHONPATH": str(SRC), "PYTHONWARNINGS": "ignore"}
    out = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


def test_help_lists_every_command_without_importing_one(tmp_path):
    code = ("import contextlib, io, json, sys\nfrom basrelief import cli\nout = io.StringIO()\n"
            "with contextlib.redirect_stdout(out):\n    try:\n        cli.main(['--help'])\n"
            "    except SystemExit:\n        pass\n"
            "print(json.dumps([out.getvalue(), sorted(m for m in sys.modules if m.startswith('basrelief.commands.'))]))")
    text, loaded = json.loads(_python(code, tmp_path))
    assert loaded == []
    for name, cmd in COMMANDS.items():
        assert name in text and cmd.help.split()[0] in text


def test_the_command_table_names_each_module_and_its_help():
    for name, cmd in COMMANDS.items():
        module = load(name)
        assert module.NAME == name and module.HELP == cmd.help
        assert callable(module.add_arguments) and callable(module.run)


@pytest.mark.slow
def test_make_in_a_fresh_process_loads_only_what_it_uses_and_reports_its_whole_time(tmp_path):
    code = ("import json, sys\nsys.argv = ['basrelief', 'make', '--example', '-o', 'out', '--frame-size', '201x241', '-q']\n"
            "from basrelief import cli\nrc = cli.main()\n"
            f"print(json.dumps([rc, [m for m in {NOT_FOR_MAKE!r} if m in sys.modules]]))")
    rc, loaded = json.loads(_python(code, tmp_path))
    assert rc == 0 and loaded == []
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    timings = report["timings_s"]
    assert list(timings)[0] == "startup" and 0 < timings["startup"] < 60
    assert abs(report["total_s"] - sum(timings.values())) < 1e-3  # the whole wall time, start-up included
    files = report["outputs_s"]
    assert set(files) == {"solid", "render.png", "height.tiff", "height.png", "relief_mm.png", "relief.stl",
                          "sheet.png"}
    assert all(v > 0 for v in files.values()) and sum(files.values()) <= timings["outputs"]
    assert report["mesh"]["method"] == "rtin" and report["mesh"]["deviation"]["max_mm"] <= 0.01


def test_the_bundled_skin_texture_is_the_render_it_replaces():
    from basrelief.config import FRAME_SIZE
    from basrelief.relight import template

    bundled = template._bundled_skin()
    assert bundled is not None, f"{template.SKIN_FILE} is missing: run `basrelief template`"
    fresh = template._render_ict_skin(FRAME_SIZE)
    for a, b in zip(bundled, fresh):
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)  # bit for bit
    texture, uv = template._ict_skin_texture(FRAME_SIZE)
    assert np.array_equal(texture, fresh[0]) and np.array_equal(uv, fresh[1])


@pytest.mark.slow
def test_make_reports_the_wall_time_the_shell_sees(tmp_path):
    """total_s was 0.7 s short of `time basrelief make`: untimed gaps between the stages, and the
    interpreter's teardown after the last file. Now the gaps are the timing "other" and the console script
    exits as soon as its files are closed."""
    import time

    env = {**os.environ, "PYTHONPATH": str(SRC), "PYTHONWARNINGS": "ignore"}
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "basrelief.cli", "make", "--example", "-o", "out", "--frame-size",
                          "201x241", "-q"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    wall = time.perf_counter() - t
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert "other" in report["timings_s"] and report["total_s"] <= wall
    assert report["total_s"] > 0.85 * wall, (report["total_s"], wall)
