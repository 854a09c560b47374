"""The page in a real Chromium (Debian's, through Playwright) against the real server on 127.0.0.1.

Each test on a page of its own, waiting on the page's state, never on the clock. A coin made through the form
with every control set (once, for the module): the settings reaching the job, the stages ticking off, the relief
in the three.js viewer (gold, lit, the light and the exaggeration changing it, a turn, the front view, the view
saved as a PNG), every download opened (the meshes watertight and of the asked size), the job's link reopened
with its settings, nothing wider than a phone, a second photo that clears the first. Then: the form before the
viewer, the messages for a number out of range, a blank photo, a file over the limit, a file that is not a
picture and a photo without a face, a reopened job made again from its photo, the methods' labels and the
summary, the light from above and the saved view, the photo in the framing preview and a coin's legends (jobs
made through the API, reopened). ``BASRELIEF_SCREENSHOTS=folder`` keeps the screenshots (1280 px and a phone's
390 px).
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
        settled(page)
        page.screenshot(path=f"{SHOTS}/{name}.png", full_page=True)


def settled(page) -> None:
    """Once the page's fonts and images have arrived and it has been laid out and drawn since."""
    page.wait_for_function("document.fonts.status === 'loaded' && [...document.images].every(i => i.complete)")
    page.evaluate("new Promise(done => requestAnimationFrame(() => requestAnimationFrame(done)))")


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


# ---- a coin made through the form with every control set: one job, made once, that each test below reads or
# reopens on a page of its own

@pytest.mark.slow
def test_the_page_before_a_photo_names_the_methods_plainly(server, browser):
    errors = []
    page = open_page(browser, server, errors)
    assert page.title().startswith("basrelief")
    assert page.is_disabled("#go") and page.inner_text("#go") == "Choose a photo first"
    # plain names for the methods, the paper's in the tooltip
    labels = page.locator("#methods label")
    assert labels.first.inner_text() == "Best measured" and "shape from shading" in labels.first.get_attribute("title")
    shot(page, "idle-1280")
    assert not errors, errors
    page.close()


@pytest.mark.slow
def test_a_number_out_of_range_is_refused_before_sending(server, browser):
    errors = []
    page = open_page(browser, server, errors)
    page.set_input_files("#photo", str(ASTRONAUT))
    page.wait_for_selector("#go:enabled")  # the file's first bytes are checked before the button opens
    posts = []
    page.on("request", lambda r: posts.append(r.url) if r.method == "POST" else None)
    set_number(page, "#ratio", -1)
    page.click("#go")
    playwright.expect(page.locator("#message")).to_contain_text("Width : depth must be more than 0")  # its field named
    assert not posts and page.evaluate("document.body.dataset.job") == "idle"
    assert not errors, errors
    page.close()


@pytest.fixture(scope="module")
def every_control(server, browser):
    """Every control of the form set to a value that is not its default, and the coin made: the page it was made on
    (left as the job left it), what it showed while the job ran, and the job's link and status."""
    errors = []
    page = open_page(browser, server, errors)
    page.set_input_files("#photo", str(ASTRONAUT))
    page.wait_for_selector("#go:enabled")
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
    set_number(page, "#zoom", 125)
    set_number(page, "#dx", 4)
    page.click("#mesh-advanced summary")
    set_number(page, "#rim-height-mm", 1.0)
    set_number(page, "#blend-mm", 0.6)
    page.select_option("#glasses", "remove")
    page.click("#go")
    page.wait_for_selector("#steps li.done", timeout=30_000)  # stages tick off as the job runs
    running = {"progress": page.is_visible("#progress"), "go": page.inner_text("#go")}
    shot(page, "running-1280")
    state = wait_done(page)
    status = job_status(page)
    yield {"page": page, "running": running, "state": state, "status": status, "link": page.url, "errors": errors}
    page.close()


@pytest.mark.slow
def test_every_control_reaches_the_job(every_control):
    page, s = every_control["page"], every_control["status"]
    assert every_control["running"] == {"progress": True, "go": "Working…"}
    assert s["status"] == "done", page.inner_text("#message")
    page.wait_for_function("document.getElementById('sheet-img').naturalWidth > 0", timeout=10_000)
    assert page.locator("#steps li").count() == len(STAGES)
    assert not page.is_visible("#viewer-empty") and not page.is_visible("#progress")
    o = s["options"]
    assert (o["method"], o["region"], o["ratio"], o["npr"], o["frame_size"], o["alignment"], o["face"]) == \
        ("sfs", "head", 45.0, False, "351x421", "similarity", 0)
    assert (o["shape"], o["die"], o["size_mm"], o["base_mm"], o["rim_mm"], o["depth_mm"]) == \
        ("coin", False, 38.6, 3.0, 1.5, 0.8)
    assert (o["max_error_mm"], o["triangles"], o["rim_height_mm"], o["blend_mm"], o["glasses"]) == \
        (0.01, 400000, 1.0, 0.6, "remove")
    assert o["crop"] == "0.068,0.1,0.8,0.8"  # zoom 125 %: a box of 0.8, moved left 4 % of it (the subject right)
    m = s["mesh"]
    assert m["watertight"] and m["decimated"] and m["deviation_mm"]["max"] <= 0.01
    summary = page.inner_text("#summary")
    assert "38.6 × 38.6 × 4 mm" in summary and f"{m['triangles']:,}" in summary and "watertight" in summary
    state = every_control["state"]
    assert state["hasRelief"] and state["exaggeration"] == 1  # true scale by default
    assert state["size_mm"] == pytest.approx(m["size_mm"], rel=0.02)  # the viewer shows the solid's true size
    assert not every_control["errors"], every_control["errors"]


@pytest.mark.slow
def test_the_viewer_shows_the_coin_gold_and_lit_and_the_light_moves(server, browser, every_control):
    errors = []
    page = reopen(browser, server, every_control["status"], errors)
    before = canvas_still(page)
    on = lit(before)
    assert on.mean() > 0.2, "the relief covers little of the view"
    gold = before[on]
    assert gold[:, 0].mean() > gold[:, 2].mean() + 30, "the relief is not gold"
    assert gold.std() > 8, "the relief is flat colour, not lit"
    shot(page, "done-1280")
    set_number(page, "#light-az", 300)
    after = canvas_still(page)
    assert (np.abs(after - before).sum(axis=-1) > 12)[on].mean() > 0.05, "moving the light does not change the picture"
    page.keyboard.down("Shift")  # shift-drag moves the light too
    drag_from_centre(page, page.locator("#view").bounding_box(), 80, 30, steps=5)
    page.keyboard.up("Shift")
    assert page.input_value("#light-az") != "300"
    assert not errors, errors
    page.close()


@pytest.mark.slow
def test_the_depth_shown_a_turn_and_the_front_view_and_the_saved_view(server, browser, every_control, tmp_path):
    errors = []
    page = reopen(browser, server, every_control["status"], errors)
    canvas = page.locator("#view")
    box = canvas.bounding_box()
    page.select_option("#exag", "4")
    page.wait_for_function("window.basreliefViewer.state().exaggeration === 4")
    page.select_option("#exag", "1")
    page.wait_for_function("window.basreliefViewer.state().exaggeration === 1")
    drag = canvas_still(page)
    if SHOTS:
        canvas.screenshot(path=f"{SHOTS}/drag.png")
    drag_from_centre(page, box, 230, 0, steps=8)  # turning: a drag turns it a little
    turned = canvas_still(page)  # the turn's damping has settled
    if SHOTS:
        canvas.screenshot(path=f"{SHOTS}/turned.png")
    assert covered(turned).mean() > 0.5 * covered(drag).mean(), "230 px of drag turned the coin (nearly) edge-on"
    assert np.abs(turned - drag).mean() > 5, "a drag does not turn it"
    page.click("#front")
    front = canvas_still(page)
    if SHOTS:
        canvas.screenshot(path=f"{SHOTS}/front.png")
    assert framed(front), "the coin runs off the view"
    png = download(page, "#save-png", tmp_path / "view.png")
    view = pixels(png.read_bytes())
    assert view.shape[1] >= 2 * box["width"] - 2 and lit(view).mean() > 0.2  # the view, at twice the size
    assert not errors, errors
    page.close()


@pytest.mark.slow
def test_every_download_opens_and_is_the_solid_asked_for(server, browser, every_control, tmp_path):
    from PIL import Image
    import tifffile

    errors = []
    page = reopen(browser, server, every_control["status"], errors)
    s = every_control["status"]
    m = s["mesh"]
    for fmt in ["stl", "3mf", "obj", "ply", "glb"]:  # the meshes are the job's solid, of the asked size
        path = download(page, f".dl[data-format='{fmt}']", tmp_path / f"relief.{fmt}")
        mesh = trimesh.load(path, file_type=fmt, force="mesh")
        assert mesh.is_watertight and len(mesh.faces) == m["triangles"], fmt
        unit = 1e-3 if fmt == "glb" else 1.0  # glTF's unit is the metre; the slicers' formats are in mm
        assert mesh.extents[:2] == pytest.approx([38.6 * unit, 38.6 * unit], rel=2e-3), fmt
        assert mesh.extents[2] == pytest.approx((3 + 1.0) * unit, rel=2e-3), fmt  # base + rim height (the 0.8 relief below)
    png16 = Image.open(download(page, ".dl[data-format=png]", tmp_path / "h.png"))
    assert png16.mode.startswith("I") and png16.size == (s["result"]["width"], s["result"]["height"])
    assert tifffile.imread(download(page, ".dl[data-format=tiff]", tmp_path / "h.tiff")).shape == \
        (s["result"]["height"], s["result"]["width"])
    report = json.loads(download(page, ".dl[data-file='report.json']", tmp_path / "r.json").read_text())
    assert report["input"] == "astronaut.png" and report["config"]["pipeline"]["crop"] == [0.068, 0.1, 0.8, 0.8]
    assert not errors, errors
    page.close()


@pytest.mark.slow
def test_the_jobs_link_reopens_with_its_relief_and_its_settings(server, browser, every_control):
    """The relief, its summary and downloads, no empty-state medallion, the form as the job was made, and a layout
    that fits the window."""
    errors = []
    again = browser.new_page(viewport={"width": 1280, "height": 900})
    again.on("pageerror", lambda e: errors.append(str(e)))
    again.goto(every_control["link"])
    again.wait_for_function("document.body.dataset.job === 'done'", timeout=20_000)
    again.wait_for_function("window.basreliefViewer.state().hasRelief")
    assert not again.is_visible("#viewer-empty") and again.is_visible("#downloads")
    assert again.inner_text("#summary") == every_control["page"].inner_text("#summary")
    again.wait_for_selector("#go:enabled")  # the photo is back: it can be made again
    assert again.inner_text("#go") == "Make it again with these settings"
    # the form shows the job's settings, not the defaults
    assert again.is_checked("input[name=shape][value=coin]") and again.is_checked("input[name=method][value=sfs]")
    assert (again.input_value("#size-mm"), again.input_value("#base-mm"), again.input_value("#zoom"),
            again.input_value("#dx")) == ("38.6", "3", "125", "4")
    settled(again)  # laid out with the stage sheet in: nothing wider than the window, no row wider than its panel
    assert again.evaluate("document.documentElement.scrollWidth") <= 1280
    for box_id in ["tools", "downloads", "form"]:  # (the old tools row was)
        assert again.evaluate(f"(e => e.scrollWidth <= e.clientWidth)(document.getElementById('{box_id}'))"), box_id
    assert not errors, errors
    again.close()


@pytest.mark.slow
def test_nothing_is_wider_than_a_phone(server, browser, every_control):
    errors = []
    phone = reopen(browser, server, every_control["status"], errors, viewport=PHONE)
    settled(phone)  # the stage sheet and the fonts in, laid out
    assert phone.evaluate("document.documentElement.scrollWidth") <= PHONE["width"]
    shot(phone, "done-phone")
    assert not errors, errors
    phone.close()


@pytest.mark.slow
def test_a_second_photo_clears_the_first_and_a_cat_is_its_subject(server, browser, every_control):
    """The first relief goes while the second runs; a cat has no face, so its subject is sculpted; then deleted."""
    errors = []
    page = reopen(browser, server, every_control["status"], errors)
    page.set_input_files("#photo", str(CHELSEA))
    page.wait_for_selector("#go:enabled")
    page.click("#relief-advanced summary")  # the face's number is among the advanced settings
    page.select_option("#face", "largest")  # a face asked for by its number must be there; the cat has none
    page.click("#outlines label:has(input[value=ellipse])")
    page.click("#dies label:has(input[value=true])")
    page.click("#go")
    page.wait_for_selector("#progress:not([hidden])")
    assert not page.is_visible("#result") and not page.is_visible("#results")
    assert page.evaluate("window.basreliefViewer.state().hasRelief") is False
    wait_done(page)
    assert page.evaluate("document.body.dataset.job") == "done", page.inner_text("#message")
    page.wait_for_function("window.basreliefViewer.state().hasRelief")
    medal = canvas_still(page)
    if SHOTS:
        page.locator("#view").screenshot(path=f"{SHOTS}/medal.png")
    assert framed(medal), "the medal (taller than wide) runs off the view"
    notice = page.inner_text("#notice")
    assert "No face was found" in notice and "main subject" in notice and notice.count("no face") == 0
    s2 = job_status(page)
    assert s2["id"] != every_control["status"]["id"]
    assert s2["mesh"]["die"] and s2["options"]["shape"] == "ellipse"
    assert "Die for a medal" in page.inner_text("#summary")
    shot(page, "cat-die-1280")

    page.click("#delete")  # gone from the server, and the page says so
    page.wait_for_function("document.getElementById('viewer-empty').textContent.includes('deleted')")
    assert page.evaluate(f"fetch('/api/jobs/{s2['id']}').then(r => r.status)") == 404
    assert not errors, errors
    page.close()


# ---- what a maker trips over (issue 28): each on its own, waiting on the page's state, not on the clock

def make_job(server, photo, **data) -> dict:
    """A finished job made through the API (at the quick working size), for a page to reopen."""
    import httpx

    with httpx.Client(base_url=server, timeout=30) as client:
        r = client.post("/api/jobs", files={"photo": (photo.name, photo.read_bytes(), "image/png")},
                        data={"frame_size": "351x421", **data})
        assert r.status_code == 202, r.text
        t0 = time.monotonic()
        while (s := client.get(f"/api/jobs/{r.json()['id']}").json())["status"] not in ("done", "failed"):
            assert time.monotonic() - t0 < 120, "the job did not finish"
            time.sleep(0.1)
    assert s["status"] == "done", s
    return s


@pytest.fixture(scope="module")
def astronaut_job(server):
    return make_job(server, ASTRONAUT)


@pytest.fixture(scope="module")
def cat_job(server):
    return make_job(server, CHELSEA, shape="ellipse")


def reopen(browser, server, job, errors, viewport=None):
    """The job's link in a new page, once its relief is in the viewer."""
    page = open_page(browser, server, errors, viewport, hash=f"#job={job['id']}")
    page.wait_for_function("document.body.dataset.job === 'done' && window.basreliefViewer.state().hasRelief",
                           timeout=30_000)
    return page


# Resolves once the viewer has stood still for three frames running: its light and depth as they were, its camera
# moved by less than a hundredth of a millimetre a frame (the damping's tail: what it has left to travel is a tenth
# of a millimetre, a pixel's fraction; the software renderer draws about a frame a second, and the tail down to
# the controls' own stop would be a hundred frames more). The viewer draws while anything moves, and two frames
# after a change, so by then the picture is drawn.
_SETTLED = """() => new Promise(done => {
    const now = () => window.basreliefViewer.state();
    let last = now(), calm = 0;
    const check = () => {
        const next = now();
        const still = next.az === last.az && next.el === last.el && next.exaggeration === last.exaggeration
            && next.hasRelief === last.hasRelief && next.camera.every((v, i) => Math.abs(v - last.camera[i]) < 0.01);
        calm = still ? calm + 1 : 0;
        last = next;
        if (calm >= 3) done(); else requestAnimationFrame(check);
    };
    requestAnimationFrame(check);
})"""


def drag_from_centre(page, box, dx: float, dy: float, steps: int) -> None:
    """A mouse drag from the middle of ``box`` (a bounding box) by (``dx``, ``dy``) pixels, in ``steps`` moves."""
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y + dy, steps=steps)
    page.mouse.up()


def canvas_still(page) -> np.ndarray:
    """The viewer's picture once it has stopped changing (waited for in the page, frame by frame)."""
    page.evaluate(_SETTLED)
    return pixels(page.locator("#view").screenshot())


FACE_PX = [230, 150]  # about the middle of the astronaut's face, in the photo's pixels


def grey_png(path, size=300):
    from PIL import Image

    Image.fromarray(np.full((size, size, 3), 128, np.uint8)).save(path)
    return path


def test_the_form_comes_before_the_viewer(server, browser):
    """The choices are there while three.js is still on its way (here: held back until they are)."""
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    held, released = [], []

    def hold(route):  # three.js's modules wait here until the form has been checked
        if released:
            route.continue_()
        else:
            held.append(route)

    page.route("**/static/vendor/three/**", hold)
    page.goto(server + "/", wait_until="commit")  # not "load": that may wait for the held modules
    for box in ["methods", "regions", "outlines"]:
        page.wait_for_selector(f"#{box} input", state="attached", timeout=5_000)
    assert page.locator("#methods input").count() >= 3 and page.locator("#outlines input").count() == 3
    assert page.evaluate("window.basreliefViewer === undefined")  # no viewer yet: three.js has not arrived
    assert held, "the viewer's modules were not even asked for"
    released.append(True)
    for route in held:
        route.continue_()
    page.wait_for_function("window.basreliefViewer !== undefined", timeout=30_000)
    page.close()


def test_the_form_is_filled_and_makes_a_relief_without_the_viewer(server, browser):
    """viewer.js refused outright: the choices are still on the page, they still act, a relief is still made, and
    its pictures and downloads are shown; only the 3D view says it cannot be shown."""
    errors, asked = [], []
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.on("pageerror", lambda e: errors.append(str(e)))

    def refuse(route):
        asked.append(route.request.url)
        route.abort()

    page.route("**/static/viewer.js", refuse)
    page.goto(server + "/")
    page.wait_for_selector("#methods input", state="attached", timeout=10_000)
    assert asked, "the viewer's script was never asked for: the test blocks nothing"
    assert page.locator("#methods input").count() >= 3 and page.locator("#regions input").count() >= 3
    assert page.locator("#outlines input").count() == 3
    assert page.input_value("#size-mm") != ""  # the number fields have the table's defaults
    playwright.expect(page.locator("#viewer-empty p")).to_contain_text("cannot show the 3D view")
    page.click("#methods label:has(input[value=ps])")  # a choice still changes what the form says
    assert page.is_checked("#methods input[value=ps]")
    page.click("#outlines label:has(input[value=coin])")
    playwright.expect(page.locator("#size-label")).to_have_text("Diameter")
    page.click("#relief-advanced summary")  # the working size is among the advanced settings
    page.select_option("#size", "351x421")
    page.set_input_files("#photo", str(ASTRONAUT))
    page.wait_for_selector("#go:enabled")
    page.click("#go")
    page.wait_for_function("document.body.dataset.job === 'done'", timeout=120_000)
    s = job_status(page)
    assert s["status"] == "done" and s["options"]["method"] == "ps" and s["options"]["shape"] == "coin"
    assert page.is_visible("#results") and page.get_attribute("#sheet-img", "src").endswith("/files/sheet.png")
    page.wait_for_function("document.getElementById('sheet-img').naturalWidth > 0", timeout=60_000)  # written after done
    assert page.get_attribute("a.dl[data-format=stl]", "href").endswith("/download/stl")
    assert page.evaluate("window.basreliefViewer === undefined")
    assert not errors, errors
    page.close()


@pytest.mark.slow
def test_a_blank_photo_is_said_to_be_blank(server, browser, tmp_path):
    errors = []
    page = open_page(browser, server, errors)
    page.set_input_files("#photo", str(grey_png(tmp_path / "wall.png")))
    page.wait_for_selector("#go:enabled")
    assert not page.is_checked("#require-face")
    page.click("#go")
    page.wait_for_function("document.body.dataset.job === 'failed'", timeout=60_000)
    message = page.inner_text("#message")
    assert "blank" in message and message.startswith("Nothing to sculpt")  # as `basrelief make` says it
    assert "Refuse a photo without a face" not in message and "No face was found" not in message
    assert not errors, errors
    page.close()


@pytest.mark.slow
def test_a_photo_without_a_face_when_one_is_required(server, browser, tmp_path):
    from PIL import Image

    errors = []
    page = open_page(browser, server, errors)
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
    page.close()


@pytest.mark.slow
def test_a_refused_upload_clears_the_photo(server, browser, tmp_path):
    """A file over the limit leaves nothing chosen: the photo before it cannot be sent (or made again)."""
    errors = []
    page = open_page(browser, server, errors)
    page.set_input_files("#photo", str(ASTRONAUT))
    page.wait_for_selector("#go:enabled")
    big = tmp_path / "huge.png"
    with open(big, "wb") as f:  # a PNG's signature, then 26 MB: refused on its size, before it is sent
        f.write(b"\x89PNG\r\n\x1a\n")
        f.truncate(26 * 2**20)
    posts = []
    page.on("request", lambda r: posts.append(r.url) if r.method == "POST" else None)
    page.set_input_files("#photo", str(big))
    page.wait_for_selector("#go:disabled")
    assert page.inner_text("#go") == "Choose a photo first"
    assert "huge.png is 26.0 MB; the limit is 25 MB" in page.inner_text("#message")
    assert not page.is_visible("#thumb") and not page.is_visible("#file-name")
    page.click("#go", force=True)  # even a click on the disabled button sends nothing
    assert not posts and page.evaluate("document.body.dataset.job") == "idle"
    assert not errors, errors
    page.close()


@pytest.mark.slow
def test_a_reopened_job_gets_its_photo_back_and_is_made_again(server, browser, astronaut_job):
    errors = []
    page = reopen(browser, server, astronaut_job, errors)
    page.wait_for_selector("#go:enabled")
    assert page.inner_text("#file-name") == "astronaut.png" and page.is_visible("#thumb")
    page.wait_for_function("document.getElementById('thumb').naturalWidth === 512")  # the photo itself
    page.click("#outlines label:has(input[value=coin])")  # another object from the same photo
    page.click("#go")
    page.wait_for_function(f"document.body.dataset.job === 'done' && !location.hash.includes('{astronaut_job['id']}')",
                           timeout=120_000)
    again = job_status(page)
    assert again["id"] != astronaut_job["id"] and again["options"]["shape"] == "coin" and again["source"] == "astronaut.png"
    assert again["options"]["frame_size"] == "351x421"  # the reopened job's settings, kept
    assert not errors, errors
    page.close()


@pytest.mark.slow
def test_method_labels_and_the_summary_name_what_was_made(server, browser, astronaut_job, cat_job):
    errors = []
    page = reopen(browser, server, astronaut_job, errors)
    labels = {page.get_attribute(f"#methods label:nth-child({i + 1}) input", "value"):
              page.inner_text(f"#methods label:nth-child({i + 1})") for i in range(page.locator("#methods label").count())}
    assert labels["fused"] == "Best measured" and labels["sfs"] == "The paper's method"
    assert labels["ps"] == "The paper's quick route"
    page.click("#methods label:has(input[value=sfs])")
    assert "84%" in page.inner_text("#method-help")  # the user study's preference, where the label points
    assert "Portrait, method “Best measured”" in page.inner_text("#summary")
    page.close()
    cat = reopen(browser, server, cat_job, errors)
    summary = cat.inner_text("#summary")
    assert "Subject, method “Best measured”" in summary and "Portrait" not in summary
    assert "No face was found" in cat.inner_text("#notice")
    assert not errors, errors
    cat.close()


@pytest.mark.slow
def test_a_file_that_is_not_a_picture_is_refused_on_choosing(server, browser, tmp_path):
    errors = []
    page = open_page(browser, server, errors)
    page.set_input_files("#photo", str(ASTRONAUT))
    page.wait_for_selector("#go:enabled")
    text = tmp_path / "holiday.jpg"
    text.write_text("Dear diary, today I went to the sea.\n" * 20)
    posts = []
    page.on("request", lambda r: posts.append(r.url) if r.method == "POST" else None)
    page.set_input_files("#photo", str(text))
    page.wait_for_selector("#message:not([hidden])")
    message = page.inner_text("#message")
    assert "holiday.jpg is not a picture" in message and message.count("not a picture") == 1
    assert page.is_disabled("#go") and page.inner_text("#go") == "Choose a photo first"
    assert not posts  # refused here: nothing was sent to be refused again
    tiff = tmp_path / "scan.tiff"  # a picture the browser cannot show but the server reads: accepted
    from PIL import Image

    Image.open(ASTRONAUT).save(tiff)
    page.set_input_files("#photo", str(tiff))
    page.wait_for_selector("#go:enabled")
    assert page.is_hidden("#message")
    assert not errors, errors
    page.close()


@pytest.mark.slow
def test_the_light_from_above_keeps_the_gold_and_a_saved_view_is_opaque(server, browser, astronaut_job, tmp_path):
    from PIL import Image

    errors = []
    page = reopen(browser, server, astronaut_job, errors)
    low = canvas_still(page)
    on = covered(low)
    page.fill("#light-el", "90")  # the slider's far end: as high as the light goes
    page.dispatch_event("#light-el", "input")
    page.wait_for_function("window.basreliefViewer.state().el > 35")
    high = canvas_still(page)
    assert page.evaluate("window.basreliefViewer.state().el") >= 60
    top, side = high[on].mean(axis=0), low[on].mean(axis=0)
    assert top[2] < side[2] + 20, f"washed out: {top.round()} from above, {side.round()} at 35°"
    assert high[on].mean(axis=-1).std() > 0.8 * low[on].mean(axis=-1).std(), "the relief's shading is lost"
    view = Image.open(download(page, "#save-png", tmp_path / "view.png"))
    alpha = np.asarray(view.convert("RGBA"))[..., 3]
    assert alpha.min() == 255, "the saved view is see-through"
    rgb = pixels((tmp_path / "view.png").read_bytes())
    assert rgb[:8, :8].mean() < 60 and lit(rgb).mean() > 0.2  # the viewer's dark backdrop, and the relief on it
    assert not errors, errors
    page.close()


@pytest.mark.slow
def test_the_framing_preview_shows_the_photo_where_the_job_put_it(server, browser, astronaut_job):
    errors = []
    page = open_page(browser, server, errors)
    preview = page.locator("#frame-preview")
    blank = pixels(preview.screenshot())
    page.set_input_files("#photo", str(ASTRONAUT))
    page.wait_for_function("document.getElementById('frame-preview').dataset.placed === 'centred'")
    assert page.is_hidden("#frame-silhouette") and page.get_attribute("#frame-photo", "href").startswith("blob:")
    chosen = pixels(preview.screenshot())
    assert np.abs(chosen - blank).mean() > 10 and chosen.std() > blank.std()  # a photo, not the flat silhouette
    page.close()

    page = reopen(browser, server, astronaut_job, errors)
    page.wait_for_function("document.getElementById('frame-preview').dataset.placed === 'job'")
    (a, b, c), (d, e, f) = astronaut_job["result"]["frame"]["affine"]
    sx, sy = 100 / 351, 120 / 421
    m = [float(v) for v in page.get_attribute("#frame-photo", "transform")[7:-1].split()]
    assert m == pytest.approx([a * sx, d * sy, b * sx, e * sy, c * sx - 50, f * sy - 60], abs=1e-5)
    # the photo's face, where the relief found it: the frame's middle, above its centre
    box = page.locator("#frame-preview").bounding_box()
    on_screen = """([x, y]) => { const img = document.getElementById('frame-photo');
        const p = new DOMPoint(x, y).matrixTransform(img.getScreenCTM()); return [p.x, p.y]; }"""
    face = page.evaluate(on_screen, FACE_PX)
    assert box["x"] + 0.3 * box["width"] < face[0] < box["x"] + 0.7 * box["width"]
    assert box["y"] + 0.15 * box["height"] < face[1] < box["y"] + 0.6 * box["height"]
    chin = page.evaluate(on_screen, [FACE_PX[0], FACE_PX[1] + 100])
    page.fill("#zoom", "150")  # the sliders move the photo as they move the crop: closer, the chin lower
    page.dispatch_event("#zoom", "input")
    spread = page.evaluate(on_screen, [FACE_PX[0], FACE_PX[1] + 100])[1] - page.evaluate(on_screen, FACE_PX)[1]
    assert spread == pytest.approx(1.5 * (chin[1] - face[1]), rel=0.02)
    assert not errors, errors
    page.close()


@pytest.mark.slow
def test_a_coin_with_legends_is_designed_and_proofed_on_the_page(server, browser):
    """The design's fields show for a coin only; what is typed reaches the job, the proof and the viewer show the
    coin as ordered, and the CNC map in mm is offered."""
    errors = []
    page = open_page(browser, server, errors)
    assert not page.is_visible("#legend")  # a plaque has no legend
    page.set_input_files("#photo", str(ASTRONAUT))
    page.wait_for_selector("#go:enabled")
    page.click("#outlines label:has(input[value=coin])")
    page.wait_for_selector("#legend", state="visible")
    page.click("#relief-advanced summary")
    page.select_option("#size", "351x421")
    page.fill("#legend", "GRACE HOPPER")
    page.fill("#legend-bottom", "1906 1992")
    page.select_option("#border", "beads")
    page.click("#go")
    wait_done(page)
    s = job_status(page)
    assert s["status"] == "done", s
    o = s["options"]
    assert (o["legend"], o["legend_bottom"], o["border"], o["legend_style"]) == ("GRACE HOPPER", "1906 1992", "beads",
                                                                                "raised")
    import httpx

    proof = pixels(httpx.get(f"{server}/api/jobs/{s['id']}/files/render.png", timeout=30).content)
    assert proof.shape[0] == proof.shape[1] and np.all(proof[:3, :3] > 250)  # the coin on paper, not the frame
    assert page.get_attribute("a.dl[data-format=mm]", "href").endswith("/download/mm")
    assert page.is_visible("a.dl[data-format=mm]")
    assert not errors, errors
    page.close()
