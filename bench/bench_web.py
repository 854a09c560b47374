"""The web app's wait, as a person at the page has it: upload to a finished job, the viewer's solid, each download.

    .venv/bin/python bench/bench_web.py [--size 701x841] [--runs 3] [--shape rectangle] [--json PATH]

A real server (uvicorn on 127.0.0.1, one worker) and a real HTTP client. Each run uploads the bundled
astronaut and times: the job from the POST to ``done`` (what the page's "made in" shows is the job's own
``elapsed_s``, printed beside it); the viewer's preview solid (built in the job, ``viewer_s``) and its
compressed size on the wire; and the first request of each converted download (3MF, OBJ, PLY, GLB, made
from the job's STL on demand). Medians over the runs; the 1-min load average is printed (the machine is shared).
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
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


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="701x841", help="working resolution WxH (default the paper's 701x841)")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--shape", default="rectangle", choices=("rectangle", "ellipse", "coin"))
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "src"))
    import httpx

    with tempfile.TemporaryDirectory() as work:
        app, srv, base = serve(work)
        try:
            with httpx.Client(base_url=base, timeout=600) as client:
                one_run(client, "235x281", args.shape)  # warm-up: models loaded, caches filled
                runs = [one_run(client, args.size, args.shape) for _ in range(args.runs)]
        finally:
            srv.should_exit = True
            app.state.jobs.close()
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    load = os.getloadavg()[0]
    print(f"web job at {args.size} ({args.shape}), median of {args.runs}, 1-min load {load:.2f}:")
    print(f"  upload to done       {med['job_s']:.2f} s   (the job's own elapsed_s {med['elapsed_s']:.2f} s)")
    print(f"  viewer's solid       {med['viewer_s']:.3f} s to build, {med['preview_mb']:.2f} MB on the wire, "
          f"{med['preview_get_s']:.3f} s to fetch")
    print(f"  STL                  {med['stl_mb']:.1f} MB, {med['triangles']:,.0f} triangles")
    print("  first download       " + ", ".join(f"{f.upper()} {med[f + '_s']:.2f} s" for f in CONVERTED))
    rows = [stagejson.row("web job (upload to done)", [r["job_s"] for r in runs], args.size,
                          f"{args.shape}; STL {med['stl_mb']:.1f} MB"),
            stagejson.row("web viewer solid", [r["viewer_s"] for r in runs], args.size,
                          f"{med['preview_mb']:.2f} MB compressed"),
            *[stagejson.row(f"web {f.upper()} from the STL", [r[f + "_s"] for r in runs], args.size)
              for f in CONVERTED]]
    stagejson.write(args.json, rows)


if __name__ == "__main__":
    main()
