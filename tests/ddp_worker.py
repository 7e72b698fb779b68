"""Runs one trainer on tiny synthetic data, for `torchrun --nproc_per_node=2` in test_ddp:

    python -m torch.distributed.run --nproc_per_node=2 --standalone tests/ddp_worker.py lm OUT

Trainers: lm, diffusion, retrieval, style (the tokenizer runs through its CLI). Each writes
its run folder to OUT/run; the test reads log.json and the checkpoint."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from smoogpt import skeleton as sk  # noqa: E402
from smoogpt.data import Take  # noqa: E402
from smoogpt.render import synthetic_walk  # noqa: E402


def synthetic_takes(count: int, styles=("normal", "old")) -> list[Take]:
    rng = np.random.default_rng(0)
    takes = []
    for i in range(count):
        frames = 48 + 4 * i
        takes.append(Take(f"take_{i}", 1, "walk" if i % 2 else "wave", styles[i % len(styles)], "train",
                          rng.normal(size=(frames, sk.FEATURE_DIM)).astype(np.float32),
                          synthetic_walk(frames=frames).astype(np.float32)))
    return takes


class HashEncoder:
    """A fixed random unit vector per text, so no sentence encoder is loaded."""

    fingerprint = "hash-encoder-ddp"

    def encode(self, texts):
        import hashlib

        out = []
        for text in texts:
            seed = int(hashlib.sha256(text.encode()).hexdigest()[:8], 16)
            v = np.random.default_rng(seed).normal(size=384)
            out.append(v / np.linalg.norm(v))
        return np.asarray(out, dtype=np.float32)


def main(trainer: str, out: Path) -> None:
    torch.set_num_threads(1)
    if trainer == "lm":
        from smoogpt.train.lm import load_lm_recipe, train_lm
        from tests.tiny import synthetic_corpus

        records, source = synthetic_corpus()
        corpus = out / "corpus"
        corpus.mkdir(parents=True, exist_ok=True)
        (corpus / "all.jsonl").write_text("\n".join(json.dumps(r) for r in records) + "\n")
        train_lm("pretrain", load_lm_recipe(REPO / "configs" / "lm_tiny.json"), [corpus], source, out / "run")
    elif trainer == "diffusion":
        from smoogpt.tokenizer import PartTokenizer
        from smoogpt.train.diffusion import load_recipe, train_diffusion
        from smoogpt.train.tokenizer import load_recipe as tokenizer_recipe

        torch.manual_seed(0)
        tokenizer = PartTokenizer(tokenizer_recipe(REPO / "configs" / "tokenizer_tiny.json")[0]).eval()
        model, train_cfg, corruption = load_recipe(REPO / "configs" / "diffusion_tiny.json")
        train_diffusion(model, train_cfg, corruption, tokenizer, out / "run", synthetic_takes=12)
    elif trainer == "retrieval":
        from smoogpt.eval.retrieval import LabelTexts, RetrievalConfig
        from smoogpt.train.evaluators import RetrievalTrainConfig, train_retrieval

        takes = synthetic_takes(8)
        config = RetrievalConfig(d_model=32, layers=1, heads=2, ff_dim=64, dropout=0.1, num_down=1,
                                 latent_dim=32, text_hidden=64, max_frames=40)
        cfg = RetrievalTrainConfig(steps=6, batch_size=8, lr=3e-3, warmup_steps=0, val_every=3,
                                   checkpoint_every=3, log_every=1, min_seconds=1.0, max_seconds=2.0)
        texts = LabelTexts({t.content: (t.content,) for t in takes}, {t.style: (t.style,) for t in takes})
        train_retrieval(config, cfg, out / "run", takes={"train": takes}, sentence_encoder=HashEncoder(),
                        eval_splits=(), label_texts=texts)
    elif trainer == "style":
        from smoogpt.train.evaluators import StyleTrainConfig, train_style_classifier

        cfg = StyleTrainConfig(steps=6, batch_size=8, lr=3e-3, warmup_steps=0, val_every=3, checkpoint_every=3,
                               log_every=1, mirror=False)
        train_style_classifier(dict(d_model=32, layers=1, heads=2, ff_dim=64, dropout=0.1, num_down=1,
                                    crop_frames=40), cfg, out / "run", takes=synthetic_takes(8))
    else:
        raise SystemExit(f"unknown trainer {trainer!r}")


if __name__ == "__main__":
    main(sys.argv[1], Path(sys.argv[2]))
