"""Content reasoning grounded in real takes: a content sentence → six part texts that say
what the sentence says.

    reasoner = ContentReasoner(load_content_templates(), content_grounder, unknown_grounder)
    answer = reasoner.reason("a person walks backward slowly")
    answer.parts            # six part texts, or None: the caller's language model answers
    answer.understanding    # Understanding: how the sentence was read (shown in the app, parts.json)

Why: the shipped language model, trained here for ~1.5k steps, wrote "moves ahead at a
fast pace" for "a person walks backward" and "turns to the right" for "turns left"
(content checks 0.64-0.79 in docs/lm.md). Everything the data covers has a real answer:
what the describer writes for real takes of that content. So:

1. **Grounding.** The sentence encoder finds the nearest known content (the content
   lexicon). A second lexicon of everyday motions the data does not have
   (`assets/lexicon/unknown_contents.json`: jumping, sitting, throwing, ...) is scored the
   same way; a sentence that lands closer to one of those than to every known content, or
   on nothing above the grounder's threshold, is *not a known content*: the note says so and
   the language model reasons it (similarity alone cannot tell "throws a ball" from a
   punch: both land near 0.58).
2. **Modifiers are binding** (`parse_modifiers`): travel direction, turn side and angle,
   the limb's side, walk vs run, speed words and repetition. They first pick the content
   within its family (walk + "backward" is walk-back, wave + "both hands" is
   wave-both-hands, walk + "turns left" is walk-turn-left); what no content has is then
   written into the template's texts in the describer's own clause vocabulary (a run
   backward, a left kick mirrored from the data's right kick, "slowly", "twice").
3. **Templates** (`build_content_templates`): per content, the describer's texts of one
   representative `normal` train take, in canonical wording: the take whose six texts
   agree most often with those of the content's other normal takes, so the six texts come
   from one coherent real motion, not a mix.
4. **Composition of a locomotion and a gesture** ("walks forward while waving the right
   hand"): root, backbone and legs from the locomotion, the gesturing arm(s) from the
   gesture's template.

Written by hand: no library maps sentences onto body-part clause templates.
"""

from __future__ import annotations

import json
import re
from collections import Counter, defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path

from smoogpt.errors import InputError
from smoogpt.paths import ASSETS_DIR
from smoogpt.skeleton import PART_NAMES
from smoogpt.text.composition import with_tempo_clause
from smoogpt.text.sequence import split_sequence
from smoogpt.text.path_clauses import leg_phrase, path_phrase

DEFAULT_TEMPLATES = ASSETS_DIR / "lexicon" / "content_templates.json"
DEFAULT_UNKNOWN_CONTENTS = ASSETS_DIR / "lexicon" / "unknown_contents.json"
TEMPLATE_STYLE = "normal"
TEMPLATES_VERSION = 1
# A known content must beat the best unknown motion by this much to be claimed (a tie is
# not knowledge).
UNKNOWN_MARGIN = 0.0

SIDES = ("left", "right")
LOCOMOTION_BY_DIRECTION = {"forward": "walk", "backward": "walk-back", "left": "walk-left",
                           "right": "walk-right"}
WALK_CONTENTS = ("walk", "walk-back", "walk-left", "walk-right", "walk-turn-left", "walk-turn-right")
RUN_CONTENTS = ("run", "dash")
# Gestures whose side is part of the content's name.
SIDED_FAMILIES = {"wave": ("wave-left-hand", "wave-right-hand", "wave-both-hands"),
                  "raise-up": ("raise-up-left-hand", "raise-up-right-hand", "raise-up-both-hands")}
GESTURE_CONTENTS = tuple(c for family in SIDED_FAMILIES.values() for c in family)


# --- reading the sentence ------------------------------------------------------------------
@dataclass(frozen=True)
class Modifiers:
    """What a content sentence states beyond the content itself (None: not stated)."""

    direction: str | None = None      # forward | backward | left | right (travel)
    turn: str | None = None           # left | right
    turn_degrees: int | None = None
    sides: tuple[str, ...] | None = None   # the gesturing limb(s): ("left",), ("right",), both
    gait: str | None = None           # walk | run
    speed: str | None = None          # slow | fast
    repeats: int | None = None
    path: str | None = None           # circle | spot_turn | in_place (smoogpt.text.path_clauses)

    def to_json(self) -> dict:
        # "path" is written "path_kind": a JSON object with a string "path" is a file to Gradio's
        # client, which then tried to download "spot_turn" from the app (403) and failed the call.
        return {("path_kind" if k == "path" else k): (list(v) if isinstance(v, tuple) else v)
                for k, v in self.__dict__.items() if v is not None}


_RUN_WORDS = re.compile(r"\b(runs?|running|jogs?|jogging|sprints?|sprinting|dash(?:es|ing)?|races?|racing|"
                        r"trots?|trotting|bolts?|bolting|rushes|rushing)\b")
_WALK_WORDS = re.compile(r"\b(walks?|walking|strolls?|strolling|steps?|stepping|paces?|pacing|wanders?|"
                         r"wandering|ambles?|ambling|marches|marching|sidesteps?|side-?steps?|side-?stepping|"
                         r"treads?|strides?|striding|shuffles?|shuffling|backs?|backing|heads?|heading|"
                         r"goes|going|moves?|moving|travels?|travelling|retreats?|retreating)\b")
_BACKWARD = re.compile(r"\bbackwards?\b|\bin reverse\b|\b(?:steps?|stepping|walks?|walking|moves?|moving|"
                       r"goes|going|backs?|backing|retreats?|retreating)\s+(?:\w+\s+)?(?:back|away)\b"
                       r"|\bbacks?\s+up\b|\bretreats?\b|\bretreating\b")
_SIDEWAYS = re.compile(r"\b(sideways|sidesteps?|side-?steps?|side-?stepping|strafes?|strafing|crab-?walks?)\b")
_LATERAL = re.compile(r"\b(?:sideways|sidesteps?|side-?steps?|side-?stepping|strafes?|strafing|steps?|stepping|"
                      r"walks?|walking|moves?|moving|shuffles?|shuffling|goes|going|travels?|heads?|heading|"
                      r"crab-?walks?)\s+(?:\w+\s+){0,2}?(?:to(?:wards?)?\s+)?(?:the\s+|his\s+|her\s+|their\s+)?"
                      r"(left|right)\b(?!\s+(?:hand|arm|leg|foot|fist|side of))|\b(left|right)wards?\b")
_TURN = re.compile(r"\b(?:turns?|turning|curves?|curving|veers?|veering|pivots?|pivoting|rotates?|rotating|"
                   r"bends?|swings?\s+round|swings?\s+around|rounds?\s+a\s+corner)\b(?:\s+[\w-]+){0,5}?\s+"
                   r"(left|right)\b(?!\s+(?:hand|arm|leg|foot|fist))|\b(left|right)(?:-hand)?\s+turn\b")
_TURN_AROUND = re.compile(r"\bturns?\s+(?:all\s+the\s+way\s+)?(?:a)?round\b|\babout-?face\b|\bu-?turn\b|"
                          r"\bhalf\s+turn\b|\bturns?\s+back\b")
_QUARTER = re.compile(r"\bquarter[\s-]turn\b|\bright\s+angle\b")
_DEGREES = re.compile(r"\b(\d{2,3})\s*(?:degrees?|°)")
_LIMB = r"(?:hands?|arms?|legs?|foot|feet|fists?|palms?)"
_SIDE_LIMB = re.compile(rf"\b(left|right)\s+{_LIMB}\b|\bwith\s+(?:the\s+|his\s+|her\s+|their\s+)?(left|right)\b"
                        rf"(?!\s*(?:side|turn))")
_BOTH_LIMBS = re.compile(rf"\b(?:both|two)\s+(?:\w+\s+)?{_LIMB}\b|\bleft\s+and\s+right\s+{_LIMB}\b|"
                         rf"\b{_LIMB}\s+both\b|\bboth\s+of\s+(?:his|her|their)\s+{_LIMB}")
_SLOW = re.compile(r"\b(slowly|slow|leisurely|unhurried(?:ly)?|lazily|sluggishly|gently|calmly)\b")
_FAST = re.compile(r"\b(quickly|quick|fast|briskly|brisk|rapidly|hurriedly|hastily|swiftly|speedily|"
                   r"in a hurry|at full speed|as fast as)\b")
_COUNTS = {"once": 1, "twice": 2, "thrice": 3, "two times": 2, "three times": 3, "four times": 4,
           "2 times": 2, "3 times": 3, "4 times": 4}
_REPEATS = re.compile(r"\b(once|twice|thrice|two times|three times|four times|[234] times)\b")


def parse_modifiers(sentence: str) -> Modifiers:
    """The modifiers a content sentence states (lower-cased, whole words)."""
    text = " ".join(sentence.lower().replace(",", " , ").split())
    turn_match = _TURN.search(text)
    turn = (turn_match.group(1) or turn_match.group(2)) if turn_match else None
    degrees = None
    if (m := _DEGREES.search(text)) and turn is not None:
        degrees = int(m.group(1))
    elif _TURN_AROUND.search(text):
        degrees = 180
    elif _QUARTER.search(text):
        degrees = 90
    if degrees is not None and turn is None and _TURN_AROUND.search(text):
        turn = None   # "turns around" with no side: the angle alone is stated
    direction = None
    travels = bool(_RUN_WORDS.search(text) or _WALK_WORDS.search(text))
    lateral = _LATERAL.search(text)
    lateral_side = (lateral.group(1) or lateral.group(2)) if lateral else None
    if _BACKWARD.search(text):
        direction = "backward"
    elif lateral_side and (_SIDEWAYS.search(text) or not turn_match or turn_match.start() > lateral.start()
                           and turn != lateral_side):
        direction = lateral_side
    elif re.search(r"\b(forwards?|ahead|straight|onward|along)\b", text) or travels:
        direction = "forward"
    if direction == "forward" and not travels:
        direction = None     # "bends forward", "punches straight": no travel
    sides: tuple[str, ...] | None = None
    if _BOTH_LIMBS.search(text):
        sides = SIDES
    else:
        found = {m.group(1) or m.group(2) for m in _SIDE_LIMB.finditer(text)}
        if found:
            sides = tuple(s for s in SIDES if s in found)
    gait = "run" if _RUN_WORDS.search(text) else "walk" if _WALK_WORDS.search(text) else None
    speed = "fast" if _FAST.search(text) else "slow" if _SLOW.search(text) else None
    repeats = _COUNTS[m.group(1)] if (m := _REPEATS.search(text)) else None
    path, turn, degrees = _path_of(text, gait, turn, degrees, repeats)
    if path is not None:
        direction = None     # the path says where the body goes
    return Modifiers(direction, turn, degrees, sides, gait, speed, repeats, path)


_CIRCLE = re.compile(r"\b(?:in|around in|round in)\s+(?:a\s+|two\s+|three\s+|[23]\s+)?(?:full\s+|big\s+|small\s+|wide\s+|tight\s+)?(?:circles?|loops?)\b"
                     r"|\bcircles?\s+(?:around|round)\b|\bcircling\b")
_JUMP_TRAVEL = re.compile(r"\b(jumps|hops) (?:forward|backward|ahead)(?: with both feet)?")
_ON_THE_SPOT = re.compile(r"\b(?:marche?s?|marching|steps?|stepping|walks?|walking|jogs?|jogging|runs?|running|"
                          r"treads?|treading)\s+(?:\w+\s+)?(?:on the spot|in place|on one spot)\b|\bmarche?s?\b|\bmarching\b")
_TURN_VERB = re.compile(r"\b(?:turns?|turning|spins?|spinning|pivots?|pivoting|rotates?|rotating|twirls?|twirling)\b")
_SPIN = re.compile(r"\b(?:spins?|spinning|twirls?|twirling|pirouettes?)\b|\bfull (?:turn|circle)\b")
_THREE_QUARTERS = re.compile(r"\bthree[\s-]quarters?\b")
_CLOCKWISE = re.compile(r"\b(counter-?clockwise|anti-?clockwise|clockwise)\b")
_BARE_SIDE = re.compile(r"\b(?:to|towards?) (?:the |his |her |their )?(left|right)\b|\b(left|right)wards?\b")
_CIRCLE_COUNT = re.compile(r"\b(two|three|2|3) (?:full )?circles\b")


def _path_of(text: str, gait: str | None, turn: str | None, degrees: int | None,
             repeats: int | None) -> tuple[str | None, str | None, int | None]:
    """(path, turn side, degrees) for a path no take walks: a circle ("walks in a circle to
    the right", "two circles": 720), a turn on the spot (a turn, spin or "turns around"
    with no walking words, or "on the spot"; "turns twice": 720, "three quarters": 270,
    "spins": 360 a time) or steps on the spot ("marches", "jogs in place"); (None, turn,
    degrees) otherwise, as read before."""
    clock = _CLOCKWISE.search(text)
    side = turn or (("right" if clock.group(1) == "clockwise" else "left") if clock else None)
    if side is None and (bare := _BARE_SIDE.search(text)):
        side = bare.group(1) or bare.group(2)
    if _CIRCLE.search(text) and (gait is not None or re.search(r"\bcircl", text)):
        count = {"two": 2, "2": 2, "three": 3, "3": 3}.get(m.group(1)) if (m := _CIRCLE_COUNT.search(text)) else repeats
        return "circle", side or "left", 360 * (count or 1)
    turning = bool(_TURN_VERB.search(text) or _TURN_AROUND.search(text) or _QUARTER.search(text))
    on_the_spot = bool(re.search(r"\b(?:on the spot|in place|on one spot)\b", text))
    if turning and (gait is None or on_the_spot):
        if _THREE_QUARTERS.search(text):
            degrees = 270
        elif _SPIN.search(text):
            degrees = 360 * (repeats or 1)
        elif repeats and (degrees is None or degrees == 180):
            degrees = 360 * repeats       # "turns twice", "turns around twice": whole turns
        return "spot_turn", side or "left", degrees or 180
    if _ON_THE_SPOT.search(text) and gait is not None:
        return "in_place", turn, degrees
    return None, turn, degrees


# --- templates -------------------------------------------------------------------------
@dataclass(frozen=True)
class ContentTemplate:
    """The six texts of one representative real take of a content, and how typical they are."""

    content: str
    parts: dict[str, str] = field(hash=False)
    global_text: str
    take: str
    takes: int
    agreement: dict[str, float] = field(hash=False)   # per part: share of the content's takes with this text

    def to_dict(self) -> dict:
        return {"parts": dict(self.parts), "global": self.global_text, "take": self.take, "takes": self.takes,
                "agreement": dict(self.agreement)}


def build_content_templates(takes, progress: bool = True) -> dict:
    """Content templates from real takes (`smoogpt.data.Take`s): for each content, the
    `TEMPLATE_STYLE` takes of the train split are described in canonical wording and the
    take whose six texts are most often shared by the others is kept (ties: take id), its texts
    then held under the word limit of a set a person reads (`composition.fit_word_limit`).
    → the JSON document of `assets/lexicon/content_templates.json`."""
    from tqdm import tqdm

    from smoogpt.text.composition import fit_word_limit
    from smoogpt.text.describer import describe

    groups: dict[str, list] = defaultdict(list)
    for take in takes:
        if take.split == "train" and take.style == TEMPLATE_STYLE:
            groups[take.content].append(take)
    if not groups:
        raise InputError(f"no {TEMPLATE_STYLE!r} train takes to build content templates from")
    contents = {}
    for content in tqdm(sorted(groups), desc="content templates", disable=not progress, dynamic_ncols=True):
        group = sorted(groups[content], key=lambda t: t.take_id)
        # The representative take is chosen on the full texts; its texts are then kept under the
        # word limit of a set a person reads.
        described = [describe(t.joints, canonical=True, max_words=None) for t in group]
        counts = {p: Counter(d["parts"][p] for d in described) for p in PART_NAMES}
        score = [sum(counts[p][d["parts"][p]] for p in PART_NAMES) for d in described]
        best = max(range(len(group)), key=lambda i: (score[i], -i))
        chosen = described[best]
        contents[content] = ContentTemplate(
            content, fit_word_limit(chosen["parts"]), chosen["global"], group[best].take_id, len(group),
            {p: round(counts[p][chosen["parts"][p]] / len(group), 3) for p in PART_NAMES}).to_dict()
    return {"version": TEMPLATES_VERSION,
            "about": ("SMooGPT content templates: for each content of the Bandai Namco Research Motion "
                      "Dataset 1 and 2 (Bandai Namco Research Inc., CC BY-NC 4.0), the describer's texts "
                      f"(canonical wording) of one representative {TEMPLATE_STYLE!r} train take. Texts only; "
                      "made by `python -m smoogpt data templates`."),
            "contents": contents}


def shard_templates_path(shard: str) -> Path:
    """assets/lexicon/content_templates_<shard>.json: the templates of a memory shard's contents."""
    return DEFAULT_TEMPLATES.with_name(f"content_templates_{shard}.json")


def load_all_content_templates(shards: tuple[str, ...] = ()) -> tuple[dict[str, "ContentTemplate"], dict[str, str]]:
    """The Bandai templates and those of `shards` (a content two files hold keeps the first one's),
    with the shards' contents the tokenizer cannot reproduce → (templates, undecodable)."""
    templates, undecodable = load_content_templates(), {}
    for shard in shards:
        path = shard_templates_path(shard)
        for name, template in load_content_templates(path).items():
            templates.setdefault(name, template)
        for name, lost in load_undecodable(path).items():
            undecodable.setdefault(name, lost)
    return templates, undecodable


def known_contents(lexicon, templates: dict) -> "object":
    """The content lexicon cut to the contents that have templates (a left-out shard's are not known)."""
    return type(lexicon)([e for e in lexicon if e.name in templates], path=lexicon.path)


def load_undecodable(path: str | Path) -> dict[str, str]:
    """A template file's contents the tokenizer cannot reproduce ({content: what is lost}; {} if none)."""
    return dict(json.loads(Path(path).read_text()).get("undecodable") or {})


def load_content_templates(path: str | Path | None = None) -> dict[str, ContentTemplate]:
    path = Path(path) if path is not None else DEFAULT_TEMPLATES
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: build it with `python -m smoogpt data templates`")
    data = json.loads(path.read_text())
    if data.get("version") != TEMPLATES_VERSION or not isinstance(data.get("contents"), dict):
        raise InputError(f"{path} is not a content template file of version {TEMPLATES_VERSION}")
    out = {}
    for name, raw in data["contents"].items():
        if set(raw["parts"]) != set(PART_NAMES):
            raise InputError(f"{path}: template {name!r} does not have the six parts {list(PART_NAMES)}")
        out[name] = ContentTemplate(name, {p: raw["parts"][p] for p in PART_NAMES}, raw["global"], raw["take"],
                                    int(raw["takes"]), dict(raw["agreement"]))
    return out


# --- editing texts in the describer's vocabulary --------------------------------------------
def mirror_parts(parts: dict[str, str]) -> dict[str, str]:
    """The texts of the mirrored motion: left and right parts exchanged, side words swapped."""
    from smoogpt.text.describer import swap_sides

    swapped = {p: swap_sides(t) for p, t in parts.items()}
    return {**swapped, "left_arm": swapped["right_arm"], "right_arm": swapped["left_arm"],
            "left_leg": swapped["right_leg"], "right_leg": swapped["left_leg"]}


_TRAVEL_DIRECTION = re.compile(r"\b(moves|travels|goes)\s+((?:diagonally\s+)?(?:forward and to the (?:left|right)|"
                               r"backward and to the (?:left|right)|forward to the (?:left|right)|"
                               r"backward to the (?:left|right)|sideways to the (?:left|right)|to the (?:left|right)|"
                               r"forwards?|backwards?|ahead))")
_LEG_DIRECTION = re.compile(r"\b(walks|runs|takes (?:short|normal|long) steps)(\s+(?:forward and to the (?:left|right)|"
                            r"backward and to the (?:left|right)|to the (?:left|right)|backward|forward))?\b")
_DIRECTION_PHRASE = {"forward": "forward", "backward": "backward", "left": "to the left", "right": "to the right"}
_ROOT_PACE = re.compile(r"\s*\b(at an? (?:steady|even|moderate|slow|fast|quick|normal) pace|at full speed|"
                        r"very quickly|very fast|very slowly|quickly|slowly|fast)\b")
_PACE_WORD = {"slow": "slowly", "moderate": "at a moderate pace", "fast": "quickly"}
_TURN_CLAUSE = re.compile(r"\bturns (?:to the )?(left|right)(?: by about (\d+) degrees)?|"
                          r"\bturns about (\d+) degrees to the (left|right)")
_COUNT_WORD = re.compile(r"\b(once|twice|three times|several times)\b")


def _count_word(n: int) -> str:
    return {1: "once", 2: "twice", 3: "three times"}.get(n, "several times")


def set_direction(parts: dict[str, str], direction: str) -> dict[str, str]:
    """Root and legs travelling in `direction` (the root's first travel clause and the legs'
    walk/run clauses); a root that does not travel is left alone."""
    phrase = _DIRECTION_PHRASE[direction]
    out = dict(parts)
    out["root"] = _TRAVEL_DIRECTION.sub(lambda m: f"{m.group(1)} {phrase}", parts["root"], count=1)
    where = "" if direction == "forward" else f" {phrase}"
    for leg in ("left_leg", "right_leg"):
        out[leg] = _LEG_DIRECTION.sub(lambda m: f"{m.group(1)}{where}", parts[leg], count=1)
    return out


def set_path(parts: dict[str, str], path: str, side: str, degrees: int, gait: str = "walk") -> dict[str, str]:
    """Texts of a path no take walks (`smoogpt.text.path_clauses`): "circle" keeps the root's
    travel clause and says the circle (degrees: 360 a circle) in place of its turns; "spot_turn"
    (by `degrees`) and "in_place" say the root's steps on the spot in place of its travel, and
    the legs step on the spot. The root's qualities (bounce, sway, pelvis) stay."""
    from smoogpt.text.composition import split_clauses

    out = dict(parts)
    signed = -abs(degrees) if side == "right" else abs(degrees)
    root = split_clauses("root", parts["root"])
    qualities = [c.text for c in root if c.slot not in ("travel", "turn", "stay", "stop_start")]
    if path == "circle":
        travel = next((c.text for c in root if c.slot == "travel"), "moves forward")
        out["root"] = ", ".join([travel, path_phrase("circle", signed or 360, gait), *qualities])
        return out
    clause = path_phrase("spot_turn", signed or 180) if path == "spot_turn" else path_phrase("in_place", gait=gait)
    out["root"] = ", ".join([clause, *qualities])
    for leg in ("left_leg", "right_leg"):
        kept = [c.text for c in split_clauses(leg, parts[leg]) if c.slot not in ("locomotion", "pace", "length", "stand")]
        out[leg] = ", ".join([leg_phrase(gait), *kept])
    return out


def read_path_phrase(root: str) -> str:
    """The path clause of a Root text ("" when it names none)."""
    from smoogpt.text.path_clauses import read_path

    path = read_path(root)
    return "" if path is None else path.clause


def set_pace(root: str, speed: str) -> str:
    """The root's travel clause at `speed` ("slow" | "moderate" | "fast")."""
    word = _PACE_WORD[speed]
    if not _TRAVEL_DIRECTION.search(root):
        return root
    if _ROOT_PACE.search(root):
        return _ROOT_PACE.sub(f" {word}", root, count=1)
    return _TRAVEL_DIRECTION.sub(lambda m: f"{m.group(0)} {word}", root, count=1)


def set_turn(root: str, side: str, degrees: int | None) -> str:
    """The root's turn clause turning to `side` (by `degrees` when given); added if missing."""
    angle = degrees
    match = _TURN_CLAUSE.search(root)
    if match is None:
        return f"{root}, turns {side} by about {angle or 90} degrees"
    old = match.group(2) or match.group(3)
    angle = angle if angle is not None else (int(old) if old else 90)
    return root[:match.start()] + f"turns {side} by about {angle} degrees" + root[match.end():]


_ACTION_WORDS = {"kick": re.compile(r"\bkicks\b"), "punch": re.compile(r"\bpunch"),
                 "hop": re.compile(r"\bboth feet leave\b|\bhops\b"), "kneel": re.compile(r"\bkneels\b")}
LEG_CONTENTS = ("kick", "hop", "kneel")      # contents whose side is a leg's


def _active_sides(parts: dict[str, str], group: str, content: str | None = None) -> set[str]:
    """Which arms (group "arm") or legs ("leg") carry the content's action: those that name
    it (a kick, a punch), else those with a gesture (arms) or kick (legs) clause."""
    from smoogpt.text.composition import split_clauses

    if content in _ACTION_WORDS:
        named = {side for side in SIDES if _ACTION_WORDS[content].search(parts[f"{side}_{group}"])}
        if named:
            return named
    active = set()
    for side in SIDES:
        part = f"{side}_{group}"
        slots = {c.slot for c in split_clauses(part, parts[part])}
        if (group == "arm" and "gesture" in slots) or (group == "leg" and "kick" in slots):
            active.add(side)
    return active


def hold_in_place(parts: dict[str, str]) -> dict[str, str]:
    """Texts of the same action done without travelling: the root's travel and stop-start
    clauses become "stays in place", the legs lose their walking clauses (a kick stays)."""
    from smoogpt.text.composition import split_clauses

    out = dict(parts)
    root = [c.text for c in split_clauses("root", parts["root"]) if c.slot not in ("travel", "stop_start", "stay")]
    out["root"] = ", ".join(["stays in place", *root])
    for leg in ("left_leg", "right_leg"):
        kept = [c.text for c in split_clauses(leg, parts[leg]) if c.slot not in ("locomotion", "pace", "length", "stand")]
        if not any(_ACTION_WORDS["kick"].search(k) for k in kept):
            kept.insert(0, "stands still")
        out[leg] = ", ".join(kept)
    return out


_RAISE_CLAUSE = re.compile(r"\b(?:holds|keeps) the (left|right) (hand|arm) raised (?:to )?(above the head|to \w+ height|\w+ height)"
                           r"|\b(?:raises|lifts) the (left|right) (hand|arm) (above the head|to \w+ height)"
                           r"(?:, (?:then lowers it(?: again)?|holds it there|keeps it up))?")


def raise_repeatedly(text: str, n: int) -> str:
    """A raising arm's text raised and lowered `n` times, in the describer's words."""
    match = _RAISE_CLAUSE.search(text)
    if match is None:
        return text
    side, limb = match.group(1) or match.group(4), match.group(2) or match.group(5)
    target = match.group(3) or match.group(6)
    if target.endswith("height") and not target.startswith("to "):
        target = f"to {target}"
    phrase = f"raises the {side} {limb} {target} and lowers it {_count_word(n)}"
    return text[:match.start()] + phrase + text[match.end():]


def set_repeats(text: str, n: int) -> str:
    """An action text done `n` times: its count word replaced, or one added to the action."""
    word = _count_word(n)
    if _COUNT_WORD.search(text):
        return _COUNT_WORD.sub(word, text, count=1)
    for verb in (r"waves (?:it|the hand) (?:from )?side to side", r"punches forward", r"kicks (?:forward|to the side)",
                 r"bows forward"):
        match = re.search(rf"\b{verb}\b", text)
        if match:
            return text[:match.end()] + f" {word}" + text[match.end():]
    return raise_repeatedly(text, n)     # a raise (a call's, a guide's) is raised and lowered n times


def tempo_parts(parts: dict[str, str], content: str) -> list[str]:
    """The parts that do a content's action in place, which carry its tempo clause: the
    kicking leg, the back that bows (a bow, a reply's nod), else the gesturing arms, else the
    back."""
    if content == "kick":
        legs = [f"{side}_leg" for side in sorted(_active_sides(parts, "leg", content))]
        if legs:
            return legs
    if content in ("bow", "respond"):
        return ["backbone"]
    return [f"{side}_arm" for side in sorted(_active_sides(parts, "arm", content))] or ["backbone"]


# --- the reasoner ----------------------------------------------------------------------
@dataclass(frozen=True)
class Understanding:
    """How an input was understood, in words a user reads (app Step 1, parts.json)."""

    method: str                       # "grounded", "model" (the language model), "describer"
    note: str
    content: str | None = None        # the known content used
    gesture: str | None = None        # a gesture composed onto a locomotion
    similarity: float | None = None
    known: bool = False
    nearest: tuple[tuple[str, float], ...] = ()
    modifiers: dict = field(default_factory=dict, hash=False)
    edits: tuple[str, ...] = ()
    details: dict = field(default_factory=dict, hash=False)   # motion inputs: rig, fps, units...

    def to_json(self) -> dict:
        out = {"method": self.method, "note": self.note, "content": self.content, "gesture": self.gesture,
               "similarity": self.similarity, "known": self.known,
               "nearest": [list(m) for m in self.nearest], "modifiers": dict(self.modifiers),
               "edits": list(self.edits)}
        if self.details:
            out["details"] = dict(self.details)
        return out


@dataclass(frozen=True)
class ReasonedContent:
    parts: dict[str, str] | None      # None: the caller's language model answers
    understanding: Understanding      # known False: `parts` are IDLE_PARTS, a calm standing idle


# What a content outside everything the data holds gets: a calm standing idle, in the
# describer's words (never an unrelated motion that the language model's texts would retrieve:
# "jumps up and down" came out as a walk backward while waving).
IDLE_PARTS = {"root": "stays in place", "backbone": "upright",
              "left_arm": "hangs relaxed at the side", "right_arm": "hangs relaxed at the side",
              "left_leg": "stands still, leg straight", "right_leg": "stands still, leg straight"}


_STAYS_PUT = re.compile(r"\b(?:on the spot|in place|on one spot|up and down|where (?:he|she|they) stands?)\b", re.I)
# A sentence that is only a turn or steps on the spot: its subject, then the verb, and no "and".
# The verb takes no object ("turns a cartwheel" is a cartwheel): a direction, an adverb of the turn, or nothing.
_PURE_PATH = re.compile(r"^(?:(?:a|an|the|one|some)\s+)?\w+\s+(?:turns?|pivots?|rotates?|steps?|marches|treads?)"
                        r"(?:\s+(?:around|round|about|back|away|to|towards|left|right|on|in|half|a\s+quarter|quarter|"
                        r"fully|all\s+the\s+way|slowly|quickly|sharply|twice|once|three\s+times)\b|\s*$|\s*,)"
                        r"(?!.*\band\b)")
PATH_OVER_WEAK_CONTENT = 0.65   # a path in the sentence wins over a non-locomotion content grounded below this
_CLAUSE_SPLIT = re.compile(r"\s*(?:,|\bwhile\b|\bwhilst\b|\band then\b|\bthen\b|\band\b|\bas\b|\bwith\b|(?=\b(?:waving|raising|lifting)\b))\s*")


class ContentReasoner:
    """Grounded content reasoning (see the module docstring)."""

    def __init__(self, templates: dict[str, ContentTemplate], grounder, unknown_grounder=None,
                 locomotion: tuple[str, ...] | None = None, undecodable: dict[str, str] | None = None):
        self.templates = templates
        # Contents the data holds but the shipped tokenizer cannot reproduce (content → what its
        # decoding loses): said so, with the calm idle, rather than a motion that does not do it.
        self.undecodable = dict(undecodable or {})
        self.grounder = grounder
        self.unknown_grounder = unknown_grounder
        lexicon = grounder.lexicon
        self.locomotion = set(locomotion if locomotion is not None else lexicon.locomotion_names())
        missing = [e.name for e in lexicon if e.name not in templates]
        if missing:
            raise InputError(f"the content templates lack {missing}: rebuild them (`python -m smoogpt data templates`)")

    # -- grounding -------------------------------------------------------------------------
    def _ground(self, text: str):
        """(grounding result, best unknown (name, score) or None)."""
        result = self.grounder.ground(text)
        unknown = None
        if self.unknown_grounder is not None and not result.exact:
            best = self.unknown_grounder.ground(text, top_k=1).matches[0]
            unknown = (best[0], float(best[1]))
        return result, unknown

    def _composition(self, sentence: str, gait: str | None) -> tuple[tuple[str, float], tuple[str, float]] | None:
        """((locomotion, score), (gesture, score)) when one clause of a sentence that walks or
        runs grounds to a locomotion and another to a gesture (wave / raise), else None."""
        if gait is None:
            return None
        clauses = [c for c in _CLAUSE_SPLIT.split(sentence.lower()) if len(c.split()) >= 2]
        if len(clauses) < 2:
            return None
        locomotion = gesture = None
        for index, clause in enumerate(clauses):
            result = self.grounder.ground(clause)
            name, score = result.matches[0]
            if not result.known:
                continue
            if name in self.locomotion and (locomotion is None or score > locomotion[1]):
                locomotion = (name, float(score), index)
            elif name in GESTURE_CONTENTS and (gesture is None or score > gesture[1]):
                gesture = (name, float(score), index)
        if locomotion is None or gesture is None or locomotion[2] == gesture[2]:
            return None
        return locomotion[:2], gesture[:2]

    # -- choosing the content ------------------------------------------------------------------
    def _within_family(self, content: str, mods: Modifiers) -> str:
        """The content the modifiers ask for inside `content`'s family."""
        if content in self.locomotion:
            if mods.path is not None:   # a path is made from a plain walk (or run) the memory has
                return "run" if mods.gait == "run" and mods.path == "in_place" else "walk"
            if mods.gait == "run" and content in WALK_CONTENTS:
                return "run"
            if mods.gait == "walk" and content in RUN_CONTENTS and not mods.speed == "fast":
                content = "walk"
            if content in WALK_CONTENTS:
                if mods.turn in SIDES and mods.direction in (None, "forward"):
                    return f"walk-turn-{mods.turn}"
                if mods.direction is not None:
                    return LOCOMOTION_BY_DIRECTION[mods.direction]
            return content
        if content == "reach up" and mods.sides and len(mods.sides) == 2:
            return "raise-up-both-hands"    # the data's reach is one hand's; both hands up is a raise
        for family in SIDED_FAMILIES.values():
            if content in family and mods.sides:
                left, right, both = family
                return both if len(mods.sides) == 2 else left if mods.sides == ("left",) else right
        return content

    def _edit(self, content: str, mods: Modifiers, sentence: str = "") -> tuple[dict[str, str], list[str]]:
        """The template of `content` with what the sentence states and it lacks written in."""
        from smoogpt.text.composition import split_clauses

        parts = dict(self.templates[content].parts)
        edits = []
        if content in self.locomotion and mods.path is not None:
            parts = set_path(parts, mods.path, mods.turn or "left", mods.turn_degrees or 0,
                             "run" if mods.gait == "run" else "walk")
            edits.append(f"path: {read_path_phrase(parts['root'])}")
        if content in self.locomotion:
            template_direction = {"walk-back": "backward", "walk-left": "left", "walk-right": "right"}.get(content)
            if template_direction is None:   # an open source's locomotion (a sneak): as its real segment goes
                from smoogpt.text.describer import says_direction
                template_direction = next((d for d in ("backward", "left", "right") if says_direction(parts["root"], d)),
                                          "forward")
            # A side-step's template (the data's walk-left / walk-right takes mostly travel
            # forward) is said sideways, so the path constraint takes it sideways.
            if mods.direction is None and template_direction != "forward" and \
                    not self.templates[content].take.startswith("dataset-"):
                # an open source's locomotion goes forward unless the sentence says otherwise (its
                # representative segment may be one that sneaks backward)
                parts = set_direction(parts, "forward")
                edits.append("travels forward")
            if mods.direction and (mods.direction != template_direction or mods.direction in SIDES):
                before = parts["root"]
                parts = set_direction(parts, mods.direction)
                if parts["root"] != before or mods.direction != template_direction:
                    edits.append(f"travels {_DIRECTION_PHRASE[mods.direction]}")
            if mods.path is None and (mods.turn in SIDES or (mods.turn_degrees and "turn" in content)):
                side = mods.turn or ("left" if content.endswith("left") else "right")
                before = parts["root"]
                parts["root"] = set_turn(parts["root"], side, mods.turn_degrees)
                if parts["root"] != before:
                    edits.append(f"turns {side}" + (f" by about {mods.turn_degrees} degrees" if mods.turn_degrees else ""))
            if mods.speed:
                before = parts["root"]
                parts["root"] = set_pace(parts["root"], mods.speed)
                if parts["root"] != before:
                    edits.append(f"pace: {_PACE_WORD[mods.speed]}")
        else:
            group = "leg" if content in LEG_CONTENTS else "arm"
            # An open-source content's template is its real segment's motion (a jump forward, a
            # spin, a cartwheel travel and turn as they do): left as it is unless the sentence says.
            real = not self.templates[content].take.startswith("dataset-")
            if real and _STAYS_PUT.search(sentence) and mods.direction is None:
                jumped = _JUMP_TRAVEL.sub(r"\1 up and down on the spot", parts["root"])
                if jumped != parts["root"]:
                    parts = {**parts, "root": jumped}
                    edits.append("jumps on the spot")
            if content != "dance-short" and (not real or _STAYS_PUT.search(sentence)) \
                    and _TRAVEL_DIRECTION.search(parts["root"]) and mods.direction is None:
                # A content that is not locomotion stays in place unless the sentence moves it
                # (the one normal kick and slash takes of the data step about while they act).
                parts = hold_in_place(parts)
                edits.append("stays in place")
            if mods.path == "spot_turn":
                # A spin or a twirl in place: the turn is a path (smoogpt.refine.paths imposes it on
                # what the window does: the data's spins turn far less than a whole turn).
                kept = [c.text for c in split_clauses("root", parts["root"]) if c.slot not in ("turn", "travel")]
                signed = -abs(mods.turn_degrees or 180) if mods.turn == "right" else abs(mods.turn_degrees or 180)
                if not any(_STAYS_PUT.search(c) or c.startswith("stays") for c in kept):
                    kept.insert(0, "stays in place")
                parts = {**parts, "root": ", ".join([*kept, path_phrase("spot_turn", signed)])}
                edits.append(f"path: {read_path_phrase(parts['root'])}")
            elif mods.turn is None and not mods.turn_degrees and "turn" not in content and not real:
                # Nor does it turn unless the sentence turns it: the data's kick, punch and slash
                # takes turn about between repetitions, and a turn asked for sends retrieval to
                # the windows that also travel.
                kept = [c.text for c in split_clauses("root", parts["root"]) if c.slot != "turn"]
                if len(kept) < len(split_clauses("root", parts["root"])):
                    parts = {**parts, "root": ", ".join(kept) or "stays in place"}
                    edits.append("faces one way")
            elif mods.turn in SIDES:
                before = parts["root"]
                parts["root"] = set_turn(parts["root"], mods.turn, mods.turn_degrees)
                if parts["root"] != before:
                    edits.append(f"turns {mods.turn}" + (f" by about {mods.turn_degrees} degrees"
                                                         if mods.turn_degrees else ""))
            if mods.sides and len(mods.sides) == 1 and content not in GESTURE_CONTENTS:
                active = _active_sides(parts, group, content)
                if active and mods.sides[0] not in active:
                    parts = mirror_parts(parts)
                    edits.append(f"mirrored: the {mods.sides[0]} {group} acts")
            if mods.repeats:
                if content == "bow":
                    targets = ["backbone"]
                else:
                    targets = [f"{side}_{group}" for side in sorted(_active_sides(parts, group, content) or set(SIDES))]
                for part in targets:
                    before = parts[part]
                    parts[part] = (raise_repeatedly(before, mods.repeats) if content.startswith("raise-up")
                                   else set_repeats(before, mods.repeats))
                    if parts[part] != before:
                        edits.append(f"{part.replace('_', ' ')}: {_count_word(mods.repeats)}")
            if mods.speed and content in GESTURE_CONTENTS + ("bye", "byebye"):
                for side in _active_sides(parts, "arm"):
                    part = f"{side}_arm"
                    text = re.sub(r"\s+\b(quickly|fast|slowly|at a slow pace)\b", "", parts[part])
                    word = _PACE_WORD[mods.speed]
                    new = re.sub(r"(waves (?:it|the hand) (?:from )?side to side)", rf"\1 {word}", text, count=1)
                    if new != parts[part]:
                        parts[part] = new
                        edits.append(f"{part.replace('_', ' ')}: waves {word}")
            if mods.speed in ("fast", "slow") and not any(": waves " in e for e in edits):
                # Any other action in place: a tempo clause on the acting part (smoogpt.refine.tempo
                # plays the clip that much faster or slower).
                word = _PACE_WORD[mods.speed]
                for part in tempo_parts(parts, content):
                    parts[part] = with_tempo_clause(parts[part], word)
                    edits.append(f"{part.replace('_', ' ')}: moves {word}")
        return parts, edits

    def reason(self, sentence: str) -> ReasonedContent:
        """The sentence as one content (its modifiers written in). A sentence of several actions in
        sequence ("walks forward, then waves") is still one clip here, and the note says so: the
        timeline (`smoogpt.timeline`, the app's Timeline panel, `generate --then`) makes them in order."""
        answer = self._reason_one(sentence)
        pieces = split_sequence(sentence)
        if len(pieces) < 2:
            return answer
        if answer.understanding.gesture is None:
            # "walks forward and then waves": the bare "waves" after the split has no subject to
            # ground by; with each action's own subject the wave's arms join the walk in one clip.
            joined = self._reason_one(" and ".join(pieces))
            if joined.understanding.gesture is not None:
                answer = joined
        u = answer.understanding
        note = (f"{u.note} The sentence holds {len(pieces)} actions in sequence ({' | '.join(pieces)}): "
                f"this is one clip of it; the Timeline panel (or `generate --then`) makes them one after another.")
        return replace(answer, understanding=replace(u, note=note, details={**u.details, "sequence": pieces}))

    def _reason_one(self, sentence: str) -> ReasonedContent:
        mods = parse_modifiers(sentence)
        result, unknown = self._ground(sentence)
        nearest = tuple((n, float(s)) for n, s in result.matches[:3])
        best, score = result.matches[0][0], float(result.matches[0][1])
        pure_path = bool(_PURE_PATH.match(sentence.lower().strip()))
        if mods.path in ("spot_turn", "in_place") and best != "spin" and \
                (pure_path or (best not in self.locomotion and score < PATH_OVER_WEAK_CONTENT)):
            # "turns to face the other way", "steps in place lifting the knees": the sentence is a
            # path of the body (made from a walk), not the action it is weakly nearest to.
            if best not in self.locomotion:
                best = "walk" if "walk" in self.templates else next(iter(self.locomotion), best)
            score = max(score, PATH_OVER_WEAK_CONTENT)
            result, unknown = replace(result, known=True), None
        if not result.known or (unknown is not None and unknown[1] > score + UNKNOWN_MARGIN):
            why = (f"closer to \"{unknown[0]}\" ({unknown[1]:.2f}), which the data does not have"
                   if unknown is not None and unknown[1] > score else "nothing known is close")
            offers = ", ".join(f"{n} ({s:.2f})" for n, s in nearest)
            note = (f"Not a known content: {why}. The motion is a calm standing idle; the nearest known "
                    f"contents are {offers}: pick one to generate it instead.")
            return ReasonedContent(dict(IDLE_PARTS), Understanding("idle", note, None, None, score, False, nearest,
                                                                   mods.to_json()))
        composition = self._composition(sentence, mods.gait)
        gesture = None
        gesture_mods = mods
        if composition is not None:
            (best, score), gesture = composition
            # A sentence's limb side and count belong to its gesture, not to the locomotion.
            gesture_mods = Modifiers(sides=mods.sides, repeats=mods.repeats)
            mods = replace(mods, sides=None, repeats=None)
        content = self._within_family(best, mods)
        if content in self.undecodable:
            note = (f"{content} (similarity {score:.2f}) is in the motion data, but the shipped part tokenizer "
                    f"cannot reproduce it yet (its decoding loses: {self.undecodable[content]}). The motion is a "
                    f"calm standing idle; pick another content, or see docs/content.md.")
            return ReasonedContent(dict(IDLE_PARTS), Understanding("idle", note, None, None, score, False, nearest,
                                                                   mods.to_json()))
        parts, edits = self._edit(content, mods, sentence)
        if content != best:
            edits.insert(0, f"{best} → {content} (the sentence's modifiers)")
        gesture_name = None
        if gesture is not None:
            gesture_name = self._within_family(gesture[0], gesture_mods)
            gesture_parts, gesture_edits = self._edit(gesture_name, gesture_mods)
            for side in _active_sides(gesture_parts, "arm") or set(SIDES):
                parts[f"{side}_arm"] = gesture_parts[f"{side}_arm"]
            edits += [f"arms from {gesture_name}"] + gesture_edits
        what = content if gesture_name is None else f"{content} with the arms of {gesture_name}"
        note = f"Reasoned from known content {what}, similarity {score:.2f}" + (
            f"; the sentence's modifiers: {', '.join(edits)}" if edits else "") + "."
        return ReasonedContent(parts, Understanding("grounded", note, content, gesture_name, score, True, nearest,
                                                    mods.to_json() if gesture is None else
                                                    {**mods.to_json(), **gesture_mods.to_json()}, tuple(edits)))
