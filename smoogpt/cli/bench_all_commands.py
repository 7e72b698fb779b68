"""CLI for the whole evaluation: `bench all`.

    python -m smoogpt bench all --quick --json docs/results.json --markdown docs/results.md
    python -m smoogpt bench all --json docs/results.json --markdown docs/results.md \
        --no-pretrain-lm runs/lm_no_pretrain/export
    python -m smoogpt bench all --tables open --json docs/results.json --markdown docs/results.md
        # the open contents' section alone: docs/results_open.json, docs/results_open.md

Trains nothing: loads the shipped pipeline (assets/lm, assets/tokenizer, assets/diffusion
when present) and evaluators (assets/evaluators), generates every method × protocol,
scores, and writes the tables, figures (next to the markdown) and discussion
(`smoogpt.eval.bench.suite`).
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

from smoogpt.cli import positive_int

log = logging.getLogger(__name__)




def register(commands, train, bench) -> None:
    """Add `bench all`."""
    b = bench.add_parser(
        "all", help="every results table: methods x protocols, evaluator validity, latency",
        description="Generate with every method (smoogpt, its ablations, global-text, the "
        "retrieval baseline) on the four protocols (text-seen, text-heldout, motion-seen, "
        "motion-heldout), score with the shipped evaluators, and write the paper's tables as "
        "JSON, markdown and bar charts. --quick takes about 10 minutes on 2 CPU cores, the full "
        "run under an hour (at most 90 minutes).")
    b.add_argument("--quick", action="store_true",
                   help="3 labels per protocol and seed instead of 20 (a smoke test of the numbers)")
    b.add_argument("--json", type=Path, default=None, help="write the results JSON here")
    b.add_argument("--markdown", type=Path, default=None,
                   help="write the markdown report here (figures go beside it as <stem>_<table>.png)")
    b.add_argument("--figures", type=Path, default=None,
                   help="folder for the bar charts (default: the markdown's folder)")
    b.add_argument("--assets", type=Path, default=None,
                   help="folder with lm/, tokenizer/ and optionally diffusion/ (default: assets/)")
    b.add_argument("--no-pretrain-lm", type=Path, default=None, metavar="DIR",
                   help="a language model trained with stage 2 only, for the smoogpt-no-pretrain "
                   "row; without it the row is reported missing")
    b.add_argument("--retrieval", type=Path, default=Path("assets/evaluators/retrieval"),
                   help="a saved retrieval evaluator folder")
    b.add_argument("--classifier", type=Path, default=Path("assets/evaluators/style_classifier"),
                   help="a saved style classifier folder")
    b.add_argument("--prompts", type=positive_int, default=None,
                   help="labels per protocol and seed (default 3 with --quick, else 20)")
    b.add_argument("--seeds", type=int, nargs="+", default=None, help="seeds (default 0 1 2)")
    b.add_argument("--cache", type=Path, default=None, help="built dataset folder")
    b.add_argument("--tables", nargs="+", choices=("paper", "open"), default=["paper", "open"],
                   help="which sections: the paper's tables and/or the open contents' section "
                   "(smoogpt.eval.bench.open_contents_suite, written beside --json/--markdown as <stem>_open.*)")
    b.add_argument("--open-retrieval", type=Path, default=Path("assets/evaluators/retrieval-open"),
                   help="the open contents' retrieval evaluator folder")
    b.set_defaults(func=run_bench_all)


def run_open_section(args, pipeline) -> None:
    """The open contents' section of bench all: <json stem>_open.json, <markdown stem>_open.md
    (+ its bar chart), and a link block in the markdown."""
    from smoogpt.cli import CommandError
    from smoogpt.errors import InputError
    from smoogpt.eval.bench.open_contents_suite import DEFAULT_SEEDS, run_open_contents, write_open_outputs
    from smoogpt.eval.retrieval import TextMotionRetrieval

    try:
        retrieval = TextMotionRetrieval.from_pretrained(args.open_retrieval)
    except InputError as error:
        raise CommandError(str(error)) from None
    if pipeline.style_grounder is not None:
        retrieval.sentence_encoder = pipeline.style_grounder.encoder
    section = run_open_contents(pipeline, retrieval, seeds=tuple(args.seeds or DEFAULT_SEEDS))
    written = write_open_outputs(
        section, args.json.with_name(args.json.stem + "_open.json") if args.json else None,
        args.markdown.with_name(args.markdown.stem + "_open.md") if args.markdown else None,
        results_markdown=args.markdown)
    for target in section["targets"]:
        print(f"{target['target']}: {target['value']} ({target['threshold']})")
    for what, path in written.items():
        log.info("wrote open contents %s: %s", what, path)


def run_bench_all(args) -> int:
    from smoogpt.cli import CommandError
    from smoogpt.data import load_takes
    from smoogpt.errors import InputError
    from smoogpt.eval.bench import suite, suite_report
    from smoogpt.eval.baselines import EMBEDDING_CACHE_NAME
    from smoogpt.eval.retrieval import TextMotionRetrieval
    from smoogpt.evaluators.style_classifier import StyleClassifier
    from smoogpt.pipeline import SMooGPT
    from smoogpt.text.grounding import default_cache_dir

    if args.json is None and args.markdown is None:
        raise CommandError("give --json and/or --markdown: bench all takes long and prints only a summary")
    config = suite.QUICK_CONFIG if args.quick else suite.FULL_CONFIG
    if args.prompts is not None:
        config = replace(config, per_seed=args.prompts)
    if args.seeds is not None:
        config = replace(config, seeds=tuple(args.seeds))
    try:
        pipeline = SMooGPT.from_pretrained(args.assets)
    except FileNotFoundError as error:
        raise CommandError(str(error)) from None
    if "paper" not in args.tables:
        run_open_section(args, pipeline)
        return 0
    no_pretrain = None
    if args.no_pretrain_lm is not None:
        from smoogpt.lm.model import SMooGPTLanguageModel

        if not args.no_pretrain_lm.is_dir():
            raise CommandError(f"--no-pretrain-lm {args.no_pretrain_lm} is not a folder")
        lm = SMooGPTLanguageModel.from_pretrained(args.no_pretrain_lm).eval()
        no_pretrain = SMooGPT(lm, pipeline.tokenizer, pipeline.style_lexicon, pipeline.style_grounder,
                              pipeline.content_grounder, pipeline.diffusion, pipeline.content_reasoner,
                              pipeline.style_classifier)
    try:
        retrieval = TextMotionRetrieval.from_pretrained(args.retrieval)
        classifier = StyleClassifier.from_pretrained(args.classifier)
    except InputError as error:
        raise CommandError(str(error)) from None
    encoder = pipeline.style_grounder.encoder if pipeline.style_grounder is not None else None
    if encoder is not None:
        retrieval.sentence_encoder = encoder
    results = suite.run_benchmark(pipeline, retrieval, classifier, load_takes(cache_dir=args.cache), config,
                                  no_pretrain_pipeline=no_pretrain, encoder=encoder, quick=args.quick,
                                  embedding_cache=default_cache_dir() / EMBEDDING_CACHE_NAME)
    written = suite_report.write_outputs(results, args.json, args.markdown, args.figures)
    for table in suite.TABLES:
        print(f"{table.title}\n{suite_report.table_markdown(results, table)}")
    for what, path in written.items():
        log.info("wrote %s: %s", what, path)
    if "open" in args.tables:
        run_open_section(args, pipeline)
    return 0
