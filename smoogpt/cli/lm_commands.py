"""CLI for the language model: `train lm` and `bench lm`.

    python -m smoogpt train lm --stage pretrain --corpus corpus/ --tokenizer-checkpoint assets/tokenizer
    python -m smoogpt train lm --stage instruct --corpus corpus/ --tokenizer-checkpoint assets/tokenizer \
        --init runs/lm/pretrain/export
    torchrun --nproc_per_node=2 -m smoogpt train lm ...          # the same on 2 processes
    python -m smoogpt bench lm --json docs/lm.json --markdown docs/lm_tables.md   # quality + speed
    python -m smoogpt bench lm-decoding --checkpoint assets/lm --json bench.json     # ms per token only
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

from smoogpt.cli import positive_int

log = logging.getLogger(__name__)




def register(commands, train, bench) -> None:
    """Add `train lm` and `bench lm` to the CLI's sub-command groups."""
    p = train.add_parser("lm", help="pre-train or instruction-tune the T5 language model",
                         description="Train one stage of the language model on a JSONL corpus; "
                         "resumes from the run folder's checkpoint; exports the model when the "
                         "schedule ends. Runs under torchrun unchanged.")
    p.add_argument("--stage", choices=("pretrain", "instruct"), required=True,
                   help="pretrain: part tokens <-> part text; instruct: reason/compose/generate")
    p.add_argument("--corpus", type=Path, nargs="+", required=True,
                   help="corpus JSONL files or folders of them")
    p.add_argument("--tokenizer-checkpoint", type=Path, default=Path("assets/tokenizer"),
                   help="the saved part tokenizer whose codes the corpus windows resolve to")
    p.add_argument("--config", type=Path, default=Path("configs/lm.json"),
                   help="recipe JSON with 'model', 'text_tokenizer', 'pretrain', 'instruct'")
    p.add_argument("--init", type=Path, default=None,
                   help="start from a saved SMooGPT LM folder or a local pretrained T5 folder")
    p.add_argument("--out", type=Path, default=None,
                   help="run folder (default runs/lm/<stage>): checkpoint.pt, log.json, "
                   "loss_curve.png, tokenizer/")
    p.add_argument("--export", type=Path, default=None,
                   help="where the finished model is saved (default <out>/export)")
    p.add_argument("--max-steps", type=positive_int, default=None,
                   help="stop after this step without changing the LR schedule (resume later)")
    p.add_argument("--no-resume", action="store_true",
                   help="start from scratch even if the run folder has a checkpoint")
    p.add_argument("--data-cache", type=Path, default=None,
                   help="built dataset folder (default: $SMOOGPT_DATA_CACHE or .cache/smoogpt-data)")
    p.add_argument("--token-cache", type=Path, default=None,
                   help="where the takes' part codes are cached (default .cache/smoogpt-lm-tokens)")
    p.set_defaults(func=run_train)

    q = bench.add_parser("lm", help="reasoning/composition/generation quality and end-to-end speed",
                         description="Quality of the shipped model on the test and held-out-style "
                         "corpus records, combinations never seen together, and the per-stage speed "
                         "of stylize() for 6-second clips (see smoogpt.eval.bench.lm).")
    q.add_argument("--assets", type=Path, default=None, help="checkpoint folder (default: shipped assets/)")
    q.add_argument("--corpus", type=Path, default=Path("runs/corpus"),
                   help="built corpus folder with test.jsonl and heldout_test.jsonl (default runs/corpus)")
    q.add_argument("--per-task", type=positive_int, default=24, help="records per reasoning/composition task and split")
    q.add_argument("--generate", type=positive_int, default=12, help="generation records per split")
    q.add_argument("--speed-repeats", type=positive_int, default=3, help="rounds of the 3 speed prompts")
    q.add_argument("--threads", type=positive_int, default=1, help="torch threads (default 1)")
    q.add_argument("--json", type=Path, required=True, help="write the results as JSON here")
    q.add_argument("--markdown", type=Path, default=None, help="also write the tables as markdown")
    q.add_argument("--training-plot", type=Path, default=None,
                   help="also plot the per-task loss curves of both stages from <assets>/lm/training.json")
    q.add_argument("--examples-dir", type=Path, default=None,
                   help="also stylize five example prompts and write their filmstrips and texts here")
    q.set_defaults(func=run_quality_bench)

    b = bench.add_parser("lm-decoding", help="parameters and decoding speed of the language model alone",
                         description="Greedy cached decoding speed (ms per generated token) of a "
                         "saved model, or of a randomly initialised one of --config with a saved "
                         "LM tokenizer.")
    source = b.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", type=Path, help="a saved SMooGPT LM folder")
    source.add_argument("--config", type=Path, help="recipe JSON (random weights)")
    b.add_argument("--tokenizer", type=Path, default=None,
                   help="with --config: a saved LM tokenizer folder (e.g. runs/lm/pretrain/tokenizer)")
    b.add_argument("--length", type=positive_int, default=30, help="motion tokens per part")
    b.add_argument("--batch", type=positive_int, default=1, help="prompts decoded together")
    b.add_argument("--threads", type=positive_int, default=None, help="torch threads")
    b.add_argument("--device", default="cpu", help="torch device (default cpu)")
    b.add_argument("--json", type=Path, default=None, help="write the results as JSON here")
    b.set_defaults(func=run_bench)


def run_train(args) -> int:
    from smoogpt.lm.motion_tokens import MotionVocab
    from smoogpt.lm.token_source import token_source_from_tokenizer
    from smoogpt.train.lm import load_lm_recipe, train_lm

    recipe = load_lm_recipe(args.config)
    vocab = MotionVocab.from_tokenizer_config(args.tokenizer_checkpoint)
    source = token_source_from_tokenizer(args.tokenizer_checkpoint, args.data_cache,
                                         args.token_cache)
    out = args.out or Path("runs/lm") / args.stage
    result = train_lm(args.stage, recipe, args.corpus, source, out, init=args.init,
                      resume=not args.no_resume, max_steps=args.max_steps,
                      export_dir=args.export, vocab=vocab)
    steps = recipe.stage(args.stage).steps
    if result.export_dir is None and result.step < steps:
        log.info("stopped at step %d of %d; rerun the same command to resume", result.step, steps)
    return 0


def run_quality_bench(args) -> int:
    import torch

    from smoogpt.eval.bench.lm import benchmark_lm, to_markdown
    from smoogpt.pipeline import SMooGPT

    torch.set_num_threads(args.threads)
    try:
        start = time.perf_counter()
        pipeline = SMooGPT.from_pretrained(args.assets)
        load_seconds = time.perf_counter() - start
    except FileNotFoundError as error:
        from smoogpt.cli import CommandError
        raise CommandError(str(error)) from None
    results = benchmark_lm(pipeline, args.corpus, per_task=args.per_task, generate_count=args.generate,
                           speed_repeats=args.speed_repeats,
                           tokenizer_dir=(args.assets / "tokenizer") if args.assets else None)
    results["load_models_seconds"] = load_seconds
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(results, indent=2) + "\n")
    markdown = to_markdown(results)
    if args.training_plot:
        from smoogpt.eval.bench.lm import plot_training
        from smoogpt.pipeline import DEFAULT_ASSETS
        logs = json.loads(((args.assets or DEFAULT_ASSETS) / "lm" / "training.json").read_text())
        plot_training(logs, args.training_plot)
    if args.examples_dir:
        from smoogpt.eval.bench.lm import examples_markdown, write_examples
        results["examples"] = write_examples(pipeline, args.examples_dir)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
        markdown += "\n" + examples_markdown(results["examples"], image_prefix=f"{args.examples_dir.name}/")
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(markdown)
    print(markdown)
    return 0


def run_bench(args) -> int:
    import torch

    from smoogpt.cli import CommandError
    from smoogpt.lm.decoding import decoding_speed
    from smoogpt.lm.model import SMooGPTLanguageModel
    from smoogpt.lm.text_tokenizer import load_text_tokenizer
    from smoogpt.train.lm import load_lm_recipe

    if args.threads:
        torch.set_num_threads(args.threads)
    if args.checkpoint:
        lm = SMooGPTLanguageModel.from_pretrained(args.checkpoint, device=args.device)
    else:
        if args.tokenizer is None:
            raise CommandError("bench lm --config needs --tokenizer (a saved LM tokenizer folder)")
        torch.manual_seed(0)
        lm = SMooGPTLanguageModel.from_config(load_lm_recipe(args.config).model,
                                              load_text_tokenizer(args.tokenizer))
        lm = lm.to(args.device).eval()
    results = decoding_speed(lm, length=args.length, batch=args.batch)
    results["source"] = str(args.checkpoint or args.config)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))
    return 0
