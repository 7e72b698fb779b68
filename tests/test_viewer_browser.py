"""The 3D skeleton viewer in a real browser (Chromium through Playwright, WebGL on
SwiftShader), on the tiny untrained pipeline: a gallery example opens in the viewer on its
click, the viewer plays the joints of "Do it all",
the camera turns when dragged, the slider scrubs, and regenerating an edited left arm
changes exactly that arm's joints in the viewer, with the last result kept as the ghost.
One app launch, one browser: the whole flow is one test (each launch costs seconds).

The same flow takes the viewer screenshots in docs/ from the real model:

    python -m tests.test_viewer_browser --screenshots docs
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")
os.environ.setdefault("NO_PROXY", "127.0.0.1,localhost")

from smoogpt import skeleton as sk  # noqa: E402
from tests.test_app_browser import CHROMIUM, chromium_page, click_example, open_app, set_slider, textbox  # noqa: E402
from tests.tiny import serve, tiny_pipeline  # noqa: E402

pytestmark = pytest.mark.browser

VIEWER = "document.querySelector('#viewer .smoo-viewer').smooViewer"
EDITED_LEFT_ARM = "raised above the head, held still"


def viewer_state(page) -> dict:
    return page.evaluate(f"""() => {{ const v = {VIEWER};
        return {{frame: v.frame, playing: v.playing, id: v.motion && v.motion.id, updates: v.stats.updates,
                 frames: v.motion && v.motion.frames, camera: v.camera.position.toArray(),
                 target: v.controls.target.toArray(), counter: document.querySelector('.smoo-counter').textContent,
                 ghostVisible: v.ghost.group.visible, canvas: !!document.querySelector('#viewer canvas')}}; }}""")


def wait_for_motion(page, updates: int) -> None:
    """Until the viewer holds its `updates`-th motion and has drawn a moving frame of it."""
    page.wait_for_function(f"""n => {{ const e = document.querySelector('#viewer .smoo-viewer');
        return e && e.smooViewer && e.smooViewer.stats.updates === n && e.smooViewer.stats.firstMoveAt !== null; }}""",
                           arg=updates)


def joint_changes(page) -> list[float]:
    """Per joint, the largest coordinate change between the previous and the current motion (metres)."""
    return page.evaluate(f"""() => {{ const v = {VIEWER}; const a = v.previous, b = v.motion;
        const out = new Array(b.count).fill(0);
        for (let t = 0; t < Math.min(a.frames, b.frames); t++)
          for (let j = 0; j < b.count; j++)
            for (let k = 0; k < 3; k++) {{
              const i = (t * b.count + j) * 3 + k;
              out[j] = Math.max(out[j], Math.abs(a.joints[i] - b.joints[i]));
            }}
        return out; }}""")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} not found: `apt-get install chromium` (scripts/setup.sh does it as root)")
    import torch

    torch.manual_seed(0)   # tiny_pipeline's part tokenizer is drawn before it seeds: one motion every run
    pipeline = tiny_pipeline(tmp_path_factory.mktemp("tiny_viewer"))
    with serve(pipeline, tmp_path_factory.mktemp("no_examples")) as url:
        yield url


def test_viewer_plays_turns_scrubs_and_updates_only_the_edited_arm(server):
    with chromium_page() as page:
        requested = open_app(page, server)
        # A gallery example opens in the viewer on its click, before any Do it all (4 s at 20 fps).
        click_example(page, "walk × old")
        wait_for_motion(page, 1)
        assert viewer_state(page)["frames"] == 80
        page.wait_for_function("() => document.querySelector('#texts-used').innerText.includes('example')")

        textbox(page, "content-text").fill("a person walks forward")
        textbox(page, "style-text").fill("old")
        set_slider(page, "seconds", 2.0)
        page.click("#do-it-all")
        wait_for_motion(page, 2)
        state = viewer_state(page)
        assert state["canvas"] and state["playing"] and state["frames"] == 40      # 2 s at 20 fps
        assert any("/viewer.js" in u for u in requested) and any("three-bundle.min.js" in u for u in requested)

        # Turn the camera: drag across the canvas; the camera orbits its target (same distance).
        box = page.locator("#viewer canvas").bounding_box()
        page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        page.mouse.down()
        page.mouse.move(box["x"] + box["width"] / 2 + 150, box["y"] + box["height"] / 2 + 40, steps=8)
        page.mouse.up()
        turned = viewer_state(page)
        assert turned["camera"] != state["camera"]

        # Scrub: the slider pauses the clip on the chosen frame.
        page.evaluate("""() => { const s = document.querySelector('#viewer .smoo-scrub');
            s.value = '12'; s.dispatchEvent(new Event('input', {bubbles: true})); }""")
        page.wait_for_timeout(300)
        scrubbed = viewer_state(page)
        assert scrubbed["frame"] == 12 and not scrubbed["playing"]
        assert scrubbed["counter"].startswith("frame 13 / 40")

        # Regenerate the edited left arm: the viewer updates without a reload, only that arm moves.
        box_text = textbox(page, "composed-left_arm")
        box_text.fill(EDITED_LEFT_ARM)
        box_text.blur()
        page.click("#regenerate")
        wait_for_motion(page, 3)
        changes = joint_changes(page)
        arm = set(sk.PART_JOINTS["left_arm"])
        assert max(changes[j] for j in arm) > 0.01, changes
        assert all(changes[j] == 0.0 for j in range(sk.NUM_JOINTS) if j not in arm), changes

        # Compare with previous: the last result as a ghost.
        page.locator("#viewer .smoo-ghost").check()
        page.wait_for_timeout(200)
        assert viewer_state(page)["ghostVisible"]


def test_payload_carries_the_joints_to_the_millimetre_and_unchanged_joints_bit_for_bit():
    """The viewer's compact payload (base64 float32) decodes to the motion rounded to 1 mm; a
    motion with one arm changed decodes to exactly the same numbers everywhere else, so the
    viewer draws the unchanged parts identically."""
    import json

    import numpy as np

    from smoogpt.render.synthetic import synthetic_walk
    from ui.viewer import decode_joints, viewer_payload

    walk = synthetic_walk(frames=60)
    payload = json.loads(json.dumps(viewer_payload(walk)))          # what travels to the page
    decoded = decode_joints(payload)
    assert decoded.shape == walk.shape and np.abs(decoded - walk).max() <= 0.0005 + 1e-6
    assert len(payload["contacts"]["left"]) == len(walk) and set(payload["contacts"]["left"]) <= {"0", "1"}
    edited = walk.copy()
    arm = list(sk.PART_JOINTS["left_arm"])
    edited[:, arm, 1] += 0.3
    other = [j for j in range(sk.NUM_JOINTS) if j not in arm]
    changed = decode_joints(viewer_payload(edited))
    assert np.array_equal(changed[:, other], decoded[:, other])
    assert np.abs(changed[:, arm, 1] - decoded[:, arm, 1]).min() > 0.29


# --- screenshots from the real model ----------------------------------------------------------------
def take_screenshots(url: str, out: Path, seconds: float = 6.0) -> list[Path]:
    """app_viewer.png (the result column: the viewer playing, the video below) and
    app_viewer_ghost.png (after regenerating an edited left arm, the last result as a ghost)."""
    out.mkdir(parents=True, exist_ok=True)
    shots = [out / "app_viewer.png", out / "app_viewer_ghost.png"]
    with chromium_page(1400, 1000) as page:
        open_app(page, url)
        textbox(page, "content-text").fill("a person walks forward")
        textbox(page, "style-text").fill("old")
        set_slider(page, "seconds", seconds)
        page.click("#do-it-all")
        wait_for_motion(page, 1)
        page.wait_for_function("() => { const v = document.querySelector('#result-video video'); "
                               "return v && v.readyState >= 2; }")
        page.evaluate(f"() => {{ const v = {VIEWER}; v.setPlaying(false); v.seek(Math.floor(v.motion.frames * 0.4)); }}")
        page.evaluate("window.scrollTo(0, 0)")
        page.wait_for_timeout(500)
        page.screenshot(path=shots[0], full_page=False)
        box_text = textbox(page, "composed-left_arm")
        box_text.fill(EDITED_LEFT_ARM)
        box_text.blur()
        page.click("#regenerate")
        wait_for_motion(page, 2)
        page.locator("#viewer .smoo-ghost").check()
        page.evaluate(f"() => {{ const v = {VIEWER}; v.setPlaying(false); v.seek(Math.floor(v.motion.frames * 0.4)); }}")
        page.locator("#viewer").scroll_into_view_if_needed()
        page.wait_for_timeout(500)
        page.locator("#viewer").screenshot(path=shots[1])
    return shots


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Screenshots of the 3D viewer (real model)")
    parser.add_argument("--screenshots", type=Path, required=True, help="folder for app_viewer*.png")
    parser.add_argument("--assets", default=None, help="checkpoints folder (default assets/)")
    args = parser.parse_args(argv)
    from smoogpt.pipeline import SMooGPT

    with serve(SMooGPT.from_pretrained(args.assets)) as url:
        for shot in take_screenshots(url, args.screenshots):
            print(shot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
