"""`bench app`: what a person waits for in the real page, measured in Chromium.

The app is started as its own process (`python app.py`, the shipped checkpoints) on
127.0.0.1 and driven through Playwright with the system's Chromium (no browser download).
For each clip length, one warm-up run, then `runs` runs of:

1. fill "a person walks forward" × "old", press ▶ Do it all;
   click → first moving skeleton frame: the viewer has the new motion and has drawn a
   frame past the first (`stats.firstMoveAt` in ui/static/viewer.js);
   click → video playable: the result video element reports HAVE_FUTURE_DATA;
2. edit the left-arm text, press "Regenerate edited parts only";
   regenerate → viewer updated: the viewer holds the new motion.

Times are browser clocks (performance.now()), so page and network are included. The
load of other processes on the machine is recorded with each run (these two cores are
shared); the render benchmark of the same process is `bench render`.

    from smoogpt.eval.bench.app import benchmark_app, app_latency_markdown
    results = benchmark_app(seconds=(6.0, 12.0), runs=5)
"""

from __future__ import annotations

import contextlib
import logging
import os
import platform
import re
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from smoogpt.skeleton import FPS

log = logging.getLogger(__name__)

REPO = Path(__file__).resolve().parents[3]
CHROMIUM = Path(os.environ.get("SMOOGPT_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-dev-shm-usage"]
START_TIMEOUT_S = 240.0
STEP_TIMEOUT_MS = 180_000
CONTENT, STYLE = "a person walks forward", "old"
EDITED_LEFT_ARM = "raised above the head, held still"
VIEWER = "document.querySelector('#viewer .smoo-viewer')"
MEASURES = ("first_moving_frame_s", "video_playable_s", "regenerate_viewer_s", "regenerate_video_s")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def app_server(assets: str | None = None):
    """`python app.py` on a free local port; yields (its URL, the path of its log), stops it after."""
    port = _free_port()
    command = [sys.executable, str(REPO / "app.py"), "--port", str(port)]
    if assets:
        command += ["--assets", str(assets)]
    env = {**os.environ, "GRADIO_ANALYTICS_ENABLED": "False", "NO_PROXY": "127.0.0.1,localhost",
           "no_proxy": "127.0.0.1,localhost"}
    log_file = tempfile.NamedTemporaryFile("w+b", prefix="smoogpt_bench_app_", suffix=".log", delete=False)
    process = subprocess.Popen(command, cwd=REPO, env=env, stdout=log_file, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            if process.poll() is not None:
                raise RuntimeError(f"the app exited while starting: {Path(log_file.name).read_text()[-2000:]}")
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=1):
                break
            if time.monotonic() > deadline:
                raise RuntimeError(f"the app did not listen on port {port} within {START_TIMEOUT_S:.0f} s")
            time.sleep(0.5)
        yield f"http://127.0.0.1:{port}/", Path(log_file.name)
    finally:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
        log_file.close()
        Path(log_file.name).unlink(missing_ok=True)


def log_error_lines(path: Path) -> list[str]:
    """The app log's lines that report an error (ERROR records, tracebacks)."""
    return [line for line in path.read_text(errors="replace").splitlines()
            if line.startswith(("ERROR", "CRITICAL", "Traceback"))]


def _set_seconds(page, seconds: float) -> None:
    box = page.locator("#seconds input[type=number]")
    box.fill(str(seconds))
    box.press("Enter")


def _textbox(page, elem_id: str):
    return page.locator(f"#{elem_id} textarea, #{elem_id} input[type=text]").first


def _click_at(page, selector: str) -> float:
    """Click in the page's own clock; returns performance.now() at the click (ms)."""
    return page.evaluate("s => { const t = performance.now(); document.querySelector(s).click(); return t; }",
                         selector)


def _wait_viewer(page, updates: int, key: str) -> float:
    """performance.now() (ms) of the viewer's `updates`-th motion's `key` event."""
    page.wait_for_function(f"""([n, key]) => {{ const e = {VIEWER};
        return e && e.smooViewer && e.smooViewer.stats.updates === n && e.smooViewer.stats[key] !== null; }}""",
                           arg=[updates, key], timeout=STEP_TIMEOUT_MS)
    return page.evaluate(f"key => {VIEWER}.smooViewer.stats[key]", key)


def _wait_video(page, result_number: int) -> float:
    """performance.now() (ms) when result `result_number`'s video can play (readyState ≥ 3)."""
    return page.wait_for_function(
        """n => { const v = document.querySelector('#result-video video');
            const t = document.querySelector('#texts-used').innerText;
            return t.includes(`Result ${n} (`) && v && v.readyState >= 3 && v.duration > 0 ? performance.now() : null; }""",
        arg=result_number, polling="raf", timeout=STEP_TIMEOUT_MS).json_value()


def _one_run(page, seconds: float, number: int) -> dict:
    """Do it all then regenerate the left arm; `number` counts this page's viewer updates so far."""
    _textbox(page, "content-text").fill(CONTENT)
    _textbox(page, "style-text").fill(STYLE)
    _set_seconds(page, seconds)
    clicked = _click_at(page, "#do-it-all")
    moving = _wait_viewer(page, number + 1, "firstMoveAt")
    playable = _wait_video(page, number + 1)
    arm = _textbox(page, "composed-left_arm")
    arm.fill(EDITED_LEFT_ARM)
    arm.blur()
    clicked_again = _click_at(page, "#regenerate")
    updated = _wait_viewer(page, number + 2, "receivedAt")
    regenerated_video = _wait_video(page, number + 2)
    return {"first_moving_frame_s": (moving - clicked) / 1000, "video_playable_s": (playable - clicked) / 1000,
            "regenerate_viewer_s": (updated - clicked_again) / 1000,
            "regenerate_video_s": (regenerated_video - clicked_again) / 1000,
            "server_timings": page.locator("#timings").inner_text(),   # the app's own stage times
            "load_average_1min": os.getloadavg()[0]}


def server_stage_seconds(timings_text: str, stage: str) -> float | None:
    """One stage's seconds from the page's timings line ("… · render video 4.29 s · …")."""
    match = re.search(rf"{re.escape(stage)} ([0-9.]+) s", timings_text)
    return float(match.group(1)) if match else None


def in_app_render_fps(clip: dict) -> dict | None:
    """Frames per second of the app's video render in each run (from its timings line)."""
    frames = round(clip["seconds"] * FPS)
    seconds = [server_stage_seconds(r["server_timings"], "render video") for r in clip["runs"]]
    fps = [frames / s for s in seconds if s]
    return _summary(fps) if fps else None


def _summary(values: list[float]) -> dict:
    return {"median": float(np.median(values)), "max": float(np.max(values)), "min": float(np.min(values)),
            "runs": len(values)}


def _stylize(client, seconds: float) -> float:
    """One /stylize call (the whole chain, video included); its wall seconds."""
    start = time.perf_counter()
    from smoogpt.pipeline import DEFAULT_STYLE_GUIDANCE, GENERATE_TEMPERATURE

    client.predict(content_from="text", content_text=CONTENT, content_motion=None, style_from="text",
                   style_text=STYLE, style_motion=None, seconds=seconds, seed=0, temperature=GENERATE_TEMPERATURE,
                   variations=1, style_strength=DEFAULT_STYLE_GUIDANCE, api_name="/stylize")
    return time.perf_counter() - start


def load_test(url: str, users: int = 4, duration_s: float = 120.0, seconds: float = 6.0,
              idle_calls: int = 3) -> dict:
    """`users` simulated users (gradio_client, one session each) calling /stylize back to back
    for `duration_s` (loopback only; each user finishes its last call), after `idle_calls`
    calls of one user alone. Every request's seconds and every error are recorded."""
    from concurrent.futures import ThreadPoolExecutor

    from gradio_client import Client

    alone = Client(url, verbose=False)
    idle = [_stylize(alone, seconds) for _ in range(idle_calls)]
    deadline = time.monotonic() + duration_s

    def user(index: int) -> dict:
        client = Client(url, verbose=False)
        times, errors = [], []
        while time.monotonic() < deadline:
            try:
                times.append(_stylize(client, seconds))
            except Exception as error:  # recorded, not raised: the test counts failures
                errors.append(f"{type(error).__name__}: {error}"[:300])
        return {"user": index, "seconds": times, "errors": errors}

    with ThreadPoolExecutor(max_workers=users) as pool:
        per_user = list(pool.map(user, range(users)))
    loaded = [t for u in per_user for t in u["seconds"]]
    return {"users": users, "duration_s": duration_s, "clip_seconds": seconds, "endpoint": "/stylize",
            "idle_seconds": idle, "idle_median_s": float(np.median(idle)), "per_user": per_user,
            "load_average_1min_after": os.getloadavg()[0],
            "requests": len(loaded), "errors": sum(len(u["errors"]) for u in per_user),
            "loaded": _summary(loaded) if loaded else None,
            "median_over_idle": float(np.median(loaded) / np.median(idle)) if loaded else None}


def benchmark_app(seconds=(6.0, 12.0), runs: int = 5, assets: str | None = None, load_users: int = 0,
                  load_duration_s: float = 120.0) -> dict:
    """Latencies of the real page (see the module docstring); a JSON-ready dict."""
    from playwright.sync_api import sync_playwright

    if not CHROMIUM.exists():
        raise RuntimeError(f"{CHROMIUM} not found: `apt-get install chromium` (or set SMOOGPT_CHROMIUM)")
    clips = {}
    started = time.perf_counter()
    with app_server(assets) as (url, log_path), sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_FLAGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.set_default_timeout(STEP_TIMEOUT_MS)
            page.goto(url)
            page.wait_for_selector("#do-it-all")
            updates = 0
            for clip_seconds in seconds:
                log.info("bench app: %.0f-s clip, warm-up", clip_seconds)
                _one_run(page, clip_seconds, updates)
                updates += 2
                measured = []
                for run in range(runs):
                    measured.append(_one_run(page, clip_seconds, updates))
                    updates += 2
                    log.info("bench app: %.0f-s clip, run %d: %s", clip_seconds, run + 1, measured[-1])
                clips[f"{clip_seconds:g}s"] = {
                    "seconds": clip_seconds, "runs": measured,
                    **{m: _summary([r[m] for r in measured]) for m in MEASURES}}
        finally:
            browser.close()
        load = (load_test(url, load_users, load_duration_s) if load_users > 0
                else "not run (give --load-users 4)")
        log_errors = log_error_lines(log_path)
    from smoogpt.render.workers import default_processes

    return {"benchmark": "app", "content": CONTENT, "style": STYLE, "edited_part": "left_arm",
            "clips": clips, "wall_seconds": time.perf_counter() - started, "cpu_count": os.cpu_count(),
            "render_processes": default_processes(),
            "machine": platform.machine(), "python": platform.python_version(), "load_test": load,
            "app_log_errors": log_errors}


def app_latency_markdown(results: dict) -> str:
    """The latencies as a markdown table (median / max seconds)."""
    names = {"first_moving_frame_s": "click → skeleton moving in the viewer",
             "video_playable_s": "click → video playable",
             "regenerate_viewer_s": "regenerate one part → viewer updated",
             "regenerate_video_s": "regenerate one part → video playable"}
    clips = list(results["clips"].values())
    header = ["measure", *(f"{c['seconds']:g}-s clip, median / max (s)" for c in clips)]
    lines = ["# App latency (bench app)", "",
             f"Chromium driving the real page, one user, {results['content']!r} × {results['style']!r}, "
             f"{clips[0]['first_moving_frame_s']['runs'] if clips else 0} runs per clip after one warm-up, "
             f"{results['cpu_count']} CPU cores shared with other work (load average per run in the JSON).", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for measure in MEASURES:
        cells = [f"{c[measure]['median']:.2f} / {c[measure]['max']:.2f}" for c in clips]
        lines.append("| " + " | ".join([names[measure], *cells]) + " |")
    render = [in_app_render_fps(c) for c in clips]
    if all(render):
        lines.append("| " + " | ".join(["video render in the app (frames/s, median / min), after regenerate",
                                         *(f"{r['median']:.1f} / {r['min']:.1f}" for r in render)]) + " |")
    for clip in clips:
        stages = {stage: [server_stage_seconds(r["server_timings"], stage) for r in clip["runs"]]
                  for stage in ("constraints", "render video", "filmstrip")}
        cells = ", ".join(f"{stage} {np.median([v for v in values if v is not None]):.2f} s"
                          for stage, values in stages.items() if any(v is not None for v in values))
        lines += ["", f"Server stages of the regenerate, {clip['seconds']:g}-s clip (median): {cells}."]
    loads = [r["load_average_1min"] for c in clips for r in c["runs"]]
    if loads:
        lines += ["", f"Load average (1 min) during the runs: {min(loads):.1f}–{max(loads):.1f}."]
    ab = results.get("render_ab")
    if ab:   # added by hand from a separate A/B run of the renderer (see its note)
        medians = ("; median: render {:.1f} → {:.1f}, render + encode {:.1f} → {:.1f}".format(
            ab["old"]["render_fps_median"], ab["new"]["render_fps_median"], ab["old"]["render_encode_fps_median"],
            ab["new"]["render_encode_fps_median"]) if "render_fps_median" in ab["old"] else "")
        lines += ["", "Renderer before → after (" + ab["note"] + "): render "
                  f"{ab['old']['render_fps_best']:.1f} → {ab['new']['render_fps_best']:.1f} frames/s, render + encode "
                  f"{ab['old']['render_encode_fps_best']:.1f} → {ab['new']['render_encode_fps_best']:.1f} (best)"
                  f"{medians}, load average {ab['load_average_1min']:.1f}."]
    load = results["load_test"]
    if isinstance(load, dict):
        loaded = load["loaded"] or {"median": float("nan"), "max": float("nan")}
        lines += ["", f"Load test: {load['users']} simulated users (gradio_client, {load['endpoint']}, "
                  f"{load['clip_seconds']:g}-s clips, back to back for {load['duration_s']:.0f} s): "
                  f"{load['requests']} requests, {load['errors']} errors; seconds per request median "
                  f"{loaded['median']:.1f}, max {loaded['max']:.1f}; one user alone median {load['idle_median_s']:.1f} "
                  f"(loaded median {load['median_over_idle']:.1f}× the idle one)."]
        earlier = load.get("earlier_run")
        if earlier:
            lines.append(f"An earlier run: {earlier['requests']} requests, {earlier['errors']} errors, median "
                         f"{earlier['loaded_median_s']:.1f} s against {earlier['idle_median_s']:.1f} s alone "
                         f"({earlier['median_over_idle']:.1f}×). Videos render one at a time on the render thread, "
                         f"so four users wait for each other's renders.")
    else:
        lines += ["", f"Load test: {load}."]
    if "app_log_errors" in results:
        lines += ["", f"Error lines in the app's log: {len(results['app_log_errors'])}."]
    for note in results.get("notes", []):   # added by hand after a run (what the numbers mean, what limits them)
        lines += ["", note]
    lines.append("")
    return "\n".join(lines)
