"""Clause-level composition of content and style part texts: the composer's training target.

    compose_parts(content_parts, style_parts)  → six composed part texts
    compose_part_text(part, content, style, content_travels) → one composed part text

The corpus pairs a neutral take's texts with a styled take's, but most styled takes of the
Bandai data are described with the same words as their neutral take ("upright", "normal
steps"), so a composer trained only on those pairs learns to copy the content (measured on
the second shipped model: "walks forward" + "old" came back as the plain walk). These rules
say what a conflict-free composition is in the describer's vocabulary, and the corpus adds
records whose target they write:

- the content decides *what* each part does (walks, stands, waves, bows, turns);
- the style decides *how*: pace, step length, knees, stance, lean, hunch, head, stiffness,
  sway and bounce, swing size and elbows; where both name the same quality the style wins;
- a part the content leaves idle (an arm hanging, an arm swinging with the steps) takes the
  style's pose or gesture (walk + aeroplane: arms out to the sides); a part the content
  uses for a gesture keeps it;
- the style never adds travel, turns, steps or kicks the content does not have, nor the
  qualities of stepping to a body that stands still (feet that cross over, stiff-legged
  swings, a stiff or rotating trunk), nor a walk's cadence, shuffle or drag to a run;
- a style read from a run (a motion's texts: the reference take of a style) gives a walking
  content none of its pace or steps (`style_for_gait`); a sideways walk's twist is the
  content's, the trunk's posture still the style's;
- a composed set stays under the word limit of a set a person reads (`fit_word_limit`).

Written by hand: no library composes clause-level body-part descriptions.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from smoogpt.skeleton import PART_NAMES
# The clause grammar is the describer's (smoogpt.text.clause_grammar); re-exported here for
# the many readers that split clauses through composition.
from smoogpt.text.clause_grammar import (NEUTRAL_PART_TEXT, SET_WORD_LIMIT, Clause, fit_word_limit,  # noqa: F401
                                         group_of as _group, split_clauses, word_count)

# Quality slots a style brings to each kind of content action.
_ROOT_STYLE_SLOTS = ("bounce", "sway", "stop_start", "pelvis")
_BACKBONE_QUALITY_SLOTS = ("side_lean", "chest", "head", "stiff", "rotation", "sway")
_ARM_QUALITY_SLOTS = ("amplitude", "elbow", "carry", "hand_height", "sync")
_LEG_WALK_SLOTS = ("knee", "stance", "shuffle", "toes", "drag", "limp", "knee_high")
_LEG_STAND_SLOTS = ("knee", "stance", "toes")

_PACE = re.compile(r"\s*(\bat an? (steady|even|moderate|slow|fast|quick|normal) pace|\bat full speed|"
                   r"\bvery (quickly|fast|slowly)|\bquickly|\bslowly|\bfast)\s*$")
# "very" is part of the grade: a style's "very short steps" is not its content's "short steps".
_LENGTH = re.compile(r"\b((?:very )?(?:short|normal|long|small|big)) (steps|strides)\b")
_DIRECTION = re.compile(r"\b(forward and to the (left|right)|diagonally forward to the (left|right)|"
                        r"backwards?|sideways to the (left|right)|to the (left|right)|forward|ahead)\b")
_LEG_PACE = re.compile(r"\b(quickly|slowly|quick|slow)\b")
_STEP_QUALITY = re.compile(r"\bcross|\bstiff\b")


# An action's tempo ("moves quickly" on the arm that punches, the leg that kicks, the back
# that bows): smoogpt.refine.tempo plays an action in place at it.
TEMPO_CLAUSE = {"quickly": "moves quickly", "slowly": "moves slowly"}
_TEMPO = re.compile(r"^moves (quickly|slowly)$")


def tempo_clause_of(part: str, text: str | None) -> str | None:
    """"quickly" / "slowly" when a (non-root) part's text has a tempo clause, else None."""
    if part == "root":
        return None
    for raw in re.split(r",\s*|;\s*", text or ""):
        match = _TEMPO.match(raw.strip().rstrip(".").strip())
        if match:
            return match.group(1)
    return None


def with_tempo_clause(text: str, word: str) -> str:
    """`text` with its tempo clause set to `word` ("quickly" | "slowly"), added at the end."""
    kept = [c.strip() for c in re.split(r",\s*", text or "") if c.strip() and not _TEMPO.match(c.strip())]
    return ", ".join(kept + [TEMPO_CLAUSE[word]])


def _first(clauses: list[Clause], *slots: str) -> Clause | None:
    return next((c for c in clauses if c.slot in slots), None)


def _all(clauses: list[Clause], *slots: str) -> list[Clause]:
    return [c for c in clauses if c.slot in slots]


def _has(clauses: list[Clause], *slots: str) -> bool:
    return any(c.slot in slots for c in clauses)


def _join(texts) -> str:
    seen, out = set(), []
    for t in texts:
        if t and t not in seen:
            seen.add(t)
            out.append(t)
    return ", ".join(out)


def _pace_of(text: str) -> str | None:
    """"slow", "fast", "normal" or None from a travel clause's pace phrase."""
    m = _PACE.search(text)
    if not m:
        return None
    words = m.group(1)
    if re.search(r"slow", words):
        return "slow"
    if re.search(r"fast|quick|full speed", words):
        return "fast"
    return "normal"


def _with_pace(travel: str, style_travel: str) -> str:
    """The content's travel clause at the style's pace (the style's own pace words)."""
    m = _PACE.search(style_travel)
    if not m or _pace_of(style_travel) == "normal":
        return travel
    return _PACE.sub("", travel).rstrip() + " " + m.group(1).strip()


def _compose_root(content: list[Clause], style: list[Clause]) -> str:
    travels = _all(content, "travel")
    out = []
    style_travel = _first(style, "travel")
    for c in content:
        if c.slot == "travel" and c is travels[0] and style_travel is not None:
            out.append(_with_pace(c.text, style_travel.text))
        elif c.slot in _ROOT_STYLE_SLOTS and _has(style, c.slot):
            continue   # the style's version of this quality replaces the content's
        else:
            out.append(c.text)
    moving = bool(travels)
    for c in style:
        if c.slot in ("sway", "pelvis") or (moving and c.slot in ("bounce", "stop_start")):
            out.append(c.text)
    return _join(out)


def _compose_backbone(content: list[Clause], style: list[Clause], content_travels: bool = True) -> str:
    if not content_travels:
        # Stiffness and shoulder rotation are how the trunk turns with the steps (the describer
        # grades them on travelling motions only): a body standing still has neither.
        style = [c for c in style if c.slot not in ("stiff", "rotation")]
    if _has(content, "twist") and not _has(content, "bow"):
        # A twist (a sideways walk's turned trunk) is what the back does, not how it is held:
        # the style's posture, chest, head and stiffness go with it (an old man walking to the
        # left still stoops); the style's own shoulder rotation would fight the twist.
        held = _compose_backbone([c for c in content if c.slot != "twist"],
                                 [c for c in style if c.slot != "rotation"], content_travels)
        return _join([held, *(c.text for c in _all(content, "twist"))])
    if _has(content, "bow", "twist"):
        # The content uses the back for an action: keep it, take only the head and stiffness.
        kept = [c.text for c in content if not (c.slot in ("head", "stiff") and _has(style, c.slot))]
        return _join(kept + [c.text for c in style if c.slot in ("head", "stiff")])
    if _has(style, "stiff", "rotation"):
        # Stiffness and shoulder rotation are one quality: the style's wins.
        content = [c for c in content if c.slot not in ("stiff", "rotation")]
    posture = _all(style, "posture")
    style_upright = all(re.search(r"upright|straightens", c.text) for c in posture)
    chosen = posture if posture and not style_upright else _all(content, "posture") or posture
    out = [c.text for c in chosen]
    for slot in _BACKBONE_QUALITY_SLOTS:
        source = _all(style, slot) or _all(content, slot)
        out += [c.text for c in source]
    if out and len(out) > 1 and out[0] in ("upright", "holds the torso upright", "keeps the back upright") \
            and _has(style, "chest") and any("hunched" in c.text or "rounded" in c.text for c in style):
        out = out[1:]   # "upright, hunched" contradicts itself
    out += [c.text for c in _all(content, "other")]
    return _join(out)


def _arm_kind(clauses: list[Clause]) -> str:
    if _has(clauses, "gesture"):
        return "gesture"
    if _has(clauses, "swing", "amplitude"):
        return "swing"   # "wide swing" alone is an arm swinging with the steps
    if _has(clauses, "still"):
        return "still"
    return "idle"


def _compose_arm(content: list[Clause], style: list[Clause], content_travels: bool) -> str:
    content_kind, style_kind = _arm_kind(content), _arm_kind(style)
    if content_kind == "gesture" or not style:
        return _join(c.text for c in content)
    if style_kind in ("gesture", "still") or (style_kind == "idle" and content_kind == "swing"):
        # The content leaves this arm free: the style's pose or gesture takes it.
        return _join(c.text for c in style)
    if style_kind == "swing" and content_kind != "swing" and not content_travels:
        style_kind = "idle"   # an arm does not swing "with the steps" of a body standing still
    base = _all(style, "swing") if style_kind == "swing" else _all(content, "swing", "idle", "still")
    out = [c.text for c in base]
    for slot in _ARM_QUALITY_SLOTS:
        if slot in ("amplitude", "sync") and not (content_kind == "swing" or style_kind == "swing"):
            continue
        out += [c.text for c in (_all(style, slot) or _all(content, slot))]
    return _join(out)


def _locomotion_clause(clause: str, length: str | None) -> str:
    """Re-say a walking/running clause with the given step length."""
    body = clause[5:] if clause.startswith("then ") else clause
    if re.search(r"\bon the spot\b", body):
        return clause   # steps without travel have no step length to re-say
    prefix = "then " if clause.startswith("then ") else ""
    verb = "runs" if re.search(r"\bruns\b", body) else "walks"
    direction = _DIRECTION.search(body)
    say = f"{verb} {direction.group(1)}" if direction and direction.group(1) not in ("forward", "ahead") else verb
    current = _LENGTH.search(body)
    length = length or (current.group(1) if current else None)
    if length:
        say += f" with {length} steps"
    return prefix + say


def _compose_leg(content: list[Clause], style: list[Clause]) -> str:
    if _has(content, "kick") or not style:
        return _join(c.text for c in content)
    if _has(content, "locomotion"):
        if any(re.search(r"\bruns\b", c.text) for c in _all(content, "locomotion")):
            # A run lifts its feet and its cadence is not graded (the describer grades a walk's):
            # the style's cadence, shuffling and dragging stay with its walks.
            style = [c for c in style if c.slot not in ("pace", "shuffle", "drag")]
        style_length = _first(style, "length", "locomotion")
        length = None
        if style_length is not None:
            m = _LENGTH.search(style_length.text)
            length = m.group(1) if m else None
        pace = _first(style, "pace")
        out = []
        done = False
        for c in content:
            if c.slot == "locomotion" and not done:
                out.append(_locomotion_clause(c.text, length))
                done = True
            elif c.slot == "length":
                if length is None:
                    out.append(c.text)
            elif c.slot == "pace" and pace is not None:
                continue
            elif c.slot in _LEG_WALK_SLOTS and _has(style, c.slot):
                continue
            else:
                out.append(c.text)
        if pace is not None:
            out.append(pace.text)
        out += [c.text for slot in _LEG_WALK_SLOTS for c in _all(style, slot)]
        return _join(out)
    # Standing (or anything else without steps): the style's knees, stance and toes only, and
    # not the qualities of a step ("feet cross over" is where the swinging foot lands, "legs
    # straight and stiff" how the swing bends the knee): a standing leg has neither.
    style = [c for c in style if not (c.slot in _LEG_STAND_SLOTS and _STEP_QUALITY.search(c.text))]
    out = [c.text for c in content if not (c.slot in _LEG_STAND_SLOTS and _has(style, c.slot))]
    out += [c.text for slot in _LEG_STAND_SLOTS for c in _all(style, slot)]
    return _join(out)


def compose_part_text(part: str, content: str, style: str, content_travels: bool = False) -> str:
    """One part's composed text (see the module docstring for the rules)."""
    c, s = split_clauses(part, content), split_clauses(part, style)
    group = _group(part)
    if not c:
        composed = _join(x.text for x in s)
    elif group == "root":
        composed = _compose_root(c, s)
    elif group == "backbone":
        composed = _compose_backbone(c, s, content_travels)
    elif group == "arm":
        composed = _compose_arm(c, s, content_travels)
    else:
        composed = _compose_leg(c, s)
    # Neither side said anything ("moves as the content needs" twice): keep the content's words.
    return composed or " ".join((content or style or NEUTRAL_PART_TEXT).split())


def travels(parts: dict) -> bool:
    """Whether the content moves through space (root travels or the legs step)."""
    root = split_clauses("root", parts.get("root", ""))
    legs = [split_clauses(p, parts.get(p, "")) for p in ("left_leg", "right_leg")]
    return _has(root, "travel") or any(_has(leg, "locomotion") for leg in legs)


def gait_of(parts: dict) -> str | None:
    """"stands" (the root stays in place), "runs", "walks" (steps or travel), or None."""
    if _has(split_clauses("root", parts.get("root", "")), "stay"):
        return "stands"
    steps = [c for p in ("left_leg", "right_leg") for c in split_clauses(p, parts.get(p, ""))
             if c.slot == "locomotion"]
    if any(re.search(r"\bruns\b", c.text) for c in steps):
        return "runs"
    return "walks" if steps or travels(parts) else None


_STEPS_ON_THE_SPOT = re.compile(r"\b(?:jogs|runs|marches|steps|walks) (?:on the spot|in place)\b")


def style_for_gait(style_parts: dict, content_parts: dict) -> dict[str, str]:
    """The style's part texts without the pace and steps of a run when the content walks. A
    style read from a motion (an upload, the motion protocols' reference take of another
    content) is that motion's texts, content included: a dash's "fast pace" and run steps say
    nothing of how the style walks (walk × angry from a dash was sped up until it read as
    normal). A lexicon entry never runs (its "walks with short steps" is how any gait of the
    content steps), so it comes back unchanged. (The arm action of a reference standing still
    stays: dropping it lost more motion-guided walks than it gained.)"""
    out = dict(style_parts)
    if any(_STEPS_ON_THE_SPOT.search(content_parts.get(p) or "") for p in ("root", "left_leg", "right_leg")):
        # Stepping on the spot is its feet leaving the ground in turn: a style's shuffle (the swing
        # foot kept low) planted both (jog or march on the spot x old: the feet no longer alternated).
        for leg in ("left_leg", "right_leg"):
            kept = [c.text for c in split_clauses(leg, out[leg]) if c.slot != "shuffle"]
            out[leg] = _join(kept) or NEUTRAL_PART_TEXT
    if not (gait_of(style_parts) == "runs" and gait_of(content_parts) == "walks"):
        return out
    drop = {"root": ("travel",), "left_leg": ("locomotion", "pace"), "right_leg": ("locomotion", "pace")}
    for part, slots in drop.items():
        kept = [c.text for c in split_clauses(part, style_parts[part]) if c.slot not in slots]
        out[part] = _join(kept) or NEUTRAL_PART_TEXT
    return out


def style_clauses(composed: dict, content_parts: dict, style_parts: dict) -> dict[str, tuple[str, ...]]:
    """Per part, the composed clauses the style brought: those the style's texts say, and those
    the composition wrote anew (the content's walk re-said with the style's step length, its
    travel at the style's pace). The rest are the content's words, and its qualities (a "moderate
    swing" the neutral take of the content template had) are not what the user asked for: retrieval
    weighs the style's clauses above them (smoogpt.memory.retrieval, `emphasis`)."""
    out = {}
    for p in PART_NAMES:
        said = {c.text for c in split_clauses(p, style_parts.get(p) or "")}
        content = {c.text for c in split_clauses(p, content_parts.get(p) or "")}
        out[p] = tuple(c.text for c in split_clauses(p, composed.get(p) or "") if c.text in said or c.text not in content)
    return out


def compose_parts(content_parts: dict, style_parts: dict) -> dict[str, str]:
    """Six composed part texts from six content and six style part texts."""
    missing = [p for p in PART_NAMES if p not in content_parts or p not in style_parts]
    if missing:
        raise ValueError(f"content and style need all six parts; missing {missing}")
    style_parts = style_for_gait(style_parts, content_parts)
    moving = travels(content_parts)
    return fit_word_limit({p: compose_part_text(p, content_parts[p], style_parts[p], moving) for p in PART_NAMES})


__all__ = ["Clause", "split_clauses", "compose_part_text", "compose_parts", "fit_word_limit", "gait_of",
           "style_clauses", "style_for_gait", "travels", "word_count"]
