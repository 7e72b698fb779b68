"""CLI for the part tokenizer: `train tokenizer` and `bench tokenizer`.

    python -m smoogpt train tokenizer --config configs/tokenizer.json --out runs/tokenizer \
        --export assets/tokenizer
    torchrun --nproc_per_node=2 -m smoogpt train tokenizer ...     # the same on 2 processes
    python -m smoogpt train tokenizer-decoders --tokenizer assets/tokenizer \
        --config configs/tokenizer_decoders.json --export assets/tokenizer       # stage 2
    python -m smoogpt bench tokenizer --checkpoint assets/tokenizer --json bench.json
"""

from __future__ import annotations

import logging
from pathlib import Path

from smoogpt.cli import add_train_options, positive_int
from smoogpt.eval.bench.report import write_report

log = logging.getLogger(__name__)




def register(commands, train, bench) -> None:
    """Add `train tokenizer` and `bench tokenizer` to the CLI's sub-command groups."""
    p = train.add_parser("tokenizer", help="train the six-part VQ-VAE motion tokenizer",
                         description="Train the six part VQ-VAEs; resumes from the run "
                         "folder's checkpoint; exports fp16 weights (with training.json) when it "
                         "stops. Runs under torchrun unchanged.")
    add_train_options(p, "configs/tokenizer.json", "runs/tokenizer", "assets/tokenizer")
    p.add_argument("--synthetic", type=positive_int, default=None, metavar="N",
                   help="train on N synthetic takes instead of the dataset (tests, smoke runs)")
    p.set_defaults(func=run_train)

    r = train.add_parser("tokenizer-decoders", help="train the tokenizer's decoders again on frozen codes (stage 2)",
                         description="Freeze a trained tokenizer's encoders and codebooks, train its six part "
                         "decoders again (0 steps in the shipped recipe), then its root path decoder, which corrects the decoded root velocity "
                         "from the root's and the legs' codes. The codes do not change, so checkpoints trained on "
                         "them stay valid. Resumes; runs under torchrun unchanged.")
    add_train_options(r, "configs/tokenizer_decoders.json", "runs/tokenizer_decoders", "assets/tokenizer",
                      max_steps="stop each phase after this many of its steps (resume later)")
    r.add_argument("--tokenizer", type=Path, default=Path("assets/tokenizer"),
                   help="the stage-1 tokenizer folder (a root path decoder it has is replaced)")
    r.add_argument("--synthetic", type=positive_int, default=None, metavar="N",
                   help="train on N synthetic takes instead of the dataset (tests, smoke runs)")
    r.set_defaults(func=run_train_decoders)

    b = bench.add_parser("tokenizer", help="reconstruction error, codebook usage and speed",
                         description="Encode→decode the test and heldout_test takes and report "
                         "MPJPE (mm), codebook usage, perplexity and speed.")
    b.add_argument("--checkpoint", type=Path, default=Path("assets/tokenizer"),
                   help="a saved tokenizer folder")
    b.add_argument("--json", type=Path, default=None, help="write the results as JSON here")
    b.add_argument("--markdown", type=Path, default=None, help="write a markdown table here")
    b.add_argument("--cache", type=Path, default=None, help="built dataset folder")
    b.add_argument("--strip", type=Path, default=None,
                   help="write a PNG: a test walk and an arm-heavy test take, original above reconstruction")
    b.add_argument("--threads", type=positive_int, default=1,
                   help="torch CPU threads (default 1: batch-1 inference gains little from "
                   "more, and oversubscribed cores slow it down badly)")
    b.set_defaults(func=run_bench)


def run_train_decoders(args) -> int:
    from smoogpt.train.decoders import load_recipe, train_decoders

    model_cfg, train_cfg = load_recipe(args.config)
    train_decoders(args.tokenizer, model_cfg, train_cfg, args.out, resume=not args.no_resume,
                   export_dir=args.export, cache_dir=args.cache, max_steps=args.max_steps,
                   synthetic_takes=args.synthetic or 0)
    return 0


def run_train(args) -> int:
    from smoogpt.train.tokenizer import load_recipe, train_tokenizer

    model_cfg, train_cfg = load_recipe(args.config)
    result = train_tokenizer(model_cfg, train_cfg, args.out, resume=not args.no_resume,
                             export_dir=args.export, cache_dir=args.cache,
                             max_steps=args.max_steps, synthetic_takes=args.synthetic or 0)
    if result.step < train_cfg.steps:
        log.info("stopped at step %d of %d; rerun the same command to resume", result.step,
                 train_cfg.steps)
    return 0


def run_bench(args) -> int:
    import torch

    from smoogpt.eval.bench.tokenizer import benchmark_tokenizer, to_markdown
    from smoogpt.tokenizer import PartTokenizer

    torch.set_num_threads(args.threads)
    tokenizer = PartTokenizer.from_pretrained(args.checkpoint)
    results = benchmark_tokenizer(tokenizer, cache_dir=args.cache)
    results["checkpoint"] = str(args.checkpoint)
    if args.strip:
        results["strip"] = reconstruction_strip(tokenizer, args.strip, args.cache)
    table = to_markdown(results)
    write_report(results, args.json, table, args.markdown, indent=2)
    print(table)
    return 0


STRIP_TAKES = (("walk", "normal"), ("wave-both-hands", "normal"))


def reconstruction_strip(tokenizer, path: Path, cache=None) -> list[str]:
    """A side-view strip of one test walk and one arm-heavy test take, each as recorded
    and as encoded then decoded; returns the take ids shown."""
    from smoogpt import data
    from smoogpt.motion.representation import joints_from_features
    from smoogpt.render import stick_figure_strip

    takes = data.load_takes("test", cache_dir=cache)
    rows, shown = [], []
    for content, style in STRIP_TAKES:
        take = next(t for t in takes if t.content == content and t.style == style)
        recon = tokenizer.reconstruct(take.features).cpu().numpy()
        rows += [(f"{content}: recorded", joints_from_features(take.features)),
                 (f"{content}: tokenized", joints_from_features(recon))]
        shown.append(take.take_id)
    stick_figure_strip(rows, path, n=8, views=("perspective",))
    return shown
