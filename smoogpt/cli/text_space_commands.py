"""`python -m smoogpt bench text-space`: the text-space report (docs/text_space.md).

    bench text-space [--corpus runs/corpus] [--json docs/text_space.json]
                     [--markdown docs/text_space.md] [--image docs/text_space_styles.png]
                     [--previous-lexicon old_styles.json]

Describes every take of the built dataset once (about a minute on one core), then runs the
describer's agreement table on the test split and on all takes, compares each Bandai
style with `normal`, checks the style lexicon's Bandai entries against that comparison and
reads the corpus statistics; see smoogpt/eval/bench/text_space.py.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from smoogpt.eval.bench.report import write_report

DEFAULT_JSON = Path("docs/text_space.json")
DEFAULT_MARKDOWN = Path("docs/text_space.md")
DEFAULT_IMAGE = Path("docs/text_space_styles.png")


def register(commands, train, bench) -> None:
    p = bench.add_parser("text-space", help="styles vs normal, lexicon check, describer agreement, corpus stats",
                         description="Describe every take, compare each Bandai style with normal (same dataset "
                         "and content), check the style lexicon's Bandai entries against it, run the describer "
                         "agreement table on the test split and all takes, and read the corpus statistics.")
    p.add_argument("--corpus", type=Path, default=Path("runs/corpus"),
                   help="built corpus folder with stats.json (default runs/corpus)")
    p.add_argument("--cache", type=Path, default=None, help="dataset cache (default .cache/smoogpt-data)")
    p.add_argument("--seed", type=int, default=0, help="describer paraphrase seed")
    p.add_argument("--json", type=Path, default=DEFAULT_JSON, help=f"results as JSON (default {DEFAULT_JSON})")
    p.add_argument("--markdown", type=Path, default=DEFAULT_MARKDOWN,
                   help=f"the report (default {DEFAULT_MARKDOWN})")
    p.add_argument("--image", type=Path, default=DEFAULT_IMAGE,
                   help=f"style × statistic heatmap PNG (default {DEFAULT_IMAGE})")
    p.add_argument("--previous-lexicon", type=Path, default=None,
                   help="an earlier styles.json: the report lists what changed in the Bandai entries")
    p.add_argument("--before", type=Path, default=None,
                   help="a JSON with the 'style_separation' of an earlier text space, shown beside today's")
    p.set_defaults(func=_bench_text_space)


def _finite(value):
    """JSON has no NaN: not-measured values become null; floats keep 4 decimals."""
    if isinstance(value, float):
        return round(value, 4) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def _bench_text_space(args) -> int:
    from smoogpt import data
    from smoogpt.cli import CommandError
    from smoogpt.eval.bench.describer import agreement_markdown
    from smoogpt.eval.bench.text_space import plot_style_heatmap, run_text_space_bench
    from smoogpt.eval.bench.text_space_report import text_space_markdown

    try:
        takes = data.load_takes(cache_dir=args.cache)
    except data.DatasetMissingError as error:
        raise CommandError(str(error)) from None
    previous = None
    if args.previous_lexicon is not None:
        from smoogpt.text.lexicon import load_style_lexicon

        previous = load_style_lexicon(args.previous_lexicon)
    result = run_text_space_bench(takes, corpus_dir=args.corpus, previous_lexicon=previous, seed=args.seed,
                                  progress=True)
    result["previous_lexicon"] = str(args.previous_lexicon) if previous is not None else None
    if args.before is not None:
        before = json.loads(args.before.read_text())
        result["style_separation_before"] = before.get("style_separation")
        result["style_separation_before_source"] = before.get("source")
    result["command"] = " ".join(
        ["python -m smoogpt bench text-space", f"--corpus {args.corpus}", f"--seed {args.seed}"]
        + ([f"--previous-lexicon {args.previous_lexicon}"] if previous is not None else []))
    plot_style_heatmap(result["styles"]["walk"], args.image)
    image = os.path.relpath(args.image, args.markdown.parent)
    report = text_space_markdown(result, agreement_markdown, image)
    write_report(_finite(result), args.json, report, args.markdown)
    print(f"wrote {args.markdown}, {args.json} and {args.image} ({result['takes']} takes)")
    return 0
