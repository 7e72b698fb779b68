"""The nearest-neighbour retrieval baseline: answer a request with a real training take.

    baseline = RetrievalBaseline(load_takes("train"))
    found = baseline.retrieve("a person walks forward in an old way", seed=0)
    found.label, found.score, found.take.take_id      # ("walk", "tired"), 0.71, "dataset-1_..."
    run_method("retrieval", pipeline, content="a person walks forward", style="old")

The request is merged into one sentence by the global-text template
(`smoogpt.eval.methods.global_sentence`) and embedded with the frozen sentence encoder
(all-MiniLM-L6-v2, `smoogpt.text.grounding.SentenceEncoder`). Each training label
(content, style) is represented by its global texts, the sentences a training take of it
is described by: every sentence-like alias of the content (`protocols.content_sentences`)
followed by every phrase of the style (`assets/corpus/style_phrases.json`, the phrases the
corpus builder writes global texts from). A label scores the best cosine similarity of its
texts; the answer is a take of the best label (the seed picks which, when it has several),
its middle `seconds`. So the baseline is as good as real motion in distribution and cannot
compose: asked for a style it has no take of, it returns the nearest seen one.

Only `train` takes may be indexed (a baseline that returned test takes would copy the
answers it is scored on). The method `retrieval` (smoogpt.eval.methods) uses the baseline given to
`use_baseline`, or builds one from the dataset's `train` split on first use.
"""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from smoogpt.errors import InputError
from smoogpt.eval.method_result import MethodResult, global_sentence
from smoogpt.eval.protocols import centre_crop, content_sentences
from smoogpt.motion.representation import joints_from_features

EMBEDDING_CACHE_NAME = "retrieval-baseline-texts.npz"


@dataclass(frozen=True)
class Retrieved:
    """The answer of the retrieval baseline to one sentence."""

    take: object              # the training take (.take_id, .content, .style, .features)
    label: tuple[str, str]    # its (content, style)
    score: float              # cosine similarity of the sentence and the label's best text
    sentence: str


class RetrievalBaseline:
    """An index of training takes by the sentence embeddings of their labels' global texts.

    takes: `train` takes (.take_id, .content, .style, .split, .features); ValueError for
    any other split. encoder: anything with `encode(list[str]) → (N, D)` unit rows (default
    the frozen SentenceEncoder). style_phrases: style → phrases (default the corpus's).
    embedding_cache: an .npz that keeps the index texts' embeddings between runs (tied to
    the encoder's fingerprint); None encodes them every time (about 4,000 texts)."""

    def __init__(self, takes: Sequence, encoder=None, style_phrases: dict | None = None,
                 content_lexicon=None, embedding_cache: str | Path | None = None):
        takes = sorted(takes, key=lambda t: t.take_id)
        if not takes:
            raise ValueError("the retrieval baseline needs training takes to index")
        leaked = sorted({t.split for t in takes} - {"train"})
        if leaked:
            raise ValueError(f"the retrieval baseline indexes `train` takes only, got splits {leaked}")
        if encoder is None:
            from smoogpt.text.grounding import SentenceEncoder

            encoder = SentenceEncoder()
        if style_phrases is None:
            from smoogpt.eval.retrieval import load_style_phrases

            style_phrases = load_style_phrases()
        if content_lexicon is None:
            from smoogpt.text.lexicon import load_content_lexicon

            content_lexicon = load_content_lexicon()
        self.encoder = encoder
        self.takes_of: dict[tuple[str, str], list] = {}
        for take in takes:
            self.takes_of.setdefault((take.content, take.style), []).append(take)
        self.labels = sorted(self.takes_of)
        texts, owners = [], []
        for index, (content, style) in enumerate(self.labels):
            if style not in style_phrases:
                raise ValueError(f"no style phrases for {style!r}")
            label_texts = sorted({" ".join(f"{c} {p}".split())
                                  for c in content_sentences(content, content_lexicon)
                                  for p in style_phrases[style]})
            texts += label_texts
            owners += [index] * len(label_texts)
        self.texts = texts
        self._owners = np.asarray(owners)
        from smoogpt.eval.retrieval import cached_sentence_embeddings

        self._embeddings = np.asarray(cached_sentence_embeddings(texts, encoder, embedding_cache),
                                      dtype=np.float32)                          # (N, D)

    def label_scores(self, sentence: str) -> np.ndarray:
        """Cosine similarity of `sentence` to each label (its best text), (L,) in `labels` order."""
        query = np.asarray(self.encoder.encode([sentence]), dtype=np.float32)[0]
        similarity = self._embeddings @ query
        scores = np.full(len(self.labels), -np.inf, dtype=np.float32)
        np.maximum.at(scores, self._owners, similarity)
        return scores

    def retrieve(self, sentence: str, seed: int = 0) -> Retrieved:
        """The training take answering `sentence`: one of the best label's takes (seeded)."""
        if not isinstance(sentence, str) or not sentence.strip():
            raise InputError("the retrieval baseline needs a non-empty sentence")
        scores = self.label_scores(sentence)
        best = int(np.argmax(scores))
        label = self.labels[best]
        candidates = self.takes_of[label]
        take = candidates[int(np.random.default_rng(seed).integers(len(candidates)))]
        return Retrieved(take, label, float(scores[best]), sentence)

    def __call__(self, pipeline, content, style, style_motion, seconds, seed) -> MethodResult:
        """The `retrieval` method (the pipeline is not used)."""
        if style is None:
            raise InputError("the retrieval baseline needs a style text (it cannot read a style motion)")
        start = time.perf_counter()
        sentence = global_sentence(content, style)
        found = self.retrieve(sentence, seed)
        features = np.asarray(centre_crop(found.take.features, float(seconds)), dtype=np.float32)
        joints = joints_from_features(features)
        timings = {"retrieve": round(time.perf_counter() - start, 4)}
        return MethodResult("retrieval", features, joints, None, sentence, timings)


_lock = threading.Lock()
_active: RetrievalBaseline | None = None


def use_baseline(baseline: RetrievalBaseline | None) -> None:
    """Make `baseline` the one the registered `retrieval` method answers with (None: the
    default, built from the dataset's `train` split on next use)."""
    global _active
    with _lock:
        _active = baseline


@contextmanager
def using_baseline(baseline: RetrievalBaseline):
    """`use_baseline(baseline)` for the duration of a with-block, the previous one restored."""
    global _active
    with _lock:
        previous, _active = _active, baseline
    try:
        yield baseline
    finally:
        with _lock:
            _active = previous


def active_baseline() -> RetrievalBaseline:
    """The baseline the `retrieval` method uses; built from `load_takes("train")` on first use."""
    global _active
    with _lock:
        if _active is None:
            from smoogpt.data import load_takes
            from smoogpt.text.grounding import default_cache_dir

            _active = RetrievalBaseline(load_takes("train"),
                                        embedding_cache=default_cache_dir() / EMBEDDING_CACHE_NAME)
        return _active


def retrieval_method(pipeline, content, style, style_motion, seconds, seed) -> MethodResult:
    """The `retrieval` method of smoogpt.eval.methods: the active baseline's answer."""
    return active_baseline()(pipeline, content, style, style_motion, seconds, seed)


__all__ = ["RetrievalBaseline", "Retrieved", "use_baseline", "using_baseline", "active_baseline",
           "retrieval_method"]
