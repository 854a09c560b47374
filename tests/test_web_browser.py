"""The page in a real Chromium (Debian's, through Playwright) against the real server on 127.0.0.1.

A maker's session: every control set and sent, the stages ticking off, the relief in the three.js
viewer (gold, lit, the light and the exaggeration changing it, the view saved as a PNG), every
download opened (the STL watertight and of the asked size), the job link reopened, a second job that
clears the first, and the messages for a file that is not a picture and a photo without a face.
``BASRELIEF_SCREENSHOTS=folder`` keeps the screenshots (1280 px and a phone's 390 px).
"""

from __future__ import annotations

import io
import json
import os
import socket
import threading
import time

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
if not os.path.exists(CHROMIUM):
    pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium)", allow_module_level=True)
playwright = pytest.importorskip("playwright.sync_api", reason="playwright is missing (pip install playwright)")
uvicorn = pytest.importorskip("uvicorn")
trimesh = pytest.importorskip("trimesh")

from basrelief.web.jobs import ServeConfig  # noqa: E402
from basrelief.outputs import STAGES  # noqa: E402
from basrelief.web.app import create_app  # noqa: E402
from conftest import ASTRONAUT, CHELSEA  # noqa: E402

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
SHOTS = os.environ.get("BASRELIEF_SCREENSHOTS")  # a folder: also keep the page's screenshots there
PHONE = {"width": 390, "height": 844}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    app = create_app(ServeConfig(workdir=str(tmp_path_factory.mktemp("work"))))
    port = free_port()
    srv = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    t0 = time.monotonic()
    while not srv.started:
        assert time.monotonic() - t0 < 10, "the server did not start"
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}"
    srv.should_exit = True
    thread.join(10)
    app.state.jobs.close()


@pytest.fixture(scope="module")
def browser():
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.float32)


def shot(page, name: str) -> None:
    if SHOTS:
        page.evaluate("window.scrollTo(0, 0)")  # the viewer is sticky: from the top it sits beside the form
        page.wait_for_timeout(200)
        page.screenshot(path=f"{SHOTS}/{name}.png", full_page=True)


def open_page(browser, server, errors, viewport=None, hash=""):
    page = browser.new_page(viewport=viewport or {"width": 1280, "height": 900}, accept_downloads=True)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(server + "/" + hash)
    page.wait_for_function("document.querySelectorAll('#methods input').length > 0")  # the table has arrived
    return page


def wait_done(page, timeout=120_000) -> dict:
    page.wait_for_function("['done', 'failed'].includes(document.body.dataset.job)", timeout=timeout)
    return json.loads(page.evaluate("JSON.stringify(window.basreliefViewer.state())"))


def job_status(page) -> dict:
    job = page.evaluate("location.hash").split("job=")[1]
    return page.evaluate(f"fetch('/api/jobs/{job}').then(r => r.json())")


def lit(img: np.ndarray) -> np.ndarray:
    """Where the relief is: far from the viewer's dark background."""
    return img.mean(axis=-1) > 60


def covered(img: np.ndarray) -> np.ndarray:
    """Where the metal is, lit or in shade: coloured, where the background is grey."""
    return img[..., 0] - img[..., 2] > 15


def framed(img: np.ndarray) -> bool:
    """The whole solid in view, with a margin: no metal in the outer 2% of the rows or columns."""
    img = img[10:-36, 10:-10]  # not the rounded corners (the page shows there), nor the help line at the bottom
    rows, cols = np.nonzero(covered(img))
    h, w = img.shape[:2]
    return rows.size > 0 and rows.min() > 0.02 * h and rows.max() < 0.98 * h and cols.min() > 0.02 * w \
        and cols.max() < 0.98 * w


def download(page, selector, path):
    with page.expect_download() as dl:
        page.click(selector)
    dl.value.save_as(path)
    return path


def set_number(page, selector, value):
    page.fill(selector, str(value))
    page.dispatch_event(selector, "input")


def test_a_coin_with_every_control_downloads_and_reopens(server, browser, tmp_path):
    errors = []
    page = open_page(browser, server, errors)
    assert page.title().startswith("basrelief")
    assert page.is_disabled("#go") and page.inner_text("#go") == "Choose a photo first"
    # plain names for the methods, the paper's in the tooltip
    labels = page.locator("#methods label")
    assert labels.first.inner_text().startswith("Portrait") and "shape from shading" in labels.first.get_attribute("title")
    shot(page, "idle-1280")
    page.set_input_files("#photo", str(ASTRONAUT))
    assert page.is_enabled("#go")

    # every control of the form, each to a value that is not its default
    page.click("#methods label:has(input[value=sfs])")
    page.click("#regions label:has(input[value=head])")
    set_number(page, "#ratio", 45)
    page.click("#relief-advanced summary")
    page.click("label.switch:has(#npr)")
    page.select_option("#size", "351x421")
    page.select_option("#alignment", "similarity")
    page.select_option("#face", "0")
    assert not page.is_checked("#require-face")
    page.click("#outlines label:has(input[value=coin])")
    assert page.input_value("#size-mm") == "38.6" and page.text_content("#size-label") == "Diameter"
    page.click("#dies label:has(input[value=true])")  # the die, then back: the coin here is a relief
    page.click("#dies label:has(input[value=false])")
    set_number(page, "#base-mm", 3)
    set_number(page, "#rim-mm", 1.5)
    set_number(page, "#depth-mm", 0.8)
    set_number(page, "#max-error-mm", 0.01)
    set_number(page, "#triangles", 400000)
    page.fill("#zoom", "125")
    page.dispatch_event("#zoom", "input")
    page.fill("#dx", "4")
    page.dispatch_event("#dx", "input")
    page.click("#mesh-advanced summary")
    set_number(page, "#rim-height-mm", 1.0)
    set_number(page, "#margin-mm", 0.4)
    set_number(page, "#blend-mm", 0.6)
    set_number(page, "#grid-mm", 0.1)

    set_number(page, "#ratio", -1)  # out of range: refused before sending, naming the field
    page.click("#go")
    assert "Width : depth must be more than 0" in page.inner_text("#message")
    set_number(page, "#ratio", 45)

    page.click("#go")
    page.wait_for_selector("#steps li.done", timeout=30_000)  # stages tick off as the job runs
    assert page.is_visible("#progress") and page.inner_text("#go") == "Working…"
    shot(page, "running-1280")
    state = wait_done(page)
    assert page.evaluate("document.body.dataset.job") == "done", page.inner_text("#message")
    page.wait_for_function("document.getElementById('sheet-img').naturalWidth > 0", timeout=10_000)
    assert page.locator("#steps li").count() == len(STAGES)
    assert not page.is_visible("#viewer-empty") and not page.is_visible("#progress")

    s = job_status(page)
    o = s["options"]
    assert (o["method"], o["region"], o["ratio"], o["npr"], o["frame_size"], o["alignment"], o["face"]) == \
        ("sfs", "head", 45.0, False, "351x421", "similarity", 0)
    assert (o["shape"], o["die"], o["size_mm"], o["base_mm"], o["rim_mm"], o["depth_mm"]) == \
        ("coin", False, 38.6, 3.0, 1.5, 0.8)
    assert (o["max_error_mm"], o["triangles"], o["rim_height_mm"], o["margin_mm"], o["blend_mm"], o["grid_mm"]) == \
        (0.01, 400000, 1.0, 0.4, 0.6, 0.1)
    assert o["crop"] == "0.068,0.1,0.8,0.8"  # zoom 125 %: a box of 0.8, moved left 4 % of it (the subject right)
    m = s["mesh"]
    assert m["watertight"] and m["decimated"] and m["deviation_mm"]["max"] <= 0.01
    summary = page.inner_text("#summary")
    assert "38.6 × 38.6 × 4 mm" in summary and f"{m['triangles']:,}" in summary and "watertight" in summary
    assert state["hasRelief"] and state["exaggeration"] == 1  # true scale by default
    assert state["size_mm"] == pytest.approx(m["size_mm"], rel=0.02)  # the viewer shows the solid's true size

    # the viewer: gold, lit, the light and the depth shown change it
    canvas = page.locator("#view")
    page.wait_for_timeout(400)
    before = pixels(canvas.screenshot())
    on = lit(before)
    assert on.mean() > 0.2, "the relief covers little of the view"
    gold = before[on]
    assert gold[:, 0].mean() > gold[:, 2].mean() + 30, "the relief is not gold"
    assert gold.std() > 8, "the relief is flat colour, not lit"
    shot(page, "done-1280")
    page.fill("#light-az", "300")
    page.dispatch_event("#light-az", "input")
    page.wait_for_timeout(400)
    after = pixels(canvas.screenshot())
    assert (np.abs(after - before).sum(axis=-1) > 12)[on].mean() > 0.05, "moving the light does not change the picture"
    box = canvas.bounding_box()  # shift-drag moves the light too
    page.keyboard.down("Shift")
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] / 2 + 80, box["y"] + box["height"] / 2 + 30, steps=5)
    page.mouse.up()
    page.keyboard.up("Shift")
    assert page.input_value("#light-az") != "300"
    page.select_option("#exag", "4")
    page.wait_for_timeout(300)
    assert page.evaluate("window.basreliefViewer.state().exaggeration") == 4
    page.select_option("#exag", "1")
    drag = pixels(canvas.screenshot(path=f"{SHOTS}/drag.png" if SHOTS else None))
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)  # turning: a drag turns it a little
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] / 2 + 230, box["y"] + box["height"] / 2, steps=8)
    page.mouse.up()
    page.wait_for_timeout(1200)
    turned = pixels(canvas.screenshot(path=f"{SHOTS}/turned.png" if SHOTS else None))
    assert covered(turned).mean() > 0.5 * covered(drag).mean(), "230 px of drag turned the coin (nearly) edge-on"
    assert np.abs(turned - drag).mean() > 5, "a drag does not turn it"
    page.click("#front")
    page.wait_for_timeout(300)
    assert framed(pixels(canvas.screenshot(path=f"{SHOTS}/front.png" if SHOTS else None))), "the coin runs off the view"
    png = download(page, "#save-png", tmp_path / "view.png")
    view = pixels(png.read_bytes())
    assert view.shape[1] >= 2 * box["width"] - 2 and lit(view).mean() > 0.2  # the view, at twice the size

    # every download opens; the meshes are the job's solid, the STL of the asked size
    for fmt in ["stl", "3mf", "obj", "ply", "glb"]:
        path = download(page, f".dl[data-format='{fmt}']", tmp_path / f"relief.{fmt}")
        mesh = trimesh.load(path, file_type=fmt, force="mesh")
        assert mesh.is_watertight and len(mesh.faces) == m["triangles"], fmt
        assert mesh.extents[:2] == pytest.approx([38.6, 38.6], rel=2e-3), fmt
        assert mesh.extents[2] == pytest.approx(3 + 1.0, rel=2e-3), fmt  # base + rim height (above the 0.8 relief)
    from PIL import Image
    import tifffile

    png16 = Image.open(download(page, ".dl[data-format=png]", tmp_path / "h.png"))
    assert png16.mode.startswith("I") and png16.size == (s["result"]["width"], s["result"]["height"])
    assert tifffile.imread(download(page, ".dl[data-format=tiff]", tmp_path / "h.tiff")).shape == \
        (s["result"]["height"], s["result"]["width"])
    report = json.loads(download(page, ".dl[data-file='report.json']", tmp_path / "r.json").read_text())
    assert report["input"] == "astronaut.png" and report["config"]["crop"] == [0.068, 0.1, 0.8, 0.8]

    # the job's link, reopened: the relief, its summary and downloads, no empty-state medallion
    link = page.url
    again = browser.new_page(viewport={"width": 1280, "height": 900})
    again.on("pageerror", lambda e: errors.append(str(e)))
    again.goto(link)
    again.wait_for_function("document.body.dataset.job === 'done'", timeout=20_000)
    again.wait_for_function("window.basreliefViewer.state().hasRelief")
    assert not again.is_visible("#viewer-empty") and again.is_visible("#downloads")
    assert again.inner_text("#summary") == summary
    assert again.is_disabled("#go") and again.inner_text("#go") == "Choose a photo first"  # no photo: nothing to redo
    # the form shows the job's settings, not the defaults
    assert again.is_checked("input[name=shape][value=coin]") and again.is_checked("input[name=method][value=sfs]")
    assert (again.input_value("#size-mm"), again.input_value("#base-mm"), again.input_value("#zoom"),
            again.input_value("#dx")) == ("38.6", "3", "125", "4")
    again.close()

    # a phone's width: nothing wider than the screen
    phone = browser.new_page(viewport=PHONE)
    phone.goto(link)
    phone.wait_for_function("document.body.dataset.job === 'done'", timeout=20_000)
    phone.wait_for_timeout(500)
    assert phone.evaluate("document.documentElement.scrollWidth") <= PHONE["width"]
    shot(phone, "done-phone")
    phone.close()
    assert page.evaluate("document.documentElement.scrollWidth") <= 1280
    for box_id in ["tools", "downloads", "form"]:  # no row wider than its panel (the old tools row was)
        assert page.evaluate(f"(e => e.scrollWidth <= e.clientWidth)(document.getElementById('{box_id}'))"), box_id
    assert not errors, errors

    # a second photo: the first relief goes while it runs; a cat has no face, so its subject is sculpted
    page.set_input_files("#photo", str(CHELSEA))
    page.select_option("#face", "largest")  # a face asked for by its number must be there; the cat has none
    page.click("#outlines label:has(input[value=ellipse])")
    page.click("#dies label:has(input[value=true])")
    page.click("#go")
    page.wait_for_selector("#progress:not([hidden])")
    assert not page.is_visible("#result") and not page.is_visible("#results")
    assert page.evaluate("window.basreliefViewer.state().hasRelief") is False
    wait_done(page)
    assert page.evaluate("document.body.dataset.job") == "done", page.inner_text("#message")
    page.wait_for_timeout(400)
    assert framed(pixels(canvas.screenshot(path=f"{SHOTS}/medal.png" if SHOTS else None))), "the medal (taller than wide) runs off the view"
    notice = page.inner_text("#notice")
    assert "No face was found" in notice and "main subject" in notice and notice.count("no face") == 0
    s2 = job_status(page)
    assert s2["mesh"]["die"] and s2["options"]["shape"] == "ellipse"
    assert "Die for a medal" in page.inner_text("#summary")
    shot(page, "cat-die-1280")

    page.click("#delete")  # gone from the server, and the page says so
    page.wait_for_function("document.getElementById('viewer-empty').textContent.includes('deleted')")
    assert page.evaluate(f"fetch('/api/jobs/{s2['id']}').then(r => r.status)") == 404
    assert not errors, errors


def test_the_messages_for_a_non_image_and_a_photo_without_a_face(server, browser, tmp_path):
    errors = []
    page = open_page(browser, server, errors)
    text = tmp_path / "holiday.jpg"
    text.write_text("Dear diary, today I went to the sea.\n" * 20)
    page.set_input_files("#photo", str(text))
    page.click("#go")
    page.wait_for_function("document.body.dataset.job === 'failed'")
    message = page.inner_text("#message")
    assert "not a picture" in message and "holiday.jpg" in message
    assert page.is_visible("#viewer-empty") and page.is_enabled("#go")

    from PIL import Image

    noise = np.random.default_rng(0).integers(0, 255, (300, 300, 3), dtype=np.uint8)
    Image.fromarray(noise).save(tmp_path / "noise.png")
    page.set_input_files("#photo", str(tmp_path / "noise.png"))
    page.click("#relief-advanced summary")
    page.select_option("#size", "351x421")
    page.check("#require-face")
    page.click("#go")
    page.wait_for_function("document.body.dataset.job === 'failed'", timeout=60_000)
    message = page.inner_text("#message")
    assert message.startswith("No face was found") and "Refuse a photo without a face" in message
    assert message.count("no face") == 0  # said once, in words, not the detector's text twice over
    shot(page, "no-face-1280")
    assert not errors, errors
