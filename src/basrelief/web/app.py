"""The web app: one page for people, the same JSON API for scripts (OpenAPI at ``/docs``).

A photo is checked while the request waits (size, that it is an image, its pixel count), so those
refusals are immediate status codes. Finding the face is part of the job: a photo without one makes the
relief of its main subject, or with ``require_face`` a job that fails with ``error_kind: "no_face"`` and a
message saying what to do, not an HTTP error.
"""

from __future__ import annotations

import asyncio
import json
import re
import threading
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Annotated, Literal

from fastapi import FastAPI, File, Form, HTTPException, Request, UploadFile
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, StreamingResponse
from fastapi.staticfiles import StaticFiles

from pydantic import BaseModel, Field, create_model

from ..core.errors import ConfigError, InputError
from ..core.imageio import MAX_PIXELS
from ..options import DESIGN_FIELDS, FORMER, OPTIONS, RunConfig, run_config, size_defaults
from ..outputs import STAGES
from ..variants import OUTLINES, REGIONS, SHAPE_METHODS
from ..version import __version__
from .jobs import Job, JobManager, JobSpec, QueueFull, Runner, ServeConfig, make_job_files

STATIC = Path(__file__).resolve().parent / "static"

# name in the URL -> (file in the job's out/, media type). Nothing else is ever served from a job.
FILES = {
    "sheet.png": "image/png",
    "render.png": "image/png",
    "height.png": "image/png",
    "height.json": "application/json",
    "height.tiff": "image/tiff",
    "relief_mm.png": "image/png",
    "relief_mm.json": "application/json",
    "relief.stl": "model/stl",
    "report.json": "application/json",
    "preview.bin": "application/octet-stream",  # gzip-compressed; served with Content-Encoding: gzip
}
# format -> (file, media type, converted on demand from relief.stl?): every mesh format is the same triangles
DOWNLOADS = {
    "stl": ("relief.stl", "model/stl", False),
    "3mf": ("relief.3mf", "model/3mf", True),
    "obj": ("relief.obj", "model/obj", True),
    "ply": ("relief.ply", "application/octet-stream", True),
    "glb": ("relief.glb", "model/gltf-binary", True),
    "png": ("height.png", "image/png", False),
    "mm": ("relief_mm.png", "image/png", False),  # the solid's top in mm, for CNC (relief_mm.json its scale)
    "tiff": ("height.tiff", "image/tiff", False),
}
LATER_WAIT_S = 60.0  # how long a file's request waits for what a done job writes after "done" (the stage sheet)
FORM_GROUPS = ("relief", "mesh")  # the web always writes the mesh and the sheet: the page shows both
CHUNK = 1 << 20

# Seconds each stage takes in a typical job, so the progress bar moves with time, not with the count of
# stages (the last two take more than half of a job): each stage's ``timings_s`` in the job's result, the
# median of three jobs through this app (the astronaut, the defaults: fused, 701x841) on the shared 2-core
# development machine; "outputs" includes the viewer's preview solid (``viewer_s``), written before the job
# is done (bench/README.md, "Tuning record": STAGE_SECONDS).
STAGE_SECONDS = {"face": 0.02, "subject": 0.02, "align": 0.62, "npr": 0.04, "relight": 0.08,
                 "mapping": 0.38, "shape": 0.51, "outputs": 1.16}
assert tuple(STAGE_SECONDS) == STAGES, "a stage without a measured time (or out of order)"

DESCRIPTION = """\
Make a bas-relief from a frontal face photograph (after Wu et al.).

1. `POST /api/jobs` with a multipart `photo` and the options below (named as the command line's
   `basrelief make` flags, without the dashes) -> `202` with the job's `id`.
2. Follow `GET /api/jobs/{id}/events` (server-sent events: a `status` event on every change, then `end`)
   or poll `GET /api/jobs/{id}`.
3. When `status` is `done`, the job's `mesh` describes the solid (format, size in mm, triangles, measured
   deviation, watertight). Fetch `GET /api/jobs/{id}/download/{format}`: **stl**, **3mf**, **obj**, **ply**,
   **glb** (the same triangles in each; STL, 3MF, OBJ and PLY in millimetres, GLB in metres, glTF's unit),
   **png** (16-bit heights in pixel units), **mm** (the solid's top as a 16-bit map in mm, for CNC: its scale in
   `files/relief_mm.json`) or **tiff** (float heights); or
   `GET /api/jobs/{id}/files/{name}` for the stage sheet, the render and report.json, or
   `GET /api/jobs/{id}/photo` for the photo it was made from (kept with its files, to make it again).
4. `DELETE /api/jobs/{id}` removes the photo's results from the server at once (otherwise after the
   server's time to keep them).

Refusals: **413** the upload or photo is too large, **415** not an image the server can read, **422** a bad
option (the answer names the field), **503** the queue is full (see `Retry-After`), **404** an unknown or
expired job. A photo in which no face is found makes the relief of its main subject with a warning; with
`require_face=true` such a job fails with `error_kind` `no_face` instead.
"""


class _TooLarge(Exception):
    pass


class BodyLimit:
    """ASGI middleware: a request body over ``limit`` bytes is refused with 413 as it arrives,
    before any of it is spooled to disk (Content-Length is checked first, then the bytes counted)."""

    def __init__(self, app, limit: int, shown: int | None = None):
        self.app = app
        self.limit = limit
        self.shown = shown or limit  # the limit as users are told it (the body also holds the form fields)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope.get("method") != "POST":
            return await self.app(scope, receive, send)
        length = dict(scope.get("headers") or []).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.limit:
            return await self._refuse(send)
        seen = 0
        started = False

        async def counted():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise _TooLarge
            return message

        async def tracked(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counted, tracked)
        except _TooLarge:
            if not started:
                await self._refuse(send)

    async def _refuse(self, send):
        body = json.dumps({"detail": f"the upload is larger than the server's limit of {self.shown / 2**20:.1f} MB"}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                                (b"connection", b"close")]})
        await send({"type": "http.response.body", "body": body})


# --------------------------------------------------------------------------------------------- helpers

def progress_of(done: int) -> float:
    """The share of a typical job's time spent in its first ``done`` stages (see :data:`STAGE_SECONDS`)."""
    seconds = list(STAGE_SECONDS.values())
    return round(sum(seconds[:done]) / sum(seconds), 4)


def elapsed(manager: JobManager, job: Job) -> float:
    """Seconds the job has run: 0.0 while it waits (never negative, never -0.0)."""
    if job.started is None:
        return 0.0
    end = job.finished if job.finished is not None else manager.clock()
    return max(0.0, round(end - job.started, 3)) + 0.0  # + 0.0 turns a -0.0 into 0.0


def _status(manager: JobManager, job: Job) -> dict:
    total = len(STAGES)
    done = total if job.status == "done" else job.done
    base = f"/api/jobs/{job.id}"
    out = {
        "id": job.id,
        "status": job.status,
        "stage": job.stage,
        "stages": list(STAGES),
        "done": done,
        "total": total,
        "progress": progress_of(done),
        "error": job.error or None,
        "error_kind": job.error_kind or None,
        "queue_position": manager.position(job),
        "elapsed_s": elapsed(manager, job),
        "expires_in_s": None if job.finished is None else round(manager.expires_in(job), 1),
        "links": {"self": base, "events": f"{base}/events"},
    }
    if job.has_photo:  # kept with the job's files, so a reopened link can make it again
        out["links"]["photo"] = f"{base}/photo"
    if job.spec is not None:  # what was asked, from the moment the job is accepted
        out["options"] = _options_echo(job.spec)
        out["source"] = job.spec.source
    if job.status == "done":
        out["result"] = job.result
        out["mesh"] = job.result.get("mesh")
        out["links"]["files"] = {name: f"{base}/files/{name}" for name in FILES}
        out["links"]["downloads"] = {fmt: f"{base}/download/{fmt}" for fmt in DOWNLOADS}
    return out


def _options_echo(spec: JobSpec) -> dict:
    """What the job used, under the form's names (defaults filled in)."""
    p, e = spec.run.pipeline, spec.run.export
    crop = p.crop
    return {"method": p.method, "npr": p.use_npr, "ratio": p.width_to_depth, "region": p.region,
            "alignment": p.alignment, "glasses": p.glasses, "hair": p.hair, "face": p.face_index,
            "require_face": p.require_face,
            "frame_size": f"{p.size[0]}x{p.size[1]}", "shape": e.shape, "size_mm": e.across_mm,
            "depth_mm": round(e.relief_depth_mm(p.width_to_depth), 4), "base_mm": e.base_mm, "rim_mm": e.rim_width_mm or None,
            "rim_height_mm": e.rim_height_mm, "blend_mm": e.blend_mm, "die": e.die, "max_error_mm": e.max_error_mm, "triangles": e.triangles,
            **{name: getattr(e.design, name) for name in DESIGN_FIELDS if name in WEB_NAMES},
            "crop": "" if crop is None else ",".join(f"{v:g}" for v in crop)}


def _job_or_404(manager: JobManager, job_id: str) -> Job:
    job = manager.get(job_id)
    if job is None:
        raise HTTPException(404, "no such job (unknown, or finished and expired)")
    return job


def _done_or_409(job: Job) -> None:
    if job.status != "done":
        raise HTTPException(409, f"the job is {job.status}" + (f": {job.error}" if job.error else ""))


def _form_field(option):
    kind = Literal[option.choices] if option.choices else option.kind
    if option.default is None:
        kind = kind | None
    bounds = {}
    if option.low is not None:
        bounds["ge" if option.low_closed else "gt"] = int(option.low) if option.kind is int else option.low
    if option.high is not None:
        bounds["lt"] = int(option.high) if option.kind is int else option.high
    return (kind, Field(default=option.default, description=option.help, **bounds))


WEB_OPTIONS = tuple(o for o in OPTIONS if o.group in FORM_GROUPS and o.web)

#: The form of ``POST /api/jobs``: one field per option of :data:`basrelief.options.OPTIONS` (groups relief
#: and mesh), with its type, range, choices and help, so the OpenAPI schema and the command line say the same.
JobForm: type[BaseModel] = create_model("JobForm", **{o.name: _form_field(o) for o in WEB_OPTIONS})
ALIASES = {name: "size_mm" for name in ("width_mm", "diameter_mm")}  # the form says size_mm for both
WEB_NAMES = frozenset(o.name for o in WEB_OPTIONS)


def validation_detail(errors) -> tuple[str, list[str]]:
    """Pydantic's complaints as one sentence per field, each naming it: "ratio: must be greater than 0 (got -1)"."""
    parts, fields = [], []
    for e in errors:
        loc = [str(x) for x in e.get("loc", ()) if x not in ("body", "query", "path")]
        name = ".".join(loc) or "request"
        msg = str(e.get("msg", "is invalid"))
        msg = msg[0].lower() + msg[1:] if msg else msg
        msg = msg.replace("input should be", "must be").replace("field required", "is required")
        got = e.get("input")
        shown = "" if got is None or isinstance(got, (dict, list)) else f" (got {got!r})"
        parts.append(f"{name}: {msg}{shown}")
        fields.append(name)
    return "; ".join(parts), fields


def _run(form: BaseModel, max_pixels: int) -> RunConfig:
    return run_config(form.model_dump(), max_pixels=max_pixels)


def options_table() -> dict:
    """``GET /api/options``: what the page builds its form from (the same table as the command line)."""
    return {
        "methods": [{"name": m.name, "label": m.label, "paper": m.paper, "help": m.help} for m in SHAPE_METHODS.values()],
        "outlines": [{"name": o.name, "label": o.label, "help": o.help} for o in OUTLINES.values()],
        "regions": [{"name": r.name, "label": r.label, "help": r.help} for r in REGIONS.values()],
        "size_defaults": size_defaults(),
        "downloads": list(DOWNLOADS),
        "options": [{"name": o.name, "type": o.kind.__name__, "default": o.default, "help": o.help,
                     "group": o.group, "choices": list(o.choices) if o.choices else None,
                     "low": o.low, "high": o.high, "low_closed": o.low_closed}
                    for o in WEB_OPTIONS],
    }


def _display_name(filename: str | None) -> str:
    """The upload's name for messages and the report only: its last part, printable, short."""
    name = re.split(r"[\\/]", filename or "")[-1]
    name = "".join(c for c in name if c.isprintable())[:80]
    return name or "upload"


def _save_upload(photo: UploadFile, dest: Path, limit: int) -> int:
    size = 0
    with open(dest, "wb") as f:
        while chunk := photo.file.read(CHUNK):
            size += len(chunk)
            if size > limit:
                raise HTTPException(413, f"the photo is larger than the server's limit of {limit / 2**20:.1f} MB")
            f.write(chunk)
    if size == 0:
        raise HTTPException(415, "the upload is empty")
    return size


def _too_many_pixels(path: Path, max_pixels: int) -> bool:
    from PIL import Image

    try:
        with Image.open(path) as img:
            w, h = img.size
    except Image.DecompressionBombError:
        return True
    except Exception:
        return False
    return w * h > max_pixels


# --------------------------------------------------------------------------------------------- the app

def create_app(config: ServeConfig = ServeConfig(), runner: Runner = make_job_files, *,
               max_pixels: int = MAX_PIXELS) -> FastAPI:
    """The FastAPI app with its own job manager (``app.state.jobs``); ``runner`` makes one job's files; photos of
    more than ``max_pixels`` (at most the reader's own :data:`~basrelief.core.imageio.MAX_PIXELS`) are refused with
    413 before they are decoded."""
    if not 0 < max_pixels <= MAX_PIXELS:
        raise ConfigError(f"max_pixels must be positive and at most {MAX_PIXELS}, got {max_pixels}")
    manager = JobManager(config, runner=runner)
    checking = asyncio.Semaphore(2)  # decoding a photo to check it: at most two at once
    meshing = threading.Lock()  # one mesh made on demand at a time (~1.2M triangles at 701x841)

    @asynccontextmanager
    async def lifespan(app):
        yield
        manager.close()

    # FastAPI's own /docs page loads Swagger UI from a CDN; ours renders /openapi.json with nothing from outside.
    app = FastAPI(title="basrelief", version=__version__, description=DESCRIPTION, lifespan=lifespan,
                  docs_url=None, redoc_url=None,
                  openapi_tags=[{"name": "jobs", "description": "make a relief and fetch its files"}])
    app.state.jobs = manager
    app.state.max_pixels = max_pixels
    _add_errors_and_static(app, config)
    _add_pages(app, manager, config)
    _add_submission(app, manager, config, checking, max_pixels)
    _add_job_status(app, manager)
    _add_job_files(app, manager, meshing)
    return app


def _add_errors_and_static(app: FastAPI, config: ServeConfig) -> None:
    """422s that name their fields, the upload limit (413 as the body arrives) and the static files."""

    @app.exception_handler(RequestValidationError)
    async def invalid(request, exc: RequestValidationError):  # FastAPI's default names no field in its text
        detail, fields = validation_detail(exc.errors())
        return JSONResponse({"detail": detail, "fields": fields}, status_code=422)
    app.add_middleware(BodyLimit, limit=config.max_upload_bytes + 256 * 1024, shown=config.max_upload_bytes)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")


def _add_pages(app: FastAPI, manager: JobManager, config: ServeConfig) -> None:
    """The page, the API's documentation page and ``/api/health``."""

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def index():
        return FileResponse(STATIC / "index.html", media_type="text/html")

    @app.get("/docs", response_class=HTMLResponse, include_in_schema=False)
    def docs():
        return FileResponse(STATIC / "docs.html", media_type="text/html")

    @app.get("/api/health", tags=["jobs"], summary="Server limits and how busy it is")
    def health():
        return {"ok": True, "version": __version__, **manager.counts(),
                "max_upload_bytes": config.max_upload_bytes, "max_pixels": app.state.max_pixels,
                "timeout_s": config.timeout_s, "ttl_s": config.ttl_s}


def _add_submission(app: FastAPI, manager: JobManager, config: ServeConfig, checking: asyncio.Semaphore,
                    max_pixels: int) -> None:
    """``POST /api/jobs`` (the photo checked while the request waits, at most ``checking`` at once) and
    ``GET /api/options``, the table its form is built from."""

    @app.post("/api/jobs", status_code=202, tags=["jobs"], summary="Upload a photo and start a relief",
              responses={413: {"description": "upload or photo too large"},
                         415: {"description": "not an image basrelief can read"},
                         422: {"description": "an option is out of range"},
                         503: {"description": "queue full; see Retry-After"}})
    async def create_job(
        photo: Annotated[UploadFile, File(description="a frontal face photograph (JPEG, PNG, TIFF, WebP, ...)")],
        form: Annotated[JobForm, Form()],
        request: Request,
    ):
        unknown = sorted(set((await request.form()).keys()) - set(JobForm.model_fields) - {"photo"})
        if unknown:  # an old or misspelt field would otherwise be dropped without a word
            renamed = {**ALIASES, **FORMER}  # a command-line spelling, or a former name
            hint = "".join(f"; {k} is {renamed[k]} here" for k in unknown if k in renamed)
            raise HTTPException(422, f"unknown field(s) {', '.join(unknown)}{hint}; the form takes photo, "
                                     f"{', '.join(JobForm.model_fields)}")
        source = _display_name(photo.filename)
        try:
            spec = JobSpec(run=_run(form, max_pixels), source=source)
        except ConfigError as exc:  # the table's own checks: their messages start with the option's name
            named = [n for n in JobForm.model_fields if re.match(rf"{n}\b", str(exc))]
            return JSONResponse({"detail": str(exc), "fields": named}, status_code=422)
        try:
            job = manager.reserve()
        except QueueFull as exc:
            raise HTTPException(503, str(exc), headers={"Retry-After": str(exc.retry_after)}) from None
        try:
            await asyncio.to_thread(_save_upload, photo, job.photo, config.max_upload_bytes)
            async with checking:
                await asyncio.to_thread(_check_image, job.photo, max_pixels, source)
        except BaseException:
            manager.release(job)
            raise
        manager.start(job, spec)
        return JSONResponse(_status(manager, job), status_code=202, headers={"Location": f"/api/jobs/{job.id}"})

    @app.get("/api/options", tags=["jobs"], summary="The options a job takes: methods, outlines, fields")
    def options():
        return options_table()


def _add_job_status(app: FastAPI, manager: JobManager) -> None:
    """A job's status, its deletion, and its progress as server-sent events."""

    @app.get("/api/jobs/{job_id}", tags=["jobs"], summary="A job's status, stage and progress")
    def get_job(job_id: str):
        return _status(manager, _job_or_404(manager, job_id))

    @app.delete("/api/jobs/{job_id}", status_code=204, tags=["jobs"], summary="Forget a job and delete its files")
    def delete_job(job_id: str):
        manager.delete(_job_or_404(manager, job_id))

    @app.get("/api/jobs/{job_id}/events", tags=["jobs"], summary="Progress as server-sent events",
             response_class=StreamingResponse,
             responses={200: {"content": {"text/event-stream": {}},
                              "description": "`event: status` with the job's JSON on every change, then `event: end`"}})
    async def job_events(job_id: str, request: Request):
        _job_or_404(manager, job_id)

        async def stream():
            yield "retry: 1000\n\n"
            last, quiet = -1, 0.0
            while True:
                job = manager.get(job_id)
                if job is None:
                    yield "event: end\ndata: {\"status\": \"gone\"}\n\n"
                    return
                # One look under the job's lock: read apart, a job that ended between the two reads ended the stream
                # before its last status was sent, and the page waited on a job it never heard finish.
                with job.lock:
                    version, terminal = job.version, job.terminal
                if version != last:
                    last = version
                    yield f"event: status\ndata: {json.dumps(_status(manager, job))}\n\n"
                    quiet = 0.0
                if terminal:
                    yield f"event: end\ndata: {json.dumps({'status': job.status})}\n\n"
                    return
                if await request.is_disconnected():
                    return
                await asyncio.sleep(0.15)
                quiet += 0.15
                if quiet > 15:
                    yield ": keep-alive\n\n"
                    quiet = 0.0

        return StreamingResponse(stream(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"})


def _add_job_files(app: FastAPI, manager: JobManager, meshing: threading.Lock) -> None:
    """A finished job's files, its photo, and its downloads (a mesh format converted on demand, one at a time
    under ``meshing``)."""

    @app.get("/api/jobs/{job_id}/files/{name}", tags=["jobs"], summary="One of a finished job's files",
             responses={404: {"description": "unknown job, or a name not in the list"}})
    def job_file(job_id: str, name: str):
        job = _job_or_404(manager, job_id)
        if name not in FILES:
            raise HTTPException(404, f"no such file; a job has {', '.join(FILES)}")
        _done_or_409(job)
        path = job.out / name
        if not path.is_file():  # written after "done" (the stage sheet): this request waits for it
            job.settled.wait(LATER_WAIT_S)
        if not path.is_file():
            raise HTTPException(404, f"this job has no {name}")
        headers = {"Cache-Control": "private, max-age=3600"}
        if name == "preview.bin":
            headers["Content-Encoding"] = "gzip"  # stored compressed; every browser and httpx undo it
        return FileResponse(path, media_type=FILES[name], headers=headers)

    @app.get("/api/jobs/{job_id}/photo", tags=["jobs"], summary="The photo the job was made from",
             responses={404: {"description": "unknown job, or its photo is gone"}})
    def job_photo(job_id: str):
        job = _job_or_404(manager, job_id)
        if not job.has_photo:
            raise HTTPException(404, "this job's photo is gone")
        return FileResponse(job.photo, media_type=_image_type(job.photo),
                            headers={"Cache-Control": "private, max-age=3600"})

    @app.get("/api/jobs/{job_id}/download/{fmt}", tags=["jobs"], summary="The relief as a mesh or a height map",
             responses={404: {"description": "unknown job or format"}})
    def job_download(job_id: str, fmt: str):
        job = _job_or_404(manager, job_id)
        if fmt not in DOWNLOADS:
            raise HTTPException(404, f"no such format; choose one of {', '.join(DOWNLOADS)}")
        _done_or_409(job)
        name, media, on_demand = DOWNLOADS[fmt]
        path = job.out / name
        if on_demand and not path.is_file():
            with meshing:
                if not path.is_file():
                    _convert_mesh(job, path)
        if not path.is_file():
            raise HTTPException(404, f"this job has no {name}")
        stem = "height-16bit" if fmt == "png" else ("height-float32" if fmt == "tiff" else "relief")
        return FileResponse(path, media_type=media, filename=f"basrelief-{stem}-{job.id[:8]}.{path.suffix[1:]}")


def _image_type(path: Path) -> str:
    """The upload's media type from its decoder (it was checked to be an image when it came)."""
    from PIL import Image

    try:
        with Image.open(path) as img:
            return Image.MIME.get(img.format, "application/octet-stream")
    except Exception:
        return "application/octet-stream"


def _check_image(path: Path, max_pixels: int, source: str) -> None:
    """Decode the upload once, so a refusal is an immediate 413/415 with the reader's own reason."""
    from ..core.imageio import read_image

    try:
        read_image(path, colour=True, max_pixels=max_pixels)
    except InputError as exc:
        reason = str(exc).replace(str(path), source)
        raise HTTPException(413 if _too_many_pixels(path, max_pixels) else 415, reason) from None


def _convert_mesh(job: Job, path: Path) -> None:
    """``relief.stl`` (the mesh the job made, decimated as asked) in the format of ``path``'s extension:
    the same triangles, not a second build."""
    import trimesh

    from ..core.errors import OutputError
    from ..export import read_binary_stl, write_mesh

    stl = job.out / "relief.stl"
    if not stl.is_file():
        raise HTTPException(404, "this job made no mesh")
    vertices, faces = read_binary_stl(stl)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    try:
        write_mesh(mesh, path)
    except OutputError as exc:
        raise HTTPException(501, str(exc)) from None
