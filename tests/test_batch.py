"""Many photos on a Dask cluster: one folder each, failures recorded, resumable, a lost worker
retried, distinct names for photos of the same name; real LocalClusters of 2 worker processes."""

import csv
import json
import os
import signal
import time
from pathlib import Path

import distributed
import pytest
from PIL import Image, ImageEnhance, ImageOps

from basrelief import cli
from basrelief.outputs import OUTPUT_NAMES
from basrelief.batch import (DONE, Job, batch, config_hash, effective_config, file_sha256, output_names, read_inputs,
                             scan_folder)
from basrelief.batch import run_job, task_cores
from basrelief.core.concurrency import keep_freed_memory
from basrelief.core.concurrency import machine_cores
from basrelief.core.errors import InputError
from basrelief.options import run_config
from conftest import ASTRONAUT


SMALL = {"frame_size": "281x337"}  # the method at a fifth of the paper's pixels
MAKE_FILES = set(OUTPUT_NAMES)  # every file make writes (outputs.OUTPUT_NAMES)


def _variants(folder: Path) -> dict[str, Path]:
    """Photos made from the astronaut, each still a face: crops, flips, rotations, brightness."""
    src = Image.open(ASTRONAUT).convert("RGB")
    (folder / "x").mkdir(parents=True, exist_ok=True)
    (folder / "y").mkdir(exist_ok=True)
    photos = {
        "x-a": (folder / "x" / "a.jpg", src),
        "y-a": (folder / "y" / "a.jpg", ImageOps.mirror(src)),  # same file name, other folder
        "crop": (folder / "crop.png", src.crop((40, 0, 512, 480))),
        "dark": (folder / "dark.jpg", ImageEnhance.Brightness(src).enhance(0.75)),
        "rot": (folder / "rot.png", src.rotate(6, resample=Image.BICUBIC)),
    }
    for path, img in photos.values():
        img.save(path)
    return {name: path for name, (path, _) in photos.items()}


@pytest.fixture(scope="module")
def cluster():
    """One warm cluster for the tests that do not test starting one (the default path is tested first)."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=40) as c, distributed.Client(c) as client:
        yield c, client


@pytest.fixture()
def photos(tmp_path):
    folder = tmp_path / "in"
    good = _variants(folder)
    (folder / "bad.jpg").write_text("this is a text file, not a JPEG\n")
    return folder, good


def _summary(out: Path) -> tuple[list[dict], dict]:
    with open(out / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return rows, json.loads((out / "summary.json").read_text())


def _mtimes(out: Path, names) -> dict:
    return {(n, f.name): f.stat().st_mtime_ns for n in names for f in (out / n).iterdir()}


def _killing_progress(client, killed: dict):
    """A progress callback that SIGKILLs a worker busy with a photo, right after the first photo is made."""
    pids = client.run(os.getpid)

    def progress(result, done, total):
        if killed or result.status != "ok":
            return
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            busy = {w: keys for w, keys in client.processing().items() if keys}
            if busy:
                worker, keys = next(iter(busy.items()))
                killed.update(worker=worker, pid=pids[worker], keys=list(keys))
                os.kill(pids[worker], signal.SIGKILL)
                return
            time.sleep(0.05)

    return progress


# ----------------------------------------------------------------------------------------- no cluster

def test_names_are_distinct_and_named_after_the_photos(tmp_path):
    paths = [tmp_path / "x" / "a.jpg", tmp_path / "y" / "a.jpg", tmp_path / "B.png", tmp_path / "b.jpg",
             tmp_path / "summary.json.png", tmp_path / ".hidden.jpg", tmp_path / "solo.jpeg"]
    names = output_names(paths, [tmp_path] * len(paths))
    assert names[:2] == ["x-a", "y-a"]
    assert names[6] == "solo"
    assert len({n.casefold() for n in names}) == len(names)  # also on file systems that ignore case
    assert names[4] != "summary.json" and not names[5].startswith(".")
    assert output_names([tmp_path / "p.jpg"] * 3, [tmp_path] * 3) == ["p", "p-2", "p-3"]
    assert output_names([tmp_path / "p.jpg", tmp_path / "q.jpg"], [tmp_path] * 2, ["mine", ""]) == ["mine", "q"]


def test_folder_scan_leaves_out_the_output_folder_and_hidden_files(tmp_path):
    _variants(tmp_path)
    (tmp_path / "notes.txt").write_text("x")
    (tmp_path / ".cache").mkdir()
    Image.new("RGB", (8, 8)).save(tmp_path / ".cache" / "thumb.png")
    (tmp_path / "out" / "crop").mkdir(parents=True)
    Image.new("RGB", (8, 8)).save(tmp_path / "out" / "crop" / "render.png")
    found = [p.relative_to(tmp_path).as_posix() for p in scan_folder(tmp_path, exclude=tmp_path / "out")]
    assert found == ["crop.png", "dark.jpg", "rot.png", "x/a.jpg", "y/a.jpg"]


def test_config_hash_is_canonical_and_sees_every_setting(tmp_path):
    from dataclasses import replace

    run = run_config(SMALL)
    job = Job(photo=tmp_path / "a.jpg", name="a", run=run)
    h = config_hash(effective_config(job))
    assert h == config_hash(effective_config(Job(tmp_path / "b.jpg", "b", run_config(dict(SMALL)))))
    changed = [replace(job, run=run_config({**SMALL, "method": "ps"})),
               replace(job, run=replace(run, pipeline=replace(run.pipeline, use_npr=not run.pipeline.use_npr))),
               replace(job, run=run_config({**SMALL, "shape": "coin"})),
               replace(job, run=run_config({**SMALL, "sheet": False}))]
    assert len({h} | {config_hash(effective_config(j)) for j in changed}) == 5


def test_csv_refuses_unknown_columns_before_starting(tmp_path):
    (tmp_path / "list.csv").write_text("photo,methd\na.jpg,ps\n")
    with pytest.raises(InputError, match="unknown column.*methd"):
        batch(tmp_path / "list.csv", tmp_path / "out", SMALL, progress=False)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no photos"):
        batch(tmp_path / "empty", tmp_path / "out", SMALL, progress=False)


# ----------------------------------------------------------------------------------- real clusters

@pytest.mark.slow
def test_batch_records_the_bad_photo_skips_what_is_done_and_redoes_what_changed(photos, tmp_path, cluster):
    folder, good = photos
    out = tmp_path / "out"
    first = batch(folder, out, SMALL, workers=2, progress=False)
    assert first.workers == 2
    assert first.counts == {"ok": 5, "failed": 1, "skipped": 0}
    rows, js = _summary(out)
    by_name = {r["name"]: r for r in rows}
    assert sorted(by_name) == sorted([*good, "bad"]) and len(rows) == 6  # each photo once, distinct folders
    bad = by_name["bad"]
    assert bad["status"] == "failed" and bad["error"] == "InputError" and "not an image" in bad["reason"]
    assert not (out / "bad" / DONE).exists()
    assert js["counts"] == {"ok": 5, "failed": 1, "skipped": 0} and len(js["photos"]) == 6
    for name, path in good.items():
        assert by_name[name]["status"] == "ok" and float(by_name[name]["seconds"]) > 0
        assert MAKE_FILES | {DONE} == {f.name for f in (out / name).iterdir()}  # nothing half-written beside
        record = json.loads((out / name / DONE).read_text())
        assert record["sha256"] == file_sha256(path) == by_name[name]["sha256"]
        assert record["config_hash"] == by_name[name]["config_hash"]
        assert json.loads((out / name / "report.json").read_text())["input"] == str(path.absolute())
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary folders left

    before = _mtimes(out, good)
    address = cluster[0].scheduler_address  # the same code on a running cluster, by its address
    second = batch(folder, out, SMALL, scheduler=address, progress=False)
    assert second.counts == {"ok": 0, "failed": 1, "skipped": 5}
    assert _mtimes(out, good) == before  # skipped means untouched

    # A changed photo is redone, alone.
    Image.open(good["dark"]).rotate(-4, resample=Image.BICUBIC).save(good["dark"])
    third = batch(folder, out, SMALL, scheduler=address, progress=False)
    assert {r.name: r.status for r in third.results if r.status != "skipped"} == {"dark": "ok", "bad": "failed"}

    # A changed config redoes everything; the files this config no longer makes do not linger.
    ratio40 = {**SMALL, "ratio": 40, "mesh": False, "sheet": False}
    fourth = batch(folder, out, ratio40, scheduler=address, progress=False)
    assert fourth.counts == {"ok": 5, "failed": 1, "skipped": 0}
    for name in good:
        assert json.loads((out / name / "report.json").read_text())["width_to_depth"] == 40.0
        assert json.loads((out / name / DONE).read_text())["config_hash"] != by_name[name]["config_hash"]
        assert MAKE_FILES - {"relief.stl", "sheet.png"} | {DONE} == {f.name for f in (out / name).iterdir()}


def _worker_state() -> dict:
    """What a worker holds after its photos: its cores, and how often its face models were loaded and reused."""
    from basrelief import batch as batch_module
    from basrelief.core import concurrency
    from basrelief.face.detect import _interpreter

    info = _interpreter.cache_info()
    return {"cores": concurrency.cores(), "prepared": batch_module._PREPARED, "loads": info.misses, "reuses": info.hits}


@pytest.mark.slow
def test_workers_share_the_cores_and_keep_their_models(tmp_path, cluster):
    client = cluster[1]
    _variants(tmp_path / "in")
    summary = batch(tmp_path / "in", tmp_path / "out", {**SMALL, "sheet": False, "mesh": False}, scheduler=client,
                    progress=False)
    assert summary.counts["ok"] == 5
    share = max(1, machine_cores() // 2)  # two single-threaded workers on this machine: half its cores each
    assert set(task_cores(client).values()) == {share}
    states = [s for s in client.run(_worker_state).values() if s["prepared"] is not None]  # the workers that made one
    assert states and all(s["cores"] == share for s in states)
    # Each model file (of four: two detectors, the landmarks, the selfie segmentation) is loaded once per worker
    # and reused by every later photo: loaded per photo, the five photos would have loaded 15 or more.
    assert all(s["loads"] <= 4 and s["reuses"] > 0 for s in states) and sum(s["loads"] for s in states) <= 8
    assert all(client.run(keep_freed_memory).values())  # glibc's malloc, as on Linux


def _imported() -> dict:
    import sys

    return {m: m in sys.modules for m in ("basrelief.relief.pipeline", "basrelief.shape", "basrelief.export")}


@pytest.mark.slow
def test_local_workers_start_with_what_a_relief_imports():
    """Forked from a fork server that imported them once: no worker imports them again for its first photo."""
    from basrelief.batch import _connect

    client, cluster, _ = _connect(None, 2, 2)
    try:
        assert len(client.scheduler_info()["workers"]) == 2
        assert all(all(found.values()) for found in client.run(_imported).values())  # before any task ran
    finally:
        client.close()
        cluster.close()


@pytest.mark.slow
def test_a_photo_or_folder_a_worker_cannot_see_fails_naming_the_shared_file_system(tmp_path, cluster):
    client = cluster[1]
    (tmp_path / "out").mkdir()
    job = Job(photo=tmp_path / "not-shared" / "a.jpg", name="a", run=run_config(SMALL))
    res = client.submit(run_job, job, str(tmp_path / "out"), "hash", pure=False).result()
    assert res["status"] == "failed" and res["error"] == "InputError"
    assert "no such file on the worker's machine" in res["reason"] and "at the same paths" in res["reason"]
    job = Job(photo=ASTRONAUT, name="a", run=run_config(SMALL))
    res = client.submit(run_job, job, str(tmp_path / "not-shared"), "hash", pure=False).result()
    assert res["error"] == "OutputError" and "output folder is not there on the worker's machine" in res["reason"]
    assert not (tmp_path / "not-shared").exists()


@pytest.mark.slow
def test_a_worker_killed_mid_batch_loses_nothing(tmp_path, cluster):
    good = _variants(tmp_path / "in")
    out = tmp_path / "out"
    client = cluster[1]
    killed: dict = {}
    summary = batch(tmp_path / "in", out, {**SMALL, "sheet": False}, scheduler=client,
                    progress=_killing_progress(client, killed))
    assert killed, "no worker was busy to be killed"
    assert killed["pid"] not in client.run(os.getpid).values()  # it really died (the nanny started another)
    assert summary.counts == {"ok": 5, "failed": 0, "skipped": 0}
    rows, _ = _summary(out)
    assert sorted(r["name"] for r in rows) == sorted(good)  # nothing missing, nothing twice
    for name in good:
        assert (out / name / DONE).exists() and (out / name / "relief.stl").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


@pytest.mark.slow
def test_a_photo_whose_worker_keeps_dying_is_resubmitted(tmp_path):
    """With the scheduler allowing no failure, the kill surfaces as KilledWorker and the batch resubmits."""
    import dask

    good = _variants(tmp_path / "in")
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                           silence_logs=40)
    with cluster, distributed.Client(cluster) as client:
        killed: dict = {}
        summary = batch(tmp_path / "in", tmp_path / "out", {**SMALL, "sheet": False, "mesh": False}, scheduler=client,
                        progress=_killing_progress(client, killed), retries=2)
    assert killed
    assert summary.counts == {"ok": 5, "failed": 0, "skipped": 0}
    assert sorted(r.name for r in summary.results) == sorted(good)
    # The killed worker held the photo it was making and maybe one queued for it: those come back, and only those.
    # One of them may have finished between the look at the worker and the kill (a relief takes under a second
    # here): it is not lost, so the photos made twice are some of the worker's, at least one.
    held = {summary.results[int(key.split("-")[2])].name for key in killed["keys"]}
    again = {r.name for r in summary.results if r.attempts == 2}
    assert again and again <= held
    assert all(r.attempts in (1, 2) for r in summary.results)


@pytest.mark.slow
def test_csv_options_per_photo(tmp_path, cluster):
    good = _variants(tmp_path / "photos")
    lst = tmp_path / "list.csv"
    lst.write_text("photo,name,method,npr,ratio,shape,diameter_mm,width_mm,depth_mm\n"
                   f"photos/crop.png,,ps,no,40,coin,30,,\n"
                   f"photos/crop.png,,,,,ellipse,,70,1.2\n"  # the same photo again, other options
                   f"photos/rot.png,rotated,wrong,,,,,,\n"  # a bad value fails its row, not the batch
                   f"{good['dark']},,,,,,,,\n")  # an absolute path
    jobs = read_inputs(lst, SMALL)
    assert [j.name for j in jobs] == ["crop", "crop-2", "rotated", "dark"]
    summary = batch(lst, tmp_path / "out", {**SMALL, "sheet": False}, scheduler=cluster[1], progress=False)
    status = {r.name: r for r in summary.results}
    assert {n: r.status for n, r in status.items()} == {"crop": "ok", "crop-2": "ok", "rotated": "failed", "dark": "ok"}
    assert "method" in status["rotated"].reason and "wrong" in status["rotated"].reason
    rep = json.loads((tmp_path / "out" / "crop" / "report.json").read_text())
    assert (rep["method"], rep["npr"], rep["width_to_depth"]) == ("ps", False, 40.0)
    assert rep["mesh"]["shape"] == "coin" and rep["mesh"]["size_mm"][0] == pytest.approx(30.0)
    rep2 = json.loads((tmp_path / "out" / "crop-2" / "report.json").read_text())
    assert rep2["method"] == "fused" and rep2["mesh"]["shape"] == "ellipse"
    assert rep2["mesh"]["size_mm"][0] == pytest.approx(70.0, abs=0.01)
    assert rep2["mesh"]["depth_mm"] == pytest.approx(1.2)
    # The row's ratio is the mesh's too: a 30 mm coin at 40:1 is 0.75 mm deep.
    assert rep["mesh"]["depth_mm"] == pytest.approx(30.0 / 40.0)


@pytest.mark.slow
def test_cli_batch_exit_code_and_resume(tmp_path, capsys):
    folder = tmp_path / "in"
    folder.mkdir()
    Image.open(ASTRONAUT).convert("RGB").save(folder / "face.jpg")
    (folder / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 40)
    out = tmp_path / "out"
    argv = ["batch", str(folder), "-o", str(out), "--frame-size", "281x337", "--workers", "2", "--no-sheet", "--shape", "coin"]
    assert cli.main(argv) == 3  # a photo failed
    err = capsys.readouterr().err
    assert "1 made, 0 skipped (done before), 1 failed of 2" in err and "failed: broken:" in err
    assert json.loads((out / "face" / "report.json").read_text())["mesh"]["shape"] == "coin"
    assert cli.main(argv + ["-q"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("basrelief: error: 1 of 2 photos failed")
    rows, _ = _summary(out)
    assert {r["name"]: r["status"] for r in rows} == {"broken": "failed", "face": "skipped"}
