"""The app in a real browser: Playwright driving Debian's Chromium (/usr/bin/chromium; no
browser download, never `playwright install`). On a tiny untrained pipeline: run an
example with "Do it all", edit the left-arm text, regenerate only it, check that the video
plays and the downloads are the right file types, upload a malformed BVH and read the
error, and check that the page fetched nothing from outside 127.0.0.1.

The same flow takes the screenshots in docs/ from the real model:

    python -m tests.test_app_browser --screenshots docs          # shipped checkpoints in assets/
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
from contextlib import contextmanager
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest

os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")
os.environ.setdefault("NO_PROXY", "127.0.0.1,localhost")

from tests.tiny import serve, tiny_pipeline  # noqa: E402

pytestmark = pytest.mark.browser   # headless Chromium: `pytest -m 'not browser'` skips these

CHROMIUM = Path(os.environ.get("SMOOGPT_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-dev-shm-usage"]
STEP_TIMEOUT_MS = 120_000        # one model step on a busy two-core machine, generously
EDITED_LEFT_ARM = "raised above the head, held still"
MALFORMED_BVH = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition\n"


@contextmanager
def chromium_page(width: int = 1400, height: int = 1000):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_FLAGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": width, "height": height}, accept_downloads=True)
            page.set_default_timeout(STEP_TIMEOUT_MS)
            yield page
        finally:
            browser.close()


# --- the flow (shared by the tests and the screenshot script) ---------------------------------
def open_app(page, url: str) -> list[str]:
    """Load the page; returns the list of every URL the page requests from now on."""
    requested: list[str] = []
    page.on("request", lambda request: requested.append(request.url))
    page.goto(url)
    page.wait_for_selector("#do-it-all")
    return requested


def set_slider(page, elem_id: str, value: float) -> None:
    box = page.locator(f"#{elem_id} input[type=number]")
    box.fill(str(value))
    box.press("Enter")


def click_example(page, label: str) -> None:
    page.locator("#examples").get_by_text(label, exact=True).click()
    page.wait_for_function("() => document.querySelector('#content-text textarea, #content-text input')?.value !== ''")


def wait_for_result(page, number: int) -> None:
    """Wait until result `number` of this session is shown ("Result N" above the texts used)
    and the result video's metadata loaded. (The video URL may stay the same: Gradio names
    files by content, and a tiny untrained model can regenerate identical motion.)"""
    page.wait_for_function(
        """n => {
            const t = document.querySelector('#texts-used').innerText;
            const v = document.querySelector('#result-video video');
            return t.includes(`Result ${n} (`) && !t.includes('processing') && v && v.readyState >= 1 && v.duration > 0;
        }""", arg=number)


def video_plays(page) -> dict:
    """Play the result video (muted) until its clock moves; its duration and frame size."""
    page.evaluate("() => { const v = document.querySelector('#result-video video'); v.muted = true; v.play(); }")
    page.wait_for_function("() => document.querySelector('#result-video video').currentTime > 0.05")
    return page.evaluate("""() => { const v = document.querySelector('#result-video video');
        return {duration: v.duration, width: v.videoWidth, height: v.videoHeight, time: v.currentTime}; }""")


def textbox(page, elem_id: str):
    return page.locator(f"#{elem_id} textarea, #{elem_id} input[type=text]").first


def download_links(page) -> dict[str, str]:
    """File name → absolute URL of each link in the downloads list."""
    page.wait_for_selector("#downloads a[href]")
    links = page.eval_on_selector_all("#downloads a[href]", "els => els.map(a => [a.textContent.trim(), a.href])")
    return {Path(urlparse(href).path).name: href for _, href in links}


def fetch(page, url: str) -> bytes:
    response = page.request.get(url)
    assert response.ok, f"{url}: HTTP {response.status}"
    return response.body()


def texts_json(page) -> dict:
    links = download_links(page)
    name = next(n for n in links if n.endswith(".json"))
    return json.loads(fetch(page, links[name]))


def do_it_all(page, example: str, seconds: float) -> None:
    click_example(page, example)
    set_slider(page, "seconds", seconds)
    page.click("#do-it-all")
    wait_for_result(page, 1)


def edit_and_regenerate(page, result_number: int = 2, part: str = "left_arm", text: str = EDITED_LEFT_ARM) -> None:
    box = textbox(page, f"composed-{part}")
    box.fill(text)
    box.blur()
    page.click("#regenerate")
    wait_for_result(page, result_number)


def upload_style_motion(page, name: str, content: bytes) -> None:
    page.locator("#style-from").get_by_text("motion file", exact=True).click()
    page.locator("#style-motion input[type=file]").set_input_files(
        {"name": name, "mimeType": "application/octet-stream", "buffer": content})
    page.wait_for_selector(f"#style-motion [aria-label='{name}']")


def error_toast_text(page) -> str:
    toast = page.locator(".toast-body").first
    toast.wait_for()
    return toast.inner_text()


# --- tests ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def server(tmp_path_factory):
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} not found: `apt-get install chromium` (scripts/setup.sh does it as root)")
    from smoogpt.cli.examples_commands import EXAMPLE_MOTIONS, build_examples

    pipeline = tiny_pipeline(tmp_path_factory.mktemp("tiny_text_tokenizer"))
    examples = tmp_path_factory.mktemp("examples")   # one gallery motion, made by the tiny model
    build_examples(pipeline, examples, seconds=1.0, specs=EXAMPLE_MOTIONS[:1], model={"lm": "tiny"}, candidates=1)
    with serve(pipeline, examples) as url:
        yield url


@pytest.fixture
def page(server):
    with chromium_page() as page:
        yield page


def test_example_do_it_all_then_regenerate_left_arm(server, page):
    requested = open_app(page, server)
    do_it_all(page, "walk × old", seconds=1.5)
    assert textbox(page, "content-text").input_value() == "a person walks forward"
    assert textbox(page, "style-left_leg").input_value()          # Step 1 filled
    composed = {p: textbox(page, f"composed-{p}").input_value() for p in
                ("root", "backbone", "left_arm", "right_arm", "left_leg", "right_leg")}
    assert all(composed.values())                                 # Step 2 filled
    playing = video_plays(page)
    assert playing["duration"] > 1.0 and playing["width"] > 0
    before = texts_json(page)
    assert before["used"] == composed and before["results"][0]["regenerated"] == list(composed)

    edit_and_regenerate(page)
    assert "motion kept" in page.locator("#texts-used").inner_text()
    after = texts_json(page)
    assert after["used"]["left_arm"] == EDITED_LEFT_ARM
    assert after["results"][0]["regenerated"] == ["left_arm"]
    for part, tokens in before["results"][0]["tokens"].items():
        if part != "left_arm":
            assert after["results"][0]["tokens"][part] == tokens, part
    assert "edited by you" in page.locator("#texts-used").inner_text()
    assert video_plays(page)["duration"] > 1.0

    links = download_links(page)
    kinds = {name.rsplit(".", 1)[-1] for name in links}
    assert {"mp4", "bvh", "npy", "json"} <= kinds
    for name, href in links.items():
        body = fetch(page, href)
        if name.endswith(".mp4"):
            assert body[4:8] == b"ftyp" and b"avc1" in body[:4096]
        elif name.endswith(".bvh"):
            assert body.startswith(b"HIERARCHY") and b"MOTION" in body
        elif name.endswith(".npy"):
            array = np.load(io.BytesIO(body), allow_pickle=False)
            assert array.shape[0] == 32 and np.isfinite(array).all()   # 1.5 s → round(7.5) = 8 tokens × 4 frames
    assert page.locator("#filmstrip img").count() == 1
    outside = [u for u in requested if urlparse(u).hostname not in ("127.0.0.1", "localhost", None)
               and not u.startswith(("data:", "blob:"))]
    assert outside == []


def test_style_motion_example_fills_the_file_input(server, page):
    open_app(page, server)
    assert not page.locator("#style-motion").is_visible()
    click_example(page, "a person waves the right hand × style motion “old walk”")
    page.wait_for_selector("#style-motion [aria-label='walk_old.bvh']")
    assert not page.locator("#style-text").is_visible()
    page.click("#reason")
    page.wait_for_function("() => document.querySelector('#grounding').innerText.includes('walk_old.bvh')")
    assert textbox(page, "style-right_leg").input_value()


def test_malformed_bvh_shows_readable_error(server, page):
    open_app(page, server)
    textbox(page, "content-text").fill("a person walks forward")
    upload_style_motion(page, "broken.bvh", MALFORMED_BVH.encode())
    page.click("#reason")
    message = error_toast_text(page)
    assert "Reason" in message and "broken.bvh" in message
    assert "Traceback" not in message and 'File "' not in message
    assert textbox(page, "style-root").input_value() == ""      # nothing was changed


def test_not_a_motion_file_is_refused_by_content(server, page):
    open_app(page, server)
    textbox(page, "content-text").fill("a person walks forward")
    upload_style_motion(page, "looks_like.bvh", b"\x89PNG\r\n\x1a\n not a motion at all")
    page.click("#reason")
    assert "not a motion file" in error_toast_text(page)


# --- screenshots from the real model --------------------------------------------------------------
def take_screenshots(url: str, out: Path, example: str, seconds: float) -> list[Path]:
    """app_start.png (the page as a newcomer sees it), app_result.png (after Do it all),
    app_steps.png (the whole page after editing the left arm and regenerating it) and
    app_error.png (a malformed BVH upload)."""
    out.mkdir(parents=True, exist_ok=True)
    shots = []
    with chromium_page(1400, 1000) as page:
        open_app(page, url)
        shots.append(out / "app_start.png")
        page.screenshot(path=shots[-1], full_page=False)
        do_it_all(page, example, seconds)
        video_plays(page)
        page.evaluate("() => { const v = document.querySelector('#result-video video'); v.pause(); "
                      "v.currentTime = v.duration / 2; }")
        page.evaluate("window.scrollTo(0, 0)")
        page.wait_for_timeout(500)
        shots.append(out / "app_result.png")
        page.screenshot(path=shots[-1], full_page=False)
        edit_and_regenerate(page)
        page.locator("#composed-root").scroll_into_view_if_needed()
        shots.append(out / "app_steps.png")
        page.screenshot(path=shots[-1], full_page=True)
        page.goto(url)
        page.wait_for_selector("#do-it-all")
        textbox(page, "content-text").fill("a person walks forward")
        upload_style_motion(page, "broken.bvh", MALFORMED_BVH.encode())
        page.click("#reason")
        error_toast_text(page)
        page.evaluate("window.scrollTo(0, 0)")
        page.wait_for_timeout(300)
        shots.append(out / "app_error.png")
        page.screenshot(path=shots[-1], full_page=False)
    return shots


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Screenshots of the app (real model) with the browser-test flow")
    parser.add_argument("--screenshots", type=Path, required=True, help="folder for app_*.png")
    parser.add_argument("--assets", default=None, help="checkpoints folder (default assets/)")
    parser.add_argument("--examples", default=None, help="gallery motions folder (default assets/examples)")
    parser.add_argument("--example", default="walk × old")
    parser.add_argument("--seconds", type=float, default=4.0)
    args = parser.parse_args(argv)
    from smoogpt.pipeline import SMooGPT

    pipeline = SMooGPT.from_pretrained(args.assets)
    with serve(pipeline, args.examples) as url:
        for shot in take_screenshots(url, args.screenshots, args.example, args.seconds):
            print(shot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
