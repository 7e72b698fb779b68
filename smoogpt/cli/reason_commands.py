"""`python -m smoogpt bench reason`: content reasoning on the hand-written sentence set
(held-back split apart) and motion reading on real test takes; see smoogpt/eval/bench/reason.py.

    bench reason --json docs/reason.json --markdown docs/reason.md [--no-motion] [--reasoners grounded model]
"""

from __future__ import annotations

from pathlib import Path


def register(commands, train, bench) -> None:
    parser = bench.add_parser("reason", help="content reasoning: content checks, modifiers, grounding (held-back split apart)")
    parser.add_argument("--json", type=Path, default=Path("docs/reason.json"))
    parser.add_argument("--markdown", type=Path, default=Path("docs/reason.md"))
    parser.add_argument("--sentences", type=Path, default=None, help="sentence file (default assets/bench/reason_sentences.json)")
    parser.add_argument("--reasoners", nargs="+", choices=("grounded", "model"), default=["grounded", "model"])
    parser.add_argument("--no-motion", dest="motion", action="store_false",
                        help="skip reading real test takes (needs the dataset cache)")
    parser.add_argument("--cache", type=Path, default=None, help="dataset cache (default .cache/smoogpt-data)")
    parser.add_argument("--assets", type=Path, default=None)
    parser.set_defaults(func=_bench_reason)


def _bench_reason(args) -> int:
    from smoogpt.cli import CommandError
    from smoogpt.eval.bench.reason import load_sentences, reason_markdown, run_reason_bench, write_reason_report
    from smoogpt.pipeline import SMooGPT

    takes = None
    if args.motion:
        from smoogpt import data

        try:
            takes = data.load_takes("test", cache_dir=args.cache)
        except data.DatasetMissingError as error:
            raise CommandError(f"{error} (or pass --no-motion)") from None
    try:
        pipeline = SMooGPT.from_pretrained(args.assets)
    except FileNotFoundError as error:
        raise CommandError(str(error)) from None
    results = run_reason_bench(pipeline, takes, load_sentences(args.sentences), reasoners=tuple(args.reasoners))
    written = write_reason_report(results, args.json, args.markdown)
    print(reason_markdown(results).split("\n## Misses")[0])
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
