"""A bounded load test of ``basrelief serve`` on 127.0.0.1: 50 uploads at once against 1 worker and a queue of 4.

Every request must get either an accepted job that finishes or a clean 503 with Retry-After; the
server must stay up and its memory bounded. The figures are printed (run with ``-s`` to see them).
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from conftest import ASTRONAUT

httpx = pytest.importorskip("httpx")
psutil = pytest.importorskip("psutil")
pytest.importorskip("uvicorn")

pytestmark = pytest.mark.slow  # fifty uploads against a real server

REQUESTS, WORKERS, QUEUE = 50, 1, 4
SIZE = "235x281"  # a third of the paper's working size: the queue is under test here, not the relief
RSS_LIMIT_MB = 2500  # generous: the pipeline at 351x421 needs a few hundred MB; a leak per request would show


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def server(tmp_path):
    port = free_port()
    cmd = [sys.executable, "-m", "basrelief.cli", "serve", "--quiet", "--host", "127.0.0.1", "--port", str(port),
           "--workers", str(WORKERS), "--queue", str(QUEUE), "--timeout", "120", "--workdir", str(tmp_path / "work")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    base = f"http://127.0.0.1:{port}"
    t0 = time.monotonic()
    while True:
        assert proc.poll() is None, proc.stdout.read().decode()
        try:
            if httpx.get(base + "/api/health", timeout=1).status_code == 200:
                break
        except httpx.TransportError:
            pass
        assert time.monotonic() - t0 < 30, "the server did not start"
        time.sleep(0.1)
    yield base, proc
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()


def test_fifty_uploads_against_a_queue_of_four(server):
    base, proc = server
    ps = psutil.Process(proc.pid)
    rss_before = ps.memory_info().rss
    peak = [rss_before]
    stop = threading.Event()

    def sample():
        while not stop.wait(0.05):
            try:
                peak[0] = max(peak[0], ps.memory_info().rss)
            except psutil.Error:
                return

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    photo = ASTRONAUT.read_bytes()
    barrier = threading.Barrier(REQUESTS)

    def upload(i):
        with httpx.Client(base_url=base, timeout=30) as c:
            barrier.wait(10)
            r = c.post("/api/jobs", files={"photo": (f"a{i}.png", photo, "image/png")}, data={"frame_size": SIZE})
            return r.status_code, r.headers.get("retry-after"), (r.json().get("id") if r.status_code == 202 else None)

    t0 = time.monotonic()
    with ThreadPoolExecutor(REQUESTS) as pool:
        answers = list(pool.map(upload, range(REQUESTS)))
    t_answers = time.monotonic() - t0
    codes = [a[0] for a in answers]
    accepted = [a[2] for a in answers if a[0] == 202]
    refused = [a for a in answers if a[0] == 503]
    assert len(accepted) + len(refused) == REQUESTS, codes  # nothing but a job or a clean 503
    assert WORKERS + QUEUE <= len(accepted) < REQUESTS, codes  # the queue filled, and then refused
    assert all(a[1] and int(a[1]) >= 1 for a in refused)

    statuses = {}
    with httpx.Client(base_url=base, timeout=10) as c:
        while len(statuses) < len(accepted) and time.monotonic() - t0 < 120:
            for job_id in accepted:
                if job_id not in statuses:
                    s = c.get(f"/api/jobs/{job_id}").json()
                    if s["status"] in ("done", "failed"):
                        statuses[job_id] = s
            time.sleep(0.2)
        t_all = time.monotonic() - t0
        # A job is done before its stage sheet is drawn, and its worker is admitted until the sheet is written.
        health = c.get("/api/health").json()
        while health["admitted"] and time.monotonic() - t0 < 130:
            time.sleep(0.1)
            health = c.get("/api/health").json()
        after = c.post("/api/jobs", files={"photo": ("late.png", photo, "image/png")}, data={"frame_size": SIZE})
    stop.set()
    sampler.join(1)
    rss_after = ps.memory_info().rss
    figures = {"requests": REQUESTS, "accepted": len(accepted), "refused_503": len(refused),
               "completed": sum(s["status"] == "done" for s in statuses.values()),
               "answers_s": round(t_answers, 2), "all_done_s": round(t_all, 2),
               "rss_before_mb": round(rss_before / 2**20), "rss_peak_mb": round(peak[0] / 2**20),
               "rss_after_mb": round(rss_after / 2**20)}
    print("\nweb load:", json.dumps(figures))
    assert proc.poll() is None, "the server died"
    assert figures["completed"] == len(accepted), statuses
    assert health["admitted"] == 0 and health["done"] == len(accepted)
    assert after.status_code == 202  # it takes work again once the queue drained
    assert peak[0] / 2**20 < RSS_LIMIT_MB, figures
