"""The web app's jobs: a bounded queue of reliefs made by worker threads, each in its own folder.

Nothing a request sends becomes a path. A job is found by its id in the in-memory table (ids come
from :func:`secrets.token_urlsafe`, so they cannot be guessed or enumerated); its files live in
``<workdir>/<id>/`` and are named by the server. Admission is counted, not left to a queue's
``put``: ``workers + queue`` jobs may be queued or running, and one more is refused with a hint of
when to retry. A running job cannot be interrupted from outside a thread, so the timeout is
checked at every stage boundary; a job past its deadline is reported failed at once and its
thread's result, when it comes, is dropped.
"""

from __future__ import annotations

import itertools
import math
import queue as queue_mod
import re
import secrets
import shutil
import struct
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..config import check, positive
from ..core.errors import BasReliefError, FaceNotFoundError
from ..options import RunConfig
from ..outputs import STAGES

ID_PATTERN = re.compile(r"^[A-Za-z0-9_-]{20,64}$")
PREVIEW_MAGIC = b"BRM1"
PREVIEW_MAX_SIDE = 320  # the viewer's grid: ~200k triangles, ~2 MB compressed


@dataclass(frozen=True)
class ServeConfig:
    """The web app (``basrelief serve``): where it listens, how many jobs it takes, how long it keeps them."""

    host: str = "127.0.0.1"
    port: int = 8000
    workers: int = 1  # jobs run at once (threads; the pipeline is numpy and releases the GIL)
    queue: int = 8  # jobs waiting beyond those running; one more is refused with 503 and Retry-After
    timeout_s: float = 300.0  # a job still running after this fails (checked between stages)
    ttl_s: float = 3600.0  # a finished job's files are deleted this long after it finished
    max_upload_bytes: int = 25 * 1024 * 1024  # larger uploads are refused with 413
    workdir: str = ""  # where jobs write their files; "" = a new temporary folder, removed at exit

    def __post_init__(self):
        check(1 <= self.port <= 65535, f"port must be 1 to 65535, got {self.port}")
        check(1 <= self.workers <= 64, f"workers must be 1 to 64, got {self.workers}")
        check(0 <= self.queue <= 10_000, f"queue must be 0 to 10000, got {self.queue}")
        positive("timeout_s", self.timeout_s)
        positive("ttl_s", self.ttl_s)
        positive("max_upload_bytes", self.max_upload_bytes)


class QueueFull(BasReliefError):
    """Every worker is busy and the queue is full."""

    def __init__(self, retry_after: int):
        super().__init__(f"the server is busy; retry in about {retry_after} s")
        self.retry_after = retry_after


class JobTimeout(BasReliefError):
    """A job ran past its deadline."""


@dataclass(frozen=True)
class JobSpec:
    """What a job makes: the run's configs (from the form's options), and the photo's name for the report."""

    run: RunConfig
    source: str = "upload"


@dataclass
class Job:
    id: str
    folder: Path
    spec: JobSpec | None = None
    status: str = "reserved"  # reserved -> queued -> running -> done | failed
    stage: str = ""
    done: int = 0
    error: str = ""
    error_kind: str = ""
    created: float = 0.0
    started: float | None = None
    finished: float | None = None
    deadline: float | None = None
    result: dict = field(default_factory=dict)
    seq: int = 0  # the order of acceptance: the queue's order, where clock readings may tie
    version: int = 0  # bumped on every change, so event streams know when to send
    thread_busy: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    # Files written after "done" (the stage sheet: the page shows the relief first): the runner sets ``later``,
    # the worker runs it once the job is done, and ``settled`` is set when nothing more is coming.
    later: Callable[[], object] | None = field(default=None, repr=False)
    settled: threading.Event = field(default_factory=threading.Event, repr=False)

    @property
    def out(self) -> Path:
        return self.folder / "out"

    @property
    def photo(self) -> Path:
        return self.folder / "upload"

    @property
    def has_photo(self) -> bool:
        return self.photo.is_file()

    @property
    def terminal(self) -> bool:
        return self.status in ("done", "failed")


Runner = Callable[[Job, Callable[[str, int, int], None]], dict]


# --------------------------------------------------------------------------------------------- making

def preview_solid(heights: np.ndarray, mask: np.ndarray, export, width_to_depth: float):
    """The viewer's solid: the same outline, base, rim and die as the mesh, built by the same code on a
    coarser grid (at most :data:`PREVIEW_MAX_SIDE` cells across), never decimated."""
    from ..config import replace
    from ..export import relief_solid

    h, w = heights.shape
    longest = export.across_mm * max(1.0, h / w)  # mm along the longer side (the width is across_mm)
    step = max(longest / (PREVIEW_MAX_SIDE - 1), export.across_mm / (w - 1))
    cfg = replace(export, max_error_mm=None, triangles=None)
    return relief_solid(heights, mask, cfg, width_to_depth=width_to_depth, grid_mm=step).mesh


def preview_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """An indexed mesh for the viewer, gzip-compressed (served with ``Content-Encoding: gzip``).

    Layout (little-endian, before compression): ``BRM1``, uint32 vertex count, uint32 triangle count,
    then float32 x, y, z per vertex (mm; x right, y up the picture, z up out of the relief, the bottom at
    z = 0), then uint32 vertex indices, three per triangle, counter-clockwise seen from outside.
    """
    import gzip

    v = np.ascontiguousarray(vertices, dtype="<f4")
    f = np.ascontiguousarray(faces, dtype="<u4")
    raw = PREVIEW_MAGIC + struct.pack("<II", len(v), len(f)) + v.tobytes() + f.tobytes()
    return gzip.compress(raw, compresslevel=5, mtime=0)


def mesh_summary(stats: dict | None, path: Path) -> dict | None:
    """The job JSON's ``mesh``: what a maker checks before printing or milling the file."""
    if not stats:
        return None
    dev = stats.get("deviation")
    return {"format": stats.get("format", "stl"), "file": path.name,
            "bytes": path.stat().st_size if path.is_file() else None,
            "size_mm": [round(v, 4) for v in stats["size_mm"]], "triangles": stats["triangles"],
            "vertices": stats["vertices"], "watertight": bool(stats["watertight"]),
            "volume_mm3": round(stats["volume_mm3"], 2),
            "decimated": dev is not None, "original_triangles": stats.get("original_triangles"),
            "deviation_mm": None if dev is None else {"max": dev["max_mm"], "rms": dev["rms_mm"]},
            "shape": stats["shape"], "die": stats["die"], "depth_mm": round(stats["depth_mm"], 4),
            "base_mm": round(stats["base_mm"], 4), "rim_height_mm": round(stats["rim_height_mm"], 4),
            "mm_per_pixel": stats["mm_per_pixel"], "warning": stats.get("warning")}


def make_job_files(job: Job, progress: Callable[[str, int, int], None]) -> dict:
    """The real work: the folder every door makes (:func:`~basrelief.outputs.make_folder`) in the job's
    ``out/``, then what the viewer and on-demand downloads need."""
    from ..core.concurrency import parts_own_the_cores
    from ..core.files import atomic_path
    from ..outputs import make_folder

    spec = job.spec
    t0 = time.perf_counter()

    def viewer_bytes(relief) -> tuple[bytes | None, float]:  # made beside the folder's files, on the other core
        t = time.perf_counter()
        if not spec.run.mesh:
            return None, 0.0
        # sized as make's and mesh's (shapes.standing)
        solid = preview_solid(relief.heights, None, spec.run.export, relief.config.width_to_depth)
        return preview_bytes(solid.vertices, solid.faces), time.perf_counter() - t

    with parts_own_the_cores():
        # The stage sheet is not needed for "done" (the page shows the relief, then the sheet below it): it is
        # written after, by the worker (JobManager._run), and its request waits for it (Job.settled).
        made = make_folder(job.photo, spec.run, job.out, source=spec.source, progress=progress, sheet_later=True,
                           while_writing=viewer_bytes)
    relief = made.relief
    preview, viewer_s = made.beside
    if preview is not None:
        with atomic_path(job.out / "preview.bin") as tmp:
            tmp.write_bytes(preview)
    job.later = made.later
    h, w = relief.heights.shape
    timings = {**made.report["timings_s"], "viewer_s": round(viewer_s, 4)}
    return {"width": w, "height": h, "depth_px": round(relief.depth, 4), "timings_s": timings,
            "total_s": round(time.perf_counter() - t0, 4), "warnings": list(relief.warnings),
            "face_found": len(relief.landmarks) > 0, "frame": working_frame(relief.affine, spec.run),
            "mesh": mesh_summary(made.report["mesh"], job.out / "relief.stl")}


def working_frame(affine: np.ndarray, run: RunConfig) -> dict:
    """The whole working frame (before the crop) and the affine from photo pixels into it: the page draws
    the photo where the relief found its subject, and moves it as the framing sliders move the crop."""
    from ..relief.framing import crop_pixels, framed_config

    crop = run.pipeline.crop
    pipeline, size, _ = framed_config(run.pipeline, crop)  # the frame the method ran on, the crop's box in it
    w, h = pipeline.size
    full = np.asarray(affine, np.float64).copy()
    if crop is not None:  # the crop only shifted that frame's origin (framing.crop_relief)
        col, row = crop_pixels(crop, (h, w), size)[:2]
        full[:, 2] += (col, row)
    return {"width": w, "height": h, "affine": full.round(6).tolist()}


# --------------------------------------------------------------------------------------------- the queue

class JobManager:
    """A table of jobs, ``workers`` threads running them, and a reaper for deadlines and expiry."""

    def __init__(self, config: ServeConfig = ServeConfig(), runner: Runner = make_job_files,
                 clock: Callable[[], float] = time.monotonic):
        self.config = config
        self.runner = runner
        self.clock = clock
        if config.workdir:
            self.workdir = Path(config.workdir).resolve()
            self.workdir.mkdir(parents=True, exist_ok=True)
            self._own_workdir = False
        else:
            self.workdir = Path(tempfile.mkdtemp(prefix="basrelief-serve-"))
            self._own_workdir = True
        self._jobs: dict[str, Job] = {}
        self._lock = threading.Lock()
        self._admitted = 0  # reserved + queued + running (a timed-out job counts until its thread returns)
        self._queue: queue_mod.Queue[Job | None] = queue_mod.Queue()
        self._durations: list[float] = []
        self._stop = threading.Event()
        self._seq = itertools.count()
        self._threads = [threading.Thread(target=self._work, name=f"basrelief-job-{i}", daemon=True)
                         for i in range(config.workers)]
        self._threads.append(threading.Thread(target=self._reap_loop, name="basrelief-reaper", daemon=True))
        for t in self._threads:
            t.start()

    # ---- admission

    @property
    def capacity(self) -> int:
        return self.config.workers + self.config.queue

    def retry_after(self) -> int:
        """Seconds until a slot is likely free: the recent mean job time times the jobs per worker ahead."""
        mean = sum(self._durations) / len(self._durations) if self._durations else 5.0
        return max(1, math.ceil(mean * max(1, self._admitted) / self.config.workers))

    def reserve(self) -> Job:
        """Take a slot and a fresh id (and folder) for an upload about to be checked; or raise QueueFull."""
        with self._lock:
            if self._admitted >= self.capacity:
                raise QueueFull(self.retry_after())
            self._admitted += 1
            job_id = secrets.token_urlsafe(24)
            job = Job(id=job_id, folder=self.workdir / job_id, created=self.clock(), seq=next(self._seq))
            self._jobs[job_id] = job
        job.folder.mkdir()
        return job

    def release(self, job: Job) -> None:
        """Give back a reservation whose upload was refused; the job and its folder vanish."""
        with self._lock:
            if self._jobs.pop(job.id, None) is not None:
                self._admitted -= 1
        shutil.rmtree(job.folder, ignore_errors=True)

    def start(self, job: Job, spec: JobSpec) -> None:
        with job.lock:
            job.spec = spec
            job.status = "queued"
            job.version += 1
        self._queue.put(job)

    # ---- lookup

    def get(self, job_id: str) -> Job | None:
        """The job with this id, if it exists and its upload was accepted (nothing else is a job)."""
        if not isinstance(job_id, str) or not ID_PATTERN.match(job_id):
            return None
        job = self._jobs.get(job_id)
        return job if job is not None and job.status != "reserved" else None

    def counts(self) -> dict:
        with self._lock:
            jobs = list(self._jobs.values())
        by = {s: sum(j.status == s for j in jobs) for s in ("queued", "running", "done", "failed")}
        return {**by, "admitted": self._admitted, "capacity": self.capacity, "workers": self.config.workers}

    def position(self, job: Job) -> int:
        """A queued job's place in the line: 1 = next to start, 2 = after that, ...; 0 when it is not waiting."""
        if job.status != "queued":
            return 0
        with self._lock:
            return 1 + sum(1 for j in self._jobs.values() if j.status == "queued" and j.seq < job.seq)

    def delete(self, job: Job) -> None:
        """Forget a finished job now and remove its files (a running one is only marked, and goes later)."""
        with self._lock:
            self._jobs.pop(job.id, None)
        if not job.thread_busy:
            shutil.rmtree(job.folder, ignore_errors=True)
        with job.lock:
            if not job.terminal:
                self._fail(job, "deleted", "cancelled")

    # ---- running

    def _fail(self, job: Job, message: str, kind: str) -> None:
        job.status, job.error, job.error_kind = "failed", message, kind
        job.finished = self.clock()
        job.version += 1

    def _work(self) -> None:
        while not self._stop.is_set():
            job = self._queue.get()
            if job is None:
                return
            try:
                self._run(job)
            finally:
                with self._lock:
                    self._admitted -= 1
                if job.id not in self._jobs:  # deleted or expired while it ran
                    shutil.rmtree(job.folder, ignore_errors=True)

    def _run(self, job: Job) -> None:
        with job.lock:
            if job.terminal:
                return
            job.status, job.started = "running", self.clock()
            job.deadline = job.started + self.config.timeout_s
            job.thread_busy = True
            job.version += 1

        def progress(stage: str, done: int, total: int) -> None:
            with job.lock:
                if job.terminal:  # timed out or deleted: stop at this stage boundary
                    raise JobTimeout(job.error or "stopped")
                if self.clock() > job.deadline:
                    self._fail(job, f"the job took longer than the server's limit of {self.config.timeout_s:g} s",
                               "timeout")
                    raise JobTimeout(job.error)
                if stage != "done":
                    job.stage, job.done = stage, done
                    job.version += 1

        try:
            result = self.runner(job, progress)
            error = None
        except FaceNotFoundError as exc:
            hint = (". Use a photo with the whole face visible, or leave 'Refuse a photo without a face' off "
                    "(require_face=false) to sculpt its main subject") if job.spec.run.pipeline.require_face else ""
            error = (f"{exc}{hint}", "no_face")
        except JobTimeout as exc:
            error = (str(exc), "timeout")
        except BasReliefError as exc:
            error = (str(exc).replace(str(job.folder), "").lstrip("/ "), "input")
        except MemoryError:
            error = ("out of memory; try a smaller working resolution", "internal")
        except Exception as exc:  # a bug: report it as ours, keep the server up
            error = (f"internal error: {type(exc).__name__}: {exc}", "internal")
        # The upload stays with the job's files (and goes with them, on delete or expiry): a reopened job
        # link gets its photo back, so the page can make it again with other settings.
        with job.lock:
            job.thread_busy = False
            if job.terminal:  # already failed by the reaper (deadline) or deleted
                shutil.rmtree(job.out, ignore_errors=True)
                return
            if error is None:
                job.status, job.stage, job.done, job.result = "done", "done", len(STAGES), result
                job.finished = self.clock()
                job.version += 1
                self._durations = (self._durations + [job.finished - job.started])[-20:]
                later, job.later = job.later, None
                job.thread_busy = later is not None  # a delete meanwhile leaves the folder to this thread
            else:
                later = None
                self._fail(job, *error)
                shutil.rmtree(job.out, ignore_errors=True)
        self._finish_later(job, later)

    def _finish_later(self, job: Job, later: Callable[[], object] | None) -> None:
        """Write what a done job left for after "done" (its stage sheet), then say nothing more is coming. A
        failure here costs only that file (its request is a 404), never the job."""
        try:
            if later is not None:
                later()
        except Exception:
            pass
        finally:
            with job.lock:
                job.thread_busy = False
            job.settled.set()

    # ---- deadlines and expiry

    def reap(self) -> int:
        """Fail running jobs past their deadline; forget finished jobs older than the TTL. Returns how many went."""
        now = self.clock()
        gone = []
        with self._lock:
            jobs = list(self._jobs.values())
        for job in jobs:
            with job.lock:
                if job.status == "running" and job.deadline is not None and now > job.deadline:
                    self._fail(job, f"the job took longer than the server's limit of {self.config.timeout_s:g} s",
                               "timeout")
                if job.terminal and job.finished is not None and now - job.finished > self.config.ttl_s:
                    gone.append(job)
        with self._lock:
            for job in gone:
                self._jobs.pop(job.id, None)
        for job in gone:
            if not job.thread_busy:
                shutil.rmtree(job.folder, ignore_errors=True)
        return len(gone)

    def expires_in(self, job: Job) -> float | None:
        if job.finished is None:
            return None
        return max(0.0, self.config.ttl_s - (self.clock() - job.finished))

    def _reap_loop(self) -> None:
        period = max(0.2, min(5.0, self.config.ttl_s / 4, self.config.timeout_s / 4))
        while not self._stop.wait(period):
            self.reap()

    def close(self) -> None:
        """Stop the threads (a running job finishes its stage first) and remove a temporary work folder."""
        self._stop.set()
        for _ in range(self.config.workers):
            self._queue.put(None)
        for t in self._threads:
            t.join(timeout=0.5)
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)
