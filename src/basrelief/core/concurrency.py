"""Independent parts of one relief, made side by side on the machine's cores.

A relief's stages are mostly numpy, OpenCV and SciPy calls on whole images, which release the GIL, so plain
threads overlap them without copying an array: the NPR abstraction beside the template's fit and render, the
prior's compression beside the relighting and the mapping, one light's network or shape from shading beside
another's (bench/bench_pipeline.py times the stages at 701x841). Threads are made per call and never
shared, so a part that itself runs parts side by side cannot wait on a pool it fills.
"""

from __future__ import annotations

import contextlib
import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Callable, Iterator, TypeVar

T = TypeVar("T")

FFT_WORKERS = 2  # scipy.fft threads of one transform; the machines this runs on have few cores and many users


def machine_cores() -> int:
    """The cores this process may run on (its CPU affinity)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def cores() -> int:
    """The cores a relief made in this process may use: the machine's, or this process's share of them
    (:func:`share_cores`)."""
    return machine_cores() if _SHARE is None else max(1, min(machine_cores(), _SHARE))


def share_cores(n: int) -> None:
    """Let every relief this process makes use at most ``n`` cores: its parts side by side, OpenCV's threads and
    BLAS's. For a process that is one of several making reliefs on one machine (a batch's workers): without it
    each would run a thread per core for its parts, OpenCV and BLAS, and the processes would take the cores from
    each other. Process-wide and lasting; a later call replaces it."""
    global _SHARE
    import cv2
    from threadpoolctl import threadpool_limits

    _SHARE = max(1, int(n))
    cv2.setNumThreads(_SHARE)
    threadpool_limits(limits=_SHARE)  # not restored: the limit is this process's from now on


def together(*calls: Callable[[], T]) -> list[T]:
    """Run zero-argument ``calls`` side by side and return their results in order; the last runs in this
    thread. An exception in any of them is raised here once all have ended. On one core they run in turn."""
    if len(calls) <= 1 or cores() == 1:
        return [call() for call in calls]
    with ThreadPoolExecutor(len(calls) - 1, thread_name_prefix="basrelief-part") as pool:
        futures = [pool.submit(call) for call in calls[:-1]]
        last = calls[-1]()
        return [f.result() for f in futures] + [last]


def beside(call: Callable[[], T]) -> Future:
    """Start ``call`` in a thread of its own and return its future: ``.result()`` waits for it (and raises what
    it raised). On one core it runs here and now."""
    if cores() == 1:
        done: Future = Future()
        try:
            done.set_result(call())
        except BaseException as exc:  # the caller meets it at .result(), as with a thread
            done.set_exception(exc)
        return done
    pool = ThreadPoolExecutor(1, thread_name_prefix="basrelief-beside")
    future = pool.submit(call)
    pool.shutdown(wait=False)  # the thread ends with its call
    return future


@contextlib.contextmanager
def parts_own_the_cores() -> Iterator[None]:
    """Keep BLAS to one thread while a relief's parts run side by side: its matmuls here are small (a pixel's
    features by a hidden layer, 3x3 light bases), and its threads, each spinning on a core between calls, take
    cycles from the parts (bench/README.md, "Tuning record": BLAS threads). The doors
    hold it around their reliefs (``basrelief make``, a batch worker's task, a web job); ``make_relief`` itself leaves
    the caller's thread settings as they are. The limit is the process's: with
    several reliefs at once (the web page's workers) the first sets it and the last one out restores it. It is
    set from the calling thread; where threadpoolctl's setting does not reach the parts' threads (seen with three
    OpenBLAS copies loaded), they keep theirs: a cost in speed only.

    threadpoolctl limits the libraries loaded when it is called, so every BLAS a relief calls is loaded first
    (:func:`_load_blas`): a door that enters here before its first relief (``basrelief make``) would otherwise leave
    SciPy's own OpenBLAS, loaded inside the relief, at a thread per core, its idle thread spinning beside the parts
    (8 % of a relief's CPU, bench/README.md, "Speed (issue 30), stop 40")."""
    global _HOLDERS, _LIMIT
    with _LIMIT_LOCK:
        if _HOLDERS == 0:
            from threadpoolctl import threadpool_limits

            _load_blas()
            _LIMIT = threadpool_limits(limits=1, user_api="blas")
        _HOLDERS += 1
    try:
        yield
    finally:
        with _LIMIT_LOCK:
            _HOLDERS -= 1
            if _HOLDERS == 0:
                _LIMIT.restore_original_limits()
                _LIMIT = None


def _load_blas() -> None:
    """Load each BLAS a relief calls: NumPy's, SciPy's (a copy of its own, loaded with ``scipy.linalg``) and
    OpenCV's (bundled with its wheel)."""
    import importlib

    for name in ("numpy", "scipy.linalg", "cv2"):
        importlib.import_module(name)


# Dask starts its workers with MALLOC_TRIM_THRESHOLD_=65536, so that freed memory goes back to the system at once.
# Setting it also stops glibc from raising its mmap threshold, and every array over 128 KiB is then mapped afresh,
# its pages faulted in and zeroed on first touch, and unmapped when freed: a relief costs several times the CPU it
# costs in a plain process (bench/README.md, issue 30's notes). A worker instead serves arrays below
# MALLOC_MMAP_THRESHOLD (glibc's own ceiling for its moving threshold) from memory it keeps, and gives back the
# top of its heap only past MALLOC_TRIM_THRESHOLD: a little more memory held between photos.
MALLOC_MMAP_THRESHOLD = 32 * 2**20
MALLOC_TRIM_THRESHOLD = 256 * 2**20
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # mallopt's parameters (glibc's malloc.h)


def keep_freed_memory() -> bool:
    """Set this process's glibc malloc thresholds as above; False where the C library has no ``mallopt``. For a
    process that makes reliefs and does little else, for good: the doors (``basrelief make``, the page's server, a
    batch's workers), never ``make_relief`` itself. In a plain process too, glibc's own moving threshold maps a
    relief's larger temporaries afresh and trims its heap's top: these thresholds took 0.958 of a relief's CPU and
    0.944 of its wall there (bench/README.md, "Speed (issue 30), stop 40")."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError, TypeError):  # not glibc (macOS, Windows): nothing to undo there
        return False
    mapped = mallopt(_M_MMAP_THRESHOLD, MALLOC_MMAP_THRESHOLD)
    return bool(mapped) and bool(mallopt(_M_TRIM_THRESHOLD, MALLOC_TRIM_THRESHOLD))


_SHARE: int | None = None  # share_cores's limit; None: the machine's cores
_LIMIT_LOCK = threading.Lock()
_HOLDERS = 0
_LIMIT = None
