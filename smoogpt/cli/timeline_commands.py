"""`python -m smoogpt timeline split` and `bench timeline`; `generate --timeline / --then` lands here.

    timeline split --text "a person walks forward, then turns left, then waves" [--seconds 4] > walk.json
    generate --timeline walk.json --style old --out out/walk_turn_wave
    generate --content "a person walks forward" --then "a person turns left" --then "a person waves" --out out/w
    bench timeline --json docs/timeline.json --markdown docs/timeline.md [--limit N] [--no-speed]

A timeline file is JSON: {"segments": [{"content": ..., "seconds": ..., "style": ..., "parts": {...},
"seed": ...}, ...], "style": ..., "seed": ...} (or a bare list of segments); smoogpt/timeline.py
says what each key means. `generate` writes the whole motion (motion.npy, joints.npy,
motion.bvh, video.mp4) and parts.json with every segment's texts, span and the joins.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from smoogpt import skeleton as sk
from smoogpt.cli import positive_int
from smoogpt.errors import InputError

PLOT = "timeline.png"


def register(commands, train, bench) -> None:
    timeline = commands.add_parser("timeline", help="long motions: split a sentence into timeline segments (JSON)")
    actions = timeline.add_subparsers(dest="timeline_command", metavar="ACTION", required=True)
    split = actions.add_parser("split", help="a content sentence with sequence words → a timeline file (JSON)")
    split.add_argument("--text", required=True, help='e.g. "a person walks forward, then turns left, then waves"')
    split.add_argument("--seconds", type=float, default=4.0, help="each segment's seconds (default 4)")
    split.add_argument("--style", default="normal", help="the style of every segment (default normal)")
    split.set_defaults(func=_split)

    parser = bench.add_parser("timeline", help="two- to four-segment timelines: each segment's predicates in its "
                                               "span, joins against real transitions, speed up to 60 s")
    parser.add_argument("--json", type=Path, default=Path("docs/timeline.json"))
    parser.add_argument("--markdown", type=Path, default=Path("docs/timeline.md"))
    parser.add_argument("--plot", type=Path, default=Path("docs") / PLOT)
    parser.add_argument("--requests", type=Path, default=None, help="default assets/bench/timeline_requests.json")
    parser.add_argument("--limit", type=positive_int, default=None, help="only the first N requests")
    parser.add_argument("--no-speed", dest="speed", action="store_false", help="skip the 15/30/60-s speed requests")
    parser.add_argument("--threads", type=positive_int, default=1, help="torch threads (default 1: the cores are shared)")
    parser.set_defaults(func=_bench_timeline)


def _split(args) -> int:
    from smoogpt.timeline import Timeline

    timeline = Timeline.from_text(args.text, seconds=args.seconds, style=args.style)
    json.dump(timeline.to_json(), sys.stdout, indent=2, ensure_ascii=False)
    sys.stdout.write("\n")
    return 0


def read_timeline_file(path: Path):
    from smoogpt.timeline import Timeline

    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(f"timeline file {path} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"timeline file {path} is not readable JSON: {error}") from None
    return Timeline.from_json(data)


def timeline_from_args(args):
    """The Timeline a `generate` command line asks for: --timeline FILE and/or --content with
    repeated --then (each --seconds long); --style / --style-motion / --seed given on the
    command line apply to the whole timeline."""
    from dataclasses import replace

    from smoogpt.timeline import Segment, Timeline

    if args.content_motion is not None and args.then:
        first = [Segment(content_motion=args.content_motion, seconds=args.seconds)]
    else:
        first = [Segment(content=args.content, seconds=args.seconds)] if args.content is not None else []
    then = [Segment(content=text, seconds=args.seconds) for text in (args.then or [])]
    if args.timeline is not None:
        timeline = read_timeline_file(args.timeline)
        if first or then:
            timeline = replace(timeline, segments=timeline.segments + tuple(first + then))
            timeline = Timeline(timeline.segments, timeline.style, timeline.seed, timeline.style_motion)
    else:
        if not first:
            raise InputError("--then follows a first content: give --content TEXT (or --timeline FILE)")
        timeline = Timeline(tuple(first + then), style="normal")
    if args.style is not None or args.style_motion is not None:
        timeline = Timeline(timeline.segments, style=args.style, seed=timeline.seed, style_motion=args.style_motion)
    if args.seed:
        timeline = Timeline(timeline.segments, style=timeline.style, seed=args.seed, style_motion=timeline.style_motion)
    return timeline


def generate_timeline_files(args, load_pipeline, config) -> int:
    """`generate --timeline/--then`: the whole motion's files in --out (smoogpt.outputs)."""
    from smoogpt.outputs import write_generation_files
    from smoogpt.timeline import generate_timeline

    timeline = timeline_from_args(args)          # checked before the models load
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out {args.out} exists and is not a folder")
    start = time.perf_counter()
    pipeline = load_pipeline(args)
    load_seconds = time.perf_counter() - start
    result = generate_timeline(pipeline, timeline, config)
    timings = {**result.timings, "load_models": round(load_seconds, 4)}
    title = " / ".join(s.content or "motion" for s in timeline.segments)
    written = write_generation_files(args.out, result.features, result.joints, result.texts_json(), timings,
                                     video=args.video, title=title[:80])
    frames = len(result.joints)
    print(f"wrote {', '.join(p.name for p in written.values())} to {args.out} ({len(timeline.segments)} segments, "
          f"{frames} frames, {frames / sk.FPS:.1f} s; generation {result.timings['total']:.2f} s)")
    return 0


def _bench_timeline(args) -> int:
    from smoogpt.eval.bench.timeline import PLOTTED, load_requests, plot_timelines, run_timeline_bench, write_timeline_report
    from smoogpt.pipeline import SMooGPT

    import torch

    torch.set_num_threads(args.threads)
    requests = load_requests(args.requests)
    if args.limit:
        requests = requests[:args.limit]
    pipeline = SMooGPT.from_pretrained()
    kept = {}

    def keep(request_id, row, result):
        if request_id in PLOTTED:
            kept[request_id] = (row, result)

    results = run_timeline_bench(pipeline, requests, speed=args.speed, keep=keep)
    results["torch_threads"] = args.threads
    plot = None
    if kept:
        plot_timelines({k: kept[k] for k in PLOTTED if k in kept}, args.plot)
        plot = args.plot.name
    write_timeline_report(results, args.json, args.markdown, plot)
    print({k: results.get(k) for k in ("segment_pass_share", "fs_over_real", "jerk_peak_ratio", "realtime_factor_60s")})
    return 0
