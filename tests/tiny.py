"""Tiny models and data for the tests, in one place: the tiny configs' paths, an untrained
tiny pipeline (every code path of the real one, built in seconds on one core, with
meaningless motion), a synthetic LM corpus, a tiny diffusion head, and `serve`, the app on
127.0.0.1. Test modules import from here, never from each other."""

from __future__ import annotations

import json
import socket
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch

from smoogpt.lm.model import LMConfig, SMooGPTLanguageModel
from smoogpt.lm.motion_tokens import MotionVocab
from smoogpt.lm.prompts import InMemoryTokenSource
from smoogpt.lm.text_tokenizer import train_text_tokenizer
from smoogpt.pipeline import SMooGPT
from smoogpt.refine.head import DiffusionHead
from smoogpt.skeleton import PART_NAMES
from smoogpt.text.lexicon import load_style_lexicon
from smoogpt.tokenizer.model import PartTokenizer
from smoogpt.train.diffusion import load_recipe as load_diffusion_recipe
from smoogpt.train.diffusion import model_config
from smoogpt.train.tokenizer import load_recipe as load_tokenizer_recipe

REPO = Path(__file__).resolve().parents[1]
TINY_TOKENIZER = REPO / "configs" / "tokenizer_tiny.json"
TINY_LM = REPO / "configs" / "lm_tiny.json"
TINY_DIFFUSION = REPO / "configs" / "diffusion_tiny.json"


def tiny_config(dropout: float = 0.0) -> LMConfig:
    model = json.loads(TINY_LM.read_text())["model"]
    return LMConfig.from_dict({**model, "dropout_rate": dropout})


def tiny_tokenizer() -> PartTokenizer:
    return PartTokenizer(load_tokenizer_recipe(TINY_TOKENIZER)[0]).eval()


def tiny_models(workdir: str | Path) -> tuple[SMooGPTLanguageModel, PartTokenizer, object]:
    """(an untrained tiny language model, an untrained tiny part tokenizer, the style lexicon);
    `workdir` receives the text tokenizer's files."""
    torch.set_num_threads(1)
    lexicon = load_style_lexicon()
    texts = [t for entry in lexicon for t in entry.parts.values()] + ["a person walks forward"]
    tokenizer = tiny_tokenizer()
    vocab = MotionVocab.from_tokenizer_config(tokenizer.config)
    text_tokenizer = train_text_tokenizer(texts, Path(workdir), vocab_size=300, vocab=vocab)
    torch.manual_seed(0)
    lm = SMooGPTLanguageModel.from_config(tiny_config(), text_tokenizer).eval()
    return lm, tokenizer, lexicon


def tiny_pipeline(workdir: str | Path) -> SMooGPT:
    """The tiny pipeline (language model, tokenizer and lexicon of `tiny_models`)."""
    return SMooGPT(*tiny_models(workdir))


def tiny_head(tokenizer, seed: int = 0, untrained_output: bool = False, **overrides) -> DiffusionHead:
    """A tiny head; its zero-initialised residual output layer is filled with random
    weights (as training would), so the denoiser's output depends on its inputs."""
    torch.manual_seed(seed)
    model, _, _ = load_diffusion_recipe(TINY_DIFFUSION)
    head = DiffusionHead(model_config({**model, **overrides}, tokenizer)).eval()
    if not untrained_output:
        with torch.no_grad():
            head.denoiser.out.weight.normal_(0, 0.05)
    return head


TAKE_TOKENS = 40   # tokens per stream of each synthetic take

SUBJECTS = ["the arm", "the hand", "the knee", "the hip", "the torso", "the foot", "the head"]
VERBS = ["swings", "lifts", "bends", "sways", "stays", "drops", "reaches", "steps", "turns"]
HOW = ["forward", "backward", "slowly", "quickly", "to the left", "to the right", "a little",
       "with big steps", "in a steady rhythm", "high above the head"]


def synthetic_text(rng: np.random.Generator) -> str:
    words = [str(rng.choice(SUBJECTS)), str(rng.choice(VERBS)), str(rng.choice(HOW))]
    if rng.random() < 0.4:
        words[-1] += ","
        words += ["then", str(rng.choice(VERBS)), str(rng.choice(HOW))]
    return " ".join(words)


def _parts(rng) -> dict[str, str]:
    return {p: synthetic_text(rng) for p in PART_NAMES}


def synthetic_corpus(seed: int = 0, per_task: int = 6) -> tuple[list[dict], InMemoryTokenSource]:
    rng = np.random.default_rng(seed)
    takes = {f"take_{i}": {p: rng.integers(0, 512, TAKE_TOKENS) for p in PART_NAMES}
             for i in range(4)}
    records = []
    for i in range(per_task):
        split = "val" if i == 0 else "train"
        meta = {"heldout": False}
        sources = {p: f"take_{int(rng.integers(4))}" for p in PART_NAMES}
        start = 4 * int(rng.integers(0, 10))
        window = [start, start + 4 * int(rng.integers(3, 8))]
        records += [
            {"task": "reason", "source": "text", "global": f"a person walks {rng.choice(HOW)}",
             "target_parts": _parts(rng), "split": split, "meta": meta},
            {"task": "reason", "source": "motion", "token_sources": sources, "window": window,
             "target_parts": _parts(rng), "split": split, "meta": meta},
            {"task": "compose", "content_parts": _parts(rng), "style_parts": _parts(rng),
             "target_parts": _parts(rng), "split": split, "meta": meta},
            {"task": "generate", "global": None if i % 2 else "a person waves", "parts": _parts(rng),
             "token_sources": sources, "window": window, "split": split, "meta": meta},
            {"task": "part_text", "part": PART_NAMES[i % 6], "token_sources": sources,
             "window": window, "text": synthetic_text(rng), "split": split, "meta": meta},
        ]
    return records, InMemoryTokenSource(takes)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def serve(pipeline, examples_dir=None, queue_size: int = 16):
    """The app around `pipeline` on 127.0.0.1, a free port; yields its URL, closes it after."""
    import app
    from ui import build_demo
    from ui.handlers import stop_example_previews
    from ui.examples import EXAMPLES_DIR

    demo = build_demo(pipeline, examples_dir or EXAMPLES_DIR).queue(max_size=queue_size,
                                                                     default_concurrency_limit=app.CONCURRENCY)
    _, url, _ = app.launch(demo, port=free_port(), prevent_thread_lock=True, quiet=True)
    try:
        yield url
    finally:
        demo.close()
        stop_example_previews()   # no generation thread may outlive its app (nor reach the exit)
