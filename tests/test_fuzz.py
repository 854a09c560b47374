"""Fuzzing the two doors users knock on: image files and the command line.

Image files: valid PNG, JPEG, TIFF, GIF, WebP and BMP bytes are mutated (bit flips, interesting bytes,
truncation, splices of two files, insertions, header fields rewritten with a valid CRC) or replaced by
random bytes, and fed to ``imageio.read_image`` and ``imageio.read_height``. Command lines: random
argument lists for every subcommand, built from the parser's own options and a pool of nasty values.

The only acceptable outcomes are a result (finite, and in [0, 1] for pictures), a ``BasReliefError``,
or argparse's ``SystemExit(2)`` (0 for ``--help``/``--version``); and on the command line never exit 1
(an internal error), never a traceback. CI runs a few hundred examples here; ``bench/fuzz_images.py``
runs the same checks for minutes and reports the figures. The helpers below are shared with it.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import random
import shutil
import struct
import sys
import tempfile
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
import tifffile
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from basrelief import cli
from basrelief.core import imageio
from basrelief.core.errors import BasReliefError

# Subcommands whose run is quick on the tiny inputs below; the rest (train, serve, batch...) are parsed only.
RUNNABLE = {"render", "from-depth", "mesh", "shape", "make"}
# Never run: training overwrites weights with --install, serve blocks, batch starts a cluster.
_NOT_IN_MAKE = {"--example"}  # the bundled photo is a whole relief at full size: too slow for a fuzz case


class Finding(Exception):
    """An outcome the contract does not allow; ``key`` groups findings that are the same bug."""

    def __init__(self, key: str, detail: str):
        super().__init__(f"{key}: {detail}")
        self.key = key


# ------------------------------------------------------------------------------------ seed files

def _encode(img: Image.Image, fmt: str, **kw) -> bytes:
    buf = io.BytesIO()
    img.save(buf, format=fmt, **kw)
    return buf.getvalue()


def seed_files() -> dict[str, bytes]:
    """Small valid files of every format we read, name (with the extension that routes them) -> bytes."""
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
    img = Image.fromarray(rgb)
    grey16 = Image.fromarray(rng.integers(0, 65536, (24, 32), dtype=np.uint16))
    exif = Image.Exif()
    exif[0x0112] = 6
    frames = [img.convert("P"), Image.fromarray(255 - rgb).convert("P")]
    seeds = {
        "rgb.png": _encode(img, "PNG"),
        "grey16.png": _encode(grey16, "PNG"),
        "palette.png": _encode(img.convert("P"), "PNG", transparency=0),
        "rgba.png": _encode(img.convert("RGBA"), "PNG"),
        "photo.jpg": _encode(img, "JPEG", quality=80, exif=exif),
        "cmyk.jpg": _encode(img.convert("CMYK"), "JPEG"),
        "anim.gif": _encode(frames[0], "GIF", save_all=True, append_images=frames[1:], duration=50),
        "lossy.webp": _encode(img, "WEBP", quality=50),
        "pic.bmp": _encode(img, "BMP"),
        "grey.pgm": _encode(img.convert("L"), "PPM"),
    }
    for name, arr, kw in [("height.tiff", rng.random((24, 32)).astype(np.float32) * 30, {}),
                          ("height-zlib.tiff", rng.random((24, 32)).astype(np.float32), {"compression": "zlib"}),
                          ("u16.tiff", rng.integers(0, 65536, (24, 32), dtype=np.uint16), {}),
                          ("f64.tiff", rng.random((24, 32)), {}),
                          ("rgb-f32.tiff", rng.random((24, 32, 3)).astype(np.float32), {"photometric": "rgb"})]:
        buf = io.BytesIO()
        tifffile.imwrite(buf, arr, **kw)
        seeds[name] = buf.getvalue()
    return seeds


SEEDS = seed_files()
SEED_NAMES = sorted(SEEDS)
INTERESTING = [0x00, 0xFF, 0x7F, 0x80, 0x01, 0xFE]
BIG_NUMBERS = [0, 1, 2, 0x7FFF, 0xFFFF, 0x10000, 100_000, 0x7FFFFFFF, 0xFFFFFFFF]


def _png_with_header(data: bytes, rnd: random.Random) -> bytes:
    """Rewrite a PNG's IHDR fields (size, bit depth, colour type...) and give it a valid CRC."""
    if data[:8] != b"\x89PNG\r\n\x1a\n" or data[12:16] != b"IHDR" or len(data) < 33:
        return data
    w, h, depth, ctype, comp, filt, inter = struct.unpack(">IIBBBBB", data[16:29])
    field = rnd.randrange(7)
    if field == 0:
        w = rnd.choice(BIG_NUMBERS)
    elif field == 1:
        h = rnd.choice(BIG_NUMBERS)
    elif field == 2:
        depth = rnd.choice([0, 1, 2, 4, 8, 16, 32, 255])
    elif field == 3:
        ctype = rnd.choice([0, 1, 2, 3, 4, 5, 6, 7, 255])
    else:
        comp, filt, inter = rnd.randrange(3), rnd.randrange(3), rnd.randrange(3)
    body = b"IHDR" + struct.pack(">IIBBBBB", w, h, depth, ctype, comp, filt, inter)
    return data[:12] + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF) + data[33:]


def mutate(data: bytes, rnd: random.Random) -> bytes:
    """One to four random mutations of ``data`` (or, now and then, random bytes instead)."""
    if rnd.random() < 0.05:
        return bytes(rnd.randrange(256) for _ in range(rnd.randrange(0, 300)))
    buf = bytearray(data)
    for _ in range(rnd.randint(1, 4)):
        op = rnd.randrange(8)
        n = len(buf)
        if n == 0:
            break
        # Headers decide most of what a decoder does: aim half of the point mutations at the first 64 bytes.
        pos = rnd.randrange(min(n, 64)) if rnd.random() < 0.5 else rnd.randrange(n)
        if op == 0:  # bit flips
            for _ in range(rnd.randint(1, 8)):
                i = rnd.randrange(n)
                buf[i] ^= 1 << rnd.randrange(8)
        elif op == 1:  # an interesting byte
            buf[pos] = rnd.choice(INTERESTING)
        elif op == 2:  # an interesting 16/32-bit number, either byte order (TIFF and PNG fields)
            size, order = rnd.choice([(2, "<H"), (2, ">H"), (4, "<I"), (4, ">I")])
            value = rnd.choice(BIG_NUMBERS) & (0xFFFF if size == 2 else 0xFFFFFFFF)
            buf[pos:pos + size] = struct.pack(order, value)
        elif op == 3:  # truncation
            del buf[rnd.randrange(n):]
        elif op == 4:  # splice: our head, another file's tail
            other = SEEDS[rnd.choice(SEED_NAMES)]
            buf = buf[:rnd.randrange(n + 1)] + other[rnd.randrange(len(other) + 1):]
        elif op == 5:  # insert random bytes
            buf[pos:pos] = bytes(rnd.randrange(256) for _ in range(rnd.randint(1, 16)))
        elif op == 6:  # duplicate a block (a repeated chunk, a looping IFD)
            a = rnd.randrange(n)
            b = min(n, a + rnd.randint(1, 64))
            buf[pos:pos] = buf[a:b]
        else:
            buf = bytearray(_png_with_header(bytes(buf), rnd))
    return bytes(buf)


# ------------------------------------------------------------------------------------ the image check

def _where(exc: BaseException) -> str:
    """file:line of the innermost basrelief frame (or the innermost frame): the bug's address."""
    tb, spot = exc.__traceback__, "?"
    while tb is not None:
        f = tb.tb_frame.f_code.co_filename
        if "basrelief" in f or spot == "?":
            spot = f"{Path(f).name}:{tb.tb_lineno}"
        tb = tb.tb_next
    return spot


class _Recorder(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record):
        self.records.append(record)


@contextlib.contextmanager
def _fd2_captured():
    """Collect what C libraries write straight to file descriptor 2 (libtiff does), past sys.stderr."""
    with tempfile.TemporaryFile() as sink:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(sink.fileno(), 2)
        got: list[bytes] = []
        try:
            yield got
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            got.append(sink.read())


@contextlib.contextmanager
def _no_noise():
    """Collect warnings and library log records: on the command line they would be extra stderr lines."""
    rec = _Recorder()
    root = logging.getLogger()
    root.addHandler(rec)
    try:
        with warnings.catch_warnings(record=True) as caught, _fd2_captured() as native:
            warnings.simplefilter("always")
            yield caught, rec.records, native
    finally:
        root.removeHandler(rec)


def check_image_bytes(data: bytes, name: str, folder: Path) -> str:
    """Feed ``data`` (as a file called ``name``) to both readers. Returns "ok" or "refused";
    raises :class:`Finding` for anything else (another exception, NaN, values out of range, noise)."""
    path = folder / name
    path.write_bytes(data)
    outcomes = []
    for label, read in (("read_image", lambda: imageio.read_image(path)),
                        ("read_image colour", lambda: imageio.read_image(path, colour=True)),
                        ("read_height", lambda: imageio.read_height(path))):
        with _no_noise() as (caught, logged, native):
            try:
                a = read()
            except BasReliefError as exc:
                if "\n" in str(exc):
                    raise Finding(f"{label}: multi-line message", str(exc)[:200]) from None
                outcomes.append("refused")
                a = None
            except (MemoryError, RecursionError) as exc:
                raise Finding(f"{label}: {type(exc).__name__}", str(exc)[:200]) from None
            except Exception as exc:  # noqa: BLE001 - the whole point: nothing else may escape
                raise Finding(f"{label}: {type(exc).__name__} at {_where(exc)}", str(exc)[:200]) from None
        if native and native[0].strip():
            raise Finding(f"{label}: native output on stderr", native[0][:200].decode(errors="replace"))
        if caught:
            w = caught[0]
            raise Finding(f"{label}: {w.category.__name__} at {Path(w.filename).name}:{w.lineno}", str(w.message)[:200])
        if logged:
            raise Finding(f"{label}: log record from {logged[0].name}", logged[0].getMessage()[:200])
        if a is not None:
            if a.dtype != np.float32 or a.ndim not in (2, 3) or not np.all(np.isfinite(a)):
                raise Finding(f"{label}: bad array", f"{a.dtype} {a.shape} finite={np.all(np.isfinite(a))}")
            if label != "read_height" and not (a.min() >= 0 and a.max() <= 1):
                raise Finding(f"{label}: values outside [0, 1]", f"{a.min()} .. {a.max()}")
            outcomes.append("ok")
    return "ok" if "ok" in outcomes else "refused"


# ------------------------------------------------------------------------------------ the argv check

def subcommand_options() -> dict[str, list[tuple[str, bool]]]:
    """Each subcommand's option strings, with whether the option takes a value."""
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    out = {}
    for name, p in sub.choices.items():
        out[name] = [(s, a.nargs != 0) for a in p._actions for s in a.option_strings if s not in ("-h", "--help")]
    return out


VALUES = ["0", "-5", "1", "2.5", "50", "1e309", "-1e309", "nan", "inf", "-inf", "1e-320", "", " ", "x",
          "-1,1,1", "0,0,0", "1,1,1", "0,0.5,1", "1,2", "1,2,3,4", "a,b,c", "30,20", "90,0", "-89,89",
          "0x0", "16x16", "100000x100000", "-5x10", "32x24", "largest", "1", "-1", "99", "gold", "plain",
          "coin", "ellipse", "rectangle", "ahe", "gradient", "sfs", "ps", "dense", "3", "100", "12345678901234567890",
          "--", "-", "-q", "é", "\x00"]


# The input and output each runnable subcommand takes, for command lines that get past the parser.
WELL_FORMED = {"render": ("h.tiff", "o.png"), "from-depth": ("h.tiff", "o"), "mesh": ("h.tiff", "o.stl"),
               "shape": ("noise.png", "o"), "make": ("noise.png", "o")}


class ArgvWorld:
    """Files a fuzzed command line may name: tiny valid inputs, broken ones, and unwritable outputs."""

    def __init__(self, folder: Path):
        self.folder = folder
        rng = np.random.default_rng(1)
        yy, xx = np.mgrid[:24, :32]
        tifffile.imwrite(folder / "h.tiff", np.clip(10 - np.hypot(yy - 12, xx - 16), 0, None).astype(np.float32))
        Image.fromarray(rng.integers(0, 256, (24, 32), dtype=np.uint8)).save(folder / "noise.png")
        Image.fromarray(((xx > 8) * 255).astype(np.uint8)).save(folder / "mask.png")
        (folder / "empty.png").write_bytes(b"")
        (folder / "a-file").write_text("x")
        (folder / "a-dir").mkdir()
        self.inputs = [str(folder / n) for n in ("h.tiff", "noise.png", "mask.png", "empty.png", "missing.png", "a-dir")]
        self.outputs = [str(folder / "out" / n) for n in ("o", "o.png", "o.stl", "o.obj", "o.glb", "o.xyz")]
        self.outputs += [str(folder / "a-file" / "o"), str(folder / "a-file"), "/proc/basrelief-fuzz/o"]
        self.cwd = folder / "cwd"
        self.cwd.mkdir()

    def clean(self):
        shutil.rmtree(self.folder / "out", ignore_errors=True)
        shutil.rmtree(self.cwd, ignore_errors=True)  # where relative outputs ("-o gold", "-o ''") land
        self.cwd.mkdir()

    @contextlib.contextmanager
    def inside(self):
        """Run with the scratch folder as the working directory, so no output lands in the checkout."""
        prev = os.getcwd()
        os.chdir(self.cwd)
        try:
            yield
        finally:
            os.chdir(prev)


def random_argv(rnd: random.Random, options: dict, world: ArgvWorld) -> list[str]:
    names = sorted(options)
    cmd = rnd.choice(names + ["nope"]) if rnd.random() < 0.97 else ""
    argv = [cmd] if cmd else []
    opts = options.get(cmd, [])
    if rnd.random() < 0.5 and cmd in WELL_FORMED:  # half the time, a command line that parses, to reach run()
        argv += [str(world.folder / WELL_FORMED[cmd][0]), "-o", str(world.folder / "out" / WELL_FORMED[cmd][1])]
        if cmd == "shape":
            argv += ["--light", rnd.choice(["0,0,1", "-1,1,1", "1,1,1", "0,0.5,1"])]
    else:
        if rnd.random() < 0.9:
            argv.append(rnd.choice(world.inputs))
        if rnd.random() < 0.85:
            argv += ["-o", rnd.choice(world.outputs)]
    for _ in range(rnd.randint(0, 5)):
        r = rnd.random()
        if opts and r < 0.75:
            opt, takes = rnd.choice(opts)
            argv.append(opt)
            if takes:
                argv.append(rnd.choice(VALUES + world.inputs + world.outputs))
        elif r < 0.9:
            argv.append(rnd.choice(VALUES + world.inputs))
        else:
            argv.append(rnd.choice(["--help", "--version", "--bogus", "-o", "--light", "-x"]))
    if rnd.random() < 0.7:
        argv.append("-q")
    return argv


def _runnable(argv: list[str]) -> bool:
    return bool(argv) and argv[0] in RUNNABLE and not (argv[0] == "make" and _NOT_IN_MAKE & set(argv))


def check_argv(argv: list[str], world: ArgvWorld) -> str:
    """Run (or, for heavy subcommands, only parse) ``argv``. Returns the outcome; raises :class:`Finding`."""
    err, out = io.StringIO(), io.StringIO()
    try:
        with world.inside(), contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            if _runnable(argv):
                rc = cli.main(list(argv))
            else:
                cli.build_parser().parse_args(cli.join_vector_values(list(argv)))
                rc = "parsed"
    except SystemExit as exc:
        if exc.code not in (0, 2):
            raise Finding(f"SystemExit({exc.code})", " ".join(argv)) from None
        rc = f"argparse {exc.code}"
        lines = err.getvalue().strip().splitlines()
        if exc.code == 2 and len(lines) != 1:
            raise Finding("usage error is not one line", f"{argv}: {lines[:3]}") from None
    except Exception as exc:  # noqa: BLE001 - cli.main must catch everything itself
        raise Finding(f"escaped cli.main: {type(exc).__name__} at {_where(exc)}", f"{argv}: {exc}"[:300]) from None
    finally:
        world.clean()
    text = err.getvalue()
    if "Traceback" in text:
        raise Finding("traceback on stderr", f"{argv}: {text[-300:]}")
    if rc == 1:
        raise Finding(f"internal error: {text.strip().splitlines()[-1][:120] if text.strip() else '?'}", " ".join(argv))
    if isinstance(rc, int) and rc != 0:
        last = text.strip().splitlines()[-1] if text.strip() else ""
        if not last.startswith("basrelief"):
            raise Finding("failure without its one line", f"{argv}: {text[-200:]!r}")
        if "-q" in argv and len(text.strip().splitlines()) != 1:
            raise Finding("quiet failure is not one line", f"{argv}: {text[-300:]!r}")
    return str(rc)


# ------------------------------------------------------------------------------------ the CI runs

@pytest.fixture(scope="module")
def scratch():
    with tempfile.TemporaryDirectory(prefix="basrelief-fuzz-") as d:
        yield Path(d)


@pytest.mark.parametrize("name", SEED_NAMES)
def test_every_seed_file_reads(scratch, name):
    assert check_image_bytes(SEEDS[name], name, scratch) == "ok"


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(name=st.sampled_from(SEED_NAMES), seed=st.integers(0, 2**63 - 1),
       as_name=st.sampled_from([None, "x.png", "x.jpg", "x.tiff", "x.gif"]))
def test_mutated_images_get_a_result_or_a_basrelief_error(scratch, name, seed, as_name):
    data = mutate(SEEDS[name], random.Random(seed))
    check_image_bytes(data, as_name or name, scratch)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=512), ext=st.sampled_from([".png", ".jpg", ".tiff", ".gif", ".webp", ".bmp", ""]))
def test_random_bytes_get_a_result_or_a_basrelief_error(scratch, data, ext):
    check_image_bytes(data, "random" + ext, scratch)


def test_a_png_header_claiming_a_huge_size_is_refused_before_decoding(scratch):
    """A header saying 100k x 100k (or more) is refused by its size, with the pixels never allocated."""
    import tracemalloc

    data = SEEDS["rgb.png"]
    for w, h in [(100_000, 100_000), (2**31 - 1, 8), (8, 2**31 - 1), (7000, 7000)]:
        body = b"IHDR" + struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
        png = data[:12] + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF) + data[33:]
        path = scratch / "huge.png"
        path.write_bytes(png)
        tracemalloc.start()
        try:
            with pytest.raises(BasReliefError, match="megapixels|too large|size"):
                imageio.read_image(path)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < 20 * 2**20, (w, h, peak)  # far below one decoded row band of such an image
        assert check_image_bytes(png, "huge.png", scratch) == "refused"


@pytest.fixture(scope="module")
def world(scratch):
    folder = scratch / "argv"
    folder.mkdir()
    return ArgvWorld(folder)


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(seed=st.integers(0, 2**63 - 1))
def test_random_command_lines_exit_cleanly(world, seed):
    check_argv(random_argv(random.Random(seed), subcommand_options(), world), world)


@pytest.mark.parametrize("argv", [[], ["--help"], ["--version"], ["make", "--help"], ["render"], ["nope"],
                                  ["make", "-o"], ["render", "x", "-o", "y", "--light"], ["shape", "--light", "-1,1,1"]])
def test_edge_command_lines(world, argv):
    assert check_argv(argv, world) in ("argparse 0", "argparse 2", "parsed", "2", "3")
