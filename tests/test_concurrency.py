"""The relief's parts side by side: the same relief as one after the other, errors that reach the caller, and a BLAS
limit that the process gets back, set by the doors and never by ``make_relief`` itself."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from basrelief.core import concurrency
from basrelief.core.concurrency import beside, parts_own_the_cores, together
from conftest import ASTRONAUT


def _blas_threads() -> list[int]:
    return list(_blas().values())


def _blas() -> dict[str, int]:
    """Each BLAS library loaded in the process (a relief's stages load more on their way) and its threads."""
    from threadpoolctl import threadpool_info

    return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


def test_together_keeps_the_order_and_raises_what_a_part_raised():
    assert together(lambda: 1, lambda: 2, lambda: 3) == [1, 2, 3]

    def broken():
        raise ValueError("part two failed")

    with pytest.raises(ValueError, match="part two failed"):
        together(lambda: 1, broken)
    with pytest.raises(ValueError, match="part two failed"):
        beside(broken).result()


def test_together_waits_for_every_part_before_it_raises_and_parts_of_parts_never_wait_for_a_thread(monkeypatch):
    monkeypatch.setattr(concurrency, "cores", lambda: 2)
    ended = threading.Event()

    def slow():
        ended.wait(0.2)
        ended.set()
        return "slow"

    def broken():
        raise ValueError("the last part failed")

    with pytest.raises(ValueError, match="the last part failed"):
        together(slow, broken)
    assert ended.is_set()  # raised only once the slow part had ended

    # Parts that run parts, deeper than two cores' worth: each call makes its own threads, so none waits for a free one.
    def nested(depth):
        return depth if depth == 0 else sum(together(lambda: nested(depth - 1), lambda: nested(depth - 1)))

    assert beside(lambda: nested(4)).result(timeout=30) == 0


def test_the_blas_limit_is_the_last_relief_outs_to_restore():
    concurrency._load_blas()  # as the limit does first: the libraries counted are those it holds
    before = _blas_threads()
    with parts_own_the_cores():
        with parts_own_the_cores():  # a second relief while the first runs
            assert _blas_threads() == [1] * len(before)
        assert _blas_threads() == [1] * len(before)  # the first still holds it
    assert _blas_threads() == before
    go = threading.Event()

    def first():
        with parts_own_the_cores():
            go.wait(5)  # still inside when the second one leaves

    def second():
        with parts_own_the_cores():
            pass
        go.set()

    together(first, second)  # overlapping from two threads, leaving in the other order
    assert _blas_threads() == before


@pytest.mark.slow
def test_a_library_caller_of_make_relief_keeps_its_own_blas_threads():
    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.relief.pipeline import make_relief

    before = _blas()
    seen = []
    make_relief(read_image(ASTRONAUT, colour=True), PipelineConfig(size=(201, 241)),
                progress=lambda name, done, total: seen.append(_blas()))
    after = _blas()
    assert before.items() <= after.items(), (before, after)
    assert seen and all(s.items() <= after.items() for s in seen), (after, seen)  # at every stage, as they were


def test_basrelief_make_holds_blas_to_one_thread_while_it_works_and_gives_it_back(tmp_path):
    """The door sets the limit: seen from a thread that watches the process's BLAS while ``make`` runs."""
    from basrelief import cli

    before = _blas()
    if max(before.values(), default=1) == 1:
        pytest.skip("BLAS runs one thread here anyway")
    seen, done = set(), threading.Event()

    def watch():
        while not done.is_set():
            seen.add(tuple(sorted(_blas().items())))
            done.wait(0.02)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        assert cli.main(["make", "--example", "-o", str(tmp_path / "out"), "--frame-size", "201x241", "-q",
                         "--no-mesh", "--no-sheet"]) == 0
    finally:
        done.set()
        watcher.join()
    assert any(all(n == 1 for _, n in s) for s in seen), seen
    after = _blas()
    assert before.items() <= after.items() and max(after.values()) > 1, (before, after)


def test_a_door_entered_before_any_relief_holds_every_blas_the_relief_loads_to_one_thread():
    """As ``basrelief make`` does, in a fresh process: the limit is set before the stages are imported, and SciPy's
    own OpenBLAS, which they load, is held too (threadpoolctl limits only the libraries loaded when it is called)."""
    import os
    import subprocess
    import sys

    probe = (
        "from basrelief.core.concurrency import parts_own_the_cores\n"
        "from threadpoolctl import threadpool_info\n"
        "with parts_own_the_cores():\n"
        "    import basrelief.relief.pipeline, scipy.sparse.linalg, scipy.linalg, cv2\n"
        "    print(sorted({i['filepath'].rsplit('/', 2)[-2]: i['num_threads'] for i in threadpool_info()\n"
        "                  if i['user_api'] == 'blas'}.items()))\n"
        "print(max(i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'))\n")
    # A fresh process with BLAS's own thread counts: Dask's workers, started by earlier tests, leave theirs set to 1
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                         env=env).stdout.split("\n")
    held, after = eval(out[0]), int(out[1])
    if after == 1:
        pytest.skip("BLAS runs one thread here anyway")
    assert len(held) >= 3 and all(n == 1 for _, n in held), held  # NumPy's, SciPy's and OpenCV's
    assert after > 1  # and given back


@pytest.mark.slow
def test_the_relief_made_side_by_side_is_the_relief_made_in_turn(monkeypatch):
    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.relief.pipeline import make_relief


    image = read_image(ASTRONAUT, colour=True)
    cfg = PipelineConfig(size=(351, 421))
    parallel = make_relief(image, cfg)
    monkeypatch.setattr(concurrency, "cores", lambda: 1)
    serial = make_relief(image, cfg)
    np.testing.assert_array_equal(parallel.heights, serial.heights)
    np.testing.assert_array_equal(parallel.mask, serial.mask)


def test_the_face_models_are_made_in_the_reliefs_own_thread_never_beside(monkeypatch):
    """Making a model's interpreter silences the process's stderr for a moment (the runtime prints an INFO line). Made
    in the thread that runs the person model beside the face's search, it swallowed the one error line of a photo with
    no face about half the time (tests/test_bad_inputs.py's noise case); the models are made where the relief runs."""
    import contextlib

    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.face import detect
    from basrelief.relief.pipeline import make_relief

    silenced_in = []
    plain = detect.native_stderr_silenced

    @contextlib.contextmanager
    def noted():
        silenced_in.append(threading.current_thread())
        with plain():
            yield

    monkeypatch.setattr(detect, "native_stderr_silenced", noted)
    detect._interpreter.cache_clear()  # made afresh by this relief
    try:
        make_relief(read_image(ASTRONAUT, colour=True), PipelineConfig(size=(281, 337)))
    finally:
        detect._interpreter.cache_clear()  # not kept with the noting wrapper's history
    assert silenced_in and all(t is threading.main_thread() for t in silenced_in)


def test_two_reliefs_side_by_side_share_the_face_models_one_run_at_a_time():
    """The page's jobs on several workers (``serve --workers 2``) run in threads of one process and share the models'
    interpreters. Two runs in one interpreter at once: the runtime refused the second ("There is at least 1 reference
    to internal data"), and that job failed. Each interpreter is now run under its own lock."""
    import skimage.data

    from basrelief.core.imageio import read_image
    from basrelief.face.segment import person_probability

    photos = [read_image(ASTRONAUT, colour=True), np.dstack([skimage.data.camera()] * 3).astype(np.float32) / 255]
    alone = [person_probability(p) for p in photos]
    wrong = []

    def runs(i):
        try:
            for _ in range(20):
                if not np.array_equal(person_probability(photos[i]), alone[i]):
                    wrong.append(f"photo {i} gave another probability")
        except Exception as exc:  # noqa: BLE001 - any failure is the test's finding
            wrong.append(f"photo {i}: {type(exc).__name__}: {exc}")

    threads = [threading.Thread(target=runs, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not wrong, wrong[:3]
