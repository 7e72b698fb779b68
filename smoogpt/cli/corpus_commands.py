"""`python -m smoogpt corpus build|stats`: the language model's training corpus (JSONL per split)."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

DEFAULT_CORPUS_DIR = Path("runs/corpus")


def register(commands, train, bench) -> None:
    corpus = commands.add_parser("corpus", help="build the language model's training corpus")
    sub = corpus.add_subparsers(dest="action", metavar="ACTION", required=True)
    build = sub.add_parser("build", help="write {split}.jsonl records of the four tasks from the built dataset")
    build.add_argument("--cache", type=Path, default=None, help="dataset cache (default .cache/smoogpt-data)")
    build.add_argument("--out", type=Path, default=DEFAULT_CORPUS_DIR, help="output folder (default runs/corpus)")
    build.add_argument("--seed", type=int, default=0)
    build.add_argument("--recombinations", type=int, default=None, help="spliced train records (default 4000)")
    build.add_argument("--rule-compositions", type=int, default=None,
                       help="rule-composed train composition records (default 12000)")
    build.add_argument("--gait-variants", action="store_true",
                       help="add records of the train walks replayed slower and with shorter strides "
                            "(smoogpt.data.GAIT_VARIANTS; the shipped model was not trained on them, docs/lm.md)")
    build.set_defaults(func=_build)
    stats = sub.add_parser("stats", help="print the statistics of a built corpus")
    stats.add_argument("--out", type=Path, default=DEFAULT_CORPUS_DIR)
    stats.set_defaults(func=_stats)


def _build(args) -> int:
    from smoogpt.data import load_takes
    from smoogpt.text.corpus import CorpusConfig, build_corpus, write_corpus

    overrides = {"seed": args.seed, "gait_variants": args.gait_variants}
    if args.recombinations is not None:
        overrides["recombinations"] = args.recombinations
    if args.rule_compositions is not None:
        overrides["rule_compositions"] = args.rule_compositions
    cfg = CorpusConfig(**overrides)
    records = build_corpus(load_takes(cache_dir=args.cache), cfg)
    stats = write_corpus(records, args.out)
    (args.out / "config.json").write_text(json.dumps({f.name: getattr(cfg, f.name) for f in fields(cfg)}, indent=1))
    print(json.dumps(stats, indent=1))
    return 0


def _stats(args) -> int:
    print((args.out / "stats.json").read_text())
    return 0
