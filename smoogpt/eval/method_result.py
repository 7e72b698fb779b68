"""What a compared method returns, and the fixed sentence template of the global-text
methods: shared by smoogpt.eval.methods (the registry) and smoogpt.eval.baselines."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

_ADVERBIAL_STARTS = {"like", "as", "in", "with", "while", "without", "very", "quite"}


@dataclass
class MethodResult:
    """What one method produced for one (content, style) prompt."""

    method: str
    features: np.ndarray            # (T, 263)
    joints: np.ndarray              # (T, 22, 3)
    parts: dict | None              # the part texts the motion was generated from (None: none)
    global_text: str | None = None  # the sentence used, for global-text methods
    timings: dict = field(default_factory=dict)


def global_sentence(content: str, style: str) -> str:
    """The template that merges a content and a style into one sentence:
    ("a person walks forward", "old") → "a person walks forward in an old way";
    adverbs and phrases ("sadly", "like a zombie") are appended as they are."""
    content, style = " ".join(content.split()).rstrip("."), " ".join(style.split())
    first = style.split()[0].lower() if style else ""
    if not style:
        return content
    if first in _ADVERBIAL_STARTS or (len(style.split()) == 1 and first.endswith("ly")):
        return f"{content} {style}"
    article = "an" if first[0] in "aeiou" else "a"
    return f"{content} in {article} {style} way"
