"""Training pairs for the language model conditioned on retrieval (`--generator rag`).

    records = edit_records(memory, Retriever(memory, encoder, tokenizer))
    # python -m smoogpt memory pairs --out runs/corpus/edit.jsonl

Every memory window (a `train` take) becomes one corpus record of task "edit": its six
describer texts, and per part a reference stream that the retriever finds for those six
texts **in other takes** (the window's own take is excluded: leave-one-take-out, so the
model cannot learn to copy its answer). The answer is the window's own stream, read from
its take at the start (moved by at most `PHASE_SEARCH` tokens) where its codes agree most
often with the reference's, or else where its left-foot contacts line up with those of the
reference's body window: where the reference already does what
the text says the model can copy it token for token, and where the texts differ (the
reference walks with normal steps, the text asks for short ones) it has to change it.
The references are stored as codes, with the tokenizer fingerprint that gives them meaning.

Written by hand: pairs of a part text, a retrieved reference and a real answer are this
project's own training data.
"""

from __future__ import annotations

import hashlib

import numpy as np
from tqdm import tqdm

from smoogpt import skeleton as sk
from smoogpt.memory.retrieval import PHASE_SEARCH, Retriever
from smoogpt.memory.store import PartMemory

# The pipeline's default clip (6 s) in tokens of 6 frames: a window is read on through its
# take up to this many tokens, so training lengths cover what generation asks for.
PAIR_TOKENS = 30
VAL_SHARE = 0.05        # takes whose records validate instead of train (by a hash of the id)


def is_val_take(take_id: str, share: float = VAL_SHARE) -> bool:
    """A stable, id-based choice of the validation takes (the same on every machine)."""
    digest = int(hashlib.sha256(take_id.encode()).hexdigest()[:8], 16)
    return digest / 0xFFFFFFFF < share


def _aligned_start(memory: PartMemory, retriever: Retriever, found, take: int, start: int, length: int) -> int:
    """The answer's first token in its take, moved by at most PHASE_SEARCH tokens to where its
    codes agree most often with the reference's (the same phase of the same kind of motion
    is the same code), or, where no shift shares a code, to where its left-foot contacts
    line up with the reference body's."""
    tokens = memory.take_tokens(take)
    total = len(tokens["root"])
    best, best_first = 0.0, None
    for shift in sorted(range(-PHASE_SEARCH, PHASE_SEARCH + 1), key=abs):
        first = start + shift
        if first < 0 or first + length > total:
            continue
        same = np.mean([np.mean(tokens[p][first:first + length] == found.tokens[p]) for p in sk.PART_NAMES])
        if same > best + 1e-9:
            best, best_first = float(same), first
    if best_first is None:
        shift = retriever._phase_shift(int(found.sources["root"]["window"]), _window_of(memory, take, start), length)
        best_first = start + shift
    return int(np.clip(best_first, 0, total - length))


def _window_of(memory: PartMemory, take: int, start: int) -> int:
    return int(np.flatnonzero((memory.window_take == take) & (memory.window_start == start))[0])


def edit_records(memory: PartMemory, retriever: Retriever, max_tokens: int = PAIR_TOKENS,
                 seed: int = 0, val_share: float = VAL_SHARE, progress: bool = True) -> list[dict]:
    """One "edit" corpus record per memory window whose six texts are all non-empty (see the
    module docstring). The retriever must read `memory`."""
    r = memory.frames_per_token
    records = []
    for w in tqdm(range(memory.num_windows), desc="edit pairs", unit="window", disable=not progress):
        take = int(memory.window_take[w])
        take_id = str(memory.take_ids[take])
        texts = {p: memory.window_text(w, p) for p in sk.PART_NAMES}
        if not all(texts.values()):
            continue
        total = int(memory.take_offsets[take + 1] - memory.take_offsets[take])
        start = int(memory.window_start[w])
        length = max(int(memory.window_length[w]), min(max_tokens, total - start))
        style = str(memory.take_styles[take])
        found = retriever.retrieve(texts, length, seed=seed + w, style=style, exclude_take=take_id)
        first = _aligned_start(memory, retriever, found, take, start, length)
        records.append({
            "task": "edit",
            "split": "val" if is_val_take(take_id, val_share) else "train",
            "parts": texts,
            "token_sources": {p: take_id for p in sk.PART_NAMES},
            "window": [first * r, (first + length) * r],
            "references": {p: [int(c) for c in found.tokens[p]] for p in sk.PART_NAMES},
            "meta": {"tokenizer": memory.tokenizer_fingerprint, "content": str(memory.take_contents[take]),
                     "style": style, "memory_window": w, "phase_shift": first - start,
                     "reference_takes": {p: found.sources[p]["take"] for p in sk.PART_NAMES}},
        })
    return records
