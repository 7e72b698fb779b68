"""CLI for the diffusion head and style adapter: `train diffusion` and `bench diffusion`.

    python -m smoogpt train diffusion --config configs/diffusion.json --out runs/diffusion \
        --export assets/diffusion
    python -m smoogpt bench diffusion --checkpoint assets/diffusion --json docs/diffusion.json \
        --markdown out/diffusion.md --strip docs/diffusion_strip.png
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from smoogpt.cli import add_train_options, positive_int
from smoogpt.eval.bench.report import write_report

log = logging.getLogger(__name__)




def register(commands, train, bench) -> None:
    """Add `train diffusion` and `bench diffusion` to the CLI's sub-command groups."""
    p = train.add_parser("diffusion", help="train the diffusion head, then its style adapter",
                         description="Stage 1 trains the diffusion head on corrupted real tokens of the "
                         "train takes; stage 2 freezes it and trains the style encoder and adapter on "
                         "Bandai (content, style) triples (held-out styles never used). Resumes from the "
                         "run folder's checkpoint; exports fp16 weights with training.json.")
    add_train_options(p, "configs/diffusion.json", "runs/diffusion", "assets/diffusion",
                      sections="'model', 'train' and 'corruption'",
                      run_files="checkpoint.pt, latents.pt, log.json, loss_curve.png",
                      max_steps="stop each stage after this many of its steps (resume later)")
    p.add_argument("--tokenizer", type=Path, default=Path("assets/tokenizer"),
                   help="the part tokenizer whose latents the head refines")
    p.add_argument("--synthetic", type=positive_int, default=None, metavar="N",
                   help="train on N synthetic takes instead of the dataset (tests, smoke runs)")
    p.set_defaults(func=run_train)

    b = bench.add_parser("diffusion", help="with/without the diffusion head and the style adapter",
                         description="FS-Ratio, jerk, part discontinuity, MPJPE and time with and without "
                         "the head on test takes (clean and corrupted tokens, and language-model tokens "
                         "when assets/lm exists); style accuracy, content preservation and FS-Ratio with "
                         "and without the style adapter on seen and held-out styles.")
    b.add_argument("--checkpoint", type=Path, default=Path("assets/diffusion"), help="a saved diffusion head")
    b.add_argument("--tokenizer", type=Path, default=Path("assets/tokenizer"), help="the part tokenizer")
    b.add_argument("--json", type=Path, default=None, help="write the results as JSON here")
    b.add_argument("--markdown", type=Path, default=None, help="write the markdown tables here")
    b.add_argument("--strip", type=Path, default=None,
                   help="write a stick-figure strip of one test clip (real / corrupted tokens without "
                   "and with the head) here")
    b.add_argument("--max-takes", type=positive_int, default=None, help="use only the first N test takes")
    b.add_argument("--max-pairs", type=positive_int, default=120, help="style pairs per protocol")
    b.add_argument("--lm", type=Path, default=None,
                   help="assets folder with lm/ for the language-model row (default: the project's "
                   "assets/ when assets/lm exists)")
    b.add_argument("--no-lm", action="store_true", help="skip the language-model row")
    b.add_argument("--only", choices=("harmonisation", "stylization"), default=None,
                   help="run one part of the benchmark (the timing always runs)")
    b.add_argument("--cache", type=Path, default=None, help="built dataset folder")
    b.add_argument("--threads", type=positive_int, default=1, help="torch CPU threads (default 1)")
    b.set_defaults(func=run_bench)


def run_train(args) -> int:
    from smoogpt.tokenizer import PartTokenizer
    from smoogpt.train.diffusion import load_recipe, train_diffusion

    model, train_cfg, corruption = load_recipe(args.config)
    tokenizer = PartTokenizer.from_pretrained(args.tokenizer)
    result = train_diffusion(model, train_cfg, corruption, tokenizer, args.out, resume=not args.no_resume,
                             export_dir=args.export, cache_dir=args.cache, max_steps=args.max_steps,
                             synthetic_takes=args.synthetic or 0)
    if result.head_step < train_cfg.head_steps or result.adapter_step < train_cfg.adapter_steps:
        log.info("stopped early (head %d/%d, adapter %d/%d); rerun the same command to resume",
                 result.head_step, train_cfg.head_steps, result.adapter_step, train_cfg.adapter_steps)
    return 0


def run_bench(args) -> int:
    import torch

    from smoogpt.pipeline import DEFAULT_ASSETS
    from smoogpt.eval.bench.diffusion import benchmark_diffusion, to_markdown
    from smoogpt.refine.head import DiffusionHead
    from smoogpt.tokenizer import PartTokenizer

    torch.set_num_threads(args.threads)
    tokenizer = PartTokenizer.from_pretrained(args.tokenizer)
    head = DiffusionHead.from_pretrained(args.checkpoint)
    head.check_tokenizer(tokenizer)
    pipeline = None
    lm_root = args.lm or DEFAULT_ASSETS
    if not args.no_lm and (lm_root / "lm").is_dir():
        from smoogpt.pipeline import SMooGPT

        pipeline = SMooGPT.from_pretrained(lm_root, grounding=False)
        pipeline.diffusion = head   # the head under test, whatever assets/diffusion holds
    results = benchmark_diffusion(head, tokenizer, cache_dir=args.cache, max_takes=args.max_takes,
                                  max_pairs=args.max_pairs, pipeline=pipeline,
                                  sections=(args.only,) if args.only else ("harmonisation", "stylization"))
    results["checkpoint"] = str(args.checkpoint)
    training = args.checkpoint / "training.json"
    if training.is_file():
        results["training"] = {k: v for k, v in json.loads(training.read_text()).items()
                               if k in ("head_steps", "adapter_steps", "complete", "step_time_s")}
    if args.strip:
        from smoogpt.eval.bench.diffusion import write_strip

        results["strip"] = write_strip(head, tokenizer, args.strip, cache_dir=args.cache)
    table = to_markdown(results)
    write_report(results, args.json, table, args.markdown, indent=2)
    print(table)
    return 0
