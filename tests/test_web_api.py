"""The web API through FastAPI's TestClient: a real job on the astronaut, refusals, the queue, expiry."""

from __future__ import annotations

import io
import json
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")
pytest.importorskip("httpx")
pytest.importorskip("multipart")

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from basrelief.web.jobs import ServeConfig  # noqa: E402
from basrelief.web.app import create_app  # noqa: E402
from basrelief.web.jobs import JobManager, JobSpec  # noqa: E402
from conftest import ASTRONAUT  # noqa: E402

SMALL = {"frame_size": "351x421"}


def wait(client, job_id, timeout=90.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        s = client.get(f"/api/jobs/{job_id}").json()
        if s["status"] in ("done", "failed"):
            return s
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} did not finish in {timeout} s")


@pytest.fixture
def make_client(tmp_path):
    made = []

    def make(runner=None, max_pixels=None, **cfg):
        cfg.setdefault("workdir", str(tmp_path / "work"))
        limits = {} if max_pixels is None else {"max_pixels": max_pixels}
        app = create_app(ServeConfig(**cfg), **({} if runner is None else {"runner": runner}), **limits)
        client = TestClient(app)
        made.append(app)
        return client, app.state.jobs

    yield make
    for app in made:
        app.state.jobs.close()


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """One real job on the astronaut at the quick working size, shared by the tests that read it."""
    app = create_app(ServeConfig(workdir=str(tmp_path_factory.mktemp("work"))))
    client = TestClient(app)
    r = client.post("/api/jobs", files={"photo": ("astronaut.png", ASTRONAUT.read_bytes(), "image/png")},
                    data={**SMALL, "shape": "ellipse", "size_mm": "50"})
    assert r.status_code == 202, r.text
    status = wait(client, r.json()["id"])
    yield client, status, app.state.jobs
    app.state.jobs.close()


@pytest.mark.slow
def test_astronaut_job_completes_with_files(finished):
    client, s, _ = finished
    assert s["status"] == "done", s
    assert s["done"] == s["total"] == len(s["stages"]) and s["progress"] == 1.0
    assert s["result"]["width"] == 351 and s["result"]["height"] == 421
    assert s["options"]["shape"] == "ellipse" and s["options"]["depth_mm"] == pytest.approx(1.0)
    mesh = s["mesh"]  # the mesh that was written, as a maker checks it
    assert mesh["file"] == "relief.stl" and mesh["format"] == "stl" and mesh["watertight"] and mesh["shape"] == "ellipse"
    assert mesh["triangles"] > 1000 and mesh["bytes"] == 84 + 50 * mesh["triangles"]  # binary STL
    assert mesh["size_mm"][0] == pytest.approx(50.0, rel=1e-3)
    assert mesh["size_mm"][2] == pytest.approx(mesh["base_mm"] + mesh["depth_mm"], rel=1e-3)
    report = client.get(f"/api/jobs/{s['id']}/files/report.json").json()
    assert report["size"] == {"width": 351, "height": 421}
    assert report["input"] == "astronaut.png"  # the upload's name, not the server's path
    assert set(report["timings_s"]) >= {"face", "npr", "shape"}
    for name, magic in [("sheet.png", b"\x89PNG"), ("render.png", b"\x89PNG"), ("height.png", b"\x89PNG"),
                        ("height.tiff", b"II"), ("preview.bin", b"BRM1")]:
        r = client.get(f"/api/jobs/{s['id']}/files/{name}")
        assert r.status_code == 200 and r.content[:len(magic)] == magic, name


def preview_mesh(blob: bytes):
    import struct

    import trimesh

    nv, nf = struct.unpack("<II", blob[4:12])
    assert len(blob) == 12 + 12 * nv + 12 * nf
    v = np.frombuffer(blob, "<f4", nv * 3, offset=12).reshape(-1, 3)
    f = np.frombuffer(blob, "<u4", nf * 3, offset=12 + 12 * nv).reshape(-1, 3)
    return trimesh.Trimesh(v, f, process=False)


def test_preview_is_the_solid_on_a_coarser_grid(finished):
    pytest.importorskip("trimesh")
    client, s, _ = finished
    r = client.get(f"/api/jobs/{s['id']}/files/preview.bin")
    assert r.headers["content-encoding"] == "gzip"  # stored compressed; the client undid it
    preview = preview_mesh(r.content)
    assert preview.is_watertight and preview.volume > 0
    # the same outline, base and depth as the downloadable mesh, to a coarse grid's resolution
    assert preview.extents == pytest.approx(s["mesh"]["size_mm"], rel=0.02)
    assert len(preview.faces) < 400_000


def test_a_3mf_download_without_lxml_says_which_extra_to_install(finished, monkeypatch):
    client, s, jobs = finished
    made = jobs.get(s["id"]).out / "relief.3mf"
    made.unlink(missing_ok=True)  # converted on demand: as before its first download
    monkeypatch.setitem(sys.modules, "lxml", None)  # as if lxml were not installed
    r = client.get(f"/api/jobs/{s['id']}/download/3mf")
    assert r.status_code == 501, r.text
    assert "writing 3MF needs lxml, which is not installed: pip install 'basrelief[formats]'" in r.json()["detail"]
    assert not made.exists()


def test_downloads_are_the_same_solid_in_every_format(finished):
    trimesh = pytest.importorskip("trimesh")
    client, s, _ = finished
    for fmt in ["stl", "3mf", "obj", "ply", "glb"]:
        r = client.get(f"/api/jobs/{s['id']}/download/{fmt}")
        assert r.status_code == 200, fmt
        assert "attachment" in r.headers["content-disposition"]
        mesh = trimesh.load(io.BytesIO(r.content), file_type=fmt, force="mesh")
        assert mesh.is_watertight, fmt
        assert len(mesh.faces) == s["mesh"]["triangles"], fmt  # converted from the STL, not rebuilt
        # the ellipse of 50 mm asked for, 1 mm deep above its base; GLB in metres, glTF's unit
        assert mesh.extents[0] == pytest.approx(0.050 if fmt == "glb" else 50.0, rel=0.02), fmt
    png = client.get(f"/api/jobs/{s['id']}/download/png")
    from PIL import Image

    assert Image.open(io.BytesIO(png.content)).mode.startswith("I")  # 16-bit grey
    import tifffile

    full = tifffile.imread(io.BytesIO(client.get(f"/api/jobs/{s['id']}/download/tiff").content))
    assert full.shape == (421, 351)
    # the CNC map: the solid's top in mm, its scale beside it
    mm = Image.open(io.BytesIO(client.get(f"/api/jobs/{s['id']}/download/mm").content))
    scale = client.get(f"/api/jobs/{s['id']}/files/relief_mm.json").json()
    assert mm.mode.startswith("I") and scale["units"] == "mm" and scale["width_mm"] == pytest.approx(50.0, rel=0.02)


@pytest.mark.slow
def test_a_coin_comes_back_with_the_sizes_asked_for(make_client):
    """38.6 mm, a 3 mm base, a 1.5 mm rim, decimated to 0.01 mm, the subject framed closer."""
    trimesh = pytest.importorskip("trimesh")
    client, _ = make_client()
    r = client.post("/api/jobs", files={"photo": ("astronaut.png", ASTRONAUT.read_bytes(), "image/png")},
                    data={**SMALL, "shape": "coin", "size_mm": "38.6", "base_mm": "3", "rim_mm": "1.5",
                          "max_error_mm": "0.01", "crop": "0.1,0.05,0.8,0.8"})
    assert r.status_code == 202, r.text
    s = wait(client, r.json()["id"])
    assert s["status"] == "done", s
    o, m = s["options"], s["mesh"]
    assert (o["size_mm"], o["base_mm"], o["rim_mm"], o["max_error_mm"]) == (38.6, 3.0, 1.5, 0.01)
    assert o["crop"] == "0.1,0.05,0.8,0.8"
    assert (s["result"]["width"], s["result"]["height"]) == (351, 421)  # the subject placed, at full resolution
    depth = 38.6 / 50
    assert m["size_mm"] == pytest.approx([38.6, 38.6, 3 + depth], rel=2e-3)
    assert m["decimated"] and m["deviation_mm"]["max"] <= 0.01 and m["triangles"] < m["original_triangles"]
    stl = trimesh.load(io.BytesIO(client.get(f"/api/jobs/{s['id']}/download/stl").content), file_type="stl")
    assert stl.is_watertight and len(stl.faces) == m["triangles"]
    assert stl.extents == pytest.approx([38.6, 38.6, 3 + depth], rel=2e-3)
    v = stl.vertices
    r_xy = np.hypot(v[:, 0], v[:, 1])
    rim = v[r_xy > 19.3 - 1.5 + 0.05]  # the rim's band: 1.5 mm wide, as high as the relief
    assert rim[:, 2].max() == pytest.approx(3 + depth, abs=1e-3)
    inside = v[(r_xy < 19.3 - 1.5 - 0.6) & (r_xy > 19.3 - 1.5 - 1.0)]  # just inside the rim and its gap: the field
    assert inside[:, 2].min() == pytest.approx(3.0, abs=1e-3)


def test_events_stream_ends_with_done(finished):
    client, s, _ = finished
    with client.stream("GET", f"/api/jobs/{s['id']}/events") as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        text = "".join(r.iter_text())
    events = [block for block in text.split("\n\n") if block.startswith("event:")]
    assert events[0].startswith("event: status") and events[-1].startswith("event: end")
    assert json.loads(events[0].split("data: ", 1)[1])["status"] == "done"


def test_a_job_that_ends_while_its_stream_looks_is_heard_ending(make_client):
    """The event stream reads a job's version and whether it has ended in one look, under the job's lock. Read apart,
    a job the worker failed between the two reads ended the stream before its last status was sent, and the page
    waited on a job it never heard finish (tests/test_web_browser.py's blank photo, timed out under load). Here the
    worker's end comes exactly between them: on the stream's second look, as soon as the job's lock is free."""
    from basrelief.web.jobs import Job

    client, jobs = make_client(runner=lambda job, progress: {})
    job = jobs.reserve()

    class HookLock:
        """A lock that runs what waits for it once it is released."""

        def __init__(self):
            self.inner, self.after_release = threading.Lock(), None

        def __enter__(self):
            self.inner.acquire()
            return self

        def __exit__(self, *exc):
            self.inner.release()
            then, self.after_release = self.after_release, None
            if then is not None:
                then()

        def locked(self):
            return self.inner.locked()

    def worker_fails_it():
        with job.lock:
            job.status, job.error, job.error_kind = "failed", "nothing to sculpt", "input"
            job.version += 1

    class EndsBetweenLooks(Job):
        looks = 0

        @property
        def terminal(self):
            self.looks += 1
            if self.looks == 2 and self.status == "running":
                if self.lock.locked():  # the stream holds it: the worker's end waits for it to be let go
                    self.lock.after_release = worker_fails_it
                else:
                    worker_fails_it()
            return self.status in ("done", "failed")

    job.lock = HookLock()
    job.status, job.version = "running", 3
    job.__class__ = EndsBetweenLooks
    with client.stream("GET", f"/api/jobs/{job.id}/events") as r:
        text = "".join(r.iter_text())
    events = [block for block in text.split("\n\n") if block.startswith("event:")]
    said = [json.loads(e.split("data: ", 1)[1])["status"] for e in events if e.startswith("event: status")]
    assert events[-1].startswith("event: end") and said[-1] == "failed", events


def test_unknown_ids_and_file_names_are_404(finished):
    client, s, _ = finished
    base = f"/api/jobs/{s['id']}"
    assert client.get("/api/jobs/" + "A" * 32).status_code == 404
    assert client.get("/api/jobs/nope").status_code == 404
    assert client.get("/api/jobs/" + "A" * 32 + "/files/report.json").status_code == 404
    for name in ["..%2F..%2Fetc%2Fpasswd", "../report.json", "%2e%2e", "relief.npz", "upload", "report.JSON",
                 "..\\report.json", "out", ".", "sheet.png%00"]:
        r = client.get(f"{base}/files/{name}")
        assert r.status_code == 404, name
    assert client.get(f"{base}/download/exe").status_code == 404
    assert client.get(f"{base}/download/..%2Frelief.npz").status_code == 404


def test_not_an_image_is_415_with_reason(make_client):
    client, jobs = make_client()
    r = client.post("/api/jobs", files={"photo": ("holiday.jpg", b"Dear diary, today I went to the sea.\n" * 20,
                                                  "image/jpeg")})
    assert r.status_code == 415
    assert "holiday.jpg: not an image file" in r.json()["detail"]
    assert str(jobs.workdir) not in r.json()["detail"]
    assert jobs.counts()["admitted"] == 0 and not any(jobs.workdir.iterdir())  # nothing kept


def test_oversized_upload_is_413(make_client):
    client, jobs = make_client(max_upload_bytes=20_000)
    r = client.post("/api/jobs", files={"photo": ("astronaut.png", ASTRONAUT.read_bytes(), "image/png")})
    assert r.status_code == 413 and "limit" in r.json()["detail"]
    assert jobs.counts()["admitted"] == 0


def test_too_many_pixels_is_413_with_reason(make_client):
    client, _ = make_client(max_pixels=100_000)  # the astronaut is 512x512
    r = client.post("/api/jobs", files={"photo": ("astronaut.png", ASTRONAUT.read_bytes(), "image/png")})
    assert r.status_code == 413
    assert "megapixels, over the limit" in r.json()["detail"]


def test_the_form_comes_from_the_options_table(make_client):
    from basrelief.options import OPTIONS
    from basrelief.variants import OUTLINES, SHAPE_METHODS

    client, _ = make_client()
    table = client.get("/api/options").json()
    assert [m["name"] for m in table["methods"]] == list(SHAPE_METHODS)
    assert [o["name"] for o in table["outlines"]] == list(OUTLINES)
    form = client.get("/openapi.json").json()["components"]["schemas"]
    fields = next(v["properties"] for k, v in form.items() if "method" in v.get("properties", {}))
    names = {o.name for o in OPTIONS if o.group in ("relief", "mesh") and o.web}
    assert set(fields) - {"photo"} == names
    assert {"method", "ratio", "region", "shape", "size_mm", "depth_mm", "base_mm", "rim_mm", "die", "max_error_mm",
            "triangles"} <= names  # named as the command line's options
    assert fields["method"]["enum"] == list(SHAPE_METHODS)
    # every number's range is documented, as the option table checks it
    for o in OPTIONS:
        if o.name in names and o.kind in (int, float):
            f = fields[o.name]
            bounds = {k: v for part in [f, *f.get("anyOf", [])] for k, v in part.items() if "imum" in k}
            assert bounds.get("minimum" if o.low_closed else "exclusiveMinimum") == o.low, o.name
            assert bounds.get("exclusiveMaximum") == o.high, o.name


def test_bad_options_are_422(make_client):
    client, _ = make_client()
    photo = {"photo": ("a.png", ASTRONAUT.read_bytes(), "image/png")}
    for data in [{"method": "magic"}, {"ratio": "-3"}, {"frame_size": "9x9"}, {"frame_size": "../../x"},
                 {"shape": "coin", "size_mm": "3"}, {"triangles": "12"}, {"crop": "3,3,1,1"}, {"die": "maybe"}]:
        r = client.post("/api/jobs", files=photo, data=data)
        assert r.status_code == 422, data
        name = next(iter(data)) if len(data) == 1 else "mm"  # the coin: "a 3 mm coin leaves no room inside..."
        assert name in r.json()["detail"], (data, r.json())  # the message names the field
    r = client.post("/api/jobs", files=photo, data={"crop": "0,0,9,9"})  # the option table's own check
    assert r.status_code == 422 and r.json()["fields"] == ["crop"]
    r = client.post("/api/jobs", files=photo, data={"size_mm": "-5"})
    assert r.status_code == 422 and r.json()["detail"].startswith("size_mm: ") and r.json()["fields"] == ["size_mm"]
    r = client.post("/api/jobs", files=photo, data={"width_mm": "50"})  # the command line's name for it
    assert r.status_code == 422 and "width_mm is size_mm here" in r.json()["detail"]


def test_no_face_fails_the_job_clearly(make_client):
    client, _ = make_client()
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.full((300, 300, 3), 128, np.uint8)).save(buf, format="PNG")
    r = client.post("/api/jobs", files={"photo": ("wall.png", buf.getvalue(), "image/png")}, data=SMALL)
    assert r.status_code == 202
    s = wait(client, r.json()["id"])
    assert s["status"] == "failed" and s["error_kind"] == "no_face"
    assert "nothing to sculpt" in s["error"]  # a blank wall: no face, and no subject either
    assert client.get(f"/api/jobs/{s['id']}/files/report.json").status_code == 409
    noise = np.random.default_rng(0).integers(0, 255, (300, 300, 3), dtype=np.uint8)
    buf = io.BytesIO()
    Image.fromarray(noise).save(buf, format="PNG")
    r = client.post("/api/jobs", files={"photo": ("noise.png", buf.getvalue(), "image/png")},
                    data={**SMALL, "require_face": "true"})
    s = wait(client, r.json()["id"])
    assert s["status"] == "failed" and s["error_kind"] == "no_face" and "no face" in s["error"]
    assert "require_face=false" in s["error"]  # says how to get the subject's relief instead


def blocking_runner(gate: threading.Event, started: threading.Event):
    def run(job, progress):
        progress("face", 0, 7)
        started.set()
        assert gate.wait(20)
        progress("shape", 5, 7)
        return {"width": 1, "height": 1}

    return run


def test_full_queue_is_503_with_retry_after(make_client):
    gate, started = threading.Event(), threading.Event()
    client, jobs = make_client(runner=blocking_runner(gate, started), workers=1, queue=1)
    photo = {"photo": ("a.png", ASTRONAUT.read_bytes(), "image/png")}
    first = client.post("/api/jobs", files=photo)
    assert first.status_code == 202 and started.wait(10)
    second = client.post("/api/jobs", files=photo)
    assert second.status_code == 202 and second.json()["status"] == "queued"
    third = client.post("/api/jobs", files=photo)
    assert third.status_code == 503
    assert int(third.headers["retry-after"]) >= 1
    assert client.get(f"/api/jobs/{first.json()['id']}").json()["stage"] == "face"
    gate.set()
    assert wait(client, first.json()["id"])["status"] == "done"
    assert wait(client, second.json()["id"])["status"] == "done"
    assert client.post("/api/jobs", files=photo).status_code == 202  # room again


def test_timeout_fails_a_slow_job(make_client):
    gate, started = threading.Event(), threading.Event()
    client, jobs = make_client(runner=blocking_runner(gate, started), timeout_s=0.3)
    r = client.post("/api/jobs", files={"photo": ("a.png", ASTRONAUT.read_bytes(), "image/png")})
    assert started.wait(10)
    time.sleep(0.4)
    jobs.reap()
    s = client.get(f"/api/jobs/{r.json()['id']}").json()
    assert s["status"] == "failed" and s["error_kind"] == "timeout"
    gate.set()
    time.sleep(0.2)
    assert client.get(f"/api/jobs/{r.json()['id']}").json()["status"] == "failed"  # the late result is dropped


def test_finished_jobs_expire(tmp_path):
    now = [1000.0]
    jobs = JobManager(ServeConfig(ttl_s=60, workdir=str(tmp_path)), runner=lambda job, progress: {}, clock=lambda: now[0])
    try:
        job = jobs.reserve()
        (job.folder / "upload").write_bytes(b"x")
        jobs.start(job, JobSpec(run=None))
        t0 = time.monotonic()
        while jobs.get(job.id).status != "done" and time.monotonic() - t0 < 5:
            time.sleep(0.01)
        assert jobs.get(job.id).status == "done" and job.folder.exists()
        now[0] += 59
        assert jobs.reap() == 0 and jobs.get(job.id) is not None
        now[0] += 2
        assert jobs.reap() == 1
        assert jobs.get(job.id) is None and not job.folder.exists()
    finally:
        jobs.close()


def test_ids_are_unguessable_and_files_stay_in_the_workdir(make_client):
    client, jobs = make_client(runner=lambda job, progress: {})
    ids = set()
    for _ in range(5):
        r = client.post("/api/jobs", files={"photo": ("../../../../tmp/evil.png", ASTRONAUT.read_bytes(), "image/png")})
        ids.add(r.json()["id"])
    assert len(ids) == 5 and all(len(i) >= 32 for i in ids)
    for p in jobs.workdir.rglob("*"):
        assert p.resolve().is_relative_to(jobs.workdir)
    assert not Path("/tmp/evil.png").exists()


def test_page_static_files_and_api_docs(make_client):
    client, _ = make_client()
    page = client.get("/")
    assert page.status_code == 200 and "app.js" in page.text and "https://" not in page.text
    for path in ["/static/app.js", "/static/viewer.js", "/static/app.css", "/docs"]:
        r = client.get(path)
        assert r.status_code == 200, path
        assert "cdn." not in r.text and "https://" not in r.text, path  # nothing fetched from outside
    import re

    for path in ["build/three.module.js", "build/three.core.js", "examples/jsm/controls/OrbitControls.js",
                 "examples/jsm/environments/RoomEnvironment.js", "examples/jsm/utils/BufferGeometryUtils.js"]:
        r = client.get(f"/static/vendor/three/{path}")  # three.js, vendored: its imports stay on this server
        assert r.status_code == 200 and ("Three.js Authors" in r.text[:300] or "from 'three'" in r.text), path
        assert not re.search(r"""(import|from)\s*\(?\s*['"](https?:)?//""", r.text), path
    spec = client.get("/openapi.json").json()
    assert {"/api/jobs", "/api/jobs/{job_id}", "/api/jobs/{job_id}/events",
            "/api/jobs/{job_id}/files/{name}", "/api/jobs/{job_id}/download/{fmt}"} <= set(spec["paths"])
    assert client.get("/static/../jobs.py").status_code == 404


def test_binary_stl_reads_back_as_the_indexed_mesh(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    from basrelief.export import write_mesh
    from basrelief.export import read_binary_stl

    solid = trimesh.creation.icosphere(subdivisions=3, radius=7.5)
    write_mesh(solid, tmp_path / "ball.stl")
    vertices, faces = read_binary_stl(tmp_path / "ball.stl")
    assert len(vertices) == len(solid.vertices) and len(faces) == len(solid.faces)  # every shared corner merged
    assert np.allclose(vertices[faces], solid.vertices[solid.faces], atol=1e-5)  # the same triangles, same order
    assert trimesh.Trimesh(vertices, faces, process=False).is_watertight


# ---- what a maker trips over (issue 28)

def stepping_clock(step=1.0):
    """A clock that moves on at every reading, as a busy server's does between two of them."""
    now = [0.0]

    def clock():
        now[0] += step
        return now[0]

    return clock


def test_progress_follows_the_measured_stage_times():
    from basrelief.outputs import STAGES
    from basrelief.web.app import STAGE_SECONDS, _status

    jobs = JobManager(ServeConfig(), runner=lambda job, progress: {})
    try:
        job = jobs.reserve()
        job.status, job.done, job.stage = "running", STAGES.index("mapping"), "mapping"
        s = _status(jobs, job)
        seconds = [STAGE_SECONDS[k] for k in STAGES]
        assert s["done"] == 5 and s["progress"] == pytest.approx(sum(seconds[:5]) / sum(seconds), abs=1e-4)
        assert s["progress"] < 0.4  # five quick stages of eight are not five eighths of the time
        shares = []
        for done in range(len(STAGES) + 1):
            job.done = done
            shares.append(_status(jobs, job)["progress"])
        assert shares[0] == 0 and shares[-1] == 1 and all(a < b for a, b in zip(shares, shares[1:]))
    finally:
        jobs.close()


def test_elapsed_is_never_negative():
    import math

    from basrelief.web.app import _status

    jobs = JobManager(ServeConfig(), runner=lambda job, progress: {}, clock=stepping_clock())
    try:
        job = jobs.reserve()
        job.status = "queued"
        waiting = _status(jobs, job)["elapsed_s"]
        assert waiting == 0.0 and math.copysign(1.0, waiting) == 1.0  # not -1.0, nor -0.0
        assert json.dumps(waiting) == "0.0"
        job.status, job.started = "running", jobs.clock()
        assert _status(jobs, job)["elapsed_s"] > 0
    finally:
        jobs.close()


def test_queued_jobs_have_their_places_in_line(make_client):
    gate, started = threading.Event(), threading.Event()
    client, jobs = make_client(runner=blocking_runner(gate, started), workers=1, queue=3)
    photo = {"photo": ("a.png", ASTRONAUT.read_bytes(), "image/png")}
    try:
        ids = [client.post("/api/jobs", files=photo).json()["id"]]
        assert started.wait(10)
        ids += [client.post("/api/jobs", files=photo).json()["id"] for _ in range(3)]
        states = [client.get(f"/api/jobs/{i}").json() for i in ids]
        assert [s["status"] for s in states] == ["running", "queued", "queued", "queued"]
        assert [s["queue_position"] for s in states] == [0, 1, 2, 3]
    finally:
        gate.set()
    for i in ids:
        assert wait(client, i)["status"] == "done"


def test_a_job_gives_its_photo_back_until_it_is_deleted(make_client):
    client, _ = make_client(runner=lambda job, progress: {"width": 1, "height": 1})
    r = client.post("/api/jobs", files={"photo": ("me.png", ASTRONAUT.read_bytes(), "image/png")}, data=SMALL)
    s = wait(client, r.json()["id"])
    assert s["status"] == "done" and s["source"] == "me.png"
    photo = client.get(s["links"]["photo"])
    assert photo.status_code == 200 and photo.headers["content-type"] == "image/png"
    assert photo.content == ASTRONAUT.read_bytes()  # the upload itself, for the page to make it again
    assert client.delete(f"/api/jobs/{s['id']}").status_code == 204
    assert client.get(s["links"]["photo"]).status_code == 404


@pytest.mark.slow
def test_the_result_says_whether_a_face_was_found_and_where_the_frame_is(finished, make_client):
    from conftest import CHELSEA

    _, s, _ = finished
    assert s["result"]["face_found"] is True
    frame = s["result"]["frame"]
    assert (frame["width"], frame["height"]) == (351, 421) and np.asarray(frame["affine"]).shape == (2, 3)
    # the astronaut's face (about the middle of the 512 px photo) lands inside the working frame
    x, y = np.asarray(frame["affine"]) @ [256, 200, 1]
    assert 0 < x < 351 and 0 < y < 421
    client, _ = make_client()
    r = client.post("/api/jobs", files={"photo": ("chelsea.png", CHELSEA.read_bytes(), "image/png")},
                    data={"frame_size": "235x281", "crop": "0.1,0.1,0.8,0.8"})
    cat = wait(client, r.json()["id"])
    assert cat["status"] == "done" and cat["result"]["face_found"] is False
    report = client.get(f"/api/jobs/{cat['id']}/files/report.json").json()
    cut = np.asarray(report["affine_photo_to_height"])  # the cut frame's affine: the whole one, shifted
    whole = np.asarray(cat["result"]["frame"]["affine"])
    # the method ran on a frame 1/0.8 as large, so the crop's box is the working size (294x351), its corner (29, 35)
    assert (cat["result"]["frame"]["width"], cat["result"]["frame"]["height"]) == (294, 351)
    assert np.allclose(whole[:, :2], cut[:, :2]) and np.allclose(whole[:, 2] - cut[:, 2], [29, 35], atol=1e-6)


def test_the_methods_are_named_by_what_was_measured(make_client):
    client, _ = make_client()
    methods = {m["name"]: m for m in client.get("/api/options").json()["methods"]}
    assert methods["fused"]["label"] == "Best measured" and "measured best on shape and detail" in methods["fused"]["help"]
    assert methods["sfs"]["label"] == "The paper's method" and "84%" in methods["sfs"]["help"]
    assert methods["ps"]["label"] == "The paper's quick route"
    assert not any(word in m["label"] for m in methods.values() for word in ("Sharp", "Fast", "Portrait"))


def test_the_stage_sheet_comes_after_done_and_its_request_waits_for_it(make_client):
    """A job is done before its sheet is written (the page shows the relief first); the sheet's request waits for
    the worker to write it, and a sheet that fails costs that file only."""
    gate = threading.Event()

    def runner(job, progress):
        def later():
            assert gate.wait(20)
            (job.out / "sheet.png").write_bytes(b"\x89PNG sheet")

        job.out.mkdir()
        (job.out / "render.png").write_bytes(b"\x89PNG render")
        job.later = later
        return {"width": 1, "height": 1}

    client, jobs = make_client(runner=runner)
    r = client.post("/api/jobs", files={"photo": ("a.png", ASTRONAUT.read_bytes(), "image/png")})
    s = wait(client, r.json()["id"])
    base = f"/api/jobs/{s['id']}/files"
    assert s["status"] == "done"
    assert client.get(f"{base}/render.png").content == b"\x89PNG render"
    job = jobs.get(s["id"])
    assert not (job.out / "sheet.png").exists() and not job.settled.is_set()  # done, the sheet still to come
    got = {}
    asking = threading.Thread(target=lambda: got.update(r=client.get(f"{base}/sheet.png")))
    asking.start()
    asking.join(0.5)
    assert asking.is_alive() and "r" not in got  # the request waits for the sheet, instead of a 404
    gate.set()
    asking.join(20)
    assert got["r"].status_code == 200 and got["r"].content == b"\x89PNG sheet"

    def failing(job, progress):
        job.out.mkdir()
        job.later = lambda: 1 / 0
        return {"width": 1, "height": 1}

    client, jobs = make_client(runner=failing)
    s = wait(client, client.post("/api/jobs", files={"photo": ("a.png", ASTRONAUT.read_bytes(), "image/png")}).json()["id"])
    assert s["status"] == "done" and client.get(f"/api/jobs/{s['id']}/files/sheet.png").status_code == 404
