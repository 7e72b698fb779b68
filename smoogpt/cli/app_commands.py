"""`python -m smoogpt bench app`: the real page's latencies in Chromium (smoogpt.eval.bench.app).

    bench app --json docs/app_latency.json --markdown docs/app_latency.md [--runs 5] [--seconds 6 12]
"""

from __future__ import annotations

from pathlib import Path

from smoogpt.cli import positive_int
from smoogpt.eval.bench.report import write_report


def register(commands, train, bench) -> None:
    b = bench.add_parser("app", help="click → skeleton moving, → video playable, regenerate → viewer updated "
                                     "(Chromium on the real page)")
    b.add_argument("--json", type=Path, required=True, help="output JSON file")
    b.add_argument("--markdown", type=Path, help="output markdown table")
    b.add_argument("--runs", type=positive_int, default=5, help="timed runs per clip length, after one warm-up")
    b.add_argument("--seconds", type=float, nargs="+", default=[6.0, 12.0], help="clip lengths (default 6 12)")
    b.add_argument("--assets", default=None, help="checkpoints folder for the app (default assets/)")
    b.add_argument("--load-users", type=int, default=0,
                   help="then this many simulated users call /stylize at once (0: no load test)")
    b.add_argument("--load-seconds", type=float, default=120.0, help="length of the load test (default 120)")
    b.set_defaults(func=_bench_app)


def _bench_app(args) -> int:
    from smoogpt.eval.bench.app import app_latency_markdown, benchmark_app

    results = benchmark_app(seconds=tuple(args.seconds), runs=args.runs, assets=args.assets,
                            load_users=args.load_users, load_duration_s=args.load_seconds)
    write_report(results, args.json, app_latency_markdown(results), args.markdown, indent=2)
    for name, clip in results["clips"].items():
        print(f"{name}: skeleton moving {clip['first_moving_frame_s']['median']:.2f} s, video "
              f"{clip['video_playable_s']['median']:.2f} s, regenerate → viewer "
              f"{clip['regenerate_viewer_s']['median']:.2f} s (medians)")
    return 0
