"""Many photos, one output folder each, on a Dask cluster: a ``LocalCluster`` on this machine by default,
any running cluster by its scheduler address with the same code.

Every photo is one task that makes the same folder as ``basrelief make``, by the same function
(:func:`~basrelief.outputs.make_folder`, atomic per folder), in ``OUT/<name>/``, then, last and atomically, a completion record ``OUT/<name>/done.json`` holding the photo's
sha256 and the hash of the effective config. A later run skips a photo whose record matches, so a batch
that was stopped, crashed or lost its machine goes on where it was; a changed photo or config is redone.

A photo that fails (not an image, no face, any exception) is recorded with its reason and the batch goes
on. A worker that dies (killed, out of memory) loses only its running task: the scheduler reschedules it,
and a task whose workers kept dying (Dask's ``KilledWorker``) is resubmitted ``retries`` times (:data:`RETRIES` by default).

On a real cluster, workers read the photos and write the outputs themselves, so ``OUT/`` and the photos
must be on a file system every worker sees at the same paths (as on an HPC cluster), and every worker needs
basrelief installed. The client only lists the photos, checks completion records and writes the summary; a
photo or ``OUT/`` a worker cannot see fails that photo with a reason naming the worker's machine and this
requirement (:func:`check_visible`). Each task sends a photo's path and options and gets back its summary line:
no pixels travel between the client and the workers.

A worker process makes photo after photo: its models (the face detector and landmark interpreters, the mapping
networks, the template's assets) are loaded by the first task that needs them, cached by the stages and reused
by every later task. Its first task also prepares it (:func:`prepare_worker`): glibc's malloc set to keep freed
memory (Dask's workers give it back at once, which makes a relief several times slower), and its reliefs held to the
cores its machine has for each of the tasks running on it at once (:func:`task_cores`: a LocalCluster of two
workers on two cores, one each, with single-threaded OpenCV and BLAS). On a cluster of your own, start one
single-threaded worker process per core (``dask worker tcp://HOST:8786 --nworkers N --nthreads 1``, N the
machine's cores): each photo is one task, and the tasks spread over the workers as they free up.

Per-photo options come from a CSV file whose columns are ``photo``, ``name`` and any of the options of
:data:`basrelief.options.OPTIONS` (the flags of ``basrelief make`` with underscores: ``method``, ``npr``,
``ratio``, ``shape``, ``width_mm``, ``diameter_mm``, ``depth_mm``, ...; every method of
:data:`basrelief.variants.SHAPE_METHODS`, fused included)::

    photo,method,npr,ratio,shape,diameter_mm,width_mm,depth_mm
    kiosk/0001.jpg,sfs,,,coin,38.6,,
    kiosk/0002.jpg,ps,no,40,rectangle,,80,1.5
"""

from __future__ import annotations

import csv
import glob
import hashlib
import io
import json
import logging
import os
import shutil
import sys
import time
import uuid
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from .version import __version__
from .config import check
from .core.errors import BasReliefError, ConfigError, InputError, OutputError
from .options import BY_NAME, FORMER, RunConfig, run_config
from .core.files import atomic_path, write_json

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".webp", ".bmp", ".pgm", ".ppm", ".pnm", ".gif")
DONE = "done.json"  # the completion record, written last in each photo's folder
SUMMARY_FIELDS = ("name", "photo", "status", "error", "reason", "warnings", "seconds", "output", "sha256",
                  "config_hash", "worker", "attempts")
_RESERVED = {"summary.csv", "summary.json"}

#: The CSV's columns. ``photo`` is required: a path relative to the CSV's folder (or absolute); ``name`` is the
#: output folder (default: the photo's name). The others are the options of :data:`basrelief.options.OPTIONS`;
#: an empty cell means the batch's own setting (the command line's, or ``options=``).
CSV_COLUMNS = ("photo", "name", *BY_NAME)  # and an option's former name (FORMER: size), read as its name now


RETRIES = 2  # a photo whose worker died (more often than the scheduler allows) is resubmitted this often


@dataclass(frozen=True)
class Job:
    """One photo to make: where it is, its output folder's name and its own configs."""

    photo: Path
    name: str
    run: RunConfig
    error: str = ""  # a CSV row whose options are invalid: recorded as failed without running


@dataclass
class PhotoResult:
    """One photo's line in the summary."""

    name: str
    photo: str
    status: str  # "ok", "failed" or "skipped"
    output: str
    reason: str = ""  # why it failed or was skipped
    error: str = ""  # the exception's type when it failed
    warnings: str = ""
    seconds: float = 0.0
    sha256: str = ""
    config_hash: str = ""
    worker: str = ""
    attempts: int = 0  # submissions to the cluster (more than 1: its worker died)


@dataclass
class BatchSummary:
    """What a batch did: one :class:`PhotoResult` per input photo, in input order."""

    out_dir: Path
    results: list[PhotoResult]
    seconds: float
    workers: int = 0  # 0: nothing was left to do, no cluster was needed
    scheduler: str | None = None
    dashboard: str | None = None
    started: str = ""

    def by_status(self, status: str) -> list[PhotoResult]:
        return [r for r in self.results if r.status == status]

    @property
    def counts(self) -> dict[str, int]:
        return {s: len(self.by_status(s)) for s in ("ok", "failed", "skipped")}

    @property
    def photos_per_minute(self) -> float:
        """Photos made (not skipped) per minute of wall time, cluster start included."""
        n = self.counts["ok"] + self.counts["failed"]
        return 60.0 * n / self.seconds if self.seconds > 0 else 0.0


# ------------------------------------------------------------------------------------------- the inputs

def _safe_name(text: str) -> str:
    """A folder name from a photo's name: no separators, nothing Windows refuses, no leading dot."""
    out = "".join("_" if (c in '<>:"/\\|?*' or ord(c) < 32) else c for c in text).strip().lstrip(".")
    return out or "photo"


def output_names(photos: list[Path], roots: list[Path], given: list[str] | None = None) -> list[str]:
    """One distinct folder name per photo: its name without the extension, else (when several photos share
    it, as x/a.jpg and y/a.jpg) prefixed by its folders relative to its root ("x-a", "y-a"), else (the same
    photo twice, a.jpg beside a.png) numbered ("a-2"). ``given`` names (the CSV's name column) win where not empty. Case is ignored in comparisons,
    because some file systems ignore it."""
    given = given or [""] * len(photos)
    rel = []
    for p, root in zip(photos, roots):
        try:
            rel.append(p.relative_to(root))
        except ValueError:
            rel.append(Path(*p.parts[1:]) if p.is_absolute() else p)
    stems = [_safe_name(r.stem) for r in rel]
    paths: dict[str, set[str]] = {}  # stem -> the different photos of that name
    for s, r in zip(stems, rel):
        paths.setdefault(s.casefold(), set()).add(r.as_posix().casefold())
    names = []
    for g, r, s in zip(given, rel, stems):
        if g:
            names.append(_safe_name(g))
        elif len(paths[s.casefold()]) > 1:
            names.append("-".join([_safe_name(part) for part in r.parts[:-1]] + [s]))
        else:
            names.append(s)
    taken = set(_RESERVED)
    unique = []
    for n in names:
        candidate, k = n, 1
        while candidate.casefold() in taken:
            k += 1
            candidate = f"{n}-{k}"
        taken.add(candidate.casefold())
        unique.append(candidate)
    return unique


def scan_folder(folder: Path, exclude: Path | None = None) -> list[Path]:
    """The photos in ``folder`` and its sub-folders (hidden ones and ``exclude`` left out), sorted."""
    folder = Path(folder)
    skip = exclude.resolve() if exclude is not None else None
    found = []
    for p in folder.rglob("*"):
        rel = p.relative_to(folder)
        if any(part.startswith(".") for part in rel.parts) or p.suffix.lower() not in IMAGE_SUFFIXES:
            continue
        if skip is not None and (p.resolve() == skip or skip in p.resolve().parents):
            continue
        if p.is_file():
            found.append(p)
    return sorted(found, key=lambda p: p.relative_to(folder).as_posix())


def read_csv(path: Path, options: Mapping[str, Any]) -> list[Job]:
    """The jobs of a CSV list (columns: :data:`CSV_COLUMNS`). A missing ``photo`` column or an unknown
    column stops the batch before it starts; a row with a bad value becomes a failed photo."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the photo list ({exc})") from None
    reader = csv.DictReader(io.StringIO(text))
    # A former name (size, width_mm, diameter_mm) stays as it is here: each row's options take it as the option's
    # name now (options.current_names), so two former names of one option in one list each count where given.
    columns = [c.strip().lower() for c in (reader.fieldnames or [])]
    if "photo" not in columns:
        raise InputError(f"{path}: a photo list needs a 'photo' column (photo paths relative to the list); "
                         f"columns: {', '.join(CSV_COLUMNS)}")
    unknown = [c for c in columns if c not in CSV_COLUMNS and c not in FORMER]
    if unknown:
        raise InputError(f"{path}: unknown column(s) {', '.join(unknown)}; known: {', '.join(CSV_COLUMNS)}")
    reader.fieldnames = columns
    rows, lines = [], []
    for row in reader:
        photo = (row.get("photo") or "").strip()
        if not photo or photo.startswith("#"):
            continue
        rows.append(row)
        lines.append(reader.line_num)  # the row's line in the file, the header being line 1
    root = path.parent
    photos = [(root / r["photo"].strip()) for r in rows]
    names = output_names(photos, [root] * len(photos), [(r.get("name") or "").strip() for r in rows])
    jobs = []
    base = run_config(options)  # the batch's own options are checked before any row
    for row, line, photo, name in zip(rows, lines, photos, names):
        given = {k: v for k, v in row.items() if (k in BY_NAME or k in FORMER) and (v or "").strip()}
        try:
            jobs.append(Job(photo=photo.absolute(), name=name, run=run_config({**options, **given})))
        except ConfigError as exc:
            jobs.append(Job(photo=photo.absolute(), name=name, run=base,
                            error=f"{path.name}, line {line} ({row['photo'].strip()}): {exc}"))
    return jobs


def read_inputs(inputs, options: Mapping[str, Any] | None = None, exclude: Path | None = None) -> list[Job]:
    """The jobs for ``inputs``: a folder of photos (searched recursively), a CSV list, or paths of photos.
    ``options`` (of :data:`basrelief.options.OPTIONS`) are every photo's; a CSV row may change them."""
    options = dict(options or {})
    if isinstance(inputs, (str, os.PathLike)):
        src = Path(inputs)
        if src.is_dir():
            photos = scan_folder(src, exclude)
            if not photos:
                raise InputError(f"{src}: no photos there ({', '.join(IMAGE_SUFFIXES)})")
            roots = [src] * len(photos)
        elif src.suffix.lower() == ".csv" and src.is_file():
            jobs = read_csv(src, options)
            if not jobs:
                raise InputError(f"{src}: the photo list names no photos")
            return jobs
        elif not src.exists():
            raise InputError(f"{src}: no such folder or photo list")
        else:
            raise InputError(f"{src}: batch takes a folder of photos or a .csv list of them")
    else:
        photos = [Path(p) for p in inputs]
        if not photos:
            raise InputError("no photos given")
        parents = [str(p.absolute().parent) for p in photos]
        roots = [Path(os.path.commonpath(parents))] * len(photos)
        photos = [p.absolute() for p in photos]
    names = output_names(photos, roots)
    run = run_config(options)
    return [Job(photo=p.absolute(), name=n, run=run) for p, n in zip(photos, names)]


# ---------------------------------------------------------------------------- completion and one photo

def effective_config(job: Job) -> dict:
    """Everything that decides a photo's outputs (besides the photo): what the completion record hashes."""
    return job.run.to_dict()


def config_hash(effective: dict) -> str:
    """sha256 of the config's canonical JSON (sorted keys, no spaces)."""
    text = json.dumps(effective, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _read_record(folder: Path) -> dict | None:
    try:
        rec = json.loads((folder / DONE).read_text())
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) else None


def completed(job: Job, out_dir: Path, chash: str) -> dict | None:
    """The completion record if this photo, with this config, was already made and its files are all there."""
    folder = Path(out_dir) / job.name
    rec = _read_record(folder)
    if rec is None or rec.get("config_hash") != chash or job.error:
        return None
    if not all((folder / f).is_file() for f in rec.get("files", [])):
        return None
    try:
        return rec if rec.get("sha256") == file_sha256(job.photo) else None
    except OSError:
        return None


def changed_options(before: Mapping[str, Any], now: Mapping[str, Any], prefix: str = "") -> list[str]:
    """The settings that differ between two effective configs (:func:`effective_config`), as
    ``"pipeline.method fused -> sfs"``, in a stable order."""
    out = []
    for key in sorted(set(before) | set(now)):
        a, b = before.get(key), now.get(key)
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            out += changed_options(a, b, f"{prefix}{key}.")
        elif a != b and not (isinstance(a, list) and isinstance(b, tuple) and a == list(b)):
            out.append(f"{prefix}{key} {_shown(a)} -> {_shown(b)}")
    return out


def _shown(value) -> str:
    return "none" if value is None else json.dumps(value, default=str) if isinstance(value, (list, tuple, dict)) \
        else str(value)


def replaced_note(job: Job, out_dir: Path, chash: str) -> str | None:
    """When a photo's folder holds an earlier run made with other options, the line that says it is replaced and
    what changed; None when there is no earlier run or its options were these."""
    rec = _read_record(Path(out_dir) / job.name)
    if rec is None or rec.get("config_hash") == chash or not isinstance(rec.get("config"), dict):
        return None
    changes = changed_options(rec["config"], json.loads(json.dumps(effective_config(job), default=str)))
    shown = "; ".join(changes[:4]) + (f"; and {len(changes) - 4} more" if len(changes) > 4 else "")
    return f"{job.name}: replaces the earlier run's folder, made with other options ({shown or 'another version'})"


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return ""


def _address_host(address: str) -> str:
    """The machine part of a worker's address (``tcp://10.0.0.5:40123`` -> ``10.0.0.5``)."""
    from distributed.comm import get_address_host

    return get_address_host(address)


_PREPARED: int | None = None  # the cores this worker process was prepared for (prepare_worker)


def prepare_worker(cores: int) -> None:
    """Ready this process to make photo after photo: malloc as a long-running maker needs it (keep_freed_memory),
    and its reliefs held to ``cores`` cores (:func:`basrelief.core.concurrency.share_cores`), so that the workers
    beside it on the machine keep theirs. Done once per process (again only when ``cores`` changes); the models
    and the template's assets, loaded on first use and cached by the stages, then stay for every later task."""
    global _PREPARED
    if _PREPARED == cores:
        return
    from .core.concurrency import keep_freed_memory, share_cores

    keep_freed_memory()
    share_cores(cores)
    _PREPARED = cores


def _host() -> str:
    import socket

    return socket.gethostname()


def check_visible(photo: Path, out_dir: Path) -> None:
    """Refuse, naming this machine, a photo or output folder this worker cannot see: on a cluster the photos and
    ``OUT/`` must be on a file system every worker sees at the paths the batch was given."""
    shared = ("on a cluster, the photos and the output folder must be on a file system every worker sees, "
              "at the same paths as where the batch was started")
    if not out_dir.is_dir():
        raise OutputError(f"{out_dir}: the output folder is not there on the worker's machine ({_host()}); {shared}")
    if not photo.is_file():
        raise InputError(f"{photo}: no such file on the worker's machine ({_host()}); {shared}")
    if not os.access(photo, os.R_OK):
        raise InputError(f"{photo}: the worker on {_host()} may not read it (permissions); {shared}")


def run_job(job: Job, out_dir: str, chash: str, cores: int | Mapping[str, int] = 1) -> dict:
    """The task: make one photo's folder, then its completion record. Never raises for a bad photo: the
    failure and its reason come back in the result. ``cores``: how many cores each relief may use, or that
    per worker host (:func:`task_cores`; a host not named: 1)."""
    from .core.concurrency import parts_own_the_cores
    from .outputs import make_folder

    address = _worker_address()
    prepare_worker(cores if isinstance(cores, int) else cores.get(_address_host(address) if address else "", 1))
    t0 = time.perf_counter()
    folder = Path(out_dir) / job.name
    res = PhotoResult(name=job.name, photo=str(job.photo), status="ok", output=str(folder), config_hash=chash,
                      worker=address)
    try:
        if job.error:
            raise ConfigError(job.error)
        check_visible(job.photo, Path(out_dir))
        previous = _read_record(folder)
        # The old record goes first: from here until the new one is written the folder counts as unfinished.
        if folder.is_dir():
            (folder / DONE).unlink(missing_ok=True)
        with parts_own_the_cores():
            made = make_folder(job.photo, job.run, folder)
        res.sha256 = file_sha256(job.photo)
        names = sorted(f.name for f in made.files)
        for stale in set((previous or {}).get("files", [])) - set(names) - {DONE}:
            (folder / stale).unlink(missing_ok=True)  # e.g. relief.stl of a run that had the mesh, this one not
        res.warnings = "; ".join(made.relief.warnings)
        res.seconds = round(time.perf_counter() - t0, 3)
        write_json(folder / DONE, {
            "photo": str(job.photo), "sha256": res.sha256, "config_hash": chash,
            "config": effective_config(job), "files": names, "seconds": res.seconds,
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "basrelief_version": __version__,
        })
    except Exception as exc:  # noqa: BLE001 - any failure belongs to this photo, not to the batch
        res.status, res.error = "failed", type(exc).__name__
        res.reason = str(exc) if isinstance(exc, BasReliefError) else f"{type(exc).__name__}: {exc}"
        res.seconds = round(time.perf_counter() - t0, 3)
    return asdict(res)


# ------------------------------------------------------------------------------------------ the cluster

def default_workers() -> int:
    """One single-threaded worker process per core this process may use: the numpy/OpenCV work is CPU-bound."""
    from .core.concurrency import machine_cores

    return machine_cores()


def task_cores(client) -> dict[str, int]:
    """The cores each relief may use on each machine of the cluster: the machine's cores shared among the tasks
    its workers run at once (their threads), at least one. A LocalCluster of one worker on 2 cores gives its
    reliefs both; of two workers, one each; a worker of 8 threads on 8 cores, one per relief."""
    from .core.concurrency import machine_cores

    threads: dict[str, int] = {}
    for address, info in client.scheduler_info(n_workers=-1).get("workers", {}).items():
        host = _address_host(address)
        threads[host] = threads.get(host, 0) + int(info.get("nthreads", 1))
    have = {_address_host(a): n for a, n in client.run(machine_cores).items()}
    return {host: max(1, have.get(host, 1) // max(1, n)) for host, n in threads.items()}


def _has_bokeh() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _connect(scheduler, workers: int | None, n_jobs: int):
    """(client, cluster or None, close?) for a scheduler address, an existing Client, or a new LocalCluster."""
    from distributed import Client, LocalCluster

    if isinstance(scheduler, Client):
        if workers:
            scheduler.wait_for_workers(workers)
        return scheduler, None, False
    if scheduler:
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot reach the Dask scheduler at {scheduler} ({exc})") from None
        if workers:
            client.wait_for_workers(workers)
        return client, None, True
    import dask

    n = max(1, min(workers or default_workers(), n_jobs))
    start = _worker_start()
    with warnings.catch_warnings(), dask.config.set({"distributed.worker.multiprocessing-method": start}):
        # A busy 8787 moves the dashboard to a free port; the address printed is the one that holds.
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        # Without bokeh there is no dashboard, only the scheduler's small HTTP server: any free port will do.
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=":8787" if _has_bokeh() else ":0", silence_logs=logging.ERROR)
    return Client(cluster), cluster, True


# What a local worker imports before its first photo. Spawned, every worker would import them itself, each paying
# the same seconds of CPU; multiprocessing's fork server imports them once and forks every worker (and any that
# replaces a dead one) with them loaded. Only modules: nothing that starts a thread or loads a model, which a fork
# would not carry over whole.
WORKER_PRELOAD = ("distributed", "basrelief.batch", "basrelief.outputs", "basrelief.relief.frontend", "basrelief.shape",
                  "basrelief.face.align", "basrelief.face.segment", "basrelief.mapping", "basrelief.export")


def _worker_start() -> str:
    """How the local workers start: forked from a fork server that has imported :data:`WORKER_PRELOAD`, where the
    system has one (Linux, macOS); else spawned, Dask's default."""
    import multiprocessing

    from distributed.utils import get_mp_context

    if "forkserver" not in multiprocessing.get_all_start_methods():
        return "spawn"
    import dask

    with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
        ctx = get_mp_context()  # Dask sets its own preload list on its first call; ours replaces it
    ctx.set_forkserver_preload(list(WORKER_PRELOAD))
    return "forkserver"


def _dashboard(client) -> str | None:
    """The dashboard's address, when the scheduler runs one (it needs bokeh)."""
    try:
        # The scheduler always serves HTTP on its "dashboard" port; the pages are there only with bokeh.
        if "dashboard" not in client.scheduler_info().get("services", {}) or not client.run_on_scheduler(_has_bokeh):
            return None
        return client.dashboard_link
    except Exception:  # noqa: BLE001 - a missing dashboard is never a reason to stop
        return None


def _bar(total: int, initial: int):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="photo", file=sys.stderr, dynamic_ncols=True, smoothing=0.1)


def _run_on_cluster(client, jobs: list[Job], out: Path, retries: int, hashes: dict[str, str],
                    record: Callable[[PhotoResult], None]) -> None:
    from distributed import as_completed

    cores = task_cores(client)
    token = uuid.uuid4().hex[:8]
    pending: dict = {}
    queue = as_completed()

    def submit(i: int, attempt: int) -> None:
        job = jobs[i]
        fut = client.submit(run_job, job, str(out), hashes[job.name], cores, key=f"basrelief-{token}-{i}-{attempt}",
                            pure=False)
        pending[fut.key] = (i, attempt)
        queue.add(fut)

    for i in range(len(jobs)):
        submit(i, 1)
    for fut in queue:
        i, attempt = pending.pop(fut.key)
        try:
            res = PhotoResult(**fut.result())
            res.attempts = attempt
        except Exception as exc:  # noqa: BLE001 - KilledWorker, or the task could not even run there
            if attempt <= retries:
                submit(i, attempt + 1)
                continue
            job = jobs[i]
            res = PhotoResult(name=job.name, photo=str(job.photo), status="failed", output=str(out / job.name),
                              error=type(exc).__name__, config_hash=hashes[job.name], attempts=attempt,
                              reason=f"its worker died or failed {attempt} times ({exc}); "
                                     f"the photo may be too large for a worker's memory")
        finally:
            fut.release()
        record(res)


def _sweep_temporaries(out: Path, names: list[str]) -> None:
    """Remove what killed workers left: the temporary folders and files of imageio.atomic_dir/atomic_path
    (``.NAME.*.part`` beside a folder, ``.FILE.*.part*`` inside it). Called once no task of these names runs:
    the finished folders themselves are whole, because they only ever appear by a rename."""
    for name in names:
        for tmp in out.glob(f"{glob.escape('.' + name)}.*.part"):
            shutil.rmtree(tmp, ignore_errors=True)
        if (out / name).is_dir():
            for tmp in (out / name).glob(".*.part*"):
                if tmp.is_dir():
                    shutil.rmtree(tmp, ignore_errors=True)
                else:
                    tmp.unlink(missing_ok=True)


def _output_folder(out: Path) -> Path:
    """``out`` made if need be, as an absolute path; an output that cannot be written is an OutputError."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out}: cannot write there ({exc.strerror or exc})") from None
    return out.absolute()


def _plan(jobs: list[Job], out: Path, hashes: dict[str, str], redo: bool):
    """``(results, todo, replaced)``: the skipped photos' results by name (their completion record matches),
    the jobs still to make, and for those whose folder holds an earlier run with other options, what changed."""
    results: dict[str, PhotoResult] = {}
    todo: list[Job] = []
    replaced: dict[str, str] = {}  # name -> what changed since the run its folder holds
    for job in jobs:
        rec = None if redo else completed(job, out, hashes[job.name])
        if rec is None:
            todo.append(job)
            note = None if job.error else replaced_note(job, out, hashes[job.name])
            if note:
                replaced[job.name] = note
        else:
            results[job.name] = PhotoResult(name=job.name, photo=str(job.photo), status="skipped", output=str(out / job.name),
                                            reason="already made from this photo with this config (done.json)",
                                            sha256=rec["sha256"], config_hash=hashes[job.name])
    return results, todo, replaced


class _Recorder:
    """Where each photo's result goes as it comes: the results by name, the progress bar (``bar``, set once the
    cluster is up and its lines are printed, so that no line is printed inside it) and the caller's callback."""

    def __init__(self, results: dict[str, PhotoResult], replaced: dict[str, str], total: int, progress):
        self.results, self.replaced, self.total = results, replaced, total
        self.show = progress is True
        self.callback = progress if callable(progress) else None
        self.bar = None

    def __call__(self, res: PhotoResult) -> None:
        if res.name in self.replaced and res.status == "ok":
            res.reason = self.replaced[res.name]
            if self.show:
                self.bar.write(self.replaced[res.name], file=sys.stderr)
        self.results[res.name] = res
        if self.bar is not None:
            self.bar.set_postfix({s: sum(r.status == s for r in self.results.values())
                                  for s in ("ok", "failed", "skipped")}, refresh=False)
            self.bar.update(1)
        if self.callback is not None:
            self.callback(res, len(self.results), self.total)

    def skipped(self, jobs: list[Job]) -> None:
        """Tell the callback about the photos already made, in input order, before any is made."""
        if self.callback is not None:
            for n, job in enumerate([j for j in jobs if j.name in self.results], 1):
                self.callback(self.results[job.name], n, self.total)


def _describe_cluster(summary: BatchSummary, client, show: bool) -> None:
    """The cluster's scheduler, workers and dashboard in the summary (and the dashboard's address on stderr)."""
    summary.scheduler = client.scheduler_info().get("address")
    summary.workers = len(client.scheduler_info().get("workers", {}))
    summary.dashboard = _dashboard(client)
    if show:
        print(f"dashboard: {summary.dashboard}" if summary.dashboard else
              "no dashboard (install bokeh for one)", file=sys.stderr, flush=True)


def _finish(summary: BatchSummary, jobs: list[Job], results: dict[str, PhotoResult], t0: float) -> None:
    """The summary completed and written: every photo without a result (the batch stopped) recorded as not made."""
    for job in jobs:
        if job.name not in results:
            results[job.name] = PhotoResult(name=job.name, photo=str(job.photo), status="failed",
                                            output=str(summary.out_dir / job.name), error="Interrupted",
                                            reason="not made: the batch stopped before this photo finished")
    summary.results = [results[j.name] for j in jobs]
    summary.seconds = round(time.perf_counter() - t0, 3)
    write_summary(summary)


def batch(inputs, out_dir, options: Mapping[str, Any] | None = None, scheduler=None, workers: int | None = None,
          progress: bool | Callable[[PhotoResult, int, int], None] = True, *,
          retries: int = RETRIES, redo: bool = False) -> BatchSummary:
    """Make the bas-relief of every photo in ``inputs`` into ``out_dir/<name>/``, on a Dask cluster.

    Parameters
    ----------
    inputs : a folder of photos (searched recursively), a CSV list (:data:`CSV_COLUMNS`) or paths of photos.
    out_dir : the output folder: one folder per photo, ``summary.csv`` and ``summary.json``.
    options : every photo's options, names of :data:`basrelief.options.OPTIONS` (a CSV row may change some).
    scheduler : a running cluster's scheduler address (``tcp://host:8786``) or a ``distributed.Client``;
        None starts a ``LocalCluster`` of ``workers`` single-threaded processes (default: one per core).
        With a scheduler, ``workers`` means: wait until that many workers have joined.
    progress : True: a progress bar on stderr (and the dashboard's address); False: silent; a callable:
        called as ``progress(result, done, total)`` after each photo.
    retries : how often a photo whose worker died is resubmitted.
    redo : make every photo again, ignoring the completion records.

    Photos already made with the same config (their completion record matches) are skipped. A failing
    photo is recorded in the summary and the batch goes on; nothing raises for one photo.
    """
    check(isinstance(retries, int) and 0 <= retries <= 100, f"retries must be 0 to 100, got {retries!r}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: is a file, the output must be a folder")
    jobs = read_inputs(inputs, options, exclude=out)
    out = _output_folder(out)
    started, t0 = time.strftime("%Y-%m-%dT%H:%M:%S%z"), time.perf_counter()
    hashes = {j.name: config_hash(effective_config(j)) for j in jobs}
    results, todo, replaced = _plan(jobs, out, hashes, redo)
    record = _Recorder(results, replaced, len(jobs), progress)
    record.skipped(jobs)
    summary = BatchSummary(out_dir=out, results=[], seconds=0.0, scheduler=None, started=started)
    client = cluster = None
    close = False
    try:
        if todo:
            client, cluster, close = _connect(scheduler, workers, len(todo))
            _describe_cluster(summary, client, progress is True)
        if progress is True:
            record.bar = _bar(len(jobs), len(results))
        if todo:
            _run_on_cluster(client, todo, out, retries, hashes, record)
            _sweep_temporaries(out, [j.name for j in todo])
    finally:
        if record.bar is not None:
            record.bar.close()
        _finish(summary, jobs, results, t0)
        if close:
            client.close()
        if cluster is not None:
            cluster.close()
    return summary


def write_summary(summary: BatchSummary) -> None:
    """``summary.csv`` (one row per photo) and ``summary.json`` (the same, with the batch's totals)."""
    rows = [asdict(r) for r in summary.results]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(SUMMARY_FIELDS), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    with atomic_path(summary.out_dir / "summary.csv") as tmp:
        tmp.write_text(buf.getvalue(), encoding="utf-8")
    write_json(summary.out_dir / "summary.json", {
        "basrelief_version": __version__, "started": summary.started, "seconds": summary.seconds,
        "scheduler": summary.scheduler, "workers": summary.workers, "dashboard": summary.dashboard,
        "counts": summary.counts, "photos_per_minute": round(summary.photos_per_minute, 2), "photos": rows,
    })
