"""Style lexicon entries written from the describer's own texts of a style's real takes.

    parts = modal_style_parts(texts)           # texts: [{part: text}] of one style's walks
    share = clause_agreement(parts, texts)      # how often those clauses hold on the takes

A lexicon clause has a measurable meaning only if the describer writes it for real takes
of that style. For a seen style, each part keeps, per quality slot of the composition
grammar, the clause the describer writes most often for its `train` walks (compared by
graded words, so "moves forward at a moderate pace" and "moves backward at a moderate
pace" are one pace), if at least `min_support` of the takes have it. Content slots (where
the body goes, turns, stops, kicks, bows) are the content's business and never taken.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from typing import Sequence

from smoogpt.skeleton import PART_NAMES
from smoogpt.text.clause_values import value_words
from smoogpt.text.composition import split_clauses
from smoogpt.text.lexicon import NEUTRAL_PART_TEXT

MIN_SUPPORT = 0.6
# A seen style's entry claims as much as holds: the lowest support of SUPPORTS whose
# clauses agree with the describer on at least AGREEMENT_TARGET of (clause, take) pairs.
SUPPORTS = (0.6, 0.65, 0.7, 0.75, 0.8)
AGREEMENT_TARGET = 0.8
# Per part group, the quality slots a style may claim, in the order they are written.
STYLE_SLOTS = {
    "root": ("travel", "bounce", "sway", "pelvis"),
    "backbone": ("posture", "chest", "head", "side_lean", "stiff", "rotation", "sway"),
    "arm": ("gesture", "swing", "idle", "amplitude", "elbow", "carry", "hand_height", "still"),
    "leg": ("locomotion", "pace", "knee", "stance", "shuffle", "drag", "toes"),
}
_CONTENT_WORDS = frozenset({"left", "right", "forward", "backward", "back"})
_DIRECTION = ("forward and to the left", "forward and to the right", "backward and to the left",
              "backward and to the right", "to the left", "to the right", "backward", "forward")


def _group(part: str) -> str:
    return "arm" if part.endswith("_arm") else "leg" if part.endswith("_leg") else part


def clause_key(clause: str) -> frozenset[str]:
    """A clause's graded words without the content's direction and side words."""
    return value_words(clause) - _CONTENT_WORDS


def _style_wording(slot: str, text: str) -> str:
    """A take's clause as a style says it: pace without the direction ("moves at a
    moderate pace"), steps without where they go ("walks with short steps")."""
    if slot in ("travel", "locomotion"):
        for direction in _DIRECTION:
            text = text.replace(f" {direction} ", " ").replace(f" {direction},", ",")
        text = text.replace("then ", "")
    return " ".join(text.split())


def _modal_part(part: str, texts: Sequence[str], min_support: float) -> str:
    slots = STYLE_SLOTS[_group(part)]
    votes: dict[str, Counter] = defaultdict(Counter)
    wording: dict[tuple[str, frozenset], Counter] = defaultdict(Counter)
    for text in texts:
        seen = set()
        for clause in split_clauses(part, text):
            if clause.slot not in slots or clause.slot in seen:
                continue
            if clause.slot == "travel" and not any(w in clause.text for w in ("pace", "quickly", "slowly", "fast")):
                continue
            if clause.slot == "locomotion" and "steps" not in clause.text and "strides" not in clause.text:
                continue
            seen.add(clause.slot)
            key = clause_key(clause.text)
            votes[clause.slot][key] += 1
            wording[(clause.slot, key)][_style_wording(clause.slot, clause.text)] += 1
    kept = []
    for slot in slots:
        if votes[slot]:
            key, count = votes[slot].most_common(1)[0]
            if count / len(texts) >= min_support:
                kept.append(wording[(slot, key)].most_common(1)[0][0])
    return ", ".join(kept) if kept else NEUTRAL_PART_TEXT


def modal_style_parts(texts: Sequence[dict[str, str]], min_support: float = MIN_SUPPORT) -> dict[str, str]:
    """Six part texts: per part and style slot the most frequent clause of `texts` (one
    dict of part texts per take), kept where it is in at least `min_support` of them.

    The two arms (and the two legs) vote together, the right side's texts mirrored, so a
    style's left and right texts are mirror images."""
    from smoogpt.text.describer import swap_sides

    if not texts:
        raise ValueError("modal_style_parts needs the texts of at least one take")
    parts = {p: _modal_part(p, [t[p] for t in texts], min_support) for p in ("root", "backbone")}
    for limb in ("arm", "leg"):
        pooled = [t[f"left_{limb}"] for t in texts] + [swap_sides(t[f"right_{limb}"]) for t in texts]
        left = _modal_part(f"left_{limb}", pooled, min_support)
        parts[f"left_{limb}"], parts[f"right_{limb}"] = left, swap_sides(left)
    return {p: parts[p] for p in PART_NAMES}


def clause_agreement(parts: dict[str, str], texts: Sequence[dict[str, str]]) -> float | None:
    """Share of (clause of `parts`, take) pairs where the take's text of that part has a
    clause of the same slot and the same graded words (None when `parts` claims nothing)."""
    hits = total = 0
    for part in PART_NAMES:
        for clause in split_clauses(part, parts[part]):
            want = clause_key(clause.text)
            for take in texts:
                hits += any(c.slot == clause.slot and clause_key(c.text) == want
                            for c in split_clauses(part, take[part]))
                total += 1
    return hits / total if total else None


# Contents every style of a dataset walks (dataset 1: four directions, dataset 2: straight and turning).
WALK_CONTENTS: dict[int, tuple[str, ...]] = {1: ("walk", "walk-back", "walk-left", "walk-right"),
                                             2: ("walk", "walk-turn-left", "walk-turn-right")}


def style_walk_texts(takes: Sequence, split: str = "train") -> dict[str, list[dict[str, str]]]:
    """{style: canonical part texts of its `split` walks} for every style that has some."""
    from smoogpt.text.describer import describe

    out: dict[str, list[dict[str, str]]] = defaultdict(list)
    for take in takes:
        if take.split == split and take.content in WALK_CONTENTS.get(take.dataset, ()):
            out[take.style].append(describe(take.joints, canonical=True, max_words=None)["parts"])
    return dict(out)


def agreeing_style_parts(texts: Sequence[dict[str, str]]) -> tuple[dict[str, str], float, float]:
    """(parts, support, agreement): `modal_style_parts` at the lowest of SUPPORTS whose
    clauses agree with `texts` on at least AGREEMENT_TARGET (else at the highest)."""
    for support in SUPPORTS:
        parts = modal_style_parts(texts, support)
        agreement = clause_agreement(parts, texts) or 0.0
        if agreement >= AGREEMENT_TARGET:
            break
    return parts, support, agreement


def calibrate_lexicon_file(path, takes: Sequence) -> dict[str, dict]:
    """Rewrite, in the styles.json at `path`, the part texts of every style with train
    walks in `takes` (held-out styles are never among them) by `agreeing_style_parts`;
    the file is validated by loading it before it is replaced. Returns {style: {"takes",
    "support", "agreement"}} of the rewritten entries."""
    import json
    import os
    from pathlib import Path

    from smoogpt.data import HELDOUT_STYLES
    from smoogpt.text.lexicon import load_style_lexicon

    path = Path(path)
    document = json.loads(path.read_text())
    texts = style_walk_texts(takes)
    changed = {}
    for entry in document["styles"]:
        name = entry["name"].lower()   # merged labels keep 100STYLE's capitals ("Angry")
        if name in texts and name not in HELDOUT_STYLES:
            entry["parts"], support, agreement = agreeing_style_parts(texts[name])
            changed[entry["name"]] = {"takes": len(texts[name]), "support": support, "agreement": agreement}
    staged = path.with_suffix(".json.tmp")
    staged.write_text(json.dumps(document, indent=2, ensure_ascii=False) + "\n")
    try:
        load_style_lexicon(staged)
    except Exception:
        staged.unlink()
        raise
    os.replace(staged, path)
    return changed
