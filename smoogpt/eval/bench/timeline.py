"""`bench timeline`: long motions made of segments, each judged inside its own span, each join
against real motion.

    requests = load_requests()                          # assets/bench/timeline_requests.json
    results = run_timeline_bench(pipeline, requests)
    write_timeline_report(results, Path("docs/timeline.json"), Path("docs/timeline.md"), Path("docs/timeline.png"))

Each request (two to four segments, written for this bench and frozen) is made by
smoogpt.timeline; every segment carries the kinematic predicates of `bench fidelity` /
`bench content` for its action, evaluated on the joints of its own span only (join to join),
so a wave that shows up during the walk, or a turn that happens in the next segment, fails.

Joins are judged against real motion:
- foot skating (FS-Ratio, smoogpt.eval.metrics.fs_ratio, against the whole motion's floor) in
  the transition windows, beside the same measure in windows of the same length centred on
  the action changes of real Bandai test takes (a walk or run starting and stopping, a hand
  going up): `real_transition_fs`;
- the jerk peak at a join: the largest per-frame jerk (mean over joints of |d³x/dt³|) inside
  the window, over the median of the same peak in every window of that length inside the
  segments (`jerk_peak_ratio`, target ≤ 1.5), beside the same ratio of real takes at their
  action changes (`real_jerk_peak_ratio`) and the peak over the within-segment per-frame median
  (`jerk_peak_over_frame_median`, stricter).

Speed: a 60-s request of six segments (and 15 s, 30 s ones, to show growth), generation
seconds per second of motion and peak traced memory (tracemalloc: numpy and Python objects;
torch's own buffers are not traced).
"""

from __future__ import annotations

import json
import os
import time
import tracemalloc
from pathlib import Path

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.eval.bench.content import evaluate as evaluate_predicate
from smoogpt.eval.metrics import fs_ratio
from smoogpt.motion.representation import forward_directions, heading_angle
from smoogpt.paths import ASSETS_DIR
from smoogpt.timeline import TRANSITION_FRAMES, Segment, Timeline, generate_timeline

DEFAULT_REQUESTS = ASSETS_DIR / "bench" / "timeline_requests.json"
PLOTTED = ("walk_turn_wave", "walk_wave_bow_walk", "old_jog_walk", "jump_walk")
SPEED_LENGTHS = (15.0, 30.0, 60.0)          # seconds of the speed requests, six segments for the last
SPEED_CONTENTS = ("a person walks forward", "a person turns left", "a person waves with the right hand",
                  "a person runs forward", "a person bows", "a person raises both hands")
TARGETS = {"segment_pass_share": 0.90, "fs_over_real": 1.3, "jerk_peak_ratio": 1.5, "realtime_factor_60s": 0.33}
REAL_CONTENTS = ("walk", "run", "walk-turn-left", "walk-turn-right", "raise-up-right-hand", "raise-up-left-hand",
                 "wave-right-hand", "wave-left-hand")
REAL_TAKES_PER_CONTENT = 40
MOVING_SPEED = 0.3         # m/s: the pelvis moves (a walk or run under way) above this ...
ARM_UP = 0.0               # ... a hand is up when the wrist is above its shoulder by this (m) ...
TURNING_DEG_PER_S = 20.0   # ... and the body turns when its facing changes faster than this
EDGE_FRAMES = 6            # a change this close to a take's first or last frame is not measured (its window is cut there)


def load_requests(path: str | Path | None = None) -> list[dict]:
    data = json.loads(Path(path or DEFAULT_REQUESTS).read_text())
    requests = list(data["requests"])
    seen = set()
    for r in requests:
        if r["id"] in seen or not 2 <= len(r["segments"]) <= 4:
            raise ValueError(f"request {r['id']!r}: ids are unique and a request has 2 to 4 segments")
        seen.add(r["id"])
    return requests


def timeline_of(request: dict, seed: int = 0) -> Timeline:
    segments = tuple(Segment(content=s["content"], seconds=s["seconds"], style=s.get("style"))
                     for s in request["segments"])
    return Timeline(segments, style=request.get("style"), seed=seed)


# --- measures -------------------------------------------------------------------------------
def frame_jerk(joints: np.ndarray) -> np.ndarray:
    """Per-frame jerk (T,), m/s³: mean over joints of the third difference's norm, centred."""
    third = np.linalg.norm(np.diff(joints, n=3, axis=0), axis=-1).mean(-1) * sk.FPS ** 3   # (T-3,)
    return np.concatenate([[third[0]], third, [third[-1], third[-1]]])


def window_peaks(jerk: np.ndarray, length: int, allowed: np.ndarray) -> np.ndarray:
    """The largest jerk of every window of `length` frames lying wholly where `allowed` is True."""
    peaks = []
    for start in range(0, len(jerk) - length + 1, 2):
        if allowed[start:start + length].all():
            peaks.append(jerk[start:start + length].max())
    return np.asarray(peaks)


def join_measures(joints: np.ndarray, windows: list[tuple[int, int]]) -> dict:
    """FS-Ratio and jerk peaks of the windows of one motion, against its frames outside them."""
    floor = float(joints[:, list(sk.FOOT_JOINTS_LEFT[1:]) + list(sk.FOOT_JOINTS_RIGHT[1:]), 1].min())
    jerk = frame_jerk(joints)
    inside = np.ones(len(joints), bool)
    for start, end in windows:
        inside[max(0, start):end] = False
    inside[:3] = inside[-3:] = False
    peaks = window_peaks(jerk, TRANSITION_FRAMES, inside)
    peak_median = float(np.median(peaks)) if len(peaks) else float("nan")
    frame_median = float(np.median(jerk[inside])) if inside.any() else float("nan")
    rows = []
    for start, end in windows:
        start, end = max(0, start), min(len(joints), end)
        if end - start < 4:
            continue
        peak = float(jerk[start:end].max())
        rows.append({"window": [int(start), int(end)], "fs": fs_ratio(joints[start:end], floor=floor),
                     "jerk_peak": peak, "jerk_peak_ratio": peak / peak_median,
                     "jerk_peak_over_frame_median": peak / frame_median})
    inside_fs = fs_ratio(joints[inside], floor=floor) if inside.sum() > 2 else float("nan")
    return {"joins": rows, "within_fs": inside_fs, "within_jerk_peak_median": peak_median,
            "within_jerk_frame_median": frame_median}


def real_change_points(joints: np.ndarray) -> list[int]:
    """Frames where a real take changes action: the pelvis starts or stops moving, the body
    starts or stops turning, a hand goes above or comes below its shoulder (each at least
    EDGE_FRAMES from the take's ends, its window cut at them, and half a window from another change)."""
    speed = np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=-1) * sk.FPS
    speed = np.convolve(speed, np.ones(5) / 5, mode="same")
    signals = [speed > MOVING_SPEED]
    heading = np.unwrap(heading_angle(forward_directions(joints)))
    turning = np.abs(np.convolve(np.diff(heading), np.ones(5) / 5, mode="same")) * sk.FPS
    signals.append(turning > np.radians(TURNING_DEG_PER_S))
    for side in ("left", "right"):
        up = joints[:, sk.JOINT_INDEX[f"{side}_wrist"], 1] - joints[:, sk.JOINT_INDEX[f"{side}_shoulder"], 1]
        signals.append(up[1:] > ARM_UP)
    points = []
    for signal in signals:
        for frame in np.flatnonzero(np.diff(signal.astype(int)) != 0) + 1:
            if (EDGE_FRAMES <= frame <= len(joints) - EDGE_FRAMES
                    and all(abs(frame - p) >= TRANSITION_FRAMES // 2 for p in points)):
                points.append(int(frame))
    return sorted(points)


def real_transitions(takes_per_content: int = REAL_TAKES_PER_CONTENT) -> dict:
    """The join measures of real Bandai test takes at their action changes (see real_change_points)."""
    from smoogpt.data.bandai import load_takes

    takes = load_takes("test", contents=REAL_CONTENTS)
    chosen, count = [], {}
    for take in sorted(takes, key=lambda t: t.take_id):
        if count.get(take.content, 0) < takes_per_content:
            chosen.append(take)
            count[take.content] = count.get(take.content, 0) + 1
    rows = []
    for take in chosen:
        joints = np.asarray(take.joints, dtype=np.float64)
        points = real_change_points(joints)
        half = TRANSITION_FRAMES // 2
        measured = join_measures(joints, [(p - half, p + half) for p in points])
        rows += [{**r, "take": take.take_id} for r in measured["joins"]]
    return {"takes": len(chosen), "transitions": len(rows),
            "fs": float(np.mean([r["fs"] for r in rows])),
            "jerk_peak_ratio": float(np.nanmedian([r["jerk_peak_ratio"] for r in rows])),
            "jerk_peak_over_frame_median": float(np.nanmedian([r["jerk_peak_over_frame_median"] for r in rows]))}


# --- the bench ------------------------------------------------------------------------------
def run_request(pipeline, request: dict, seed: int = 0) -> tuple[dict, object]:
    start = time.perf_counter()
    result = generate_timeline(pipeline, timeline_of(request, seed))
    seconds = time.perf_counter() - start
    joints = np.asarray(result.joints, dtype=np.float64)
    segments = []
    for k, (segment, (s, e)) in enumerate(zip(request["segments"], result.spans)):
        checks = [evaluate_predicate(joints[s:e], spec) for spec in segment["predicates"]]
        made = result.segments[k]
        understanding = (made.stylization.content.understanding or {}) if made.stylization else {}
        segments.append({"content": segment["content"], "span": [s, e], "holds": all(c["holds"] for c in checks),
                         "predicates": checks, "grounded_to": understanding.get("content")})
    measured = join_measures(joints, [(j.start, j.end) for j in result.joins])
    return {"id": request["id"], "style": request.get("style"), "seconds": round(result.seconds, 2),
            "generation_seconds": round(seconds, 3), "segments": segments,
            "joins": [{**j.to_json(), **m} for j, m in zip(result.joins, measured["joins"])],
            "within_fs": measured["within_fs"], "within_jerk_peak_median": measured["within_jerk_peak_median"]}, result


def speed_requests() -> list[Timeline]:
    out = []
    for total in SPEED_LENGTHS:
        count = 6 if total >= 60 else max(2, int(total // 10) + 1)
        each = total / count
        out.append(Timeline(tuple(Segment(content=SPEED_CONTENTS[k % len(SPEED_CONTENTS)], seconds=each)
                                  for k in range(count)), style="normal"))
    return out


def measure_speed(pipeline) -> list[dict]:
    rows = []
    generate_timeline(pipeline, speed_requests()[0])            # warm
    for timeline in speed_requests():
        start = time.perf_counter()
        result = generate_timeline(pipeline, timeline)
        elapsed = time.perf_counter() - start
        tracemalloc.start()
        generate_timeline(pipeline, timeline)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rows.append({"seconds": timeline.seconds, "segments": len(timeline.segments), "frames": len(result.joints),
                     "load_average_1min": round(os.getloadavg()[0], 2),
                     "generation_seconds": round(elapsed, 3), "realtime_factor": round(elapsed / result.seconds, 4),
                     "peak_traced_mb": round(peak / 2 ** 20, 2), "timings": result.timings})
    return rows


def run_timeline_bench(pipeline, requests: list[dict], speed: bool = True, keep=None) -> dict:
    rows = []
    for request in requests:
        row, result = run_request(pipeline, request)
        rows.append(row)
        if keep is not None:
            keep(request["id"], row, result)
    segments = [s for r in rows for s in r["segments"]]
    joins = [j for r in rows for j in r["joins"]]
    real = real_transitions()
    fs = float(np.mean([j["fs"] for j in joins]))
    out = {
        "requests": len(rows), "segments": len(segments), "joins": len(joins),
        "segment_pass_share": round(float(np.mean([s["holds"] for s in segments])), 4),
        "request_pass_share": round(float(np.mean([all(s["holds"] for s in r["segments"]) for r in rows])), 4),
        "join_fs": round(fs, 4), "within_segment_fs": round(float(np.nanmean([r["within_fs"] for r in rows])), 4),
        "real_transition_fs": round(real["fs"], 4),
        "fs_over_real": round(fs / real["fs"], 3) if real["fs"] > 0 else None,
        "jerk_peak_ratio": round(float(np.median([j["jerk_peak_ratio"] for j in joins])), 3),
        "jerk_peak_ratio_p90": round(float(np.percentile([j["jerk_peak_ratio"] for j in joins], 90)), 3),
        "jerk_peak_over_frame_median": round(float(np.median([j["jerk_peak_over_frame_median"] for j in joins])), 3),
        "real": real,
        "phase_matched_share": round(float(np.mean([j["phase_matched"] for j in joins])), 3),
        "targets": TARGETS, "rows": rows,
    }
    if speed:
        out["speed"] = measure_speed(pipeline)
        sixty = [s for s in out["speed"] if s["seconds"] >= 60]
        out["realtime_factor_60s"] = sixty[0]["realtime_factor"] if sixty else None
    return out


# --- the report ----------------------------------------------------------------------------
def plot_timelines(kept: dict, path: Path) -> None:
    """One row per request: pelvis speed and height over time, segment spans coloured and
    named with their predicates (✓ / ✗), transition windows shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(kept), 1, figsize=(11, 2.6 * len(kept)), squeeze=False)
    colours = plt.cm.Pastel1.colors
    for ax, (request_id, (row, result)) in zip(axes[:, 0], kept.items()):
        joints = np.asarray(result.joints, dtype=np.float64)
        t = np.arange(len(joints)) / sk.FPS
        speed = np.linalg.norm(np.gradient(joints[:, 0, [0, 2]], axis=0), axis=-1) * sk.FPS
        speed = np.convolve(speed, np.ones(5) / 5, mode="same")
        for k, segment in enumerate(row["segments"]):
            s, e = segment["span"]
            ax.axvspan(s / sk.FPS, e / sk.FPS, color=colours[k % len(colours)], alpha=0.6, lw=0)
            words = ", ".join(f"{c['name']} {'✓' if c['holds'] else '✗'}" for c in segment["predicates"])
            ax.text((s + e) / 2 / sk.FPS, 2.55, segment["content"].replace("a person ", ""), ha="center", fontsize=8)
            ax.text((s + e) / 2 / sk.FPS, 2.3, words, ha="center", fontsize=7,
                    color="darkgreen" if segment["holds"] else "darkred")
        for join in row["joins"]:
            a, b = join["window"]
            ax.axvspan(a / sk.FPS, b / sk.FPS, color="grey", alpha=0.35, lw=0)
        ax.plot(t, speed, color="tab:blue", label="pelvis speed (m/s)")
        ax.plot(t, joints[:, 0, 1], color="tab:orange", label="pelvis height (m)")
        ax.plot(t, joints[:, sk.JOINT_INDEX["right_wrist"], 1], color="tab:green", lw=0.8, label="right wrist height (m)")
        ax.set_ylim(0, 2.8)
        ax.set_xlim(0, t[-1])
        ax.set_title(f"{request_id} (style {row['style'] or 'per segment'})", fontsize=9, loc="left")
        ax.set_xlabel("seconds")
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=3, bbox_to_anchor=(1.0, 1.32))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def timeline_markdown(results: dict, plot: str | None) -> str:
    r, real = results, results["real"]
    lines = ["# Long motions: the content timeline (`bench timeline`)", "",
             "Made by `python -m smoogpt bench timeline` (smoogpt/eval/bench/timeline.py) from the "
             f"{r['requests']} requests of `assets/bench/timeline_requests.json` ({r['segments']} segments, "
             f"{r['joins']} joins), shipped models, retrieval generator, seed 0. How a timeline is made and "
             "joined: `smoogpt/timeline.py`.", "",
             "| target | today | target value |", "|---|---|---|",
             f"| segment predicates hold (each in its own span) | {r['segment_pass_share']:.3f} | ≥ 0.90 |",
             f"| FS-Ratio in transition windows / real takes' transitions | {r['join_fs']:.3f} / {r['real_transition_fs']:.3f}"
             f" = {r['fs_over_real']}× | ≤ 1.3× |",
             f"| jerk peak at joins / within-segment median of the same peak (median over joins) | "
             f"{r['jerk_peak_ratio']:.2f}× (90th percentile {r['jerk_peak_ratio_p90']:.2f}×; real takes at their "
             f"action changes {real['jerk_peak_ratio']:.2f}×) | ≤ 1.5× |"]
    if r.get("speed"):
        sixty = [s for s in r["speed"] if s["seconds"] >= 60][0]
        lines.append(f"| 60-s six-segment request, generation time / motion time | {sixty['realtime_factor']:.3f}× "
                     f"({sixty['generation_seconds']:.1f} s) | ≤ 0.33× |")
    lines += ["", f"Whole requests with every segment holding: {r['request_pass_share']:.3f}. Joins whose two cuts "
              f"have the same four foot contacts: {r['phase_matched_share']:.3f}. FS-Ratio inside the segments "
              f"(outside the windows): {r['within_segment_fs']:.3f}. The jerk peak over the within-segment "
              f"per-frame median (stricter; a window's peak over one frame): {r['jerk_peak_over_frame_median']:.2f}× "
              f"(real takes {real['jerk_peak_over_frame_median']:.2f}×).", "",
              f"Real reference: {real['transitions']} action changes in {real['takes']} Bandai test takes "
              f"({', '.join(REAL_CONTENTS)}): where the pelvis starts or stops moving, the body starts or stops "
              "turning, or a hand goes above or below its shoulder, each measured over a window of the same length "
              "(cut at the take's ends). Where the jerk peak came from, and what the planting does to it (the "
              "same 33 requests, segments made once without the pipeline's own foot hold, only the joins changed): without planting in the windows "
              "the joins measured a jerk peak ratio of 0.95× but FS-Ratio 2.3× real (a decoded foot slides while "
              "the latents blend); the earlier planting, which held each foot on the floor rigidly where a kept "
              "frame or its stretch's middle had it and placed the knee by two-bone IK, held the feet (0.26× real) "
              "but measured 1.94×: a swing foot skimming the floor was caught and released in a frame or two "
              "(ankles and toes at 3000–4000 m/s³, 8 m/s for a frame), and a nearly straight knee flipped its bend "
              "plane (a knee alone at 3000–6800 m/s³). The planting now is a least-squares shift of each foot "
              "over the floor (its floor steps held still, the shift's own jerk and size kept small, none at two "
              "kept frames on either side, so position and velocity carry on), the knee following by FABRIK, "
              "and the window's bones are set to the skeleton's lengths from the root down, each joint towards "
              "where the decoder put it from its parent's new place (with the decoded bone's own direction, an arm "
              "whose blended latents decode it shrunk through the shoulder, going from down to up, turned over in a "
              "frame: a wrist at 1800 m/s³): 1.02× and 0.65× real on those segments, the 90th percentile 2.31× → "
              "1.92×. What is left above 1.5× is mostly a change between two still poses (raise the left hand, "
              "then the right: the segments' own peak is a still body's, about 30 m/s³) and changes of pace (a jog "
              "slowing to a walk).", ""]
    if r.get("speed"):
        lines += ["## Time and memory", "", f"One torch thread ({r.get('torch_threads', 1)} set), on the 2 shared "
                  "cores of this machine (the 1-minute load average beside each: other work ran beside it).", "",
                  "| seconds | segments | generation s | × real time | peak traced MB | load average |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| {s['seconds']:g} | {s['segments']} | {s['generation_seconds']:.2f} | {s['realtime_factor']:.3f} | "
                  f"{s['peak_traced_mb']:.1f} | {s['load_average_1min']:.1f} |" for s in r["speed"]]
        lines += ["", "Peak traced memory is tracemalloc's (numpy arrays and Python objects of the request); the "
                  "models' own memory is loaded once and does not grow with the request.", ""]
    if plot:
        lines += ["## Four requests over time", "", f"![timelines]({plot})", "",
                  "Coloured: each segment's span (its content and predicates, ✓ holds, ✗ fails); grey: the "
                  "transition windows. Pelvis speed, pelvis height and the right wrist's height.", ""]
    lines += ["## How a timeline is made", "",
              "Each segment is made by the pipeline on its own (its own part texts, style and seed), with 1 s of "
              "motion before and after its seconds. At each join the two cuts are chosen together, each within "
              "± 0.4 s, so that the body-frame poses, joint velocities and the four foot contacts match (the gait "
              "phase); both clips are encoded around the cuts by the part tokenizer, the six part latents go from "
              "the first clip's to the second's over a 1.2-s window and are decoded (the decoder's error at the "
              "window's edges taken out in value and velocity, the root's velocity channels eased from one clip's "
              "to the other's), and a foot on the floor in the window is kept from sliding by a smooth least-squares "
              "shift that meets the kept frames in position and velocity (the knee by FABRIK). The features are velocities of the root in its own frame, so the joined features "
              "integrate into one root path: position and heading carry on, a walk goes on where the last segment "
              "stopped, the way it faced. Regenerating one segment reuses every other segment and the neighbours' "
              "cuts: the frames they keep are bit-identical. In the app, ▶ Do it all (and /stylize) with a content "
              "sentence of several actions in sequence plays it this way, one segment per action, each the page's "
              "Length long; a bare \"turns left\" in a timeline is a quarter turn (\"turns left by about 90 "
              "degrees\": the content reasoner alone reads a turn with no size as a half turn on the spot; the frozen "
              "requests here keep their own texts).", "",
              "Not measured here: CMU takes with several actions as a second real reference (only Bandai test takes "
              "are used); the join of two segments of open-source contents (a jump) goes through the open "
              "tokenizer, whose reconstruction of those contents is weak (README).", ""]
    lines += ["## Every request", "", "| request | style | s | segments (✓ holds) | join jerk peak ratio | join FS |",
              "|---|---|---|---|---|---|"]
    for row in r["rows"]:
        segs = "; ".join(f"{s['content'].replace('a person ', '')} {'✓' if s['holds'] else '✗'}" for s in row["segments"])
        jerks = ", ".join(f"{j['jerk_peak_ratio']:.2f}" for j in row["joins"])
        fss = ", ".join(f"{j['fs']:.2f}" for j in row["joins"])
        lines.append(f"| {row['id']} | {row['style'] or 'own'} | {row['seconds']:g} | {segs} | {jerks} | {fss} |")
    return "\n".join(lines) + "\n"


def write_timeline_report(results: dict, json_path: Path, markdown_path: Path, plot: str | None = None) -> None:
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(results, indent=1) + "\n")
    markdown_path.write_text(timeline_markdown(results, plot))
