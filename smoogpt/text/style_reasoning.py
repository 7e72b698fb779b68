"""Free style text read phrase by phrase: named styles and body-part phrases → part texts.

    read = read_style_phrases("proudly, with the chin up", pipeline.ground_style, lexicon)
    read.parts        # Proud's six part texts with the backbone's head clause set to "head up"
    read.grounded_to  # "Proud" (the retrieval's style prior)
    read.understanding["note"]

Why: a style text that is not one lexicon name is grounded as a whole by the sentence
encoder, and "proudly, with the chin up" lands at 0.57 from Proud, under the score at which
the lexicon answers; the language model then wrote "head slightly down" for it. A person
reads it as two statements: "proudly" names a style, "with the chin up" says what the head
does. So the text is split into phrases (commas, "and", "with", "while", "but"); a phrase
that states a body-part quality the describer has a clause for ("chin up" → backbone "head
up", "arms folded" → both arms "folded across the chest", "long strides" → both legs "walks
with long steps") gives that clause, on the side the phrase names; what is left of a phrase
is grounded on its own and names a style where it matches a name exactly or scores 0.7
(`PHRASE_STYLE_SCORE`).
The named styles' part texts are merged (the first named keeps a clause slot, the others
fill the slots it leaves open), where no phrase names one the whole text's nearest style at
that score is the base, and the stated clauses are written over the clause slot they fill
(`smoogpt.text.composition`'s grammar): the text said it, so it wins, unless the base
already says the same more precisely ("bent over" on BentForward's "leans forward strongly
(about 45 degrees)" keeps the 45). A negated phrase ("not hunched") states nothing.

Only when a text gives at least one body-part clause or names two styles does this answer;
otherwise (and for a text of more than 12 phrases) the caller grounds the whole text as before. Written by hand: no library maps
body-part phrases onto the describer's clause vocabulary.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Callable

from smoogpt.skeleton import PART_NAMES
from smoogpt.text.composition import split_clauses
from smoogpt.text.lexicon import NEUTRAL_PART_TEXT, normalise_phrase

_POSSESSIVE = r"(?:the|his|her|their|its|one's)"

# (pattern, {part group: clause}); groups: root, backbone, arms, legs. First match per row;
# every row is tried on every phrase. The clauses are the describer's own words.
BODY_PHRASES: tuple[tuple[str, dict[str, str]], ...] = (
    # root
    (r"\b(?:no|without(?: any)?) bounc(?:e|ing)\b|\bsmooth(?:ly)?\b|\bglid(?:es|ing)\b", {"root": "no bounce"}),
    (r"\bbounc(?:y|ing|es)\b|\bspring(?:y|ing)\b|\bbobbing\b", {"root": "clear bounce"}),
    (r"\bsway(?:s|ing)?\b|\bwobbl(?:y|es|ing)\b|\bstaggering\b|\bswaying\b", {"root": "sways side to side"}),
    (r"\bslow(?:ly)?\b|\bsluggish(?:ly)?\b|\bleisurely\b|\bunhurried(?:ly)?\b",
     {"root": "moves slowly", "legs": "steps slowly"}),
    (r"\bquick(?:ly)?\b|\bfast\b|\bhurried(?:ly)?\b|\bbrisk(?:ly)?\b|\bin a (?:hurry|rush)\b|\bhastily\b",
     {"root": "moves quickly", "legs": "steps quickly"}),
    (r"\bcrouch(?:ed|es|ing)?\b|\blow to the ground\b|\bsquatting\b", {"root": "pelvis held low", "legs": "knee bent"}),
    # backbone
    (r"\bchin (?:up|high|raised|lifted)\b|\bhead (?:held )?(?:up|high)\b|\blooking up\b|\bnose in the air\b",
     {"backbone": "head up"}),
    (r"\bchin (?:down|tucked(?: in)?)\b|\bhead (?:held )?(?:down|low|bowed|hanging)\b|\bhanging (?:the |his |her |their )?head\b"
     r"|\blooking (?:down|at the (?:ground|floor))\b|\beyes (?:down|on the (?:ground|floor))\b", {"backbone": "head down"}),
    (r"\bchest (?:out|up|lifted|raised|puffed(?: out)?|forward)\b|\bpuffed[- ](?:up|out) chest\b|\bshoulders back\b",
     {"backbone": "chest lifted"}),
    (r"\bhunch(?:ed|es|ing)?\b|\bhunchback(?:ed)?\b|\bstoop(?:ed|s|ing)?\b|\bslouch(?:ed|es|ing)?\b|\brounded back\b",
     {"backbone": "hunched"}),
    (r"\bstraight back\b|\bback (?:held )?straight\b|\bupright\b|\b(?:standing|stands|walking|walks) tall\b|\berect\b",
     {"backbone": "upright"}),
    (r"\bbent (?:forward|over|double)\b|\bbending (?:forward|over)\b|\bdoubled over\b",
     {"backbone": "leans forward strongly (about 30 degrees)"}),
    (r"\blean(?:s|ing)? forward\b|\bforward lean\b|\bleaning into\b", {"backbone": "leans forward slightly"}),
    (r"\blean(?:s|ing)? back(?:ward|wards)?\b|\bleaning away\b", {"backbone": "leans back slightly"}),
    (r"\bstiff (?:back|torso|upper body|body|spine)\b|\brigid(?:ly)?\b|\bstiffly\b", {"backbone": "stiff"}),
    # arms
    (rf"\barms? (?:folded|crossed)\b|\b(?:folded|crossed) arms\b|\bfold(?:s|ing)? {_POSSESSIVE} arms\b"
     rf"|\bcross(?:es|ing)? {_POSSESSIVE} arms\b", {"arms": "folded across the chest"}),
    (rf"\bhands? on {_POSSESSIVE} hips?\b|\bakimbo\b", {"arms": "hand on the hip"}),
    (rf"\bhands? in {_POSSESSIVE} pockets?\b", {"arms": "hand in the pocket"}),
    (rf"\b(?:hands?|arms?) (?:held |clasped |kept )?behind {_POSSESSIVE} back\b", {"arms": "held behind the back"}),
    (r"\b(?:arms?|hands?) (?:stretched |held |reaching |extended |out |raised )?(?:out )?(?:forward|in front|ahead)\b",
     {"arms": "extended forward, hand at chest height"}),
    (r"\b(?:arms?|hands?) (?:stretched |held |spread |extended |out )?(?:out )?(?:to the sides?|wide|sideways)\b"
     r"|\barms? spread\b|\barms? (?:out )?like wings\b", {"arms": "extended to the side, hand at shoulder height"}),
    (rf"\b(?:arms?|hands?) (?:raised|up|held up|held high|high|overhead|in the air|above {_POSSESSIVE} head)\b"
     rf"|\braising {_POSSESSIVE} (?:arms?|hands?)\b", {"arms": "raised above the head"}),
    (rf"\b(?:swinging|swings?) {_POSSESSIVE}? ?arms? (?:wide(?:ly)?|a lot|big|high|vigorously)\b"
     r"|\barms? swinging (?:wide(?:ly)?|a lot|big|high|vigorously)\b|\bbig arm swings?\b", {"arms": "very wide swing"}),
    (rf"\barms? (?:swinging|swing)\b|\bswinging {_POSSESSIVE}? ?arms?\b", {"arms": "wide swing"}),
    (r"\b(?:arms?|hands?) (?:held |kept )?(?:still|motionless|not moving)\b|\bstiff arms?\b", {"arms": "held still"}),
    (r"\barms? (?:hanging|dangling|limp|loose)\b|\b(?:limp|dangling|loose) arms?\b", {"arms": "hangs relaxed at the side"}),
    # legs
    (r"\b(?:long|big|large|wide) (?:steps|strides|paces)\b|\bstrid(?:es|ing)\b", {"legs": "walks with long steps"}),
    (r"\b(?:short|small|tiny|little|mincing) (?:steps|strides|paces)\b|\bmincing\b", {"legs": "walks with short steps"}),
    (rf"\btip-?toes?\b|\btip-?toeing\b|\bon {_POSSESSIVE} toes\b", {"legs": "on the toes"}),
    (r"\bstiff[- ]legged\b|\b(?:legs?|knees?) (?:held )?(?:straight|stiff|locked)\b|\b(?:straight|stiff|locked) (?:legs?|knees?)\b",
     {"legs": "legs straight and stiff"}),
    (rf"\bknees? (?:deeply )?bent\b|\bbent knees?\b|\bbending {_POSSESSIVE} knees\b", {"legs": "knee bent"}),
    (rf"\bshuffl(?:e|es|ing)\b|\bdrag(?:s|ging)? {_POSSESSIVE} feet\b", {"legs": "shuffles"}),
    (r"\bwide stance\b|\b(?:legs|feet) (?:wide |far )?apart\b|\bwide[- ]legged\b|\bbow[- ]legged\b", {"legs": "wide stance"}),
    (rf"\bhigh knees\b|\bknees? (?:up )?high\b|\blift(?:s|ing)? {_POSSESSIVE} knees\b", {"legs": "lifts the knee high"}),
    (r"\bnarrow stance\b|\bfeet close together\b", {"legs": "narrow stance"}),
)
_COMPILED = tuple((re.compile(pattern, re.IGNORECASE), clauses) for pattern, clauses in BODY_PHRASES)
_PHRASE_SPLIT = re.compile(r"\s*(?:[,;]|\band\b|\bwith\b|\bwhile\b|\bwhilst\b|\bbut\b)\s*", re.IGNORECASE)
# A negation before a match in its phrase ("not hunched", "without swinging the arms") states nothing.
_NEGATION = re.compile(r"\b(?:not|no|never|without|nor)\b|n't\b", re.IGNORECASE)
_FILLER = frozenset("a an the like as if in on of his her their its one s way manner style person someone "
                    "somebody man woman walking moving very quite bit little both left right arm arms hand hands leg legs foot "
                    "feet head back chest knee knees body".split())
_INTENSIFIERS = frozenset("very slightly strongly a bit quite about degrees".split())
# A phrase names a style on its own only when this close (or exact): a phrase is shorter than
# a text and lands near something more easily ("its arms stretched out" is 0.63 from Flapping).
PHRASE_STYLE_SCORE = 0.7
# Each phrase costs a sentence-encoder call; a text of more phrases is grounded whole.
MAX_PHRASES = 12
_SIDE = re.compile(r"\b(left|right)\b", re.IGNORECASE)
# A stated arm pose replaces what the base arm did; a stated swing replaces its pose.
_ARM_POSE_SLOTS = frozenset({"gesture", "swing", "amplitude", "idle", "hand_height", "carry", "still"})
_ARM_SWING_SLOTS = frozenset({"gesture", "idle", "still", "hand_height"})


@dataclass(frozen=True)
class StatedClause:
    phrase: str
    parts: tuple[str, ...]
    clause: str

    def to_json(self) -> dict:
        return {"phrase": self.phrase, "parts": list(self.parts), "clause": self.clause}


@dataclass(frozen=True)
class StyleReading:
    parts: dict[str, str]
    grounded_to: str | None
    styles: tuple[tuple[str, str, float], ...]      # (phrase, style name, score)
    stated: tuple[StatedClause, ...]
    understanding: dict = field(default_factory=dict)


def _parts_of(group: str, phrase: str) -> tuple[str, ...]:
    if group in ("root", "backbone"):
        return (group,)
    kind = "arm" if group == "arms" else "leg"
    sides = {side.lower() for side in _SIDE.findall(phrase)}
    if len(sides) == 1 and kind == "arm":        # "left hand on the hip"; gaits stay two-legged
        return (f"{sides.pop()}_{kind}",)
    return (f"left_{kind}", f"right_{kind}")


def stated_clauses(phrase: str) -> tuple[list[StatedClause], str]:
    """The body-part clauses one phrase states, and what is left of it after their words."""
    found, spans = [], []
    for pattern, clauses in _COMPILED:
        match = pattern.search(phrase)
        if match is None or any(s <= match.start() < e for s, e in spans):
            continue
        spans.append(match.span())
        if "no bounce" not in clauses.values() and _NEGATION.search(phrase[:match.start()]):
            continue
        for group, clause in clauses.items():
            found.append(StatedClause(phrase, _parts_of(group, phrase), clause))
    rest = phrase
    for start, end in sorted(spans, reverse=True):
        rest = rest[:start] + " " + rest[end:]
    return found, rest


def _has_words(text: str) -> bool:
    return any(len(w) > 2 and w not in _FILLER for w in normalise_phrase(text).split())


def _words(clause: str) -> set[str]:
    return {w for w in re.sub(r"\(.*?\)", " ", clause).split() if w not in _INTENSIFIERS and not w.isdigit()}


def _merge(entries_parts: list[dict[str, str]]) -> dict[str, list[str]]:
    merged = {p: [] for p in PART_NAMES}
    for parts in entries_parts:
        for part in PART_NAMES:
            taken = {c.slot for c in split_clauses(part, ", ".join(merged[part]))}
            for clause in split_clauses(part, parts.get(part, NEUTRAL_PART_TEXT)):
                if clause.slot not in taken:
                    merged[part].append(clause.text)
    return merged


def _write(clauses: list[str], part: str, stated: str) -> list[str]:
    """`clauses` of `part` with the stated clause(s) written over the slots they fill."""
    new = split_clauses(part, stated)
    new_slots = {c.slot for c in new}
    drop = set(new_slots)
    if part.endswith("_arm"):
        if "gesture" in new_slots:
            drop |= _ARM_POSE_SLOTS
        if new_slots & {"amplitude", "swing"}:
            drop |= _ARM_SWING_SLOTS
    old = split_clauses(part, ", ".join(clauses))
    same = [c for c in old if c.slot in new_slots
            and all(_words(n.text) <= _words(c.text) for n in new if n.slot == c.slot)]
    if same and len(same) == len([c for c in old if c.slot in new_slots]) and len(new) == 1:
        return clauses                     # the base already says it, more precisely
    kept = [c.text for c in old if c.slot not in drop]
    return kept + [c.text for c in new]


def read_style_phrases(text: str, ground: Callable, lexicon, answer_score: float) -> StyleReading | None:
    """Read a style text phrase by phrase (see the module docstring), or None where it
    states no body-part clause and names fewer than two styles (ground it whole instead).
    `ground(text)` → GroundingResult; `lexicon`: the style lexicon (`.get(name).parts`)."""
    stated: list[StatedClause] = []
    named: list[tuple[str, str, float]] = []
    phrases = [p for p in _PHRASE_SPLIT.split(text.strip()) if p and p.strip()]
    if len(phrases) > MAX_PHRASES:
        return None
    for phrase in phrases:
        found, rest = stated_clauses(phrase)
        stated += found
        if not _has_words(rest):
            continue
        result = ground(rest.strip())
        if result is not None and result.known and (result.exact or result.best_score >= max(answer_score,
                                                                                               PHRASE_STYLE_SCORE)):
            if result.best not in {n for _, n, _ in named}:
                named.append((rest.strip(), result.best, round(float(result.best_score), 4)))
    if not stated and len(named) < 2:
        return None
    if not named:
        whole = ground(text)
        if whole is not None and whole.known and (whole.exact or whole.best_score >= answer_score):
            named.append((text.strip(), whole.best, round(float(whole.best_score), 4)))
    merged = _merge([dict(lexicon.get(name).parts) for _, name, _ in named])
    for claim in stated:
        for part in claim.parts:
            merged[part] = _write(merged[part], part, claim.clause)
    parts = {p: ", ".join(merged[p]) if merged[p] else NEUTRAL_PART_TEXT for p in PART_NAMES}
    pieces = [f"“{phrase}” → lexicon style {name}" for phrase, name, _ in named]
    pieces += [f"“{c.phrase}” → {', '.join(p.replace('_', ' ') for p in c.parts)} “{c.clause}”" for c in stated]
    note = ("Read phrase by phrase (no lexicon style matched the whole text well enough): "
            + "; ".join(pieces) + ". Parts no phrase speaks of move as the content needs."
            if not named else
            "Read phrase by phrase: " + "; ".join(pieces) + ". The stated body-part clauses are written over the "
            "style's texts.")
    understanding = {"method": "phrases", "note": note, "styles": [list(n) for n in named],
                     "stated": [c.to_json() for c in stated]}
    return StyleReading(parts, named[0][1] if named else None, tuple(named), tuple(stated), understanding)
