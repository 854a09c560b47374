"""The ``basrelief`` command: parses arguments, calls the public API, reports. Nothing else.

Exit codes (also in the README):
  0 success; 1 an internal error (a bug: please report it); 2 bad usage or a bad parameter;
  3 an input file is missing, unreadable or refused; 4 no face found; 5 an output cannot be written.
"""

from __future__ import annotations

import time


def _process_start() -> float:
    """When this process started, on the ``time.perf_counter()`` clock: from the kernel's record where
    there is one (Linux: interpreter start-up and imports included), else now (the imports from here on)."""
    now = time.perf_counter()
    try:
        with open("/proc/self/stat") as f:
            ticks = int(f.read().rsplit(")", 1)[1].split()[19])  # field 22, starttime, in clock ticks since boot
        import os

        age = time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf("SC_CLK_TCK")
        return now - age if 0 <= age < 60 else now
    except (OSError, ValueError, IndexError, AttributeError):
        return now


_STARTED = _process_start()

import argparse  # noqa: E402  (after the clock is read)
import contextlib
import re
import sys
import warnings

from .version import __version__
from .commands import COMMANDS, load
from .core.errors import BasReliefError, ConfigError, FaceNotFoundError, InputError, OutputError

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_INPUT, EXIT_NO_FACE, EXIT_OUTPUT = 0, 1, 2, 3, 4, 5
_EXIT_FOR = ((ConfigError, EXIT_USAGE), (InputError, EXIT_INPUT), (FaceNotFoundError, EXIT_NO_FACE), (OutputError, EXIT_OUTPUT))

# "-1,1,1" or "-30,10": argparse would take a leading minus for an option; see join_vector_values.
_VECTOR = re.compile(r"^-[\d.]+(e-?\d+)?(,\s*-?[\d.]+(e-?\d+)?)+$")


def join_vector_values(argv: list[str]) -> list[str]:
    """Rewrite ``--light -1,1,1`` as ``--light=-1,1,1`` so argparse does not read ``-1,1,1`` as a flag.

    Any option followed by a comma-separated list of numbers starting with a minus is joined, which
    is what anyone typing a direction means.
    """
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok.startswith("--") and "=" not in tok and i + 1 < len(argv) and _VECTOR.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _one_line(text: object) -> str:
    """A message as the single stderr line the command line promises (OpenCV's own messages span lines)."""
    return " ".join(str(text).split())


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (with where to look) instead of the usage block and a line."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {_one_line(message)} (see: {self.prog} --help)\n")


@contextlib.contextmanager
def _warnings_as_lines(quiet: bool):
    """A library's warning (numpy's RuntimeWarning, say) as one ``basrelief: warning:`` line, or
    nothing under ``--quiet``; Python's default prints two lines, the second a line of our source."""
    def show(message, category, filename, lineno, file=None, line=None):
        if not quiet:
            print(f"basrelief: warning: {category.__name__}: {_one_line(message)}", file=sys.stderr)

    with warnings.catch_warnings():
        if quiet:
            warnings.simplefilter("ignore")
        warnings.showwarning = show
        yield


def build_parser(commands=None) -> argparse.ArgumentParser:
    """The parser; the options of ``commands`` (names; default: all) in full, the others' only listed.

    ``main`` gives the one command being run, so a run imports only that command's module, and
    ``basrelief --help`` none.
    """
    loaded = set(COMMANDS if commands is None else commands)
    parser = _Parser(
        prog="basrelief",
        description="Turn a frontal face photograph into a bas-relief (height field, mesh, renders).",
    )
    parser.add_argument("--version", action="version", version=f"basrelief {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, cmd in COMMANDS.items():
        p = sub.add_parser(name, help=cmd.help, description=cmd.help)
        if name in loaded:
            module = load(name)
            p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
            module.add_arguments(p)
            p.set_defaults(_run=module.run)
    return parser


def command_of(argv: list[str]) -> str | None:
    """The subcommand ``argv`` runs: its first word that is not an option (None for ``--help`` alone)."""
    first = next((a for a in argv if not a.startswith("-")), None)
    return first if first in COMMANDS else None


def main(argv: list[str] | None = None) -> int:
    # A run from the command line reports its process's start-up; a call from Python (argv given) has none.
    started = _STARTED if argv is None else None
    argv = join_vector_values(list(sys.argv[1:] if argv is None else argv))
    command = command_of(argv)
    parser = build_parser(() if command is None else (command,))
    args = parser.parse_args(argv)
    args._started = started
    try:
        with _warnings_as_lines(getattr(args, "quiet", False)):
            return int(args._run(args) or 0)
    except BasReliefError as exc:
        print(f"basrelief: error: {_one_line(exc)}", file=sys.stderr)
        return next((code for kind, code in _EXIT_FOR if isinstance(exc, kind)), EXIT_USAGE)
    except KeyboardInterrupt:
        print("basrelief: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("basrelief: error: out of memory; try a smaller working resolution", file=sys.stderr)
        return EXIT_INTERNAL
    except Exception as exc:  # a bug: still one line, never a traceback, but say it is ours
        if "Insufficient memory" in str(exc):  # OpenCV's MemoryError is a cv2.error
            print("basrelief: error: out of memory; try a smaller working resolution", file=sys.stderr)
            return EXIT_INTERNAL
        print(f"basrelief: internal error: {type(exc).__name__}: {_one_line(exc)} (please report this)", file=sys.stderr)
        return EXIT_INTERNAL


def entry() -> None:
    """The console script: :func:`main`, then an exit without the interpreter's teardown (freeing a run's
    arrays and thread pools costs about a quarter of a second after every file is written and closed)."""
    import os

    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    entry()
