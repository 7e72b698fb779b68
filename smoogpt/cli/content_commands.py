"""`python -m smoogpt bench content`: everyday content sentences, each checked by what the joints do.

    bench content --json docs/content.json --markdown docs/content.md [--limit N] [--styles old happy]

See smoogpt/eval/bench/content.py for the sentences, predicates and shares.
"""

from __future__ import annotations

from pathlib import Path

from smoogpt.cli import positive_int

FILMSTRIP_IDS = ("jump_spot", "squat_stand", "circle", "turn_around", "crawl", "cartwheel", "clap", "march_spot")


def register(commands, train, bench) -> None:
    parser = bench.add_parser("content", help="everyday content sentences (heldback apart), judged by kinematic predicates")
    parser.add_argument("--json", type=Path, default=Path("docs/content.json"))
    parser.add_argument("--markdown", type=Path, default=Path("docs/content.md"))
    parser.add_argument("--filmstrip", type=Path, default=Path("docs/content_filmstrip.png"))
    parser.add_argument("--sentences", type=Path, default=None, help="default assets/bench/content_sentences.json")
    parser.add_argument("--styles", nargs="*", default=None, help="styles besides the default (default: the file's)")
    parser.add_argument("--limit", type=positive_int, default=None, help="only the first N sentences of each split")
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.set_defaults(func=_bench_content)


def _bench_content(args) -> int:
    from smoogpt.eval.bench.content import DEFAULT_STYLE, load_sentences, run_content_bench, write_content_report
    from smoogpt.pipeline import SMooGPT
    from smoogpt.render.filmstrip import stick_figure_strip

    doc = load_sentences(args.sentences)
    if args.limit:
        kept, seen = [], {}
        for row in doc["sentences"]:
            seen[row["split"]] = seen.get(row["split"], 0) + 1
            if seen[row["split"]] <= args.limit:
                kept.append(row)
        doc = {**doc, "sentences": kept}
    pipeline = SMooGPT.from_pretrained()
    strips = {}

    def keep(row_id, style, joints):
        if style == DEFAULT_STYLE and row_id in FILMSTRIP_IDS:
            strips[row_id] = joints

    results = run_content_bench(pipeline, doc, styles=args.styles, seconds=args.seconds, keep=keep)
    reasoner = pipeline.content_reasoner
    results["undecodable"] = dict(getattr(reasoner, "undecodable", {}) or {})
    rows = [(row_id, strips[row_id]) for row_id in FILMSTRIP_IDS if row_id in strips]
    filmstrip = None
    if rows:
        stick_figure_strip(rows, args.filmstrip, n=8)
        filmstrip = args.filmstrip.name
    write_content_report(results, args.json, args.markdown, filmstrip)
    print({k: results[k] for k in ("pass_share", "heldback_pass_share", "styled_pass_share", "honest_share",
                                    "seconds_per_6s_clip")})
    return 0
