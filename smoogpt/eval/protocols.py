"""The benchmark's prompt sets, built from the real takes: what each method is asked for.

    prompts = build_prompts(load_takes(), per_seed=16, seeds=(0, 1, 2))
    prompts["text-heldout"][0]
    # Prompt(protocol="text-heldout", seed=0, content="walk", style="old",
    #        content_text="a person strolls ahead", style_text="old", seconds=5.4, ...)

Four protocols (names kept stable; the results tables use them):
- `text-seen`: the content of a `test` take, typed as a sentence, and one of the styles the
  generator was trained on, typed as its name ("angry", "not confident").
- `text-heldout`: the same with a style in `HELDOUT_STYLES` (old, elderly, giant, musical),
  none of whose takes any generator saw; the (content, style) pairs are those of
  `heldout_test`.
- `motion-seen` / `motion-heldout`: the content sentence and a reference take of the style
  instead of its name (`reference_take_id`): a take of that style, from the same dataset,
  preferably of another content (so the style has to be transferred, not the take copied).
  Seen styles take the reference from `test` (then `val`, then `train` when `test` holds no
  take of another content); held-out styles from `heldout_test`, the only split that has them.

A prompt is a (content, style) label of the protocol's split: every such label except the
`normal` style (no style to transfer). Its `real_take_id` names one real take of that label,
the real-motion row's answer and reference ceiling, and `seconds` is the median length of
the label's takes, clipped to [min_seconds, max_seconds] and rounded to whole motion tokens
(0.2 s), so generated and real clips are about as long.

Seeds. Decoding in the pipeline is greedy, so a method answers one prompt the same way
whatever its seed (only a sampling diffusion head would differ). A seed therefore draws a
prompt set: `per_seed` labels (half locomotion, where SRA-L is measured, when there are
enough), the content phrasing among the content lexicon's sentence aliases, the reference
take and the real take; the seed is also passed to the method. The seen and held-out draws
are shared by the text and motion protocols of the same seed, so their rows compare the
same labels. Everything is a pure function of the takes and the seeds.
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.data import HELDOUT_STYLES, LOCOMOTION_CONTENTS

PROTOCOLS = ("text-seen", "text-heldout", "motion-seen", "motion-heldout")
NO_STYLE = "normal"
SPLIT_OF_KIND = {"seen": "test", "heldout": "heldout_test"}
# Where a seen style's reference take may come from, in order of preference.
SEEN_REFERENCE_SPLITS = ("test", "val", "train")
MIN_SECONDS, MAX_SECONDS = 2.0, 6.0
TOKEN_SECONDS = 4 / sk.FPS   # the part tokenizer's 4 frames per token at 20 fps
SENTENCE_STARTS = ("a person ", "someone ")


@dataclass(frozen=True)
class Prompt:
    """One request of a protocol: a content sentence and a style (as text or as a take)."""

    protocol: str
    seed: int
    dataset: int
    content: str                     # content label ("walk"): the evaluation target
    style: str                       # style label ("old"): the style classifier's target
    content_text: str                # what the user types ("a person walks forward")
    style_text: str | None           # text protocols: the style as typed ("old")
    reference_take_id: str | None    # motion protocols: the take that shows the style
    real_take_id: str                # a real take of (content, style), the real row's answer
    seconds: float

    @property
    def kind(self) -> str:
        return self.protocol.split("-", 1)[1]

    @property
    def guidance(self) -> str:
        return self.protocol.split("-", 1)[0]

    @property
    def label(self) -> tuple[str, str]:
        return self.content, self.style

    @property
    def locomotion(self) -> bool:
        return self.content in LOCOMOTION_CONTENTS

    def to_json(self) -> dict:
        return asdict(self)


def user_style_text(style: str) -> str:
    """A style label as a user types it: "not-confident" → "not confident", "old" → "old"."""
    return " ".join(style.replace("-", " ").split())


def content_sentences(content: str, lexicon=None) -> tuple[str, ...]:
    """The ways a user says a content as a sentence: the content lexicon's aliases that start
    "a person"/"someone" ("a person walks forward", "someone jogs ahead"); when it has none,
    its aliases of three words or more ("waving goodbye excitedly"); else its first alias."""
    if lexicon is None:
        from smoogpt.text.lexicon import load_content_lexicon

        lexicon = load_content_lexicon()
    entry = lexicon.get(content)
    sentences = tuple(a for a in entry.aliases if a.lower().startswith(SENTENCE_STARTS))
    if not sentences:
        sentences = tuple(a for a in entry.aliases if len(a.split()) >= 3)
    return sentences or (entry.aliases[0] if entry.aliases else content.replace("-", " "),)


def clip_seconds(lengths_frames: Sequence[int], min_seconds: float = MIN_SECONDS,
                 max_seconds: float = MAX_SECONDS) -> float:
    """The generation length for a label: the median of its takes' lengths (frames at 20 fps),
    clipped to [min_seconds, max_seconds], rounded to whole tokens."""
    seconds = float(np.median(lengths_frames)) / sk.FPS
    seconds = min(max(seconds, min_seconds), max_seconds)
    return round(round(seconds / TOKEN_SECONDS) * TOKEN_SECONDS, 4)


def centre_crop(features: np.ndarray, seconds: float) -> np.ndarray:
    """The middle `seconds` of a (T, C) clip (the whole clip when it is not longer)."""
    frames = int(round(seconds * sk.FPS))
    if len(features) <= frames:
        return features
    start = (len(features) - frames) // 2
    return features[start:start + frames]


def reference_motion(prompt: "Prompt", takes_by_id: dict, seconds: float) -> np.ndarray:
    """The middle `seconds` of the prompt's reference take (its style motion)."""
    return centre_crop(takes_by_id[prompt.reference_take_id].features, seconds)


def _rng(seed: int, *salt: str) -> np.random.Generator:
    """An independent stream per (seed, purpose): crc32 keeps the salt stable across runs."""
    return np.random.default_rng([int(seed), *(zlib.crc32(s.encode()) for s in salt)])


def protocol_labels(takes: Sequence, kind: str) -> dict[tuple[int, str, str], list]:
    """(dataset, content, style) → the takes of that label in the kind's split ("seen":
    `test`, "heldout": `heldout_test`), the `normal` style left out, sorted by take id."""
    if kind not in SPLIT_OF_KIND:
        raise ValueError(f"unknown protocol kind {kind!r}; choose one of {sorted(SPLIT_OF_KIND)}")
    split = SPLIT_OF_KIND[kind]
    labels: dict[tuple[int, str, str], list] = {}
    for take in takes:
        if take.split != split or take.style == NO_STYLE:
            continue
        if (take.style in HELDOUT_STYLES) != (kind == "heldout"):
            raise ValueError(f"take {take.take_id}: style {take.style!r} in split {split!r}")
        labels.setdefault((take.dataset, take.content, take.style), []).append(take)
    return {k: sorted(v, key=lambda t: t.take_id) for k, v in sorted(labels.items())}


def draw_labels(labels: Sequence[tuple[int, str, str]], count: int,
                rng: np.random.Generator) -> list[tuple[int, str, str]]:
    """`count` distinct labels (all when there are fewer): half of them (rounded up) with a
    locomotion content when there are enough, the rest from the others, topped up from
    either side when one runs short; returned in label order."""
    labels = sorted(labels)
    if count >= len(labels):
        return labels
    moving = [label for label in labels if label[1] in LOCOMOTION_CONTENTS]
    other = [label for label in labels if label[1] not in LOCOMOTION_CONTENTS]
    n_moving = min(len(moving), (count + 1) // 2)
    n_other = min(len(other), count - n_moving)
    n_moving = count - n_other
    chosen = [moving[i] for i in rng.choice(len(moving), n_moving, replace=False)]
    chosen += [other[i] for i in rng.choice(len(other), n_other, replace=False)]
    return sorted(chosen)


def _reference(label: tuple[int, str, str], real_take_id: str, takes_by_split: dict[str, list],
               splits: Sequence[str], rng: np.random.Generator):
    """A take showing the label's style: same dataset, another content, from the first split
    in `splits` that has one; failing that, another take of the same content (not the real
    take when possible)."""
    dataset, content, style = label
    same_style = {s: [t for t in takes_by_split.get(s, ()) if t.dataset == dataset and t.style == style]
                  for s in splits}
    for split in splits:
        others = [t for t in same_style[split] if t.content != content]
        if others:
            return others[int(rng.integers(len(others)))]
    for split in splits:
        candidates = [t for t in same_style[split] if t.take_id != real_take_id] or same_style[split]
        if candidates:
            return candidates[int(rng.integers(len(candidates)))]
    raise ValueError(f"no take of style {style!r} (dataset {dataset}) in {list(splits)} to use as reference")


def build_prompts(takes: Sequence, per_seed: int, seeds: Sequence[int] = (0, 1, 2),
                  content_lexicon=None, min_seconds: float = MIN_SECONDS,
                  max_seconds: float = MAX_SECONDS) -> dict[str, list[Prompt]]:
    """The prompts of every protocol: protocol → list of Prompt (seed by seed, label order).

    takes: real takes (.take_id, .dataset, .content, .style, .split, .features) of every
        split the protocols use (`test`, `heldout_test`, and `val`/`train` for seen-style
        references when `test` lacks one).
    per_seed: labels drawn per protocol and seed (see the module doc)."""
    if per_seed <= 0:
        raise ValueError(f"per_seed must be positive, got {per_seed}")
    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"need distinct seeds, got {seeds}")
    if content_lexicon is None:
        from smoogpt.text.lexicon import load_content_lexicon

        content_lexicon = load_content_lexicon()
    takes_by_split: dict[str, list] = {}
    for take in sorted(takes, key=lambda t: t.take_id):
        takes_by_split.setdefault(take.split, []).append(take)
    out: dict[str, list[Prompt]] = {p: [] for p in PROTOCOLS}
    for kind in ("seen", "heldout"):
        labels = protocol_labels(takes, kind)
        if not labels:
            raise ValueError(f"no {SPLIT_OF_KIND[kind]} takes with a style to build the {kind} protocols from")
        ref_splits = SEEN_REFERENCE_SPLITS if kind == "seen" else (SPLIT_OF_KIND[kind],)
        for seed in seeds:
            rng = _rng(seed, kind, "labels")
            for label in draw_labels(list(labels), per_seed, rng):
                dataset, content, style = label
                label_takes = labels[label]
                sentences = content_sentences(content, content_lexicon)
                pick = _rng(seed, kind, "pick", *map(str, label))
                content_text = sentences[int(pick.integers(len(sentences)))]
                real = label_takes[int(pick.integers(len(label_takes)))]
                seconds = clip_seconds([len(t.features) for t in label_takes], min_seconds, max_seconds)
                common = dict(seed=seed, dataset=dataset, content=content, style=style,
                              content_text=content_text, real_take_id=real.take_id, seconds=seconds)
                out[f"text-{kind}"].append(Prompt(protocol=f"text-{kind}", style_text=user_style_text(style),
                                                  reference_take_id=None, **common))
                reference = _reference(label, real.take_id, takes_by_split, ref_splits, pick)
                out[f"motion-{kind}"].append(Prompt(protocol=f"motion-{kind}", style_text=None,
                                                    reference_take_id=reference.take_id, **common))
    return out


__all__ = ["PROTOCOLS", "Prompt", "build_prompts", "protocol_labels", "draw_labels",
           "content_sentences", "user_style_text", "clip_seconds", "centre_crop"]
