"""`python -m smoogpt bench fidelity`: does the generated motion do what its part texts say?
Predicates a user would check by eye on the prompt suite, and the describer's read-back of
the requested clauses, per generator; see smoogpt/eval/bench/fidelity.py.

    bench fidelity --json docs/fidelity.json --markdown docs/fidelity.md [--generators lm retrieval]
                   [--seeds 0] [--limit N] [--assets DIR] [--prompts FILE] [--seconds 6] [--no-filmstrips]

Filmstrips (fidelity_<generator>.png) go beside the JSON file.
"""

from __future__ import annotations

from pathlib import Path


def register(commands, train, bench) -> None:
    from smoogpt.cli import positive_int

    parser = bench.add_parser("fidelity", help="generated motion vs its part texts: prompt-suite predicates, "
                                               "read-back agreement, seconds per clip, per generator")
    parser.add_argument("--json", type=Path, default=Path("docs/fidelity.json"))
    parser.add_argument("--markdown", type=Path, default=Path("docs/fidelity.md"))
    parser.add_argument("--generators", nargs="+", default=None,
                        help="generator names passed to stylize/generate (default: the pipeline's GENERATORS, "
                             "else lm retrieval); without a `generator` keyword only lm runs")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--limit", type=positive_int, default=None, help="only the first N requests")
    parser.add_argument("--seconds", type=float, default=6.0, help="clip length (default 6)")
    parser.add_argument("--prompts", type=Path, default=None,
                        help="request file (default assets/bench/fidelity_prompts.json)")
    parser.add_argument("--no-filmstrips", dest="filmstrips", action="store_false",
                        help="do not draw docs/fidelity_<generator>.png")
    parser.add_argument("--assets", type=Path, default=None)
    parser.set_defaults(func=_bench_fidelity)


def default_generators() -> tuple[str, ...]:
    """The pipeline module's GENERATORS when it defines them, else fidelity.DEFAULT_GENERATORS."""
    from smoogpt import pipeline
    from smoogpt.eval.bench.fidelity import DEFAULT_GENERATORS

    return tuple(getattr(pipeline, "GENERATORS", None) or DEFAULT_GENERATORS)


def _bench_fidelity(args) -> int:
    from smoogpt.cli import CommandError
    from smoogpt.eval.bench.fidelity import fidelity_markdown, load_prompts, run_fidelity, write_fidelity_report
    from smoogpt.pipeline import SMooGPT, check_seconds

    check_seconds(args.seconds)
    try:
        prompts = load_prompts(args.prompts)
    except (OSError, ValueError, KeyError) as error:
        raise CommandError(f"bad prompt file: {error}") from None
    if args.limit is not None:
        prompts = prompts[:args.limit]
    try:
        pipeline = SMooGPT.from_pretrained(args.assets)
    except FileNotFoundError as error:
        raise CommandError(str(error)) from None
    generators = tuple(args.generators) if args.generators else default_generators()
    results = run_fidelity(pipeline, generators, prompts, seconds=args.seconds, seeds=tuple(args.seeds),
                           filmstrip_dir=args.json.parent if args.filmstrips else None, prompts_file=args.prompts)
    written = write_fidelity_report(results, args.json, args.markdown)
    written += [Path(r["filmstrip"]) for r in results["generators"].values() if r.get("filmstrip")]
    print(fidelity_markdown(results).split("\n## Per predicate")[0])
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
