"""What a part-text clause claims about measured motion: the describer statistics a style
changes (`STATISTICS`), the clause patterns that claim a change of one of them
(`CLAIM_RULES`), the effects worth a clause when no clause claims them (`UNCLAIMED`) and
the shared vocabulary of part texts (`VOCABULARY`). Data, not measurement: `bench
text-space` (smoogpt/eval/bench/text_space.py) checks the style lexicon against real takes
with these rules.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class Statistic:
    """One compared number: `summary()` key, label, how it is compared, colour scale."""

    key: str
    label: str
    kind: str            # "ratio" (style / normal) or "difference" (style − normal)
    unit: str            # unit of a difference ("°", "arm", "share"); "" for ratios
    scale: float         # full colour in the heatmap: a ratio of 2^±scale, a difference of ±scale
    aggregate: str = "median"   # over a group's takes; "mean" for 0/1 values (share of takes)

    def summarise(self, values: Sequence[float]) -> float:
        finite = [v for v in values if np.isfinite(v)]
        if not finite:
            return math.nan
        return float(np.mean(finite) if self.aggregate == "mean" else np.median(finite))

    def relative(self, value: float, reference: float) -> float:
        if self.kind == "ratio":
            return value / reference if reference > 0 else math.nan
        return value - reference

    def colour(self, relative: float) -> float:
        """Heatmap colour in [-1, 1]: log2 of a ratio, or a difference, over `scale`."""
        if not np.isfinite(relative):
            return math.nan
        x = math.log2(max(relative, 1e-6)) if self.kind == "ratio" else relative
        return float(np.clip(x / self.scale, -1.0, 1.0))

    def format(self, relative: float) -> str:
        if not np.isfinite(relative):
            return "–"
        if self.kind == "ratio":
            return f"{relative:.2f}×"
        if self.unit == "°":
            return f"{relative:+.0f}°"
        return f"{relative:+.2f}"


STATISTICS: tuple[Statistic, ...] = (
    Statistic("speed", "speed", "ratio", "", 1.0),
    Statistic("step_length", "step length", "ratio", "", 1.0),
    Statistic("cadence", "cadence", "ratio", "", 1.0),
    Statistic("arm_swing", "arm swing", "ratio", "", 1.0),
    Statistic("arm_speed", "hand speed", "ratio", "", 1.0),
    Statistic("elbow_deg", "elbow angle", "difference", "°", 40.0),
    Statistic("hand_height", "hand height", "difference", "arm", 0.4),
    Statistic("lean_deg", "lean", "difference", "°", 20.0),
    Statistic("hunch_deg", "hunch", "difference", "°", 20.0),
    Statistic("head_pitch_deg", "head pitch", "difference", "°", 30.0),
    Statistic("twist_range_deg", "twist range", "ratio", "", 1.0),
    Statistic("roll_range_deg", "trunk roll range", "ratio", "", 1.0),
    Statistic("pelvis_height", "pelvis height", "ratio", "", 0.1),
    Statistic("bounce", "bounce", "ratio", "", 1.0),
    Statistic("sway", "pelvis sway", "ratio", "", 1.0),
    Statistic("knee_flexion_deg", "knee flexion", "difference", "°", 20.0),
    Statistic("knee_lift_deg", "knee lift", "difference", "°", 20.0),
    Statistic("stance_width", "stance width", "ratio", "", 1.0),
    Statistic("clearance", "foot clearance", "ratio", "", 1.0),
    Statistic("toes_share", "on the toes", "difference", "share", 0.3),
    Statistic("heels_share", "on the heels", "difference", "share", 0.3),
    Statistic("cross_share", "feet cross over", "difference", "share", 0.3),
    Statistic("side_reach", "hand out to the side", "difference", "arm", 0.3),
    Statistic("forward_reach", "hand forward", "difference", "arm", 0.3),
    Statistic("stopping", "stops and starts", "difference", "share", 0.5, aggregate="mean"),
    Statistic("hopping", "hops", "difference", "share", 0.5, aggregate="mean"),
)
STATISTIC = {s.key: s for s in STATISTICS}
# The statistics in the style-vs-normal table of the markdown report, in order.
TABLE_KEYS = ("speed", "step_length", "cadence", "arm_swing", "lean_deg", "hunch_deg", "head_pitch_deg",
              "pelvis_height", "bounce", "roll_range_deg", "knee_flexion_deg", "stance_width", "elbow_deg")


@dataclass(frozen=True)
class ClaimRule:
    """A clause pattern of one part group and the measured change it claims.

    direction: "up" (relative ≥ margin for a ratio, ≥ +margin for a difference), "down"
    (≤ 1/margin, ≤ −margin), "at_most" (≤ margin: "upright" allows a little lean),
    "at_least" (≥ margin: an arm that still swings) or "band" (within [1/margin, margin]:
    "at a moderate pace"). `phrase` names the VOCABULARY entry whose share of describer
    texts is the second line of evidence.
    """

    group: str           # "root", "backbone", "arm" or "leg"
    pattern: str         # regex searched in one clause
    statistic: str       # STATISTICS key
    direction: str
    margin: float
    phrase: str = ""

    def verdict(self, relative: float) -> str:
        s = STATISTIC[self.statistic]
        if not np.isfinite(relative):
            return "not measured"
        ratio = s.kind == "ratio"
        if self.direction == "band":
            return "supported" if 1.0 / self.margin <= relative <= self.margin else "contradicted"
        if self.direction == "at_most":
            return "supported" if relative <= self.margin else "contradicted"
        if self.direction == "at_least":
            return "supported" if relative >= self.margin else "contradicted"
        sign = 1.0 if self.direction == "up" else -1.0
        x = (math.log(max(relative, 1e-6)) if ratio else relative) * sign
        m = math.log(self.margin) if ratio else self.margin
        if x >= m:
            return "supported"
        return "contradicted" if x <= -m else "weak"

    def expectation(self) -> str:
        s = STATISTIC[self.statistic]
        if s.kind == "ratio":
            text = {"up": f"≥ {self.margin:.2f}×", "down": f"≤ {1 / self.margin:.2f}×",
                    "at_most": f"≤ {self.margin:.2f}×", "at_least": f"≥ {self.margin:.2f}×",
                    "band": f"{1 / self.margin:.2f}–{self.margin:.2f}×"}[self.direction]
        else:
            unit = "°" if s.unit == "°" else f" {s.unit}" if s.unit else ""
            text = {"up": f"≥ +{self.margin:g}{unit}", "down": f"≤ −{self.margin:g}{unit}",
                    "at_most": f"≤ {self.margin:+g}{unit}", "at_least": f"≥ {self.margin:+g}{unit}",
                    "band": f"±{self.margin:g}{unit}"}[self.direction]
        return f"{s.label} {text}"


# What the lexicon's phrases claim, in the describer's vocabulary. Margins are what a
# reader would notice: a tenth faster or slower, a quarter more bounce, 4 degrees of lean.
CLAIM_RULES: tuple[ClaimRule, ...] = (
    ClaimRule("root", r"\b(slowly|slow pace)\b", "speed", "down", 1.1, "moves slowly"),
    ClaimRule("root", r"\b(quickly|fast pace|fast)\b", "speed", "up", 1.1, "moves quickly"),
    ClaimRule("root", r"\bmoderate pace\b", "speed", "band", 1.15, "moves at a moderate pace"),
    ClaimRule("root", r"\b(clear|strong) bounce\b|\bbounces\b", "bounce", "up", 1.25, "clear / strong bounce"),
    ClaimRule("root", r"\bno bounce\b", "bounce", "down", 1.25, "no / slight bounce"),
    ClaimRule("root", r"\bsways?\b", "sway", "up", 1.25, "slight sway / sways side to side"),
    ClaimRule("root", r"\bpelvis held low\b", "pelvis_height", "down", 1.03, "pelvis held low, crouched"),
    ClaimRule("root", r"\bpelvis high\b", "pelvis_height", "up", 1.02, "pelvis high"),
    ClaimRule("root", r"\bstops and starts\b", "stopping", "up", 0.2, "stops and starts"),
    ClaimRule("root", r"\bhops\b", "hopping", "up", 0.2, "hops"),
    ClaimRule("backbone", r"\bleans forward (slightly|about)\b", "lean_deg", "up", 3.0, "leans forward slightly"),
    ClaimRule("backbone", r"\bleans forward strongly\b", "lean_deg", "up", 15.0, "leans forward strongly"),
    ClaimRule("backbone", r"\bleans back\b", "lean_deg", "down", 3.0, "leans back slightly"),
    ClaimRule("backbone", r"^upright$", "lean_deg", "at_most", 6.0, "upright"),
    ClaimRule("backbone", r"\bhunched\b", "hunch_deg", "up", 5.0, "hunched"),
    ClaimRule("backbone", r"\brounded back\b", "hunch_deg", "up", 3.0, "(slightly) rounded back"),
    ClaimRule("backbone", r"\bchest lifted\b", "hunch_deg", "down", 3.0, "chest lifted"),
    ClaimRule("backbone", r"\bhead (slightly )?down\b", "head_pitch_deg", "up", 5.0, "head up / (slightly) down"),
    ClaimRule("backbone", r"\bhead (held )?up\b", "head_pitch_deg", "down", 5.0, "head up / (slightly) down"),
    ClaimRule("backbone", r"\btwists\b", "twist_range_deg", "up", 1.2, "twists to the left / right"),
    ClaimRule("backbone", r"\bshoulders (rotate|turn)\b", "twist_range_deg", "up", 1.2, "shoulders rotate"),
    ClaimRule("backbone", r"\bstiff\b", "twist_range_deg", "down", 1.2, "stiff"),
    ClaimRule("backbone", r"\brocks\b", "roll_range_deg", "up", 1.25, "torso rocks (slightly / side to side)"),
    ClaimRule("arm", r"\bswings (forward and back|back and forth|with the steps)\b|\bswing\b", "arm_swing",
              "at_least", 0.4, "swings with the steps / a swing size"),
    ClaimRule("arm", r"\bhangs\b", "hand_height", "at_most", 0.1, "hangs relaxed at the side"),
    ClaimRule("arm", r"\bsmall swing\b", "arm_swing", "down", 1.15, "small swing"),
    ClaimRule("arm", r"\bwide swing\b", "arm_swing", "up", 1.15, "wide swing"),
    ClaimRule("arm", r"\bheld still\b", "arm_speed", "down", 2.0, "held still"),
    ClaimRule("arm", r"\belbow bent\b", "elbow_deg", "down", 5.0, "elbow bent"),
    ClaimRule("arm", r"\belbow slightly bent\b", "elbow_deg", "down", 2.0, "elbow slightly bent"),
    ClaimRule("arm", r"\belbow straight\b", "elbow_deg", "up", 3.0, "elbow straight"),
    ClaimRule("arm", r"\barm held out\b", "side_reach", "up", 0.05, "arm held out / close"),
    ClaimRule("arm", r"\barm held close\b", "side_reach", "down", 0.05, "arm held out / close"),
    ClaimRule("arm", r"\bhand at (hip|chest|shoulder|head) height\b", "hand_height", "up", 0.15,
              "hand at hip / chest / shoulder / head height"),
    ClaimRule("arm", r"\bextended to the side\b", "side_reach", "up", 0.2, "extended to the side"),
    ClaimRule("arm", r"\bextended forward\b", "forward_reach", "up", 0.2, "extended forward"),
    ClaimRule("leg", r"\blong steps\b", "step_length", "up", 1.05, "walks with long steps"),
    ClaimRule("leg", r"\bshort steps\b", "step_length", "down", 1.05, "walks with short steps"),
    ClaimRule("leg", r"\bsteps quickly\b", "cadence", "up", 1.1, "steps quickly"),
    ClaimRule("leg", r"\bsteps slowly\b", "cadence", "down", 1.1, "steps slowly"),
    ClaimRule("leg", r"\bknee bent\b", "knee_flexion_deg", "up", 5.0, "knee bent"),
    ClaimRule("leg", r"\bknee slightly bent\b", "knee_flexion_deg", "up", 2.0, "knee slightly bent"),
    ClaimRule("leg", r"\bleg straight$", "knee_flexion_deg", "down", 2.0, "leg straight"),
    ClaimRule("leg", r"\bstraight and stiff\b", "knee_flexion_deg", "down", 3.0, "legs straight and stiff"),
    ClaimRule("leg", r"\bwide stance\b", "stance_width", "up", 1.15, "wide stance"),
    ClaimRule("leg", r"\bnarrow stance\b", "stance_width", "down", 1.1, "narrow stance"),
    ClaimRule("leg", r"\bfeet cross over\b", "cross_share", "up", 0.2, "feet cross over"),
    ClaimRule("leg", r"\blifts the knee high\b", "knee_lift_deg", "up", 8.0, "lifts the knee high"),
    ClaimRule("leg", r"\bdrags the foot\b", "clearance", "down", 1.25, "drags the foot"),
    ClaimRule("leg", r"\bshuffles\b", "clearance", "down", 1.25, "shuffles"),
    ClaimRule("leg", r"\bon the toes\b", "toes_share", "up", 0.15, "on the toes"),
    ClaimRule("leg", r"\bon the heels\b", "heels_share", "up", 0.15, "on the heels"),
)
# In dataset 1 almost every style sways more than normal (normal's pelvis sways 0.04 m
# peak to peak against 0.055 m in dataset 2; the median dataset-1 style has 1.8× normal's
# pelvis sway and 1.6× its trunk roll), so a dataset-1 sway claim needs twice normal's.
DATASET_MARGINS: dict[tuple[int, str], float] = {(1, "sway"): 2.0, (1, "roll_range_deg"): 2.0}
# A claim the statistic leaves weak still stands when the describer writes its phrase on
# this much larger a share of the style's takes (or sides) than of normal's.
TEXT_EVIDENCE_SHARE = 0.3
# Effects this large (the rule's margin) with no claim on their statistic are listed as
# unclaimed, with the phrase that would say them. Twist range has no entry: the
# describer's "twists" means a held twist, not more rotation with the steps.
UNCLAIMED = {
    ("speed", "down"): "moves slowly", ("speed", "up"): "moves quickly",
    ("step_length", "down"): "short steps", ("step_length", "up"): "long steps",
    ("cadence", "down"): "steps slowly", ("cadence", "up"): "steps quickly",
    ("arm_swing", "down"): "small swing", ("arm_swing", "up"): "wide swing",
    ("lean_deg", "up"): "leans forward slightly", ("lean_deg", "down"): "leans back slightly",
    ("hunch_deg", "up"): "hunched", ("hunch_deg", "down"): "chest lifted",
    ("head_pitch_deg", "up"): "head down", ("head_pitch_deg", "down"): "head up",
    ("bounce", "up"): "clear bounce", ("roll_range_deg", "up"): "torso rocks side to side",
    ("sway", "up"): "sways side to side", ("knee_flexion_deg", "up"): "knee bent",
    ("stance_width", "up"): "wide stance", ("stance_width", "down"): "narrow stance",
    ("elbow_deg", "down"): "elbow bent", ("knee_lift_deg", "up"): "lifts the knee high",
    ("clearance", "down"): "shuffles", ("pelvis_height", "down"): "pelvis held low",
    ("twist_range_deg", "down"): "stiff", ("twist_range_deg", "up"): "shoulders rotate",
    ("toes_share", "up"): "on the toes",
    ("cross_share", "up"): "feet cross over", ("stopping", "up"): "stops and starts",
    ("hand_height", "up"): "hand at hip / chest height", ("side_reach", "up"): "extended to the side",
}

# The shared vocabulary of part texts (group, phrase, how the describer's wordings of it
# are found): the lexicon writes the phrase, the describer one of its paraphrases.
VOCABULARY: tuple[tuple[str, str, str], ...] = (
    ("root", "stays in place", r"stays in place|stays in one spot|remains in place|does not leave the spot"),
    ("root", "moves forward", r"\b(moves|travels|goes) (forward|ahead)"),
    ("root", "moves slowly", r"\bslowly\b|slow pace"),
    ("root", "moves at a moderate pace", r"moderate pace|steady pace|even pace"),
    ("root", "moves quickly", r"\bquickly\b|fast pace|\bfast\b|full speed"),
    ("root", "moves backward", r"\b(moves|travels|goes) backward"),
    ("root", "moves to the left / right", r"\b(moves|travels|goes) (sideways )?to the (left|right)"),
    ("root", "turns left / right", r"\bturns\b"),
    ("root", "no / slight bounce", r"\b(no|slight) bounce\b|bounces slightly"),
    ("root", "clear / strong bounce", r"\b(clear|strong) bounce\b|bounces (clearly|strongly)|bobs"),
    ("root", "pelvis held low, crouched", r"pelvis (held )?low"),
    ("root", "pelvis high", r"pelvis high"),
    ("root", "stops and starts", r"stops and starts|stopping and starting"),
    ("root", "slight sway / sways side to side", r"\bsways?\b"),
    ("root", "moves in a zigzag", r"zigzag"),
    ("root", "hops", r"\bhops\b"),
    ("backbone", "upright", r"upright"),
    ("backbone", "leans forward slightly", r"leans forward slightly|leans a little forward"),
    ("backbone", "leans forward strongly", r"leans forward strongly|leans far forward"),
    ("backbone", "leans back slightly", r"leans back"),
    ("backbone", "leans to the left / right", r"leans to the|tilts to the"),
    ("backbone", "hunched", r"hunched"),
    ("backbone", "(slightly) rounded back", r"rounded back"),
    ("backbone", "chest lifted", r"chest lifted"),
    ("backbone", "bows forward then straightens", r"\bbow"),
    ("backbone", "twists to the left / right", r"twists|turns the shoulders"),
    ("backbone", "torso rocks (slightly / side to side)", r"\brocks\b"),
    ("backbone", "head up / (slightly) down", r"head (held |tilted |slightly )?(up|down)"),
    ("backbone", "stiff", r"\bstiff\b"),
    ("backbone", "shoulders rotate", r"shoulders (rotate|turn)"),
    ("arm", "hangs relaxed at the side", r"hangs|rests at the side"),
    ("arm", "swings with the steps / a swing size", r"\bswing\b|\bswings (with|forward|back)"),
    ("arm", "very small swing", r"very small swing"),
    ("arm", "small swing", r"(?<!very )small swing"),
    ("arm", "moderate swing", r"moderate swing"),
    ("arm", "wide swing", r"(?<!very )wide swing"),
    ("arm", "very wide swing", r"very wide swing"),
    ("arm", "arm held out / close", r"arm (held|kept) (out|close)"),
    ("arm", "held still", r"held still|does not move"),
    ("arm", "hand at hip / chest / shoulder / head height", r"hand (held )?at (hip|chest|shoulder|head) height"),
    ("arm", "raised above the head", r"above the head"),
    ("arm", "extended forward", r"extended forward|stretched (out )?forward"),
    ("arm", "extended to the side", r"extended to the side|stretched (out )?to the side"),
    ("arm", "elbow bent", r"elbow bent|bent at the elbow"),
    ("arm", "elbow slightly bent", r"elbow slightly bent"),
    ("arm", "elbow straight", r"elbow straight|arm straight"),
    ("arm", "waves side to side", r"\bwaves\b"),
    ("arm", "hand on the hip", r"on the hip"),
    ("arm", "held behind the back", r"behind the back"),
    ("arm", "folded across the chest", r"folded across"),
    ("arm", "hand in the pocket", r"pocket"),
    ("arm", "punches forward", r"punch"),
    ("arm", "swings in big circles", r"circles"),
    ("arm", "flaps up and down", r"flaps"),
    ("leg", "walks with very long steps", r"very long (steps|strides)"),
    ("leg", "walks with long steps", r"(?<!very )long (steps|strides)"),
    ("leg", "walks with normal steps", r"normal (steps|strides)"),
    ("leg", "walks with short steps", r"(?<!very )short (steps|strides)"),
    ("leg", "walks with very short steps", r"very short (steps|strides)"),
    ("leg", "steps quickly", r"steps quickly|quick steps"),
    ("leg", "steps slowly", r"steps slowly|slow steps"),
    ("leg", "lifts the knee high", r"knee high"),
    ("leg", "knee bent", r"knee bent"),
    ("leg", "knee slightly bent", r"knee slightly bent"),
    ("leg", "leg straight", r"\bleg straight\b(?! and)"),
    ("leg", "legs straight and stiff", r"straight and stiff"),
    ("leg", "wide stance", r"wide stance|set wide apart"),
    ("leg", "narrow stance", r"narrow stance"),
    ("leg", "feet cross over", r"cross over"),
    ("leg", "kicks forward / to the side", r"\bkicks\b"),
    ("leg", "drags the foot", r"drags the foot"),
    ("leg", "shuffles", r"shuffles"),
    ("leg", "on the toes", r"on the toes"),
    ("leg", "on the heels", r"on the heels"),
    ("leg", "stands still", r"stands still|stays planted|stands in place"),
    ("leg", "hops on this leg", r"hops on"),
    ("leg", "limps, short stance on this leg", r"limps"),
)


# --- whole-body action clauses (smoogpt.text.action_clauses), checked on a motion ---------
@dataclass(frozen=True)
class ActionClaim:
    """A clause pattern of one part group that claims an action `smoogpt.motion.actions`
    measures. `side` takes the side from the clause's own words ("hops on the left foot")
    or, for an arm or a leg, from its part."""

    group: str           # "root", "backbone", "arm" or "leg"
    pattern: str         # regex searched in one clause; every wording of the describer's clause
    action: str          # key of ACTION_CHECKS


@dataclass(frozen=True)
class ActionVerdict:
    part: str
    clause: str
    action: str
    held: bool
    measured: str        # what the motion does, in words ("3 jumps on the spot")


ACTION_CLAIMS: tuple[ActionClaim, ...] = (
    ActionClaim("root", r"\bjumps up (and down )?(on the spot|in place)\b", "jump_on_spot"),
    ActionClaim("root", r"\b(jumps|leaps) (forward|backward|to the left|to the right) with both feet\b", "jump_travel"),
    ActionClaim("root", r"\b(jumping jacks|star jumps)\b", "jacks"),
    ActionClaim("root", r"\bhops on the (left|right) (foot|leg)\b", "hop"),
    ActionClaim("root", r"\b(lowers into a squat and rises|squats down and stands up again)\b", "squats"),
    ActionClaim("root", r"^(lowers into a squat|squats down)$", "squat_down"),
    ActionClaim("root", r"\b(rises|stands up) from a squat\b", "squat_up"),
    ActionClaim("root", r"\bsits down\b", "sit_down"),
    ActionClaim("root", r"\b(stands up from sitting|gets up from the seat)\b", "sit_up"),
    ActionClaim("root", r"^(stays seated|sits)$", "seated"),
    ActionClaim("root", r"\blies down (on the floor )?on the (back|front|side)\b", "lie_down"),
    ActionClaim("root", r"^lies (on the floor )?on the (back|front|side)\b", "lying"),
    ActionClaim("root", r"\b(gets|stands) up from the floor\b", "get_up"),
    ActionClaim("root", r"\bcrawls\b", "crawl"),
    ActionClaim("root", r"\b(turns|goes) upside down\b", "inverted"),
    ActionClaim("root", r"\b(kneels down|goes down on a knee)\b", "kneel"),
    ActionClaim("backbone", r"\bupside down\b|\bhead below the hips\b", "inverted"),
    ActionClaim("backbone", r"\btorso (horizontal|held level)\b", "horizontal"),
    ActionClaim("backbone", r"\blies face up\b", "face_up"),
    ActionClaim("backbone", r"\blies face down\b", "face_down"),
    ActionClaim("backbone", r"\bbends down (to|towards) the floor\b", "bend_floor"),
    ActionClaim("arm", r"\b(hands meet|claps the hands) in front of the chest\b", "claps"),
    ActionClaim("arm", r"\bthrows (with both hands|two-handed)\b", "two_hand_throw"),
    ActionClaim("arm", r"\bthrows (overhand|overarm)\b", "throw"),
    ActionClaim("arm", r"\b(circles the arm|swings the arm in a circle) overhead\b", "circle"),
    ActionClaim("arm", r"\b(reaches|stretches) up high\b", "reach"),
    ActionClaim("arm", r"\bhand (touches|reaches) the floor\b", "floor_touch"),
    ActionClaim("leg", r"\b(both feet leave the ground together|jumps off both feet)\b", "jump"),
    ActionClaim("leg", r"\b(jumps the feet apart|feet jump apart)\b", "jacks"),
    ActionClaim("leg", r"\bhops on the (left|right) (foot|leg)\b", "hop"),
    ActionClaim("leg", r"\bheld (bent|up) off the ground\b", "held_up"),
    ActionClaim("leg", r"\bkneels (down )?on the (left|right) knee\b", "kneel_side"),
    ActionClaim("leg", r"\b(knee on the floor while crawling|crawls on the knee)\b", "crawl"),
    ActionClaim("leg", r"\b(knee deeply bent|bends the knee deeply)\b", "deep_knee"),
    ActionClaim("leg", r"\b(seated|sits) with the knee bent\b", "seated_leg"),
    ActionClaim("leg", r"\b(lies|rests) on the floor\b", "on_floor"),
    ActionClaim("leg", r"\b(swings|goes) over the head\b", "inverted"),
)
_ACTION_COUNTS = {"once": 1, "twice": 2, "three times": 3, "several times": 4}
_COUNT = re.compile(r"\b(once|twice|three times|several times)\b")
_SIDE = re.compile(r"\b(left|right)\b")
_FACE = re.compile(r"\bon the (back|front|side)\b")
_TRAVEL = re.compile(r"\b(forward|backward|left|right)\b")


def _checks(a, clause: str, side: str) -> dict[str, tuple[int | bool, str]]:
    """Per action key: (the measured count, or a bool, and its words) for one clause."""
    face = (_FACE.search(clause) or [None, ""])[1]
    travel = (_TRAVEL.search(clause.split("with both feet")[0]) or [None, ""])[1]
    arm, leg = a.arm(side), a.leg(side)
    flip = next((kind for word, kind in (("cartwheel", "sideways"), ("backflip", "backward"), ("forward flip", "forward"))
                 if word in clause), None)
    lying_words = f"lying {a.lying}" if a.lying else "not lying"
    return {
        "jump_on_spot": (a.jumps if not a.jump_direction else 0, f"{a.jumps} jumps {a.jump_direction or 'on the spot'}"),
        "jump_travel": (a.jumps if a.jump_direction == travel else 0, f"{a.jumps} jumps {a.jump_direction or 'on the spot'}"),
        "jacks": (a.jacks, f"{a.jacks} jumping jacks"),
        "hop": (leg.hops, f"{leg.hops} hops on the {side} foot"),
        "squats": (a.squats, f"{a.squats} squats"),
        "squat_down": (a.squat_end, "ends squatting" if a.squat_end else "does not end squatting"),
        "squat_up": (a.squat_start, "starts squatting" if a.squat_start else "does not start squatting"),
        "sit_down": (a.sit_end and not a.sit_start, f"seated at start {a.sit_start}, at end {a.sit_end}"),
        "sit_up": (a.sit_start and not a.sit_end, f"seated at start {a.sit_start}, at end {a.sit_end}"),
        "seated": (a.sit_start and a.sit_end, f"seated at start {a.sit_start}, at end {a.sit_end}"),
        "lie_down": (a.gets_down and a.lying_end == face, f"gets down {a.gets_down}, {lying_words}"),
        "lying": (a.lying_start == face or a.lying_end == face, lying_words),
        "get_up": (a.gets_up, "gets up from the floor" if a.gets_up else "does not get up from the floor"),
        "crawl": (a.crawl_share >= 0.5, f"on hands and knees {a.crawl_share:.0%} of the time"),
        "inverted": (a.inverted_share > 0 and (flip is None or a.flip == flip),
                     f"upside down {a.inverted_share:.0%} of the time, {a.flip or 'no'} rotation"),
        "kneel": (bool(a.kneel), f"kneels: {a.kneel or 'no'}"),
        "kneel_side": (a.kneel in (side, "both"), f"kneels: {a.kneel or 'no'}"),
        "horizontal": (bool(a.lying) or a.crawl_share >= 0.5, f"{lying_words}, crawling {a.crawl_share:.0%}"),
        "face_up": (a.lying == "back", lying_words),
        "face_down": (a.lying == "front", lying_words),
        "bend_floor": (a.bend_to_floor, "a hand reaches the floor" if a.bend_to_floor else "no hand at the floor"),
        "claps": (a.claps, f"{a.claps} claps"),
        "two_hand_throw": (a.two_hand_throws, f"{a.two_hand_throws} two-handed throws"),
        "throw": (arm.throws, f"{arm.throws} overhand throws with the {side} hand"),
        "circle": (arm.circles, f"{arm.circles} circles of the {side} arm"),
        "reach": (arm.reaches_up, f"{side} hand reaches up: {arm.reaches_up}"),
        "floor_touch": (arm.floor_touches > 0 or a.crawl_share >= 0.5, f"{arm.floor_touches} touches of the floor"),
        "jump": (a.jumps, f"{a.jumps} two-footed jumps"),
        "held_up": (leg.held_up_share > 0, f"{side} foot held up {leg.held_up_share:.0%} of the time"),
        "deep_knee": (a.squats > 0 or a.squat_start or a.squat_end, f"{a.squats} squats"),
        "seated_leg": (a.sit_start or a.sit_end, f"seated at start {a.sit_start}, at end {a.sit_end}"),
        "on_floor": (bool(a.lying), lying_words),
    }


def parse_action_claims(parts: dict[str, str]) -> list[tuple[str, str, ActionClaim]]:
    """(part, clause, claim) for every action clause in six part texts."""
    out = []
    for part, text in parts.items():
        group = "arm" if part.endswith("_arm") else "leg" if part.endswith("_leg") else part
        for clause in (c.strip() for c in re.split(r",\s*", text or "")):
            for claim in ACTION_CLAIMS:
                if claim.group == group and re.search(claim.pattern, clause):
                    out.append((part, clause, claim))
                    break
    return out


def check_action_claims(parts: dict[str, str], motion) -> list[ActionVerdict]:
    """Whether a motion does what the action clauses of its six part texts say: one verdict
    per action clause. `motion` is joints (T, 22, 3) or already measured MotionStats. A stated
    count ("twice") holds within one (several: three or more); without one, once is enough."""
    from smoogpt.motion.kinematics import MotionStats, measure

    stats = motion if isinstance(motion, MotionStats) else measure(np.asarray(motion))
    verdicts = []
    for part, clause, claim in parse_action_claims(parts):
        side_word = _SIDE.search(clause) if claim.action in ("hop", "kneel_side") else None
        side = side_word.group(1) if side_word else part.split("_")[0] if "_" in part else "left"
        value, words = _checks(stats.actions, clause, side)[claim.action]
        if isinstance(value, bool):
            held = value
        else:
            count = _COUNT.search(clause)
            stated = _ACTION_COUNTS[count.group(1)] if count else None
            held = value >= 1 if stated is None else (value >= 3 if stated == 4 else abs(value - stated) <= 1)
        verdicts.append(ActionVerdict(part, clause, claim.action, bool(held), words))
    return verdicts
