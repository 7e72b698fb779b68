"""`python -m smoogpt describe FILE` and `python -m smoogpt bench describer`: the kinematic
describer from the command line.

    describe take.bvh [--seed 3] [--stats]      # JSON: {"global": ..., "parts": {...}} (+ "stats")
    describe joints.npy                         # (T, 22, 3) joints or (T, 263) features
    bench describer [--split test] [--json out.json] [--markdown out.md]

`load_motion_file` (BVH or .npy → joints) is what `describe` reads with; the agreement
table and its markdown are smoogpt.eval.bench.describer's.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.data import SPLITS
from smoogpt.eval.bench.report import write_report


def register(commands, train, bench) -> None:
    describe = commands.add_parser("describe", help="describe a motion file as a global text and six part texts")
    describe.add_argument("file", type=Path,
                          help=f".bvh, or .npy of (T, {sk.NUM_JOINTS}, 3) joints or (T, {sk.FEATURE_DIM}) features")
    describe.add_argument("--seed", type=int, default=0, help="paraphrase seed (same seed, same wording)")
    describe.add_argument("--stats", action="store_true", help="add the measured numbers under \"stats\"")
    describe.set_defaults(func=_describe)

    agreement = bench.add_parser("describer", help="agreement of the describer's texts with the content labels")
    agreement.add_argument("--split", default="test", choices=(*SPLITS, "all"), help="dataset split (default test)")
    agreement.add_argument("--cache", type=Path, default=None, help="dataset cache (default .cache/smoogpt-data)")
    agreement.add_argument("--seed", type=int, default=0)
    agreement.add_argument("--json", type=Path, default=None, help="also write the rows as JSON here")
    agreement.add_argument("--markdown", type=Path, default=None, help="also write a markdown table here")
    agreement.set_defaults(func=_bench_describer)


# Command-line files may be longer than app uploads (the app caps them at 60 s).
CLI_MAX_SECONDS = 300.0


def load_motion_file(path: Path) -> np.ndarray:
    """Joints (T, 22, 3) of a motion file (BVH, or .npy of features or joints), read by
    `smoogpt.motion.io.load_motion_file` (type by content, size and length capped).

    Raises:
        MotionFileError: missing or unreadable file, or an array of another shape.
    """
    from smoogpt.motion.io import load_motion_file as read_motion

    return read_motion(path, max_seconds=CLI_MAX_SECONDS).joints


def _describe(args) -> int:
    from smoogpt.text.describer import describe_stats
    from smoogpt.motion.kinematics import measure

    stats = measure(load_motion_file(args.file))
    texts = describe_stats(stats, seed=args.seed)
    if args.stats:
        texts["stats"] = {key: round(value, 4) for key, value in stats.summary().items()}
    print(json.dumps(texts, indent=2))
    return 0


def _bench_describer(args) -> int:
    from smoogpt import data
    from smoogpt.eval.bench.describer import agreement_markdown, agreement_table

    from smoogpt.cli import CommandError

    split = None if args.split == "all" else args.split
    try:
        takes = data.load_takes(split, cache_dir=args.cache)
    except data.DatasetMissingError as error:
        raise CommandError(str(error)) from None
    rows = agreement_table(takes, seed=args.seed)
    table = agreement_markdown(rows)
    print(f"describer agreement on {len(takes)} takes ({args.split} split)\n\n{table}")
    write_report({"split": args.split, "takes": len(takes), "rows": rows}, args.json, table, args.markdown)
    return 0
