"""Issue 28, "What a maker trips over": each case as a maker meets it, on the bundled photos.

A small photo, several faces, an upside-down photo, a face index that is not there, an output that cannot
be written, a depth map that is no depth map, shape from shading without a mask, the --help texts and a batch
rerun with other options: each must say what happened (a warning, a usage error) instead of quietly making
something else.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from basrelief import cli
from basrelief.face.detect import detect_faces
from basrelief.face.landmarks import NOSE_TIP, find_landmarks
from basrelief.face.segment import person_probability, subject_mask
from basrelief.core.imageio import read_height, read_image
from basrelief.options import run_config
from basrelief.relief.pipeline import make_relief
from conftest import ASTRONAUT

SMALL = "281x337"  # a small working frame: the same code, a fifth of the pixels
FAST = ["--frame-size", SMALL, "--no-mesh", "--no-sheet"]
USAGE = 2


def run_main(argv, capsys) -> tuple[int, list[str]]:
    """``basrelief argv`` in this process: (exit code, stderr lines)."""
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    return rc, capsys.readouterr().err.strip().splitlines()


def save(path: Path, rgb: np.ndarray) -> Path:
    Image.fromarray((np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8)).save(path)
    return path


@pytest.fixture(scope="module")
def astronaut() -> np.ndarray:
    return read_image(ASTRONAUT, colour=True)


@pytest.fixture(scope="module")
def two_people(astronaut) -> np.ndarray:
    """The astronaut and, beside her, a 0.75 copy of her photo: the selfie model makes one piece of the two."""
    small = cv2.resize(astronaut, (384, 384), interpolation=cv2.INTER_AREA)
    canvas = np.zeros((512, 896, 3), np.float32)
    canvas[:, :512] = astronaut
    canvas[128:, 512:] = small
    return canvas


# ------------------------------------------------------------------------------ 7: a photo too small

def test_a_tiny_photo_is_said_to_be_magnified(astronaut, tmp_path, capsys):
    tiny = save(tmp_path / "tiny.png", cv2.resize(astronaut, (64, 64), interpolation=cv2.INTER_AREA))
    rc, err = run_main(["make", tiny, "-o", tmp_path / "r", *FAST], capsys)
    assert rc == 0, err
    warned = [w for w in json.loads((tmp_path / "r" / "report.json").read_text())["warnings"] if "64x64" in w]
    assert len(warned) == 1 and "281x337" in warned[0], warned
    assert any("64x64" in line for line in err)  # and on stderr
    rc, err = run_main(["make", ASTRONAUT, "-o", tmp_path / "a", *FAST], capsys)
    assert rc == 0 and not any("magnifies" in line for line in err), err  # the bundled photo is large enough


def test_a_speck_of_noise_is_said_to_be_magnified(tmp_path, capsys):
    noise = np.random.default_rng(28).random((12, 12, 3))
    rc, err = run_main(["make", save(tmp_path / "n.png", noise), "-o", tmp_path / "r", *FAST], capsys)
    assert rc == 0, err
    assert any("12x12" in line and "281x337" in line for line in err), err


# ------------------------------------------------------------------------------ 8: several faces

def test_the_other_person_is_left_out_of_the_silhouette(two_people):
    faces = detect_faces(two_people)
    assert len(faces) == 2 and faces[0].centre[0] < 512 < faces[1].centre[0]
    nose = find_landmarks(two_people).points[NOSE_TIP, :2]
    together = person_probability(two_people) > 0.5
    mask = subject_mask(two_people, nose=nose, face=(faces[0].centre, faces[0].size),
                        others=[(faces[1].centre, faces[1].size)]).mask
    (ox, oy), (mx, my) = np.round(faces[1].centre).astype(int), np.round(faces[0].centre).astype(int)
    assert together[oy, ox] and together[:, 650:].mean() > 0.3  # the selfie model sees both people
    assert mask[my, mx] and not mask[oy, ox]
    assert mask[:, 650:].mean() < 0.01  # nothing of the second person's body either
    assert mask[:, :300].mean() > 0.5  # while the astronaut's own bust is whole


def test_several_faces_are_counted_in_a_warning(two_people):
    relief = make_relief(two_people, run_config({"frame_size": SMALL}).pipeline)
    said = [w for w in relief.warnings if "2 faces" in w]
    assert len(said) == 1 and "--face" in said[0], relief.warnings


# ------------------------------------------------------------------------------ 10: --face N out of range

def test_a_face_index_that_is_not_there_is_a_usage_error(tmp_path, capsys):
    rc, err = run_main(["make", ASTRONAUT, "-o", tmp_path / "r", "--face", "3", *FAST], capsys)
    assert rc == USAGE, err
    assert len(err) == 1 and "1 face(s)" in err[0] and "--face 3" in err[0], err
    assert not (tmp_path / "r").exists()


# ------------------------------------------------------------------------------ 11: an output that cannot be written

OUTPUT = 5


def _unwritable(tmp_path: Path) -> list[Path]:
    """Places no output can go (as root too): under a file, and in /proc."""
    a_file = tmp_path / "a-file"
    a_file.write_text("not a folder")
    return [a_file / "sub" / "out", Path("/proc/basrelief-x/out")]


@pytest.mark.parametrize("command", ["make", "from-depth", "shape", "batch", "mesh", "render"])
def test_an_unwritable_output_is_refused_before_the_input_is_read(tmp_path, capsys, command):
    # The input does not exist: reading it first would exit 3 (input missing); the output comes first.
    missing = tmp_path / "no-such-input.png"
    extra = {"shape": ["--light", "0,0.5,1"]}.get(command, [])
    for out in _unwritable(tmp_path):
        target = out.with_suffix(".stl") if command == "mesh" else out.with_suffix(".png") if command == "render" else out
        rc, err = run_main([command, missing, "-o", target, *extra], capsys)
        assert rc == OUTPUT, (command, out, err)
        assert len(err) == 1 and ("a-file: is a file" in err[0] or "/proc" in err[0]), err  # names the place


def test_reverse_refuses_an_unwritable_output_before_reading_its_picture(tmp_path, capsys):
    for out in _unwritable(tmp_path):
        rc, err = run_main(["reverse", "-o", out, "--text", "ONE", "--image", tmp_path / "no-such.png"], capsys)
        assert rc == OUTPUT and len(err) == 1 and ("a-file: is a file" in err[0] or "/proc" in err[0]), err


def test_make_refuses_an_unwritable_output_at_once(tmp_path, capsys):
    import time

    for out in _unwritable(tmp_path):
        t = time.perf_counter()
        rc, err = run_main(["make", ASTRONAUT, "-o", out, *FAST], capsys)
        assert rc == OUTPUT and time.perf_counter() - t < 0.5, (out, err)  # the relief takes seconds


# ------------------------------------------------------------------------------ 13: from-depth's inputs and files

def _dome(h: int = 96, w: int = 128) -> np.ndarray:
    yy, xx = np.mgrid[:h, :w]
    return np.clip(40.0 - np.hypot(yy - h / 2, xx - w / 2), 0, None)


def _from_depth(path: Path, out: Path, capsys, *extra) -> tuple[dict, list[str]]:
    rc, err = run_main(["from-depth", path, "-o", out, *extra], capsys)
    assert rc == 0, err
    return json.loads((out / "report.json").read_text()), err


def test_from_depth_warns_of_an_8_bit_depth_map(tmp_path, capsys):
    d = _dome()
    Image.fromarray((d / d.max() * 255).astype(np.uint8)).save(tmp_path / "d8.png")
    cv2.imwrite(str(tmp_path / "d16.png"), (d / d.max() * 65535).astype(np.uint16))
    rep, err = _from_depth(tmp_path / "d8.png", tmp_path / "r8", capsys)
    said = [w for w in rep["warnings"] if "256 levels" in w]
    assert len(said) == 1 and "terraces" in said[0] and any("256 levels" in line for line in err)
    rep, _ = _from_depth(tmp_path / "d16.png", tmp_path / "r16", capsys)
    assert not [w for w in rep["warnings"] if "levels" in w or "colour" in w], rep["warnings"]


def test_from_depth_warns_of_a_colour_photo(astronaut, tmp_path, capsys):
    save(tmp_path / "photo.png", cv2.resize(astronaut, (128, 128), interpolation=cv2.INTER_AREA))
    rep, _ = _from_depth(tmp_path / "photo.png", tmp_path / "r", capsys)
    said = [w for w in rep["warnings"] if "colour" in w]
    assert len(said) == 1 and "red, green and blue" in said[0] and "luma" in said[0], rep["warnings"]
    grey = np.repeat(np.asarray(Image.open(tmp_path / "photo.png").convert("L"))[..., None], 3, axis=-1)
    Image.fromarray(grey).save(tmp_path / "grey-as-rgb.png")  # three equal channels: no photo, no colour warning
    rep, _ = _from_depth(tmp_path / "grey-as-rgb.png", tmp_path / "g", capsys)
    assert not [w for w in rep["warnings"] if "colour" in w], rep["warnings"]


def test_from_depth_writes_relief_stl_as_make_does(tmp_path, capsys):
    import tifffile

    tifffile.imwrite(tmp_path / "d.tiff", _dome().astype(np.float32))
    rep, _ = _from_depth(tmp_path / "d.tiff", tmp_path / "r", capsys, "--shape", "coin", "--size-mm", "30")
    assert {"height.tiff", "height.png", "render.png", "relief.stl", "report.json"} <= \
        {p.name for p in (tmp_path / "r").iterdir()}
    assert rep["mesh"]["path"] == "relief.stl" and rep["mesh"]["watertight"] and rep["mesh"]["shape"] == "coin"
    assert rep["mesh"]["size_mm"][0] == pytest.approx(30, abs=0.1)
    rep, _ = _from_depth(tmp_path / "d.tiff", tmp_path / "n", capsys, "--no-mesh")
    assert not (tmp_path / "n" / "relief.stl").exists() and rep["mesh"] is None


# ------------------------------------------------------------------------------ 14: shape from shading without a mask

def test_shape_from_shading_finds_the_relief_without_a_mask(tmp_path, capsys):
    from basrelief.core.geometry import unit
    from support.roundtrip import exact_images, held_out_relief

    relief, mask = held_out_relief(shape=(211, 176))  # a held-out ICT face at 50:1, the field around it
    image = exact_images(relief, [unit((0.0, 0.5, 1.0))])[0]  # the paper's light
    Image.fromarray(np.round(np.clip(image, 0, 1) * 255).astype(np.uint8)).save(tmp_path / "i.png")
    rc, err = run_main(["shape", tmp_path / "i.png", "--light", "0,0.5,1", "-o", tmp_path / "r"], capsys)
    assert rc == 0, err
    got = read_height(tmp_path / "r" / "height.tiff")
    r = float(np.corrcoef(got[mask], relief[mask])[0, 1])
    assert r > 0.6, r  # measured 0.91 (0.90 with the true mask; -0.28 when the whole image was taken as the relief)
    rep = json.loads((tmp_path / "r" / "report.json").read_text())
    assert any("found automatically" in w for w in rep["warnings"]) and any("found automatically" in l for l in err)
    assert (tmp_path / "r" / "relief.stl").exists() and rep["mesh"]["watertight"]


# ------------------------------------------------------------------------------ 9: an upside-down photo

def test_turn_matrix_follows_numpy_rot90():
    from basrelief.relief.locate import turn_matrix

    photo = np.zeros((5, 7))
    photo[1, 4] = 1  # x 4, y 1
    for k in range(4):
        y, x = np.argwhere(np.rot90(photo, k))[0]
        assert tuple(turn_matrix(k, photo.shape) @ [4, 1, 1]) == (x, y, 1), k


@pytest.mark.slow
def test_an_upside_down_photo_is_turned_and_its_affine_stays_the_photos(astronaut, tmp_path, capsys):
    flipped = save(tmp_path / "flipped.png", astronaut[::-1, ::-1])
    rc, err = run_main(["make", ASTRONAUT, "-o", tmp_path / "up", *FAST], capsys)
    assert rc == 0, err
    rc, err = run_main(["make", flipped, "-o", tmp_path / "down", *FAST], capsys)
    assert rc == 0, err
    up, down = (json.loads((tmp_path / d / "report.json").read_text()) for d in ("up", "down"))
    said = [w for w in down["warnings"] if "turned 180 degrees" in w]
    assert len(said) == 1 and any("turned 180" in line for line in err), down["warnings"]
    assert not [w for w in up["warnings"] if "turned" in w]
    h, w = astronaut.shape[:2]
    nose = np.array(up["landmarks_photo_px"])[NOSE_TIP, :2]
    nose_flipped = np.array([w - 1, h - 1]) - nose  # the same point in the flipped photo's pixels
    assert np.abs(np.array(down["landmarks_photo_px"])[NOSE_TIP, :2] - nose_flipped).max() < 3
    a_up, a_down = np.array(up["affine_photo_to_height"]), np.array(down["affine_photo_to_height"])
    # Both affines take the nose to the same place of the height map, each from its own photo's pixels.
    assert np.abs((a_up @ [*nose, 1]) - (a_down @ [*nose_flipped, 1])).max() < 3
    heights = [read_height(tmp_path / d / "height.tiff") for d in ("up", "down")]
    assert np.corrcoef(heights[0].ravel(), heights[1].ravel())[0, 1] > 0.9  # the same relief, not a pillow


def test_a_photo_with_no_face_gets_none_from_turning_it_and_a_turned_small_face_is_still_found():
    import cv2
    import skimage.data

    from basrelief.config import PipelineConfig
    from basrelief.relief.locate import _find_face

    # scikit-image's rocket turned 90 degrees and its galaxy field turned 180 each showed a "face" the landmark
    # model half believed (0.67 and 0.54): a human face was sculpted onto a rocket
    for photo in (skimage.data.rocket(), skimage.data.hubble_deep_field()):
        lm, turn, why = _find_face(np.ascontiguousarray(photo, np.float32) / 255.0, PipelineConfig())
        assert lm is None and turn == 0 and "no face" in why
    small = cv2.resize(np.asarray(Image.open(ASTRONAUT).convert("RGB")), (160, 160), interpolation=cv2.INTER_AREA)
    lm, turn, _ = _find_face(np.ascontiguousarray(np.rot90(small, 1), np.float32) / 255.0, PipelineConfig())
    assert lm is not None and turn != 0 and lm.score > 0.95  # found in a turn of it, and believed


# ------------------------------------------------------------------------------ 17: batch

@pytest.fixture(scope="module")
def cluster():
    import distributed

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=40) as c, distributed.Client(c) as client:
        yield c, client


@pytest.mark.slow
def test_a_batch_rerun_with_other_options_says_it_replaced_the_folder(tmp_path, capsys, cluster):
    from basrelief.batch import batch

    (tmp_path / "in").mkdir()
    Image.open(ASTRONAUT).convert("RGB").save(tmp_path / "in" / "astro.png")
    options = {"frame_size": SMALL, "mesh": False, "sheet": False}
    first = batch(tmp_path / "in", tmp_path / "out", {**options, "method": "ps"}, scheduler=cluster[1])
    assert first.counts["ok"] == 1
    err = capsys.readouterr().err
    lines = err.replace("\r", "\n").split("\n")
    # The dashboard's line is a line of its own, printed before the progress bar starts, not into its line.
    assert any(line == "no dashboard (install bokeh for one)" or line.startswith("dashboard: http") for line in lines)
    before = err[:err.index("dashboard")]
    assert "|" not in before and "\r" not in before and "photo" not in before, err
    assert not any("replaces" in line for line in lines)
    second = batch(tmp_path / "in", tmp_path / "out", {**options, "method": "sfs"}, scheduler=cluster[1])
    err = capsys.readouterr().err
    assert second.counts["ok"] == 1
    said = [line for line in err.replace("\r", "\n").split("\n") if "replaces the earlier run" in line]
    assert len(said) == 1 and "method ps -> sfs" in said[0] and said[0].startswith("astro:"), err
    assert "method ps -> sfs" in second.results[0].reason  # and in summary.csv
    assert json.loads((tmp_path / "out" / "astro" / "report.json").read_text())["method"] == "sfs"
    third = batch(tmp_path / "in", tmp_path / "out", {**options, "method": "sfs"}, scheduler=cluster[1])
    assert third.counts["skipped"] == 1 and "replaces" not in capsys.readouterr().err  # the same options: kept


@pytest.mark.slow
def test_a_bad_option_in_a_batch_list_is_a_usage_error(tmp_path, capsys, cluster):
    Image.open(ASTRONAUT).convert("RGB").save(tmp_path / "astro.png")
    (tmp_path / "list.csv").write_text("photo,method,ratio\nastro.png,,40\nastro.png,magic,\n")
    rc, err = run_main(["batch", tmp_path / "list.csv", "-o", tmp_path / "out", "-q", "--frame-size", SMALL,
                        "--no-mesh", "--no-sheet", "--scheduler", cluster[0].scheduler_address], capsys)
    assert rc == USAGE, err
    assert len(err) == 1 and "line 3" in err[0] and "method" in err[0] and "magic" in err[0], err


# ------------------------------------------------------------------------------ 15: the --help texts

COMMAND_NAMES = ["make", "batch", "serve", "shape", "from-depth", "render", "mesh", "reverse", "train", "template"]


def help_text(command: str) -> str:
    """``basrelief COMMAND --help``, as printed."""
    return cli.build_parser((command,))._subparsers._group_actions[0].choices[command].format_help()


def help_entries(text: str) -> dict[str, str]:
    """Each option's entry of a --help text, by its first flag, its wrapped lines joined."""
    entries: dict[str, str] = {}
    flag = None
    for line in text.splitlines():
        stripped = line.strip()
        if line.startswith("  -"):
            flag = stripped.split()[0].rstrip(",")
            entries[flag] = stripped
        elif flag and line.startswith("       ") and stripped:
            entries[flag] += " " + stripped
        else:
            flag = None
    return entries


@pytest.mark.parametrize("command", COMMAND_NAMES)
def test_help_has_readable_metavars_and_one_default_per_option(command):
    entries = help_entries(help_text(command))
    assert entries, command
    for flag, entry in entries.items():
        words = entry.split()
        # argparse's own metavar is the option's name in capitals (LIGHT, DEPTH_SCALE): each is given one instead
        if len(words) > 1 and words[1] == flag.lstrip("-").replace("-", "_").upper():
            pytest.fail(f"{command} {flag}: metavar {words[1]} is its name in capitals")
        assert entry.count("default") <= 1, (command, flag, entry)


def test_make_help_names_the_frame_size_and_the_outlines_as_they_are():
    entries = help_entries(help_text("make"))
    assert "--size" not in entries and entries["--frame-size"].startswith("--frame-size WxH")
    assert "pixels" in entries["--frame-size"] and "--size-mm" in entries["--frame-size"]
    size_mm = entries["--size-mm"]
    assert not any(word in size_mm for word in ("medal", "cameo", "plaque"))  # the outlines' own names
    assert all(outline in size_mm for outline in ("rectangle", "ellipse", "coin")) and "mm" in size_mm
    assert entries["--design-light"].count("0,0.5,1") == 1


def test_the_former_size_flag_and_column_still_mean_the_frame(tmp_path):
    args = cli.build_parser(("make",)).parse_args(["make", "x.png", "--size", "281x337"])
    assert args.frame_size == (281, 337)  # parsed once, at the door
    assert run_config({"size": "281x337"}).pipeline.size == (281, 337)
    from basrelief.batch import read_inputs

    (tmp_path / "list.csv").write_text("photo,size\na.png,201x241\n")
    assert read_inputs(tmp_path / "list.csv")[0].run.pipeline.size == (201, 241)
