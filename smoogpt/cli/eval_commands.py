"""CLI for the evaluators: `train retrieval`, `train style-classifier`, `bench evaluators`.

    python -m smoogpt train retrieval --config configs/retrieval.json --out runs/retrieval \
        --export assets/evaluators/retrieval
    python -m smoogpt train style-classifier --config configs/style_classifier.json \
        --out runs/style_classifier --export assets/evaluators/style_classifier
    python -m smoogpt bench evaluators --json runs/evaluators.json \
        --confusion docs/evaluators_confusion.png
"""

from __future__ import annotations

import logging
from pathlib import Path

from smoogpt.cli import add_train_options
from smoogpt.eval.bench.report import write_report

log = logging.getLogger(__name__)




def register(commands, train, bench) -> None:
    """Add `train retrieval`, `train style-classifier` and `bench evaluators`."""
    p = train.add_parser("retrieval", help="train the text-motion retrieval evaluator",
                         description="Train the TMR-style retrieval model on real train takes "
                         "and their label paraphrases; resumes from the run folder; exports "
                         "fp16 weights when the schedule ends.")
    add_train_options(p, "configs/retrieval.json", "runs/retrieval", "assets/evaluators/retrieval")
    p.set_defaults(func=run_train_retrieval)

    p = train.add_parser("style-classifier", help="train the style classifier used for SRA",
                         description="Train the style classifier on real takes of every style "
                         "(held-out styles split 80/20 by take id); resumes from the run "
                         "folder; exports fp16 weights when the schedule ends.")
    add_train_options(p, "configs/style_classifier.json", "runs/style_classifier",
                   "assets/evaluators/style_classifier")
    p.set_defaults(func=run_train_style)

    b = bench.add_parser("evaluators", help="validity of the retrieval model and style classifier",
                         description="R-Precision of real test motions against their own texts "
                         "(pools of 32 distinct labels) and style accuracy on real "
                         "classifier-test takes, per dataset, as recorded and as the part tokenizer "
                         "and rigid fit ship them.")
    b.add_argument("--retrieval", type=Path, default=Path("assets/evaluators/retrieval"),
                   help="a saved retrieval model folder")
    b.add_argument("--classifier", type=Path, default=Path("assets/evaluators/style_classifier"),
                   help="a saved style classifier folder")
    b.add_argument("--tokenizer", type=Path, default=Path("assets/tokenizer"),
                   help="also score the classifier on the test takes as this part tokenizer and the "
                        "rigid fit ship them ('none': skip)")
    b.add_argument("--json", type=Path, default=None, help="write the results as JSON here")
    b.add_argument("--markdown", type=Path, default=None, help="write a markdown table here")
    b.add_argument("--confusion", type=Path, default=None,
                   help="write the classifier's confusion matrix PNG here")
    b.add_argument("--seed", type=int, default=0, help="seed of the text draw and the pools")
    b.add_argument("--cache", type=Path, default=None, help="built dataset folder")
    b.set_defaults(func=run_bench)


def _report(result, steps: int, what: str) -> int:
    if result.export_dir is None and result.step < steps:
        log.info("%s stopped at step %d of %d; rerun the same command to resume", what,
                 result.step, steps)
    return 0


def run_train_retrieval(args) -> int:
    from smoogpt.train.evaluators import load_retrieval_recipe, train_retrieval

    model_cfg, train_cfg = load_retrieval_recipe(args.config)
    result = train_retrieval(model_cfg, train_cfg, args.out, resume=not args.no_resume,
                             export_dir=args.export, cache_dir=args.cache,
                             max_steps=args.max_steps)
    return _report(result, train_cfg.steps, "retrieval")


def run_train_style(args) -> int:
    from smoogpt.train.evaluators import load_style_recipe, train_style_classifier

    model_fields, train_cfg = load_style_recipe(args.config)
    result = train_style_classifier(model_fields, train_cfg, args.out, resume=not args.no_resume,
                                    export_dir=args.export, cache_dir=args.cache,
                                    max_steps=args.max_steps)
    return _report(result, train_cfg.steps, "style classifier")


def run_bench(args) -> int:
    import numpy as np

    from smoogpt.eval.retrieval import TextMotionRetrieval
    from smoogpt.evaluators.style_classifier import StyleClassifier
    from smoogpt.eval.bench.evaluators import measure_evaluators, plot_confusion, validity_markdown

    retrieval = TextMotionRetrieval.from_pretrained(args.retrieval)
    classifier = StyleClassifier.from_pretrained(args.classifier)
    tokenizer = None
    if str(args.tokenizer).lower() != "none":
        from smoogpt.tokenizer import PartTokenizer

        tokenizer = PartTokenizer.from_pretrained(args.tokenizer).eval()
    results = measure_evaluators(retrieval, classifier, cache_dir=args.cache, seed=args.seed, tokenizer=tokenizer)
    if tokenizer is not None:
        results["tokenizer_checkpoint"] = str(args.tokenizer)
    results["retrieval_checkpoint"] = str(args.retrieval)
    results["classifier_checkpoint"] = str(args.classifier)
    table = validity_markdown(results)
    write_report(results, args.json, table, args.markdown, indent=2)
    if args.confusion:
        found = results["style_classifier_test"]
        plot_confusion(np.array(found["confusion"]), found["labels"], args.confusion)
    print(table)
    return 0
