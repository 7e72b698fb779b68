"""Command-line interface: `python -m smoogpt <command> [...]`.

Each module in `COMMAND_MODULES` defines `register(commands, train, bench)`, adding its
sub-commands to the top-level parser (`commands`) or to the `train` / `bench` groups, and
sets `func` on each parser it adds. The library itself never parses arguments.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from smoogpt.errors import InputError

COMMAND_MODULES = (
    "smoogpt.cli.data_commands",
    "smoogpt.cli.motion_commands",
    "smoogpt.cli.tokenizer_commands",
    "smoogpt.cli.diffusion_commands",
    "smoogpt.cli.corpus_commands",
    "smoogpt.cli.demo_commands",
    "smoogpt.cli.lm_commands",
    "smoogpt.cli.eval_commands",
    "smoogpt.cli.bench_all_commands",
    "smoogpt.cli.render_commands",
    "smoogpt.cli.app_commands",
    "smoogpt.cli.text_commands",
    "smoogpt.cli.text_space_commands",
    "smoogpt.cli.examples_commands",
    "smoogpt.cli.pipeline_commands",
    "smoogpt.cli.reason_commands",
    "smoogpt.cli.memory_commands",
    "smoogpt.cli.fidelity_commands",
    "smoogpt.cli.content_commands",
    "smoogpt.cli.timeline_commands",
    "smoogpt.cli.study_commands",
)


class CommandError(Exception):
    """A user-facing failure: printed as one line, exit status 2."""


def positive_int(text: str) -> int:
    """argparse type: an integer ≥ 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text}")
    return value


def add_train_options(p, config: str, out: str, export: str, sections: str = "'model' and 'train'",
                      run_files: str = "checkpoint.pt, log.json, loss_curve.png",
                      max_steps: str = "stop after this step without changing the LR schedule (resume later)") -> None:
    """The options every `train` command shares: recipe, run folder, export, a step limit,
    the dataset folder and --no-resume."""
    from pathlib import Path

    p.add_argument("--config", type=Path, default=Path(config), help=f"recipe JSON with {sections} sections")
    p.add_argument("--out", type=Path, default=Path(out), help=f"run folder: {run_files}")
    p.add_argument("--export", type=Path, default=Path(export),
                   help="where the model is saved when the run stops (save_pretrained, fp16)")
    p.add_argument("--max-steps", type=positive_int, default=None, help=max_steps)
    p.add_argument("--cache", type=Path, default=None,
                   help="built dataset folder (default: $SMOOGPT_DATA_CACHE or .cache/smoogpt-data)")
    p.add_argument("--no-resume", action="store_true",
                   help="start from scratch even if the run folder has a checkpoint")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m smoogpt",
        description="SMooGPT: stylized human motion generation through body-part text.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    train_parser = commands.add_parser("train", help="train a component (tokenizer, lm, ...)")
    train = train_parser.add_subparsers(dest="component", metavar="COMPONENT", required=True)
    bench_parser = commands.add_parser("bench", help="measure a component and write JSON/markdown")
    bench = bench_parser.add_subparsers(dest="component", metavar="COMPONENT", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(commands, train, bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except (CommandError, InputError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
