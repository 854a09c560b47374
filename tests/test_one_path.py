"""One path from photo to folder: the same options make the same relief and the same mesh from the command
line, a batch list and the web form; the relief's ratio is the mesh's."""

from __future__ import annotations

import json
import time
import warnings

import numpy as np
import pytest
import tifffile

from basrelief import cli
from conftest import ASTRONAUT

# A quick frame, and options off the defaults, so that a door which drops one shows it.
OPTIONS = {"frame_size": "201x241", "method": "ps", "ratio": "30", "shape": "coin", "size_mm": "30", "base_mm": "1.5"}


def _folder(out):
    report = json.loads((out / "report.json").read_text())
    return tifffile.imread(out / "height.tiff"), report


def _flags(options: dict) -> list[str]:
    return [a for k, v in options.items() for a in (f"--{k.replace('_', '-')}", v)]


@pytest.mark.slow
def test_the_ratio_sets_the_mesh_depth_too(tmp_path):
    depth = {}
    for ratio in ("50", "20"):
        out = tmp_path / ratio
        assert cli.main(["make", str(ASTRONAUT), "-o", str(out), "--frame-size", "201x241", "--ratio", ratio,
                         "--no-sheet", "-q"]) == 0
        heights, report = _folder(out)
        # the ratio once, on the run: the relief and the solid read the same one
        assert report["width_to_depth"] == float(ratio) == report["config"]["pipeline"]["width_to_depth"]
        assert "width_to_depth" not in report["config"]["export"]
        depth[ratio] = report["mesh"]["depth_mm"]
        assert heights.max() == pytest.approx(201 / float(ratio), rel=1e-5)
    assert depth["20"] / depth["50"] == pytest.approx(2.5)
    assert depth["50"] == pytest.approx(60.0 / 50)  # the default 60 mm plaque at 50:1


@pytest.mark.slow
def test_make_batch_and_web_make_the_same_folder(tmp_path):
    # The command line.
    assert cli.main(["make", str(ASTRONAUT), "-o", str(tmp_path / "make"), *_flags(OPTIONS), "-q"]) == 0
    made = _folder(tmp_path / "make")

    # A batch list with the same options as columns, on a real local cluster.
    from basrelief.batch import batch

    listing = tmp_path / "list.csv"
    listing.write_text("photo,name," + ",".join(OPTIONS) + "\n"
                       f"{ASTRONAUT},face," + ",".join(OPTIONS.values()) + "\n")
    summary = batch(listing, tmp_path / "batch", workers=1, progress=False)
    assert summary.counts["ok"] == 1, summary.results
    batched = _folder(tmp_path / "batch" / "face")

    # The web form.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from fastapi.testclient import TestClient
    from basrelief.web.app import create_app
    from basrelief.web.jobs import ServeConfig

    app = create_app(ServeConfig(workdir=str(tmp_path / "work")))
    try:
        client = TestClient(app)
        r = client.post("/api/jobs", files={"photo": ("astronaut.png", ASTRONAUT.read_bytes(), "image/png")},
                        data=OPTIONS)
        assert r.status_code == 202, r.text
        job = app.state.jobs.get(r.json()["id"])
        for _ in range(600):
            if job.terminal:
                break
            time.sleep(0.1)
        assert job.status == "done", job.error
        web = _folder(job.out)
    finally:
        app.state.jobs.close()

    for heights, report in (batched, web):
        # The same to float32 rounding: a Dask worker runs BLAS on one thread, this process on several, and
        # sums of many products may round apart (measured: 1e-6 px at most, of a 6.7 px relief).
        np.testing.assert_allclose(heights, made[0], rtol=0, atol=1e-4)
        assert report["config"] == made[1]["config"]  # what was actually used, everything
        for key in ("triangles", "size_mm", "depth_mm", "base_mm", "shape"):
            assert report["mesh"][key] == made[1]["mesh"][key], key
    assert made[1]["method"] == "ps" and made[1]["mesh"]["shape"] == "coin"
    assert made[1]["mesh"]["size_mm"][0] == pytest.approx(30.0) and made[1]["mesh"]["depth_mm"] == pytest.approx(1.0)
