"""The participant page in a real browser (Debian's Chromium through Playwright): consent,
a pair whose two videos play, choosing A/B for each question, the next pair, a reload that
resumes. With SMOOGPT_STUDY_SCREENSHOT=PATH it also saves the screenshot used in
docs/user_study.md."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from smoogpt.study.storage import StudyStore
from tests.study_helpers import Server

pytestmark = pytest.mark.browser   # headless Chromium: `pytest -m 'not browser'` skips these

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-dev-shm-usage"]


@pytest.mark.timeout(240)
def test_participant_page_in_chromium(prepared, tmp_path):
    if not Path(CHROMIUM).exists() or shutil.which("chromium") is None:
        pytest.skip(f"no browser at {CHROMIUM} (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    study, _, cache = prepared
    url = f"sqlite:///{tmp_path / 'study.sqlite'}"
    server = Server(study, cache, url, tmp_path / "server.log")
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
            page = browser.new_page(viewport={"width": 1100, "height": 900})
            page.goto(server.base + "/study/")
            page.click("#start")
            page.wait_for_selector("#clips")
            total = study.pairs_per_participant + study.attention_checks
            assert page.inner_text("#progress").startswith(f"Pair 1 of {total}")
            # Both clips decode and play in this browser (H.264 from the clip cache).
            page.wait_for_function("[...document.querySelectorAll('#clips video')].every(v => v.readyState >= 2 "
                                   "&& v.videoWidth === 160)", timeout=30_000)
            page.click("#submit")                     # nothing chosen yet: the browser refuses the form
            assert page.evaluate("document.getElementById('answer').checkValidity()") is False
            assert page.inner_text("#progress").startswith(f"Pair 1 of {total}")
            page.check("input[name=content][value=A]")
            page.check("input[name=style][value=B]")
            page.check("input[name=realism][value=A]")
            page.fill("#comment", "the left one drags its feet")
            if os.environ.get("SMOOGPT_STUDY_SCREENSHOT"):
                page.screenshot(path=os.environ["SMOOGPT_STUDY_SCREENSHOT"], full_page=True)
            with page.expect_navigation():
                page.click("#submit")
            page.wait_for_selector("#progress")
            assert page.inner_text("#progress").startswith(f"Pair 2 of {total}")
            page.reload()
            assert page.inner_text("#progress").startswith(f"Pair 2 of {total}")     # resumed
            browser.close()
    finally:
        server.kill()
    store = StudyStore.open(url)
    rows = store.answer_rows(study.id)
    store.close()
    assert len(rows) == 1 and rows[0]["choices"] == {"content": "A", "style": "B", "realism": "A"}
    assert rows[0]["comment"] == "the left one drags its feet"
