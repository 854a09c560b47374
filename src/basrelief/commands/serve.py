"""``basrelief serve``: the web page and its JSON API (FastAPI on uvicorn), for people who never open a terminal.

One process: the job table lives in memory, so ``--workers`` is the number of jobs run at once (threads),
not of server processes.
"""

from __future__ import annotations

from ..web.jobs import ServeConfig
from .common import positive_float, progress
from . import COMMANDS

NAME = "serve"
HELP = COMMANDS[NAME].help

_DEFAULT = ServeConfig()


def add_arguments(p) -> None:
    p.add_argument("--host", default=_DEFAULT.host, metavar="ADDRESS", help=f"address to listen on (default {_DEFAULT.host}; 0.0.0.0 for every interface)")
    p.add_argument("--port", type=int, default=_DEFAULT.port, metavar="N", help=f"port (default {_DEFAULT.port})")
    p.add_argument("--workers", type=int, default=_DEFAULT.workers, metavar="N", help=f"jobs run at once (default {_DEFAULT.workers})")
    p.add_argument("--queue", type=int, default=_DEFAULT.queue, metavar="N",
                   help=f"jobs that may wait for a worker; more are refused with 503 (default {_DEFAULT.queue})")
    p.add_argument("--timeout", type=positive_float, default=_DEFAULT.timeout_s, metavar="S",
                   help=f"a job running longer fails (default {_DEFAULT.timeout_s:g} s)")
    p.add_argument("--ttl", type=positive_float, default=_DEFAULT.ttl_s, metavar="S",
                   help=f"finished jobs and their files are deleted after this (default {_DEFAULT.ttl_s:g} s)")
    p.add_argument("--max-upload-mb", type=positive_float, default=_DEFAULT.max_upload_bytes / 2**20, metavar="MB",
                   help=f"largest upload (default {_DEFAULT.max_upload_bytes / 2**20:g} MB)")
    p.add_argument("--workdir", default="", metavar="DIR",
                   help="folder for the jobs' files (default: a new temporary folder, removed at exit)")


def config_from_args(args) -> ServeConfig:
    return ServeConfig(host=args.host, port=args.port, workers=args.workers, queue=args.queue,
                       timeout_s=args.timeout, ttl_s=args.ttl, max_upload_bytes=int(args.max_upload_mb * 2**20),
                       workdir=args.workdir)


def run(args) -> int:
    from ..core.extras import require

    require("web", "basrelief serve")
    import uvicorn

    from ..core.concurrency import keep_freed_memory
    from ..web.app import create_app

    keep_freed_memory()  # a server that makes relief after relief, as a batch's worker does
    cfg = config_from_args(args)
    app = create_app(cfg)
    progress(args, f"basrelief: serving on http://{cfg.host}:{cfg.port}/ (API docs at /docs); Ctrl-C stops")
    uvicorn.run(app, host=cfg.host, port=cfg.port, log_level="warning" if args.quiet else "info",
                timeout_graceful_shutdown=5)
    return 0
