"""The describer's words for whole-body actions (jumps, hops, jumping jacks, squats, sitting,
kneeling, lying, crawling, reaching the floor, clapping, throwing, arm circles, reaching up,
turning upside down), per body part, from `smoogpt.motion.actions.ActionStats`.

    clauses = action_clauses(stats.actions, rng)      # {"root": [...], "left_leg": [...], ...}
    text = merge_part_text("root", clauses["root"], describer_root_text)

An action clause comes first in its part's text (the clause limit keeps it); the clauses of
the ordinary describer text that the action makes wrong or empty go (a jump's legs do not
"run with very short strides", a squat's root does not "stay in place, crouched"), the
qualities stay after it. The first wording of every clause is its canonical form; the claims
in `smoogpt.text.claims.ACTION_CLAIMS` read every wording back.
"""

from __future__ import annotations

import random
import re
from typing import Sequence

from smoogpt.motion.actions import ActionStats

SIDES = ("left", "right")


def _pick(rng: random.Random, options: Sequence[str]) -> str:
    return options[rng.randrange(len(options))]


def _times(n: int) -> str:
    """" twice", " three times", " several times" ("" for one)."""
    return "" if n <= 1 else " " + {2: "twice", 3: "three times"}.get(n, "several times")


def _other(side: str) -> str:
    return "right" if side == "left" else "left"


def root_action(a: ActionStats, rng: random.Random) -> list[str]:
    """The root's action clauses (empty: the ordinary root text stands)."""
    out: list[str] = []
    hop_sides = sorted((s for s in SIDES if a.leg(s).hops), key=lambda s: a.leg(s).first_hop)   # in time order
    face = {"back": "on the back", "front": "on the front", "side": "on the side", "": ""}[a.lying_end]
    # Getting down or up comes first: it is what the clip is about (the word limit keeps it).
    if a.gets_up:
        out.append(_pick(rng, ("gets up from the floor", "stands up from the floor")))
    elif a.gets_down and a.lying_end:
        out.append(_pick(rng, (f"lies down {face}", f"lies down on the floor {face}")))
    elif a.lying_start and a.lying_end:
        out.append(_pick(rng, (f"lies {face}", f"lies on the floor {face}")))
    if a.crawl_share >= 0.5:
        out.append(_pick(rng, ("crawls forward on hands and knees", "crawls on hands and knees")))
    if a.climbs:
        out.append(_pick(rng, ("climbs up onto a ledge", "climbs up onto something")))
    if a.inverted_share > 0:
        how = {"sideways": " in a cartwheel", "backward": " in a backflip", "forward": " in a forward flip"}.get(a.flip, "")
        out.append(_pick(rng, ("turns upside down", "goes upside down")) + how)
    if a.jacks:
        out.append(_pick(rng, ("does jumping jacks", "does star jumps")) + _times(a.jacks))
    elif a.jumps:
        if a.jump_direction:
            where = {"forward": "forward", "backward": "backward", "left": "to the left",
                     "right": "to the right"}[a.jump_direction]
            out.append(_pick(rng, (f"jumps {where} with both feet", f"leaps {where} with both feet")) + _times(a.jumps))
        elif a.jumps > 1:
            out.append(_pick(rng, ("jumps up and down on the spot", "jumps up and down in place")) + _times(a.jumps))
        else:
            out.append(_pick(rng, ("jumps up on the spot", "jumps up in place")))
    for s in hop_sides:
        out.append(_pick(rng, (f"hops on the {s} foot", f"hops on the {s} leg")) + _times(a.leg(s).hops))
    if a.squats:
        out.append(_pick(rng, ("lowers into a squat and rises", "squats down and stands up again")) + _times(a.squats))
    elif a.squat_end and not a.lying_end:
        out.append(_pick(rng, ("lowers into a squat", "squats down")))
    elif a.squat_start and not a.gets_up:
        out.append(_pick(rng, ("rises from a squat", "stands up from a squat")))
    if a.sit_end and not a.sit_start:
        out.append(_pick(rng, ("sits down", "sits down on a seat")))
    elif a.sit_start and not a.sit_end:
        out.append(_pick(rng, ("stands up from sitting", "gets up from the seat")))
    elif a.sit_start and a.sit_end:
        out.append(_pick(rng, ("stays seated", "sits")))
    if a.kneel and not out:
        out.append(_pick(rng, ("kneels down", "goes down on a knee")))
    return out


def backbone_action(a: ActionStats, rng: random.Random) -> list[str]:
    out: list[str] = []
    if a.inverted_share > 0:
        out.append(_pick(rng, ("head below the hips", "body upside down")))
    if a.lying:
        face = {"back": ("lies face up",), "front": ("lies face down",), "side": ("lies on the side",)}[a.lying]
        out += ["torso horizontal", face[0]]
    elif a.crawl_share >= 0.5:
        out.append(_pick(rng, ("torso horizontal", "torso held level")))
    if a.bend_to_floor and not (a.lying or a.crawl_share >= 0.5):
        out.append(_pick(rng, ("bends down to the floor", "bends down towards the floor")))
    return out


def arm_action(a: ActionStats, side: str, rng: random.Random, busy: bool = False) -> list[str]:
    """busy: the arm waves or the body travels, so a held stretch forward-up is a wave or a
    gesture on the way, not a reach."""
    arm = a.arm(side)
    out: list[str] = []
    if a.claps:
        out.append(_pick(rng, ("hands meet in front of the chest", "claps the hands in front of the chest"))
                   + _times(a.claps))
    if a.two_hand_throws:
        out.append(_pick(rng, ("throws with both hands", "throws two-handed")) + _times(a.two_hand_throws))
    if arm.throws:
        out.append(_pick(rng, ("throws overhand", "throws overarm")) + _times(arm.throws))
    if arm.circles:
        out.append(_pick(rng, ("circles the arm overhead", "swings the arm in a circle overhead")) + _times(arm.circles))
    if arm.reaches_up and not busy:
        out.append(_pick(rng, ("reaches up high", "stretches up high")))
    if arm.floor_touches or (a.crawl_share >= 0.5):
        out.append(_pick(rng, ("hand touches the floor", "hand reaches the floor")))
    return out


def leg_action(a: ActionStats, side: str, rng: random.Random) -> list[str]:
    leg, other = a.leg(side), a.leg(_other(side))
    out: list[str] = []
    if a.inverted_share > 0:
        out.append(_pick(rng, ("swings over the head", "goes over the head")))
    if a.jacks:
        out.append(_pick(rng, ("jumps the feet apart and together", "feet jump apart and back together")))
    elif a.jumps:
        out.append(_pick(rng, ("both feet leave the ground together", "jumps off both feet")))
    if leg.hops:
        out.append(_pick(rng, (f"hops on the {side} foot", f"hops on the {side} leg")))
    if other.hops and leg.held_up_share > 0:
        out.append(_pick(rng, ("held bent off the ground", "held up off the ground")))
    if a.crawl_share >= 0.5:
        out.append(_pick(rng, ("crawls on the knee", "knee on the floor while crawling")))
    elif a.kneel in (side, "both"):
        out.append(_pick(rng, (f"kneels on the {side} knee", f"kneels down on the {side} knee")))
    if a.sit_start or a.sit_end:
        out.append(_pick(rng, ("seated with the knee bent", "sits with the knee bent")))
    elif a.squats or a.squat_end or a.squat_start:
        out.append(_pick(rng, ("knee deeply bent", "bends the knee deeply")))
    if a.lying and not a.gets_up:
        out.append(_pick(rng, ("lies on the floor", "rests on the floor")))
    return out


def action_clauses(a: ActionStats | None, rng_for, busy_arms: dict[str, bool] | None = None) -> dict[str, list[str]]:
    """{part: action clauses} for the six parts (all empty without actions). rng_for(key) →
    the random stream of a side-neutral part key ("root", "backbone", "arm", "leg");
    busy_arms: side → the arm waves or the body travels (no reach is read then)."""
    busy_arms = busy_arms or {}
    if a is None:
        return {p: [] for p in ("root", "backbone", "left_arm", "right_arm", "left_leg", "right_leg")}
    arm_rng, leg_rng = rng_for("action-arm"), rng_for("action-leg")
    return {"root": root_action(a, rng_for("action-root")), "backbone": backbone_action(a, rng_for("action-backbone")),
            "left_arm": arm_action(a, "left", arm_rng, busy_arms.get("left", False)),
            "right_arm": arm_action(a, "right", arm_rng, busy_arms.get("right", False)),
            "left_leg": leg_action(a, "left", leg_rng), "right_leg": leg_action(a, "right", leg_rng)}


def global_phrases(a: ActionStats | None, root: list[str], busy_arms: dict[str, bool]) -> list[str]:
    """Verb phrases for the global sentence: the root's actions, else what the arms do."""
    if a is None:
        return []
    if root:
        return root[:2]
    out = []
    if a.claps:
        out.append("claps the hands in front of the chest" + _times(a.claps))
    if a.two_hand_throws:
        out.append("throws with both hands" + _times(a.two_hand_throws))
    for kind, phrase in (("throws", "throws overhand with the {} hand"), ("circles", "circles {} overhead"),
                         ("reaches_up", "reaches up high with the {} hand"), ("floor_touches", "reaches down to the floor")):
        sides = [s for s in SIDES if getattr(a.arm(s), kind) and not (kind == "reaches_up" and busy_arms.get(s))]
        if not sides:
            continue
        if kind == "floor_touches":
            out.append(phrase)
        elif kind == "circles":
            out.append(phrase.format("both arms" if len(sides) == 2 else f"the {sides[0]} arm"))
        else:
            out += [phrase.format(s) for s in sides]
    if a.bend_to_floor and not out:
        out.append("bends down to the floor")
    return out[:2]


# Ordinary clauses an action makes wrong: the root's travel plan and crouch, the legs' gait,
# the backbone's bow (a bend to the floor or a squat is no bow), standing words.
_REPLACED = {
    "root": re.compile(r"^(then )?(moves|travels|goes|stays|remains|does not leave|takes a small step|shifts|steps|walks"
                       r"|runs|jogs|marches|skips|side-steps)\b"
                       r"|^stops and starts|^keeps stopping|^hops( up and down)?( once| twice| three times| several times)?$"
                       r"|pelvis (held )?low|keeps the pelvis low|^crouched$|bounce"),
    "backbone": re.compile(r"\bbow|\bbends forward into a bow|^(then )?straightens"),
    "arm": re.compile(r"\bswing\b|in sync with|together with|^hangs|^rests at the side|^hand (held )?at"),
    "leg": re.compile(r"^(then )?(walks|runs|jogs|marches|skips|takes|taking|stands|stays planted|steps|comes to a stop"
                      r"|stops)\b"
                      r"|quick steps|slow steps|^shuffles|^drags|^limps|lifts the knee high|raises the knee high"),
}
# Which parts' ordinary clauses an action clause replaces (arms keep theirs unless the arm acts).
_WHOLE_BODY = re.compile(r"jump|hop|crawl|climbs|lies|upside|squat|sits|stands up|gets up|kneels|leave the ground|"
                         r"over the head|on the floor|knee deeply|seated")


# Ordinary clauses an action clause of the same part contradicts (a deep squat's "knee bent",
# a horizontal trunk's "leans forward strongly").
_CONTRADICTED = (
    (re.compile(r"knee deeply|bends the knee deeply|kneels|crawl|lies on the floor|rests on the floor|with the knee bent"),
     re.compile(r"^knee (slightly )?bent$|^leg straight$")),
    (re.compile(r"torso horizontal|torso held level|upside|lies face|lies on the side"),
     re.compile(r"\bleans\b|upright|^then |^straightens")),
)


def merge_part_text(part: str, actions: list[str], text: str, limit: int | None, whole_body: bool = False) -> str:
    """The action clauses first, then the ordinary clauses the actions leave true.
    whole_body: the root acts (a jump, a squat …), so the legs' gait and the backbone's bow
    go even where the part has no action clause of its own."""
    group = "arm" if part.endswith("_arm") else "leg" if part.endswith("_leg") else part
    if not actions and not (whole_body and group in ("leg", "backbone")):
        return text
    replaced = _REPLACED[group]
    if group == "leg" and not whole_body and not any(_WHOLE_BODY.search(c) for c in actions):
        replaced = None
    contradicted = [pattern for cue, pattern in _CONTRADICTED if any(cue.search(c) for c in actions)]
    kept = []
    for clause in (c.strip() for c in text.split(",")):
        if clause and not (replaced is not None and replaced.search(clause)) \
                and not any(p.search(clause) for p in contradicted):
            kept.append(clause)
    if not actions and not kept:
        return text
    clauses = list(dict.fromkeys(actions + kept))
    return ", ".join(clauses if limit is None else clauses[:limit])
