"""`python -m smoogpt render FILE --out video.mp4` and `python -m smoogpt bench render --json F`.

    render walk.npy --out walk.mp4 [--filmstrip walk.png] [--size 640x480] [--no-trail]
    render take.bvh --out take.mp4 --title "take 1"
    bench render --json bench/render.json           # fps at 640x480, a 6-second clip

FILE is a .npy of (T, 263) HumanML3D features, a .npy of (T, 22, 3) joint positions, or a
.bvh file (retargeted to our skeleton). `load_joints_file` does that dispatch and can be
used by scripts too; the benchmark is smoogpt.eval.bench.render.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.eval.bench.report import write_report

DEFAULT_SIZE = (640, 480)


def register(commands, train, bench) -> None:
    render = commands.add_parser("render", help="render a motion file to an H.264 MP4 skeleton video")
    render.add_argument("file", type=Path,
                        help=f".npy of (T, {sk.FEATURE_DIM}) features or (T, {sk.NUM_JOINTS}, 3) joints, or .bvh")
    render.add_argument("--out", type=Path, required=True, help="output .mp4")
    render.add_argument("--filmstrip", type=Path, help="also write a PNG strip of 8 evenly spaced frames")
    render.add_argument("--size", type=parse_size, default=DEFAULT_SIZE, metavar="WxH",
                        help="video size in pixels, multiples of 16 (default 640x480)")
    render.add_argument("--no-trail", dest="trail", action="store_false", help="do not draw the root's path")
    render.add_argument("--title", help="text drawn in the corner (default: the file name)")
    render.set_defaults(func=_render)

    bench_render = bench.add_parser("render", help="measure rendering frames per second on this machine")
    bench_render.add_argument("--json", type=Path, required=True, help="output JSON file")
    bench_render.add_argument("--size", type=parse_size, default=DEFAULT_SIZE, metavar="WxH")
    bench_render.add_argument("--seconds", type=float, default=6.0, help="clip length (default 6)")
    bench_render.add_argument("--repeats", type=int, default=2, help="timed runs of each measurement; best is kept")
    bench_render.set_defaults(func=_bench)


def parse_size(text: str) -> tuple[int, int]:
    """'640x480' → (640, 480) for argparse."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise argparse.ArgumentTypeError(f"size must look like 640x480; got {text!r}")
    return int(parts[0]), int(parts[1])


# Command-line files may be longer than app uploads (the app caps them at 60 s).
CLI_MAX_SECONDS = 300.0


def load_joints_file(path: Path) -> np.ndarray:
    """Joints (T, 22, 3) of a motion file (BVH, or .npy of features or joints), read by
    `smoogpt.motion.io.load_motion_file` (type by content, size and length capped).

    Raises:
        MotionFileError: missing or unreadable file, or an array of another shape.
    """
    from smoogpt.motion.io import load_motion_file as read_motion

    return read_motion(path, max_seconds=CLI_MAX_SECONDS).joints


def _quiet_opengl() -> None:
    # PyOpenGL logs at INFO that its optional C accelerator is missing; not news to a user.
    logging.getLogger("OpenGL").setLevel(logging.WARNING)


def _render(args) -> int:
    from smoogpt.render import filmstrip_png, render_video

    _quiet_opengl()
    joints = load_joints_file(args.file)
    title = args.title if args.title is not None else args.file.name
    out = render_video(joints, args.out, size=args.size, trail=args.trail, title=title)
    print(f"wrote {out} ({len(joints)} frames, {len(joints) / sk.FPS:.1f} s)")
    if args.filmstrip is not None:
        strip = filmstrip_png(joints, args.filmstrip, trail=args.trail)
        print(f"wrote {strip}")
    return 0


def _bench(args) -> int:
    if args.seconds <= 0 or args.repeats < 1:
        raise InputError("--seconds must be positive and --repeats at least 1")
    _quiet_opengl()
    from smoogpt.eval.bench.render import benchmark_render

    result = benchmark_render(size=args.size, seconds=args.seconds, repeats=args.repeats)
    write_report(result, args.json, indent=2)
    print(f"render {result['render_fps']:.1f} fps, render+encode {result['render_encode_fps']:.1f} fps "
          f"at {result['size'][0]}x{result['size'][1]} ({result['platform']}); wrote {args.json}")
    return 0
