"""For the app tests: a tiny untrained SMooGPT pipeline (every code path of the real one,
built in seconds on one core, with meaningless motion; the shipped language model is not
needed), built like `tests/test_pipeline.py::pipeline`, and `serve`, the app on 127.0.0.1."""

from __future__ import annotations

import socket
from contextlib import contextmanager
from pathlib import Path

import torch

from smoogpt.lm.model import SMooGPTLanguageModel
from smoogpt.lm.motion_tokens import MotionVocab
from smoogpt.lm.text_tokenizer import train_text_tokenizer
from smoogpt.pipeline import SMooGPT
from smoogpt.text.lexicon import load_style_lexicon
from smoogpt.tokenizer.model import PartTokenizer
from smoogpt.train.tokenizer import load_recipe
from tests.test_lm import tiny_config
from tests.test_tokenizer import TINY as TINY_TOKENIZER


def tiny_pipeline(workdir: str | Path) -> SMooGPT:
    """The tiny pipeline; `workdir` receives the text tokenizer's files."""
    torch.set_num_threads(1)
    lexicon = load_style_lexicon()
    texts = [t for entry in lexicon for t in entry.parts.values()] + ["a person walks forward"]
    tokenizer = PartTokenizer(load_recipe(TINY_TOKENIZER)[0]).eval()
    vocab = MotionVocab.from_tokenizer_config(tokenizer.config)
    text_tokenizer = train_text_tokenizer(texts, Path(workdir), vocab_size=300, vocab=vocab)
    torch.manual_seed(0)
    lm = SMooGPTLanguageModel.from_config(tiny_config(), text_tokenizer).eval()
    return SMooGPT(lm, tokenizer, lexicon)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def serve(pipeline, examples_dir=None, queue_size: int = 16):
    """The app around `pipeline` on 127.0.0.1, a free port; yields its URL, closes it after."""
    import app
    from ui import build_demo
    from ui.examples import EXAMPLES_DIR

    demo = build_demo(pipeline, examples_dir or EXAMPLES_DIR).queue(max_size=queue_size,
                                                                     default_concurrency_limit=app.CONCURRENCY)
    _, url, _ = app.launch(demo, port=free_port(), prevent_thread_lock=True, quiet=True)
    try:
        yield url
    finally:
        demo.close()
