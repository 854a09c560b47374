"""The web app's wait, as a person at the page has it: upload to a finished job, the viewer's solid, each download.

    .venv/bin/python bench/bench_web.py [--size 701x841] [--runs 3] [--shape rectangle] [--json PATH]

A real server (uvicorn on 127.0.0.1, one worker) and a real HTTP client. Each run uploads the bundled
astronaut and times: the job from the POST to ``done`` (what the page's "made in" shows is the job's own
``elapsed_s``, printed beside it); the viewer's preview solid (built in the job, ``viewer_s``) and its
compressed size on the wire; and the first request of each converted download (3MF, OBJ, PLY, GLB, made
from the job's STL on demand). Medians over the runs; the 1-min load average is printed (the machine is shared).

Beside the page, as issue 30 compares them: ``basrelief make`` of the same photo with the same frame and shape, a
fresh process each run as a user runs it (imports, model loading, the relief, the mesh and the stage sheet, all
files written); and, with ``--page`` (Chromium at /usr/bin/chromium through Playwright), the page's own wait: from
navigating to the form's choices being there, and to the 3D viewer being ready.
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import stagejson  # bench/: the --json rows

ROOT = Path(__file__).resolve().parent.parent
ASTRONAUT = ROOT / "src" / "basrelief" / "assets" / "photos" / "astronaut.png"
CONVERTED = ("3mf", "obj", "ply", "glb")


def serve(workdir: str):
    import uvicorn

    from basrelief.web.app import create_app
    from basrelief.web.jobs import ServeConfig

    app = create_app(ServeConfig(workdir=workdir))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    srv = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    threading.Thread(target=srv.run, daemon=True).start()
    while not srv.started:
        time.sleep(0.05)
    return app, srv, f"http://127.0.0.1:{port}"


def one_run(client, size: str, shape: str) -> dict:
    t0 = time.perf_counter()
    r = client.post("/api/jobs", files={"photo": ("astronaut.png", ASTRONAUT.read_bytes(), "image/png")},
                    data={"frame_size": size, "shape": shape})
    r.raise_for_status()
    job = r.json()["id"]
    while True:
        s = client.get(f"/api/jobs/{job}").json()
        if s["status"] in ("done", "failed"):
            break
        time.sleep(0.05)
    wall = time.perf_counter() - t0
    if s["status"] != "done":
        raise SystemExit(f"the job failed: {s['error']}")
    t = time.perf_counter()
    with client.stream("GET", f"/api/jobs/{job}/files/preview.bin") as resp:
        wire = sum(len(chunk) for chunk in resp.iter_raw())
    preview_get = time.perf_counter() - t
    out = {"job_s": wall, "elapsed_s": s["elapsed_s"], "viewer_s": s["result"]["timings_s"]["viewer_s"],
           "preview_get_s": preview_get, "preview_mb": wire / 2**20, "stl_mb": s["mesh"]["bytes"] / 2**20,
           "triangles": s["mesh"]["triangles"]}
    for fmt in CONVERTED:
        t = time.perf_counter()
        client.get(f"/api/jobs/{job}/download/{fmt}").raise_for_status()
        out[f"{fmt}_s"] = time.perf_counter() - t
    client.delete(f"/api/jobs/{job}")
    return out


def make_run(size: str, shape: str) -> float:
    """``basrelief make`` of the astronaut in a fresh process, as a user runs it: seconds to its exit."""
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "basrelief.cli", "make", str(ASTRONAUT), "-o", out, "-q",
                        "--frame-size", size, "--shape", shape], check=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
        return time.perf_counter() - t0


def page_runs(base: str, runs: int) -> list[dict]:
    """The page in Chromium: seconds from navigating to the form's choices, and to the viewer's being ready."""
    from playwright.sync_api import sync_playwright

    out = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=["--headless", "--no-sandbox",
                                                                                 "--disable-gpu"])
        try:
            for _ in range(runs + 1):  # the first warms the browser's cache, as a returning visitor's is
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                t0 = time.perf_counter()
                page.goto(base + "/", wait_until="commit")
                page.wait_for_selector("#methods input", state="attached", timeout=30_000)
                choices = time.perf_counter() - t0
                page.wait_for_function("window.basreliefViewer !== undefined", timeout=60_000)
                out.append({"choices_s": choices, "viewer_ready_s": time.perf_counter() - t0})
                page.close()
        finally:
            browser.close()
    return out[1:]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="701x841", help="working resolution WxH (default the paper's 701x841)")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--shape", default="rectangle", choices=("rectangle", "ellipse", "coin"))
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--page", action="store_true", help="also time the page itself in Chromium (Playwright)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "src"))
    import httpx

    with tempfile.TemporaryDirectory() as work:
        app, srv, base = serve(work)
        try:
            with httpx.Client(base_url=base, timeout=600) as client:
                one_run(client, "235x281", args.shape)  # warm-up: models loaded, caches filled
                runs = []
                for _ in range(args.runs):  # alternating with make, so that both see the machine's same moments
                    runs.append(one_run(client, args.size, args.shape))
                    runs[-1]["make_s"] = make_run(args.size, args.shape)
            pages = page_runs(base, args.runs) if args.page else []
        finally:
            srv.should_exit = True
            app.state.jobs.close()
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    load = os.getloadavg()[0]
    print(f"web job at {args.size} ({args.shape}), median of {args.runs}, 1-min load {load:.2f}:")
    print(f"  upload to done       {med['job_s']:.2f} s   (the job's own elapsed_s {med['elapsed_s']:.2f} s)")
    print(f"  basrelief make       {med['make_s']:.2f} s   (a fresh process, files written): the page takes "
          f"{med['job_s'] / med['make_s']:.2f}x")
    if pages:
        choices = statistics.median(p["choices_s"] for p in pages)
        ready = statistics.median(p["viewer_ready_s"] for p in pages)
        print(f"  the page             choices shown {choices:.2f} s after navigating, the viewer ready {ready:.2f} s")
    print(f"  viewer's solid       {med['viewer_s']:.3f} s to build, {med['preview_mb']:.2f} MB on the wire, "
          f"{med['preview_get_s']:.3f} s to fetch")
    print(f"  STL                  {med['stl_mb']:.1f} MB, {med['triangles']:,.0f} triangles")
    print("  first download       " + ", ".join(f"{f.upper()} {med[f + '_s']:.2f} s" for f in CONVERTED))
    rows = [stagejson.row("web job (upload to done)", [r["job_s"] for r in runs], args.size,
                          f"{args.shape}; STL {med['stl_mb']:.1f} MB"),
            stagejson.row("make, a fresh process (the same photo)", [r["make_s"] for r in runs], args.size,
                          f"{args.shape}; the page's upload to done {med['job_s'] / med['make_s']:.2f}x this"),
            *([stagejson.row("web page: the form's choices shown", [p["choices_s"] for p in pages], "page"),
               stagejson.row("web page: the 3D viewer ready", [p["viewer_ready_s"] for p in pages], "page")]
              if pages else []),
            stagejson.row("web viewer solid", [r["viewer_s"] for r in runs], args.size,
                          f"{med['preview_mb']:.2f} MB compressed"),
            *[stagejson.row(f"web {f.upper()} from the STL", [r[f + "_s"] for r in runs], args.size)
              for f in CONVERTED]]
    stagejson.write(args.json, rows)


if __name__ == "__main__":
    main()
