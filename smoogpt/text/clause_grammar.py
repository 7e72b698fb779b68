"""The describer's clause grammar: which slot each clause of a part text fills, how many
words a six-text set a person reads may have, and how a set is cut to that limit.

    split_clauses("left_arm", "wide swing, elbow bent")  # [Clause(text, slot="amplitude"), ...]
    fit_word_limit(parts)                                # six texts under SET_WORD_LIMIT words

The describer writes in this grammar; composition, the lexicon, calibration and the
constraints read it, so it sits below all of them (no import circle: the describer never
imports the modules that read its words).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from smoogpt.skeleton import MIRROR_PARTS, PART_NAMES

# A six-text set a person reads and edits stays under this many words (issue 16); the
# least important clauses go first (fit_word_limit).
SET_WORD_LIMIT = 60
# What a lexicon style writes for a part it leaves to the content.
NEUTRAL_PART_TEXT = "moves as the content needs"
_SIDE_WORD = re.compile(r"\b(left|right)\b")


def swap_sides(text: str) -> str:
    """Swap the words "left" and "right" (what mirroring a motion does to its texts)."""
    return _SIDE_WORD.sub(lambda m: "right" if m.group(1) == "left" else "left", text)


# --- clause grammar ----------------------------------------------------------------------
# (slot, pattern) in priority order per part group; the first matching pattern names the
# clause's slot. "action" slots carry what the part does; the others are qualities.
_ROOT_SLOTS = (
    ("stop_start", r"stopping|stops and starts"),
    ("bounce", r"\bbounces\b|\bbobs\b|\bbounce\b"),
    ("sway", r"\bsways?\b|\brocks\b"),
    ("turn", r"\bturns\b|\bspins\b|\bin a (?:full )?circle\b|\bcurves\b"),
    ("hop", r"\bhops\b|\bjumps\b"),
    ("pelvis", r"\bpelvis\b|\bcrouch"),
    ("stay", r"stays in|remains in|does not leave|in one spot|shifting its feet|stays still|stands|\bon the spot\b"),
    ("travel", r"\b(moves|goes|travels|walks|runs|takes a small step|shifts a little|steps)\b"),
)
_BACKBONE_SLOTS = (
    ("bow", r"\bbows?\b|\bbends forward into\b"),
    ("twist", r"turns the shoulders|\btwists\b"),
    ("head", r"\bhead\b|\blooks (up|down)\b"),
    ("chest", r"\bhunched\b|rounded back|\bchest\b"),
    ("stiff", r"\bstiff\b|no rotation|does not rotate"),
    ("rotation", r"shoulders (rotate|turn with)"),
    ("sway", r"\bsways\b|\brocks\b|\bwiggles\b"),
    ("side_lean", r"leans to the (left|right)|tilts to the (left|right)"),
    ("posture", r"upright|\bleans\b|straightens|\bbent forward\b|\bcrouch"),
)
_ARM_SLOTS = (
    ("sync", r"in sync with|together with|in turn with|alternating with"),
    ("amplitude", r"\b(wide|small|moderate|large|big) swing\b"),
    ("elbow", r"\belbow\b|arm straight|\bstraight arm\b"),
    ("hand_height", r"^(the )?hand (held )?at \w+ height$"),
    ("still", r"held still|does not move"),
    ("carry", r"^arm (held|kept) (close|out)"),
    ("swing", r"\bswings?\b"),
    ("idle", r"\bhangs\b|rests at the side|\bby the side\b|at the side$"),
    ("gesture", r"."),   # anything else an arm does is a gesture (raise, wave, punch, hold, hip)
)
_LEG_SLOTS = (
    ("knee_high", r"knee high"),
    ("knee", r"\bknees?( slightly)? bent\b|\blegs? flexed\b|\bknees? straight\b|\blegs? straight\b|\bknee soft\b"),
    ("stance", r"\bstance\b(?! on this leg)|feet cross|feet set wide|wide apart|\bcross(es)? over\b"),
    ("limp", r"\blimps\b|short stance on this leg"),
    ("shuffle", r"\bshuffles\b"),
    ("toes", r"\btoes\b|\bheels\b"),
    ("drag", r"\bdrags\b"),
    ("pace", r"^(steps|walks) (quickly|slowly)$|^(quick|slow) steps$"),
    ("length", r"^(taking|takes|with) (short|normal|long|small|big) (steps|strides)$"),
    ("kick", r"\bkicks?\b|^(?:high|low)$|\bhops\b|\bjumps\b"),
    ("stand", r"\bstands\b|stays planted|stays still"),
    ("locomotion", r"\b(walks|runs|jogs|takes|taking|steps|marches|skips)\b"),
)
_GROUP_SLOTS = {"root": _ROOT_SLOTS, "backbone": _BACKBONE_SLOTS, "arm": _ARM_SLOTS, "leg": _LEG_SLOTS}


@dataclass(frozen=True)
class Clause:
    text: str
    slot: str


def group_of(part: str) -> str:
    """"root", "backbone", "arm" or "leg"."""
    return "arm" if part.endswith("_arm") else "leg" if part.endswith("_leg") else part


def split_clauses(part: str, text: str) -> list[Clause]:
    """A part text's comma-separated clauses, each with the slot it fills."""
    if part not in PART_NAMES:
        raise ValueError(f"unknown part {part!r}; parts are {list(PART_NAMES)}")
    slots = _GROUP_SLOTS[group_of(part)]
    if (text or "").strip().rstrip(".") == NEUTRAL_PART_TEXT:
        return []   # a lexicon style that leaves this part to the content
    out = []
    for raw in re.split(r",\s*|;\s*", text or ""):
        clause = raw.strip().rstrip(".").strip()
        if not clause:
            continue
        body = clause[5:] if clause.startswith("then ") else clause
        slot = next((name for name, pattern in slots if re.search(pattern, body)), "other")
        out.append(Clause(clause, slot))
    return out


def word_count(parts: dict) -> int:
    """Words in a six-text set, as a person reads it."""
    return sum(len((parts.get(p) or "").split()) for p in PART_NAMES)


# What a part does (travel, turns, gestures, kicks, bows): kept while any quality can go.
_ACTION_SLOTS = frozenset({"travel", "stay", "turn", "hop", "bow", "twist", "gesture", "kick", "stand",
                           "locomotion"})


_EVENT = re.compile(r"^(?:then )?(?:punches|kicks)\b")


def _clause_groups(part: str, text: str) -> list[Clause]:
    # A "then …" clause continues the one before it (a path, a turn sequence): never cut apart.
    groups: list[Clause] = []
    for clause in split_clauses(part, text):
        if clause.text.startswith("then ") and groups:
            groups[-1] = Clause(f"{groups[-1].text}, {clause.text}", groups[-1].slot)
        else:
            groups.append(clause)
    return groups


def fit_word_limit(parts: dict, limit: int = SET_WORD_LIMIT) -> dict[str, str]:
    """The six texts with their least important clauses dropped until the set has fewer than
    `limit` words.

    Qualities go before actions (what a part does: travel, turns, gestures, kicks), and within
    those the last clause of the wordiest part first: the describer writes a part's clearest
    qualities first, and composition keeps the content's action first. No part loses its first
    clause. Where the mirror part ends its droppable clauses with the mirrored clause, both
    go, so a symmetric set stays symmetric. A set already under the limit comes back unchanged."""
    if word_count(parts) < limit:
        return {**parts}
    groups = {p: _clause_groups(p, parts.get(p) or "") for p in PART_NAMES}
    trimmed: set[str] = set()

    def words(part: str) -> int:
        return sum(len(g.text.split()) for g in groups[part])

    def last_droppable(part: str, actions: bool) -> int | None:
        later = [i for i in range(1, len(groups[part])) if actions or groups[part][i].slot not in _ACTION_SLOTS]
        # Among actions, an event (a punch, a kick) goes last: it is what the content is
        # (a whole boxing take's arms kept "raises the hand ... several times" and lost the punches).
        later.sort(key=lambda i: _EVENT.search(groups[part][i].text) is None)
        return later[-1] if later else None

    while sum(words(p) for p in PART_NAMES) >= limit:
        for actions in (False, True):
            droppable = [p for p in PART_NAMES if last_droppable(p, actions) is not None]
            if droppable:
                break
        else:
            break
        part = max(droppable, key=lambda p: (words(p), -PART_NAMES.index(p)))
        dropped = groups[part].pop(last_droppable(part, actions))
        trimmed.add(part)
        twin = MIRROR_PARTS[part]
        index = last_droppable(twin, actions) if twin != part else None
        if index is not None and groups[twin][index].text == swap_sides(dropped.text):
            groups[twin].pop(index)
            trimmed.add(twin)
    return {**parts, **{p: ", ".join(g.text for g in groups[p]) for p in trimmed}}


__all__ = ["Clause", "NEUTRAL_PART_TEXT", "SET_WORD_LIMIT", "fit_word_limit", "group_of", "split_clauses", "swap_sides",
           "word_count"]
