"""Issue 9: whatever a user drops on basrelief gets a result or one clear line (and the documented exit code).

Every case of the corpus is made here by code (nothing binary is shipped). For each refusal the
command line must exit with the code cli.py documents (2 usage/config, 3 input, 4 no face, 5 output),
print exactly one line naming the problem, print no traceback, and leave nothing behind: no output
folder, no ``*.part`` file, nothing new beside it. Valid photos in odd encodings (16-bit, CMYK, RGBA,
palette, animated GIF, EXIF-rotated, two faces) must simply work. A few cases run the real
``basrelief`` executable, for the process's own exit status and stderr.
"""

from __future__ import annotations

import io
import json
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
import tifffile
from PIL import Image

from basrelief import cli
from basrelief.core import geometry, imageio
from basrelief.core.errors import BasReliefError, ConfigError, FaceNotFoundError, InputError
from conftest import ASTRONAUT, CHELSEA

EXE = Path(sys.executable).with_name("basrelief")
FAST = ["--frame-size", "281x337", "-q", "--no-mesh", "--no-sheet"]
PROMISED = {"height.tiff", "height.png", "render.png", "report.json"}
USAGE, INPUT, NO_FACE, OUTPUT = 2, 3, 4, 5


# ------------------------------------------------------------------------------------ the corpus

def png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png_bomb(width: int = 100_000, height: int = 100_000) -> bytes:
    """A PNG whose (valid, CRC-checked) header claims ``width`` x ``height`` 8-bit grey, with a tiny body."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", ihdr) + png_chunk(b"IDAT", zlib.compress(b"\0" * 4096))
            + png_chunk(b"IEND", b""))


def encoded(img: Image.Image, fmt: str, **kw) -> bytes:
    buf = io.BytesIO()
    img.save(buf, format=fmt, **kw)
    return buf.getvalue()


def build_corpus(folder: Path) -> dict[str, Path]:
    """Every input of the corpus, written into ``folder``; returns name -> path."""
    astro = Image.open(ASTRONAUT).convert("RGB")
    rgb = np.asarray(astro)
    rng = np.random.default_rng(9)
    jpg, png = encoded(astro, "JPEG", quality=90), encoded(astro, "PNG")
    out: dict[str, Path] = {}

    def put(name: str, data: bytes) -> None:
        out[name] = folder / name
        out[name].write_bytes(data)

    def save(name: str, img: Image.Image, **kw) -> None:
        out[name] = folder / name
        img.save(out[name], **kw)

    put("empty.jpg", b"")
    put("text.jpg", b"This is not a photograph, it is a shopping list: eggs, milk.\n")
    put("truncated.jpg", jpg[: len(jpg) // 3])
    put("truncated.png", png[: len(png) // 2])
    put("header-only.png", png[:33])  # signature + IHDR, no pixels at all
    put("bomb.png", png_bomb())
    save("1x1.png", Image.fromarray(np.full((1, 1, 3), 128, np.uint8)))
    save("3x2000.png", Image.fromarray(rng.integers(0, 256, (2000, 3, 3), dtype=np.uint8)))
    save("black.png", Image.fromarray(np.zeros((400, 400, 3), np.uint8)))
    save("white.png", Image.fromarray(np.full((400, 400, 3), 255, np.uint8)))
    save("noise.png", Image.fromarray(rng.integers(0, 256, (400, 400, 3), dtype=np.uint8)))
    out["cat.png"] = CHELSEA
    # Valid photos of a face in every encoding a camera, a scanner or a web page produces.
    save("grey16.png", Image.fromarray((rgb.astype(np.float64) @ geometry.LUMA * 257).astype(np.uint16)))
    save("cmyk.jpg", astro.convert("CMYK"), quality=92)
    rgba = astro.convert("RGBA")
    rgba.putalpha(Image.fromarray(np.where(rng.random(rgb.shape[:2]) < 0.02, 0, 255).astype(np.uint8)))
    save("rgba.png", rgba)
    save("palette.png", astro.convert("P", palette=Image.Palette.ADAPTIVE, colors=256))
    frames = [astro.convert("P", palette=Image.Palette.ADAPTIVE), Image.fromarray(255 - rgb).convert("P")]
    save("animated.gif", frames[0], save_all=True, append_images=frames[1:], duration=200, loop=0)
    exif = Image.Exif()
    exif[0x0112] = 6  # "rotate 90 degrees clockwise to view": the pixels are stored turned left
    save("exif-rotated.jpg", Image.fromarray(np.ascontiguousarray(np.rot90(rgb, 1))), exif=exif, quality=92)
    save("two-faces.png", Image.fromarray(np.concatenate([rgb, rgb[:, ::-1]], axis=1)))
    # Height maps.
    yy, xx = np.mgrid[:48, :64]
    dome = np.clip(20.0 - np.hypot(yy - 24, xx - 32), 0, None).astype(np.float32)
    tifffile.imwrite(folder / "dome.tiff", dome)
    out["dome.tiff"] = folder / "dome.tiff"
    for name, value in (("nan.tiff", np.nan), ("inf.tiff", np.inf), ("-inf.tiff", -np.inf)):
        bad = dome.copy()
        bad[10, 20] = value
        tifffile.imwrite(folder / name, bad)
        out[name] = folder / name
    tifffile.imwrite(folder / "flat.tiff", np.zeros((32, 32), np.float32))
    out["flat.tiff"] = folder / "flat.tiff"
    save("depth16.png", Image.fromarray((dome / dome.max() * 65535).astype(np.uint16)))
    (folder / "depth16.json").write_text("{not json")  # a broken sidecar beside it
    out["a-file"] = folder / "a-file"
    out["a-file"].write_text("I am a file, not a folder\n")
    return out


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> dict[str, Path]:
    return build_corpus(tmp_path_factory.mktemp("corpus"))


# ------------------------------------------------------------------------------------ helpers

def run_main(argv: list[str], capsys) -> tuple[int, list[str]]:
    """``basrelief argv`` in this process: (exit code, stderr lines). argparse's exit counts as its code."""
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    return rc, capsys.readouterr().err.strip().splitlines()


def snapshot(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()} if folder.is_dir() else set()


def assert_refused(rc, err, code: int, needle: str) -> None:
    assert rc == code, f"exit {rc}, expected {code}: {err}"
    assert len(err) == 1, f"expected one line on stderr, got {err}"
    assert err[0].startswith("basrelief"), err
    assert "Traceback" not in err[0] and "internal error" not in err[0]
    assert needle.lower() in err[0].lower(), f"{needle!r} not in {err[0]!r}"


# ------------------------------------------------------------------------------------ refusals

# (case id, input name in the corpus, expected exit code, a word the message must contain)
BAD_PHOTOS = [
    ("empty file", "empty.jpg", INPUT, "empty"),
    ("text named .jpg", "text.jpg", INPUT, "not an image"),
    ("truncated JPEG", "truncated.jpg", INPUT, "truncated"),
    ("truncated PNG", "truncated.png", INPUT, "truncated"),
    ("PNG header, no pixels", "header-only.png", INPUT, "header-only.png"),
    ("decompression bomb 100000x100000", "bomb.png", INPUT, "10,000 megapixels"),
    ("1x1 image", "1x1.png", NO_FACE, "nothing to sculpt"),
    ("3x2000 sliver", "3x2000.png", NO_FACE, "nothing to sculpt"),
    ("all black", "black.png", NO_FACE, "blank"),
    ("all white", "white.png", NO_FACE, "blank"),
    ("missing file", "does-not-exist.png", INPUT, "no such file"),
]


@pytest.mark.parametrize("name,code,needle", [c[1:] for c in BAD_PHOTOS], ids=[c[0] for c in BAD_PHOTOS])
def test_make_refuses_with_one_line_and_leaves_nothing(corpus, tmp_path, capsys, name, code, needle):
    photo = corpus.get(name, tmp_path / name)
    out = tmp_path / "relief"
    rc, err = run_main(["make", photo, "-o", out, *FAST], capsys)
    assert_refused(rc, err, code, needle)
    assert snapshot(tmp_path) == set(), "a failed run left files behind"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["noise.png", "cat.png"])
def test_make_without_a_face_refuses_only_when_a_face_is_required(corpus, tmp_path, capsys, name):
    rc, err = run_main(["make", corpus[name], "-o", tmp_path / "r", "--require-face", *FAST], capsys)
    assert_refused(rc, err, NO_FACE, "no face")
    assert snapshot(tmp_path) == set()
    rc, err = run_main(["make", corpus[name], "-o", tmp_path / "r", *[a for a in FAST if a != "-q"]], capsys)
    assert rc == 0 and any("no face" in line and "main subject" in line for line in err), err  # the warning


def test_make_refuses_a_missing_face_index_and_names_the_count(corpus, tmp_path, capsys):
    rc, err = run_main(["make", corpus["two-faces.png"], "-o", tmp_path / "r", "--face", "2", *FAST], capsys)
    assert_refused(rc, err, USAGE, "2 face(s)")
    assert snapshot(tmp_path) == set()


HEIGHT_COMMANDS = ["render", "from-depth", "mesh"]


def _height_argv(command: str, height: Path, out: Path) -> list:
    target = {"render": out / "picture.png", "from-depth": out / "relief", "mesh": out / "relief.stl"}[command]
    return [command, height, "-o", target, "-q"]


@pytest.mark.parametrize("command", HEIGHT_COMMANDS)
@pytest.mark.parametrize("name,needle", [("nan.tiff", "NaN"), ("inf.tiff", "infinite"), ("-inf.tiff", "infinite"),
                                         ("empty.jpg", "empty"), ("truncated.png", "truncated"),
                                         ("depth16.png", "depth16.json")])
def test_height_commands_refuse_bad_height_maps(corpus, tmp_path, capsys, command, name, needle):
    rc, err = run_main(_height_argv(command, corpus[name], tmp_path / "out"), capsys)
    assert_refused(rc, err, INPUT, needle)
    assert snapshot(tmp_path) == set()


def test_from_depth_refuses_a_flat_depth_map(corpus, tmp_path, capsys):
    rc, err = run_main(["from-depth", corpus["flat.tiff"], "-o", tmp_path / "r", "-q"], capsys)
    assert_refused(rc, err, INPUT, "flat")
    assert snapshot(tmp_path) == set()


# (case id, argv after the input, expected code, a word of the message); "{dome}" / "{photo}" are filled in.
BAD_NUMBERS = [
    ("make --ratio 0", ["make", "{photo}", "--ratio", "0"], USAGE, "--ratio"),
    ("make --ratio -5", ["make", "{photo}", "--ratio", "-5"], USAGE, "--ratio"),
    ("make --ratio nan", ["make", "{photo}", "--ratio", "nan"], USAGE, "--ratio"),
    ("make --frame-size 0x0", ["make", "{photo}", "--frame-size", "0x0"], USAGE, "0x0"),
    ("make --frame-size 100000x100000", ["make", "{photo}", "--frame-size", "100000x100000"], USAGE, "100000x100000"),
    ("make --frame-size banana", ["make", "{photo}", "--frame-size", "banana"], USAGE, "--frame-size"),
    ("make --face -1", ["make", "{photo}", "--face", "-1"], USAGE, "--face"),
    ("from-depth --ratio 0", ["from-depth", "{dome}", "--ratio", "0"], USAGE, "--ratio"),
    ("from-depth --ratio -5", ["from-depth", "{dome}", "--ratio", "-5"], USAGE, "--ratio"),
    ("from-depth --ratio 1e-320", ["from-depth", "{dome}", "--ratio", "1e-320"], USAGE, "ratio"),
    ("from-depth --light 0,0,0", ["from-depth", "{dome}", "--light", "0,0,0"], USAGE, "zero"),
    ("from-depth --clip 0", ["from-depth", "{dome}", "--clip", "0"], USAGE, "clip"),
    ("from-depth --mix inf", ["from-depth", "{dome}", "--mix", "inf"], USAGE, "mix"),
    ("render --light 0,0,0", ["render", "{dome}", "--light", "0,0,0"], USAGE, "zero"),
    ("render --light 1,nan,1", ["render", "{dome}", "--light", "1,nan,1"], USAGE, "finite"),
    ("render --view 90,0", ["render", "{dome}", "--view", "90,0"], USAGE, "view"),
    ("render --exaggerate -5", ["render", "{dome}", "--exaggerate", "-5"], USAGE, "--exaggerate"),
    ("render --exaggerate 1e300", ["render", "{dome}", "--exaggerate", "1e300"], USAGE, "exaggerate"),
    ("shape --ratio -5", ["shape", "{dome}", "--light", "0,0,1", "--ratio", "-5"], USAGE, "--ratio"),
    ("shape light from behind", ["shape", "{dome}", "--light", "0,0,-1"], USAGE, "front"),
    ("mesh --diameter-mm -5", ["mesh", "{dome}", "--shape", "coin", "--diameter-mm", "-5"], USAGE, "diameter"),
    ("mesh --width-mm 0", ["mesh", "{dome}", "--width-mm", "0"], USAGE, "width"),
    ("mesh --triangles 3", ["mesh", "{dome}", "--triangles", "3"], USAGE, "triangles"),
]


@pytest.mark.parametrize("argv,code,needle", [c[1:] for c in BAD_NUMBERS], ids=[c[0] for c in BAD_NUMBERS])
def test_absurd_numbers_are_refused_before_any_output(corpus, tmp_path, capsys, argv, code, needle):
    argv = [a.format(photo=ASTRONAUT, dome=corpus["dome.tiff"]) for a in argv]
    out = tmp_path / ("out.stl" if argv[0] == "mesh" else "out.png" if argv[0] == "render" else "out")
    rc, err = run_main([*argv, "-o", out, "-q"] + (["--no-mesh", "--no-sheet"] if argv[0] == "make" else []), capsys)
    assert_refused(rc, err, code, needle)
    assert snapshot(tmp_path) == set()


# Unwritable outputs. We run as root, where a chmod 0o500 folder still takes writes, so "cannot be
# written" is made the way no permission bit can lift: a path *under a regular file*, and /proc.
@pytest.mark.parametrize("command", ["from-depth", "render", "mesh", "make"])
@pytest.mark.parametrize("where", ["under a file", "under a file, deeper", "in /proc", "an existing file"])
def test_unwritable_outputs_exit_5_and_leave_nothing(corpus, tmp_path, capsys, command, where):
    blocker = tmp_path / "a-file"
    blocker.write_text("occupied\n")
    name = {"render": "pic.png", "mesh": "relief.stl"}.get(command, "out")
    target = {"under a file": blocker / name, "under a file, deeper": blocker / "sub" / name,
              "in /proc": Path("/proc/basrelief-test") / name, "an existing file": blocker}[where]
    if where == "an existing file" and command in ("render", "mesh"):
        pytest.skip("render and mesh write one file: an existing one is replaced, as documented")
    source = ASTRONAUT if command == "make" else corpus["dome.tiff"]
    extra = FAST if command == "make" else ["-q"]
    rc, err = run_main([command, source, "-o", target, *extra], capsys)
    assert rc == OUTPUT, (rc, err)
    assert len(err) == 1 and "internal error" not in err[0], err
    assert "a-file" in err[0] or "/proc" in err[0], err
    assert snapshot(tmp_path) == {"a-file"} and blocker.read_text() == "occupied\n"


def test_render_replaces_an_existing_picture_atomically(corpus, tmp_path, capsys):
    target = tmp_path / "pic.png"
    target.write_bytes(b"old")
    rc, err = run_main(["render", corpus["dome.tiff"], "-o", target, "-q"], capsys)
    assert rc == 0 and err == []
    assert Image.open(target).size == (64, 48)
    assert snapshot(tmp_path) == {"pic.png"}


# ------------------------------------------------------------------------------------ valid odd photos

ODD_BUT_VALID = ["grey16.png", "cmyk.jpg", "rgba.png", "palette.png", "animated.gif", "exif-rotated.jpg", "two-faces.png"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ODD_BUT_VALID)
def test_valid_photos_in_odd_encodings_make_a_relief(corpus, tmp_path, capsys, name):
    out = tmp_path / "relief"
    rc, err = run_main(["make", corpus[name], "-o", out, *FAST], capsys)
    assert rc == 0, err
    assert err == []  # --quiet: nothing at all on stderr
    assert PROMISED <= snapshot(out)
    report = json.loads((out / "report.json").read_text())
    # A real face was found: no whole-image fallback (two faces are only said to be two).
    assert [w for w in report["warnings"] if not (name == "two-faces.png" and "2 faces" in w)] == []
    heights = imageio.read_height(out / "height.tiff")
    assert heights.shape == (337, 281) and np.all(np.isfinite(heights))
    # SFS averages two reliefs each scaled to 50:1 (paper section 3.4), so the mean spans at most that.
    assert 0.8 * 281 / 50 < heights.max() <= 281 / 50 * (1 + 1e-5)
    assert not [p for p in tmp_path.rglob("*.part*")]


def test_odd_encodings_read_as_the_same_picture(corpus):
    ref = imageio.read_image(ASTRONAUT)
    for name, tol in [("grey16.png", 1e-3), ("cmyk.jpg", 0.06), ("palette.png", 0.06), ("animated.gif", 0.06),
                      ("exif-rotated.jpg", 0.05), ("rgba.png", 0.03)]:
        got = imageio.read_image(corpus[name])
        assert got.shape == ref.shape, name
        assert np.abs(got - ref).mean() < tol, name  # the GIF's first frame, the EXIF turn undone, ...


def test_exif_rotation_is_undone_before_the_face_is_found(corpus):
    raw = np.asarray(Image.open(corpus["exif-rotated.jpg"]).convert("L"), np.float32) / 255
    upright = imageio.read_image(corpus["exif-rotated.jpg"])
    ref = imageio.read_image(ASTRONAUT)
    assert np.abs(raw - ref).mean() > 4 * np.abs(upright - ref).mean()  # the stored pixels really are turned


@pytest.mark.slow
def test_two_faces_pick_by_index(corpus, tmp_path, capsys):
    rc, err = run_main(["make", corpus["two-faces.png"], "-o", tmp_path / "r", "--face", "1", *FAST], capsys)
    assert rc == 0, err
    affine = np.array(json.loads((tmp_path / "r" / "report.json").read_text())["affine_photo_to_height"])
    # The second face is the mirrored astronaut on the right half: its frame's centre maps from x > 512.
    centre_in_photo = np.linalg.solve(affine[:, :2], np.array([281 / 2, 337 / 2]) - affine[:, 2])
    assert centre_in_photo[0] > 512


# ------------------------------------------------------------------------------------ the Python API

@pytest.mark.parametrize("name", ["empty.jpg", "text.jpg", "truncated.jpg", "truncated.png", "header-only.png",
                                  "bomb.png", "does-not-exist.png"])
def test_read_image_raises_input_error(corpus, tmp_path, name):
    with pytest.raises(InputError, match=name):
        imageio.read_image(corpus.get(name, tmp_path / name))


@pytest.mark.parametrize("name", ["nan.tiff", "inf.tiff", "-inf.tiff", "empty.jpg", "bomb.png", "depth16.png"])
def test_read_height_raises_input_error(corpus, name):
    with pytest.raises(InputError):
        imageio.read_height(corpus[name])


def test_read_height_reads_what_pillow_cannot(tmp_path):
    depth = np.linspace(0, 1e3, 30 * 20).reshape(30, 20)  # numpy's default float64, as GIS tools write
    tifffile.imwrite(tmp_path / "d64.tiff", depth)
    np.testing.assert_allclose(imageio.read_height(tmp_path / "d64.tiff"), depth, rtol=1e-6)
    tifffile.imwrite(tmp_path / "d16.tiff", depth.astype(np.float16))
    assert imageio.read_height(tmp_path / "d16.tiff").shape == (30, 20)
    tifffile.imwrite(tmp_path / "c.tiff", depth.astype(np.complex64))
    with pytest.raises(InputError, match="complex"):
        imageio.read_height(tmp_path / "c.tiff")


def test_read_image_maps_a_huge_float_range_without_nan(tmp_path):
    f = np.full((8, 8), 3e38, np.float32)
    f[0, 0] = -3e38
    tifffile.imwrite(tmp_path / "huge.tiff", f)
    a = imageio.read_image(tmp_path / "huge.tiff")
    assert np.all(np.isfinite(a)) and a[0, 0] == 0 and a[1, 1] == 1


@pytest.mark.parametrize("sidecar", ["{broken", '{"min": "low", "max": 1}', '{"max": 1}', "[0, 1]",
                                     '{"min": 0, "max": Infinity}'])
def test_a_broken_png_sidecar_is_named(tmp_path, sidecar):
    Image.fromarray(np.arange(64, dtype=np.uint16).reshape(8, 8) * 1000).save(tmp_path / "h.png")
    (tmp_path / "h.json").write_text(sidecar)
    with pytest.raises(InputError, match="h.json"):
        imageio.read_height(tmp_path / "h.png")


@pytest.mark.parametrize("name,require_face", [("black.png", False), ("white.png", False), ("1x1.png", False),
                                               ("noise.png", True), ("cat.png", True)])
def test_make_relief_raises_a_basrelief_error(corpus, name, require_face):
    from basrelief.config import PipelineConfig
    from basrelief.relief.pipeline import make_relief

    with pytest.raises(FaceNotFoundError):
        make_relief(imageio.read_image(corpus[name], colour=True), PipelineConfig(require_face=require_face))


@pytest.mark.parametrize("array", [np.zeros((0, 0)), np.zeros(5), np.zeros((4, 4, 4)), np.zeros((0, 7, 3))],
                         ids=["0x0", "1-D", "4 channels", "0x7 RGB"])
def test_make_relief_refuses_arrays_that_are_not_pictures(array):
    from basrelief.relief.pipeline import make_relief

    with pytest.raises(ConfigError):
        make_relief(array)


@pytest.mark.slow
def test_make_relief_of_the_subject_answers_every_degenerate_photo(corpus):
    from basrelief.config import PipelineConfig, replace
    from basrelief.relief.pipeline import make_relief

    cfg = PipelineConfig()
    cfg = replace(cfg, size=(141, 169))
    for name in ["1x1.png", "3x2000.png", "black.png", "noise.png"]:
        try:
            relief = make_relief(imageio.read_image(corpus[name], colour=True), cfg)
        except BasReliefError:
            continue  # a clear refusal is an answer too (a black photo has nothing to relight)
        assert np.all(np.isfinite(relief.heights)) and relief.warnings, name


# ------------------------------------------------------------------------------------ the real executable

def run_exe(*argv) -> subprocess.CompletedProcess:
    return subprocess.run([str(EXE), *map(str, argv)], capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(not EXE.exists(), reason="the basrelief script is not installed in this environment")
@pytest.mark.parametrize("case", ["bomb", "noise", "ratio", "under a file", "nan height", "unknown option"])
def test_the_executable_exits_with_the_code_and_one_stderr_line(corpus, tmp_path, case):
    out = tmp_path / "out"
    argv, code = {
        "bomb": (["make", corpus["bomb.png"], "-o", out, "-q"], INPUT),
        "noise": (["make", corpus["noise.png"], "-o", out, "--require-face", *FAST], NO_FACE),
        "ratio": (["make", ASTRONAUT, "-o", out, "--ratio", "-5"], USAGE),
        "under a file": (["from-depth", corpus["dome.tiff"], "-o", corpus["a-file"] / "out", "-q"], OUTPUT),
        "nan height": (["render", corpus["nan.tiff"], "-o", out / "p.png"], INPUT),
        "unknown option": (["render", corpus["dome.tiff"], "-o", out / "p.png", "--shiny"], USAGE),
    }[case]
    proc = run_exe(*argv)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == code, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("basrelief"), proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert snapshot(tmp_path) == set()
