"""The base install and its extras: ``make`` needs nothing beyond the base, and a door whose extra is missing says
which one to install, in one line, with a usage error's code.

A missing package is simulated in a fresh process by ``sys.modules[name] = None`` before anything is imported: an
``import`` of it then fails, and ``importlib.util.find_spec`` does not find it, as when it is not installed.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import re
import socket
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from basrelief.core.extras import EXTRAS

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "src"
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
EXTRA_MODULES = {m for extra in EXTRAS.values() for modules, _ in extra for m in modules}
# What only the tests, the web page, the batch or a format use: none of it is the base's.
NOT_BASE = sorted(EXTRA_MODULES | {"bokeh", "starlette", "sklearn", "skimage", "httpx", "playwright", "psutil",
                                   "hypothesis"})


def _name(requirement: str) -> str:
    """A requirement's distribution name, normalised (PEP 503)."""
    return re.sub(r"[-_.]+", "-", re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement).group(1)).lower()


def _basrelief(args: list[str], cwd: Path, hide: list[str]) -> subprocess.CompletedProcess:
    """The console script's own path (``basrelief.cli`` as ``__main__``) in a fresh process without ``hide``."""
    code = (f"import runpy, sys\nsys.modules.update(dict.fromkeys({hide!r}))\n"
            f"sys.argv = ['basrelief', *{args!r}]\nrunpy.run_module('basrelief.cli', run_name='__main__')")
    env = {**os.environ, "PYTHONPATH": str(SRC), "PYTHONWARNINGS": "ignore"}
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_serve_without_the_web_extra_says_which_to_install(tmp_path):
    out = _basrelief(["serve", "--port", str(_free_port())], tmp_path, ["fastapi"])
    assert out.returncode == 2, out.stderr
    assert out.stderr == ("basrelief: error: basrelief serve needs fastapi, which is not installed: "
                          "pip install 'basrelief[web]'\n")
    everything = _basrelief(["serve", "--port", str(_free_port())], tmp_path, ["fastapi", "uvicorn", "multipart",
                                                                               "python_multipart"])
    assert everything.returncode == 2 and "needs fastapi, uvicorn and python-multipart, which are not installed: " \
        "pip install 'basrelief[web]'" in everything.stderr


def test_batch_without_the_batch_extra_says_which_to_install_before_it_starts(tmp_path):
    from conftest import ASTRONAUT

    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "a.png").write_bytes(ASTRONAUT.read_bytes())
    out = _basrelief(["batch", str(photos), "-o", str(tmp_path / "out")], tmp_path, ["distributed"])
    assert out.returncode == 2, out.stderr
    assert out.stderr == ("basrelief: error: basrelief batch needs distributed, which is not installed: "
                          "pip install 'basrelief[batch]'\n")
    assert not (tmp_path / "out").exists()  # refused before anything was made


def test_a_3mf_without_the_formats_extra_says_which_to_install(tmp_path):
    import tifffile

    heights = np.zeros((60, 50), np.float32)
    heights[10:50, 10:40] = 1.0
    tifffile.imwrite(tmp_path / "height.tiff", heights)
    out = _basrelief(["mesh", "height.tiff", "-o", "relief.3mf"], tmp_path, ["lxml"])
    assert out.returncode == 5, out.stderr  # as for any output that cannot be written
    assert out.stderr.count("\n") == 1 and "writing 3MF needs lxml, which is not installed: " \
        "pip install 'basrelief[formats]'; or write .stl" in out.stderr
    assert not (tmp_path / "relief.3mf").exists()
    stl = _basrelief(["mesh", "height.tiff", "-o", "relief.stl", "-q"], tmp_path, ["lxml"])
    assert stl.returncode == 0 and (tmp_path / "relief.stl").is_file(), stl.stderr


def test_the_extras_in_the_code_are_the_extras_in_pyproject():
    extras = {k: {_name(r) for r in v} for k, v in PROJECT["optional-dependencies"].items()}
    assert set(extras) == {"web", "batch", "formats", "train", "test", "all"}
    for extra, packages in EXTRAS.items():  # what the messages name is what the extra installs
        assert {dist for _, dist in packages} <= extras[extra], extra
    everything = set().union(*(v for k, v in extras.items() if k != "all"))
    assert PROJECT["optional-dependencies"]["all"] == ["basrelief[web,batch,formats,train,test]"]
    base = {_name(r) for r in PROJECT["dependencies"]}
    assert not base & everything, base & everything  # an extra's package is not also the base's
    assert "threadpoolctl" in base  # imported by make (concurrency, the fit), so declared


@pytest.mark.slow
def test_make_needs_only_the_base(tmp_path):
    """``make --example`` with every extra's package hidden, and every distribution it loaded a declared base
    dependency or one of theirs."""
    code = (f"import importlib.metadata, json, sys\nstart = set(sys.modules)  # the interpreter's own (site's .pth)\n"
            f"sys.modules.update(dict.fromkeys({NOT_BASE!r}))\n"
            "sys.argv = ['basrelief', 'make', '--example', '-o', 'out', '--frame-size', '201x241', '-q']\n"
            "from basrelief import cli\nrc = cli.main()\n"
            "owners = importlib.metadata.packages_distributions()\n"
            "print(json.dumps([rc, sorted({d for m in list(sys.modules) if sys.modules[m] is not None "
            "and m not in start for d in owners.get(m.partition('.')[0], [])})]))")
    env = {**os.environ, "PYTHONPATH": str(SRC), "PYTHONWARNINGS": "ignore"}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    rc, loaded = json.loads(out.stdout.strip().splitlines()[-1])
    assert rc == 0 and (tmp_path / "out" / "relief.stl").is_file()

    allowed, todo = set(), [_name(r) for r in PROJECT["dependencies"]]
    while todo:  # the base and what it brings (each distribution's own requirements, not its extras')
        name = todo.pop()
        if name in allowed:
            continue
        allowed.add(name)
        try:
            requires = importlib.metadata.requires(name) or []
        except importlib.metadata.PackageNotFoundError:
            continue
        todo += [_name(r) for r in requires if "extra ==" not in r.replace('"', "").replace("'", "")]
    loaded = {_name(d) for d in loaded} - {"basrelief"}
    assert loaded <= allowed, f"make loaded undeclared distributions: {sorted(loaded - allowed)}"
