"""The text space measured: how each Bandai style moves compared with `normal`, whether the
style lexicon says the same, how well the describer agrees with the content labels, and
what the language model's corpus holds (the report docs/text_space.md).

    measured = measure_takes(load_takes())                  # describer numbers + texts, once per take
    rows = style_comparison(measured)                       # style vs normal, same content and dataset
    checks = check_lexicon(load_style_lexicon(), rows, phrase_shares(measured))
    result = run_text_space_bench(takes, corpus_dir=Path("runs/corpus"))   # all of it, JSON-able
    plot_style_heatmap(result["styles"]["walk"], Path("docs/text_space_styles.png"))
    report = text_space_markdown(result, agreement_markdown, "text_space_styles.png")

Style vs normal. For each dataset, style and content, a statistic's value is the median
over that group's takes (the mean for 0/1 flags) of `MotionStats.summary()` plus a few
per-side means (`measure_takes`); the style's relative value is that divided by the
`normal` value of the same content and dataset (ratios: speed, step length, ...) or minus
it (differences: angles in degrees, hand height and reach in arm lengths, shares), and a
style's row is the median of its per-content relative values. Content sets:
`WALK_CONTENTS` (dataset 1: walk, walk-back, walk-left, walk-right with one or two takes
per style each; dataset 2: walk, walk-turn-left, walk-turn-right with 17-41), `RUN_CONTENTS`
and `IN_PLACE_CONTENTS`. A cadence or step length of 0 means the foot contacts gave no
steps; such takes are left out of that statistic instead of counting as zero.

Lexicon check. Each Bandai entry's part texts are split into clauses (keeping the
describer's two-clause phrases such as "stiff, no rotation" whole); a clause that one of
`CLAIM_RULES` reads claims that one statistic differs from normal in one direction by the
rule's margin (`DATASET_MARGINS` raises it for dataset-1 sway). Against each dataset the
entry comes from, the claim is "supported" (margin met), "contradicted" (the other way by
the margin, or outside a band such as "at a moderate pace"), "supported by the texts" (in
between, but the describer writes the phrase on `TEXT_EVIDENCE_SHARE` more of the style's
takes than of normal's) or "weak"; a clause no rule reads is "no rule". Effects a margin
large that no clause claims are listed as "unclaimed", so that the lexicon can say them.
"""

from __future__ import annotations

import json
import logging
import math
import re
from collections import defaultdict
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np
from tqdm import tqdm

from smoogpt import skeleton as sk
from smoogpt.text.describer import agreement_table, describe_stats
from smoogpt.text.kinematics import THRESHOLDS, Thresholds, measure
from smoogpt.text.lexicon import NEUTRAL_PART_TEXT, StyleLexicon

log = logging.getLogger(__name__)

REFERENCE_STYLE = "normal"
# Contents that every style of a dataset walks; run and dash are compared on their own.
WALK_CONTENTS: dict[int, tuple[str, ...]] = {1: ("walk", "walk-back", "walk-left", "walk-right"),
                                             2: ("walk", "walk-turn-left", "walk-turn-right")}
RUN_CONTENTS: dict[int, tuple[str, ...]] = {1: ("run", "dash"), 2: ("run",)}
# Contents done on the spot: the style's backbone and arm texts apply to them too.
IN_PLACE_CONTENTS: dict[int, tuple[str, ...]] = {
    1: ("bow", "bye", "byebye", "guide"),
    2: ("raise-up-both-hands", "raise-up-left-hand", "raise-up-right-hand", "wave-both-hands", "wave-left-hand",
        "wave-right-hand")}
CONTENT_SETS = {"walk": WALK_CONTENTS, "run": RUN_CONTENTS, "in_place": IN_PLACE_CONTENTS}
IN_PLACE_KEYS = ("lean_deg", "hunch_deg", "head_pitch_deg", "roll_range_deg", "twist_range_deg", "elbow_deg",
                 "hand_height", "arm_speed", "knee_flexion_deg", "stance_width", "pelvis_height")
DATASET_SOURCES = {1: "bandai-1", 2: "bandai-2"}
_NOT_MEASURED_WHEN_ZERO = ("cadence", "step_length")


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
_UNCLAIMED = {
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
_GROUP_PARTS = {"root": ("root",), "backbone": ("backbone",), "arm": ("left_arm", "right_arm"),
                "leg": ("left_leg", "right_leg")}


@dataclass(frozen=True)
class MeasuredTake:
    """One take's labels, its describer numbers (`values`, NaN = not measured) and texts."""

    take_id: str
    dataset: int
    content: str
    style: str
    split: str
    values: dict
    parts: dict
    global_text: str


def measure_takes(takes: Iterable, seed: int = 0, thresholds: Thresholds = THRESHOLDS,
                  progress: bool = False) -> list[MeasuredTake]:
    """Measure and describe takes (objects like `smoogpt.data.Take`) once each.

    `values` holds `MotionStats.summary()` plus, as means of the two sides, `toes_share`,
    `heels_share`, `cross_share`, `side_reach` and `forward_reach`, and 0/1 flags
    `stopping` (a still phase between moving ones) and `hopping`; a cadence or step
    length of 0 becomes NaN (no steps found).
    """
    measured = []
    for take in tqdm(list(takes), desc="describe", disable=not progress):
        stats = measure(take.joints, thresholds)
        values = dict(stats.summary())
        legs, arms = (stats.left_leg, stats.right_leg), (stats.left_arm, stats.right_arm)
        values.update(
            toes_share=float(np.mean([leg.toes_share for leg in legs])),
            heels_share=float(np.mean([leg.heels_share for leg in legs])),
            cross_share=float(np.mean([leg.cross_share for leg in legs])),
            side_reach=float(np.mean([arm.side_reach for arm in arms])),
            forward_reach=float(np.mean([arm.forward_reach for arm in arms])),
            stopping=float(stats.root.stops > 0), hopping=float(stats.root.hops > 0))
        for key in _NOT_MEASURED_WHEN_ZERO:
            if values[key] <= 0:
                values[key] = math.nan
        texts = describe_stats(stats, seed, thresholds)
        measured.append(MeasuredTake(take.take_id, take.dataset, take.content, take.style, take.split,
                                     values, texts["parts"], texts["global"]))
    return measured


def style_comparison(measured: Sequence[MeasuredTake], contents: dict[int, tuple[str, ...]] = WALK_CONTENTS,
                     reference: str = REFERENCE_STYLE) -> list[dict]:
    """Each dataset's styles against `reference`, over `contents` (dataset → content names).

    Returns one row per (dataset, style), the reference included, sorted by dataset then
    style (the reference first): {"dataset", "style", "takes", "reference_takes", "contents", "median" (the
    style's own median, or mean for 0/1 flags, over all its takes of these contents),
    "reference_median", "relative" (median over contents of the per-content relative
    value), "per_content" ({content: {"takes", "relative"}})}; values keyed by STATISTICS keys.
    """
    groups: dict[tuple[int, str, str], list[MeasuredTake]] = defaultdict(list)
    for m in measured:
        if m.content in contents.get(m.dataset, ()):
            groups[(m.dataset, m.style, m.content)].append(m)
    rows = []
    for dataset in sorted(contents):
        styles = sorted({s for d, s, _ in groups if d == dataset}, key=lambda s: (s != reference, s))
        if reference not in styles:
            continue
        ref = [m for (d, s, _), ms in groups.items() if d == dataset and s == reference for m in ms]
        for style in styles:
            own = [m for (d, s, _), ms in groups.items() if d == dataset and s == style for m in ms]
            per_content = {}
            for content in contents[dataset]:
                a, b = groups.get((dataset, style, content)), groups.get((dataset, reference, content))
                if not a or not b:
                    continue
                per_content[content] = {
                    "takes": len(a),
                    "relative": {s.key: s.relative(s.summarise([m.values[s.key] for m in a]),
                                                   s.summarise([m.values[s.key] for m in b])) for s in STATISTICS}}
            if not per_content:
                continue
            relative = {}
            for s in STATISTICS:
                finite = [c["relative"][s.key] for c in per_content.values() if np.isfinite(c["relative"][s.key])]
                relative[s.key] = float(np.median(finite)) if finite else math.nan
            rows.append({
                "dataset": dataset, "style": style, "takes": len(own), "reference_takes": len(ref),
                "contents": list(per_content),
                "median": {s.key: s.summarise([m.values[s.key] for m in own]) for s in STATISTICS},
                "reference_median": {s.key: s.summarise([m.values[s.key] for m in ref]) for s in STATISTICS},
                "relative": relative,
                "per_content": per_content,
            })
    return rows


def phrase_shares(measured: Sequence[MeasuredTake], contents: dict[int, tuple[str, ...]] = WALK_CONTENTS
                  ) -> dict[str, dict[str, float]]:
    """Share of takes (arms and legs: of take sides) whose describer text has each VOCABULARY phrase.

    Keys "dataset/style" (e.g. "2/elderly") → {phrase: share}, over `contents`.
    """
    groups: dict[str, list[MeasuredTake]] = defaultdict(list)
    for m in measured:
        if m.content in contents.get(m.dataset, ()):
            groups[f"{m.dataset}/{m.style}"].append(m)
    result = {}
    for key in sorted(groups):
        shares = {}
        for group, phrase, pattern in VOCABULARY:
            texts = [m.parts[p] for m in groups[key] for p in _GROUP_PARTS[group]]
            shares[_phrase_key(group, phrase)] = sum(bool(re.search(pattern, t)) for t in texts) / len(texts)
        result[key] = shares
    return result


def _phrase_key(group: str, phrase: str) -> str:
    return f"{group}: {phrase}"


def vocabulary_coverage(measured: Sequence[MeasuredTake]) -> list[dict]:
    """How many takes' describer texts use each VOCABULARY phrase: [{"group", "phrase", "takes"}]."""
    rows = []
    for group, phrase, pattern in VOCABULARY:
        count = sum(any(re.search(pattern, m.parts[p]) for p in _GROUP_PARTS[group]) for m in measured)
        rows.append({"group": group, "phrase": phrase, "takes": count})
    return rows


def stop_phrase_audit(measured: Sequence[MeasuredTake]) -> dict:
    """Root texts saying "stops and starts" against a measured stop (a still phase between moving ones).

    Returns {"texts": takes whose root text says it, "with_stop": of those, takes with a
    measured stop, "stops": takes with a measured stop}.
    """
    says = [m for m in measured if re.search(r"stops and starts|stopping and starting", m.parts["root"])]
    return {"texts": len(says), "with_stop": sum(m.values["stopping"] > 0 for m in says),
            "stops": sum(m.values["stopping"] > 0 for m in measured)}


# Describer phrases whose second clause belongs to the first ("stiff, no rotation"):
# the lexicon check keeps them in one clause.
_COMPOUND_PHRASES = ("stiff, no rotation", "knee bent, legs flexed", "pelvis held low, crouched")


def _clauses(text: str) -> list[str]:
    protected = text
    for phrase in _COMPOUND_PHRASES:
        protected = protected.replace(phrase, phrase.replace(", ", "\0"))
    return [c.strip().replace("\0", ", ") for c in re.split(r"[,.;]", protected) if c.strip()]


def _group(part: str) -> str:
    return part.split("_")[-1] if "_" in part else part


def _rule_for(rule: ClaimRule, dataset: int) -> ClaimRule:
    margin = DATASET_MARGINS.get((dataset, rule.statistic))
    return rule if margin is None or rule.direction != "up" else replace(rule, margin=margin)


def _part_clauses(entry) -> list[tuple[str, str, str]]:
    """(part label, group, clause) of an entry's non-neutral part texts; a left/right pair
    with the same text is listed once, labelled "arms" / "legs"."""
    items = []
    for part in sk.PART_NAMES:
        text, group = entry.parts[part], _group(part)
        if text == NEUTRAL_PART_TEXT:
            continue
        mirror = part.replace("left_", "right_") if part.startswith("left_") else part.replace("right_", "left_")
        if part.startswith("right_") and entry.parts[mirror] == text:
            continue
        label = f"{group}s" if mirror != part and entry.parts[mirror] == text else part
        items += [(label, group, clause) for clause in _clauses(text)]
    return items


def _check_clause(rule: ClaimRule, row: dict, shares: dict | None, reference: dict | None) -> dict:
    rule = _rule_for(rule, row["dataset"])
    relative = row["relative"][rule.statistic]
    verdict = rule.verdict(relative)
    share = ref_share = None
    if shares is not None and reference is not None and rule.phrase:
        key = _phrase_key(rule.group, rule.phrase)
        share, ref_share = shares[key], reference[key]
        if verdict == "weak" and share - ref_share >= TEXT_EVIDENCE_SHARE:
            verdict = "supported by the texts"
    return {"statistic": rule.statistic, "expected": rule.expectation(),
            "relative": relative if np.isfinite(relative) else None, "verdict": verdict,
            "text_share": share, "normal_text_share": ref_share}


def check_lexicon(lexicon: StyleLexicon, rows: Sequence[dict], shares: dict | None = None) -> list[dict]:
    """Every claim of the Bandai entries checked against `style_comparison` rows.

    `shares`: `phrase_shares` of the same contents, the second line of evidence (a weak
    claim whose phrase the describer writes on TEXT_EVIDENCE_SHARE more of the style's
    takes than of normal's is "supported by the texts"). Returns one dict per (entry,
    dataset, part, clause, rule): {"entry", "style", "dataset", "part", "clause",
    "statistic", "expected", "relative", "verdict", "text_share", "normal_text_share"},
    verdict one of "supported", "supported by the texts", "weak", "contradicted", "not
    measured", "no rule"; then per (entry, dataset) the effects no clause claims (verdict
    "unclaimed", clause = the phrase that would say it). A left/right pair with the same
    text is checked once, as part "arms" / "legs".
    """
    checks = []
    for row in rows:
        dataset, style = row["dataset"], row["style"]
        entry = lexicon.lookup(style)
        if entry is None or DATASET_SOURCES[dataset] not in entry.sources:
            continue
        key = f"{dataset}/{style}"
        own = shares.get(key) if shares else None
        reference = shares.get(f"{dataset}/{REFERENCE_STYLE}") if shares else None
        base = {"entry": entry.name, "style": style, "dataset": dataset}
        claimed: set[str] = set()
        for label, group, clause in _part_clauses(entry):
            rules = [r for r in CLAIM_RULES if r.group == group and re.search(r.pattern, clause)]
            if not rules:
                checks.append({**base, "part": label, "clause": clause, "statistic": "", "expected": "",
                               "relative": None, "verdict": "no rule", "text_share": None,
                               "normal_text_share": None})
            for rule in rules:
                claimed.add(rule.statistic)
                checks.append({**base, "part": label, "clause": clause, **_check_clause(rule, row, own, reference)})
        if style == REFERENCE_STYLE:
            continue
        for (statistic, direction), phrase in _UNCLAIMED.items():
            rule = _rule_for(next(r for r in CLAIM_RULES if r.statistic == statistic and r.direction == direction),
                             dataset)
            if statistic in claimed or rule.verdict(row["relative"][statistic]) != "supported":
                continue
            checks.append({**base, "part": rule.group, "clause": phrase,
                           **_check_clause(rule, row, own, reference), "verdict": "unclaimed"})
    return checks




def lexicon_changes(previous: StyleLexicon, current: StyleLexicon, rows: Sequence[dict],
                    shares: dict | None = None) -> list[dict]:
    """What changed in the Bandai entries from `previous` to `current`, with the verdicts.

    Returns one dict per Bandai entry whose definition or part texts differ: {"entry",
    "definition_changed", "removed", "added"}; "removed" / "added" list {"part", "clause",
    "checks": [{"dataset", "statistic", "relative", "verdict"}]} of the clauses only one
    of the two lexicons has, checked against the same `style_comparison` rows.
    """
    def index(lexicon):
        found = defaultdict(list)
        for c in check_lexicon(lexicon, rows, shares):
            if c["verdict"] != "unclaimed":
                found[(c["entry"], c["part"], c["clause"])].append(
                    {k: c[k] for k in ("dataset", "statistic", "relative", "verdict")})
        return found

    before, after = index(previous), index(current)
    changes = []
    for entry in current:
        if not set(entry.sources) & set(DATASET_SOURCES.values()) or entry.name not in previous:
            continue
        old = previous.get(entry.name)
        if old.parts == entry.parts and old.definition == entry.definition:
            continue
        old_clauses = [(label, clause) for label, _, clause in _part_clauses(old)]
        new_clauses = [(label, clause) for label, _, clause in _part_clauses(entry)]
        changes.append({
            "entry": entry.name, "definition_changed": old.definition != entry.definition,
            "removed": [{"part": label, "clause": clause, "checks": before[(entry.name, label, clause)]}
                        for label, clause in old_clauses if (label, clause) not in new_clauses],
            "added": [{"part": label, "clause": clause, "checks": after[(entry.name, label, clause)]}
                      for label, clause in new_clauses if (label, clause) not in old_clauses],
        })
    return changes


def missing_steps(measured: Sequence[MeasuredTake]) -> dict:
    """Locomotion takes whose foot contacts gave no cadence: {"walk"/"run": {"takes", "missing", "take_ids"}}."""
    result = {}
    for name, contents in (("walk", WALK_CONTENTS), ("run", RUN_CONTENTS)):
        chosen = [m for m in measured if m.content in contents.get(m.dataset, ())]
        ids = [m.take_id for m in chosen if not np.isfinite(m.values["cadence"])]
        result[name] = {"takes": len(chosen), "missing": len(ids), "take_ids": ids}
    return result


def corpus_lexicon_match(corpus_dir: Path, lexicon: StyleLexicon) -> dict | None:
    """Whether the corpus's lexicon-sourced compose records carry this lexicon's part texts.

    Returns {"records": compose records whose style input is the lexicon, "current":
    those whose style parts equal the entry's parts now} over every {split}.jsonl, or None
    without a corpus. Fewer current than records: the corpus predates the lexicon.
    """
    files = sorted(Path(corpus_dir).glob("*.jsonl")) if corpus_dir is not None else []
    if not files:
        return None
    records = current = 0
    for path in files:
        with open(path) as f:
            for line in f:
                if '"style_input": "lexicon"' not in line:
                    continue
                record = json.loads(line)
                entry = lexicon.lookup(record["meta"]["style"])
                records += 1
                current += entry is not None and record["style_parts"] == entry.parts
    return {"records": records, "current": current}


def corpus_statistics(corpus_dir: Path) -> dict | None:
    """The corpus builder's stats.json of `corpus_dir` (None when it is not there)."""
    path = Path(corpus_dir) / "stats.json"
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def run_text_space_bench(takes: Sequence, corpus_dir: Path | None = None, lexicon: StyleLexicon | None = None,
                         previous_lexicon: StyleLexicon | None = None, seed: int = 0,
                         thresholds: Thresholds = THRESHOLDS, progress: bool = False) -> dict:
    """The whole bench on `takes` (every take of the dataset, `smoogpt.data.Take`s).

    `lexicon` defaults to the shipped style lexicon; with `previous_lexicon` the result
    also lists what changed in the Bandai entries. Returns a JSON-able dict (NaN where a
    value was not measured): "styles" ({"walk": rows, "run": rows} of `style_comparison`),
    "phrases" (`phrase_shares` over the walk contents), "lexicon_checks",
    "lexicon_changes" (or None), "agreement" ({"test": {"takes", "rows"}, "all": ...}),
    "vocabulary" (`vocabulary_coverage` over every take), "stop_phrases",
    "missing_steps", "in_place_checks" (the backbone claims against the in-place
    contents), "corpus" (stats.json or None), "corpus_lexicon" (`corpus_lexicon_match`),
    "corpus_dir", "thresholds", "seed", "takes".
    """
    from smoogpt.text.lexicon import load_style_lexicon

    lexicon = lexicon if lexicon is not None else load_style_lexicon()
    takes = list(takes)
    log.info("describing %d takes", len(takes))
    measured = measure_takes(takes, seed, thresholds, progress=progress)
    styles = {name: style_comparison(measured, contents) for name, contents in CONTENT_SETS.items()}
    phrases = phrase_shares(measured)
    log.info("describer agreement on the test split and on all takes")
    agreement = {split: {"takes": len(chosen), "rows": agreement_table(chosen, seed=seed, thresholds=thresholds)}
                 for split, chosen in (("test", [t for t in takes if t.split == "test"]), ("all", takes))}
    corpus = corpus_statistics(corpus_dir) if corpus_dir is not None else None
    log.info("style separation of the Bandai-2 walks")
    separation = _style_separation(takes, lexicon)
    if corpus_dir is not None and corpus is None:
        log.warning("no corpus statistics at %s/stats.json", corpus_dir)
    return {
        "seed": seed,
        "takes": len(takes),
        "style_separation": separation,
        "styles": styles,
        "phrases": phrases,
        "lexicon_checks": check_lexicon(lexicon, styles["walk"], phrases),
        "lexicon_changes": (lexicon_changes(previous_lexicon, lexicon, styles["walk"], phrases)
                            if previous_lexicon is not None else None),
        "agreement": agreement,
        "vocabulary": vocabulary_coverage(measured),
        "stop_phrases": stop_phrase_audit(measured),
        "missing_steps": missing_steps(measured),
        "in_place_checks": [c for c in check_lexicon(lexicon, styles["in_place"])
                            if c["part"] == "backbone" and c["verdict"] != "unclaimed"],
        "corpus_lexicon": corpus_lexicon_match(corpus_dir, lexicon) if corpus is not None else None,
        "corpus": corpus,
        "corpus_dir": str(corpus_dir) if corpus_dir is not None else None,
        "thresholds": {k: getattr(thresholds, k) for k in _THRESHOLD_KEYS},
    }


def _separation_section(result: dict) -> list[str]:
    from smoogpt.eval.bench.separation import separation_markdown
    from smoogpt.text.calibration import load_calibration

    before = result.get("style_separation_before")
    text = separation_markdown(result["style_separation"], before, load_calibration())
    if before and result.get("style_separation_before_source"):
        text += f"\n*Before*: {result['style_separation_before_source']}.\n"
    return [text]


def _style_separation(takes: Sequence, lexicon: StyleLexicon) -> dict:
    from smoogpt.eval.bench.separation import describe_takes, separation_takes, style_separation
    from smoogpt.text.grounding import SentenceEncoder
    from smoogpt.text.lexicon_calibration import style_walk_texts

    walks = separation_takes(takes)
    return style_separation(walks, describe_takes(walks), SentenceEncoder(), lexicon, style_walk_texts(takes))


# --- plot -------------------------------------------------------------------------------
HEATMAP_KEYS = TABLE_KEYS + ("twist_range_deg", "sway", "knee_lift_deg", "clearance", "hand_height", "cross_share")


def _axis_label(s: Statistic) -> str:
    if s.kind == "ratio":
        return f"{s.label} (×{2 ** s.scale:.2g})" if s.scale != 1.0 else s.label
    unit = "°" if s.unit == "°" else f" {s.unit}"
    return f"{s.label} (±{s.scale:g}{unit})"


def plot_style_heatmap(rows: Sequence[dict], path: Path, keys: Sequence[str] = HEATMAP_KEYS) -> Path:
    """Heatmap of style × statistic relative to normal (`style_comparison` rows) → PNG.

    Red: more than normal, blue: less; each cell carries its value (ratio or difference).
    Full colour at ½× / 2× for ratios unless the column label gives another factor, and at
    the ± amount in the label for differences. One block per dataset, normal left out.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    shown = [r for r in rows if r["style"] != REFERENCE_STYLE]
    stats = [STATISTIC[k] for k in keys]
    colours = np.array([[s.colour(r["relative"][s.key]) for s in stats] for r in shown])
    labels = [f"{r['style']} (d{r['dataset']}, {r['takes']} takes)" for r in shown]
    fig, ax = plt.subplots(figsize=(1.6 + 0.8 * len(stats), 1.9 + 0.42 * len(shown)))
    image = ax.imshow(np.ma.masked_invalid(colours), cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    for i in range(len(shown)):
        for k, s in enumerate(stats):
            strong = np.isfinite(colours[i, k]) and abs(colours[i, k]) > 0.6
            ax.text(k, i, s.format(shown[i]["relative"][s.key]), ha="center", va="center", fontsize=7.5,
                    color="white" if strong else "black")
    ax.set_xticks(range(len(stats)), [_axis_label(s) for s in stats], rotation=40, ha="right", fontsize=9)
    ax.set_yticks(range(len(shown)), labels, fontsize=9)
    for i in range(1, len(shown)):
        if shown[i]["dataset"] != shown[i - 1]["dataset"]:
            ax.axhline(i - 0.5, color="black", linewidth=2)
    ax.set_title("Bandai styles vs normal of the same dataset and content (walk contents):\n"
                 "ratio (×) or difference (±; hand height and reach in arm lengths, shares of contact frames)",
                 fontsize=10)
    bar = fig.colorbar(image, ax=ax, fraction=0.025, pad=0.01)
    bar.set_ticks([-1, 0, 1], labels=["less\n(½× or −)", "as normal", "more\n(2× or +)"], fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --- markdown ---------------------------------------------------------------------------
_THRESHOLD_KEYS = ("still_speed", "slow_speed", "fast_speed", "run_speed", "lean_slight_deg", "lean_strong_deg",
                   "lean_back_deg", "hunch_deg", "sway_min", "crouch_ratio", "high_pelvis_ratio", "swing_min",
                   "elbow_bent_deg", "elbow_straight_deg", "knee_lift_deg", "cross_share", "shuffle_clearance",
                   "toes_share")
_ABSOLUTE_UNITS = {"speed": "m/s", "step_length": "m", "cadence": "/min", "arm_swing": "m", "arm_speed": "m/s",
                   "pelvis_height": "m", "bounce": "m", "sway": "m", "stance_width": "m", "clearance": "m",
                   "twist_range_deg": "°", "roll_range_deg": "°"}
_MARKS = {"supported": "✓", "supported by the texts": "✓ (texts)", "weak": "~", "contradicted": "✗",
          "not measured": "–", "no rule": "no rule"}


def _absolute(s: Statistic, value: float) -> str:
    if not np.isfinite(value):
        return "–"
    unit = _ABSOLUTE_UNITS.get(s.key, s.unit if s.unit == "°" else "")
    if unit in ("°", "/min"):
        return f"{value:.0f}{unit}"
    return f"{value:.2f} {unit}".strip()


def style_table_markdown(rows: Sequence[dict], keys: Sequence[str] = TABLE_KEYS) -> str:
    """Style-vs-normal rows as a markdown table (the reference rows give absolute values)."""
    stats = [STATISTIC[k] for k in keys]
    head = "| dataset | style | takes | " + " | ".join(
        s.label + ("" if s.kind == "ratio" else f" ({s.unit})") for s in stats) + " |"
    lines = [head, "|---|---|---:|" + "---:|" * len(stats)]
    for r in rows:
        if r["style"] == REFERENCE_STYLE:
            cells = [_absolute(s, r["median"][s.key]) for s in stats]
            name = f"**{r['style']}** (absolute)"
        else:
            cells = [s.format(r["relative"][s.key]) for s in stats]
            name = r["style"]
        lines.append(f"| {r['dataset']} | {name} | {r['takes']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _measured(check: dict) -> str:
    s = STATISTIC.get(check["statistic"])
    if s is None or check["relative"] is None:
        return ""
    return f"{s.label} {s.format(check['relative'])}"


def _claims_markdown(checks: Sequence[dict]) -> str:
    """One row per (entry, dataset, part): each clause with its measurements and marks."""
    grouped: dict[tuple, dict[str, list[str]]] = defaultdict(dict)
    for c in checks:
        if c["verdict"] == "unclaimed":
            continue
        measured = _measured(c)
        grouped[(c["entry"], c["dataset"], c["part"])].setdefault(c["clause"], []).append(
            f"{measured + ': ' if measured else ''}{_MARKS[c['verdict']]}")
    lines = ["| entry | dataset | part | clauses (measured vs normal: verdict) |", "|---|---:|---|---|"]
    lines += [f"| {entry} | {dataset} | {part} | "
              + "; ".join(f"{clause} ({', '.join(marks)})" for clause, marks in clauses.items()) + " |"
              for (entry, dataset, part), clauses in grouped.items()]
    return "\n".join(lines)


def _unclaimed_markdown(checks: Sequence[dict]) -> str:
    grouped: dict[tuple, list[str]] = defaultdict(list)
    for c in checks:
        if c["verdict"] == "unclaimed":
            grouped[(c["entry"], c["dataset"])].append(f"{c['clause']} ({_measured(c)})")
    lines = ["| entry | dataset | measured but not said |", "|---|---:|---|"]
    lines += [f"| {entry} | {dataset} | {'; '.join(items)} |" for (entry, dataset), items in grouped.items()]
    return "\n".join(lines)


# Why a clause went although the measurement supports it (matched on the clause text).
REMOVAL_REASONS: tuple[tuple[str, str], ...] = (
    ("twists", "the describer's \"twists to the left\" is a held twist of the shoulders against the hips; "
               "more rotation with the steps has no phrase"),
    ("hangs relaxed at the side", "the arms swing; the describer says \"hangs\" only for an arm that does not"),
    ("drags the foot", "the describer's \"drags the foot\" is one foot lower than the other; both low is "
                       "\"shuffles\""),
    ("knee bent", "now the describer's whole phrase \"knee bent, legs flexed\""),
    ("held still in front of the body", "not vocabulary; now \"held still\""),
    ("hand at hip height", "the hands are held higher, at chest height"),
    ("sways from side to side", "moved to the part whose sway the data shows"),
    ("raised above the head and extended to the side in turn", "not vocabulary; now \"extended to the side\""),
    ("swings forward and back with the steps", "the two datasets disagree on the arm swing"),
    ("small swing", "the two datasets disagree on the arm swing"),
    ("elbow bent", "the two datasets disagree on the elbow"),
    ("wide swing", "the describer's texts say it, but the measured swing is as normal's"),
    ("narrow stance", "now the describer's whole phrase \"narrow stance, feet cross over\""),
    ("head up", "now \"head looks up\", the phrase for a lifted head without a lifted chest"),
)


def _removal_reason(item: dict) -> str:
    if not any(c["verdict"].startswith("supported") for c in item["checks"]):
        return ""
    return next((why for start, why in REMOVAL_REASONS if item["clause"].startswith(start)), "")


def _change_item(item: dict) -> str:
    verdicts = [f"d{c['dataset']} {_measured(c) + ' ' if _measured(c) else ''}{_MARKS[c['verdict']]}"
                for c in item["checks"]]
    why = _removal_reason(item) if item.get("removed") else ""
    return (f"{item['part']} \"{item['clause']}\"" + (f" ({', '.join(verdicts)}" if verdicts else "")
            + (f"; {why}" if why and verdicts else f" ({why}" if why else "")
            + (")" if verdicts or why else ""))


def _changes_markdown(changes: Sequence[dict]) -> list[str]:
    lines = []
    for c in changes:
        pieces = []
        if c["removed"]:
            pieces.append("removed " + "; ".join(_change_item({**i, "removed": True}) for i in c["removed"]))
        if c["added"]:
            pieces.append("added " + "; ".join(_change_item(i) for i in c["added"]))
        if c["definition_changed"]:
            pieces.append("definition rewritten to match")
        lines.append(f"- **{c['entry']}**: " + ". ".join(pieces) + ".")
    return lines


def _corpus_markdown(corpus: dict | None, corpus_dir: str | None) -> str:
    if corpus is None:
        return (f"No corpus statistics were found at `{corpus_dir}/stats.json` when this report was written; "
                "build the corpus (`python -m smoogpt corpus build --out runs/corpus`) and rerun the bench.")
    cells: dict[str, dict[str, int]] = defaultdict(dict)
    splits: list[str] = []
    for key, n in corpus["per_task_split"].items():
        task, split = key.split("|")
        cells[task][split] = n
        if split not in splits:
            splits.append(split)
    known = ("train", "val", "test", "heldout_test")
    order = [s for s in known if s in splits] + [s for s in splits if s not in known]
    lines = ["| task | " + " | ".join(order) + " | all |", "|---|" + "---:|" * (len(order) + 1)]
    for task in sorted(cells):
        lines.append(f"| {task} | " + " | ".join(str(cells[task].get(s, 0)) for s in order)
                     + f" | {sum(cells[task].values())} |")
    lines.append("| **all** | " + " | ".join(str(sum(cells[t].get(s, 0) for t in cells)) for s in order)
                 + f" | {corpus['records']} |")
    words = corpus.get("text_words", {})
    lines += ["", f"Texts (globals, part texts, composition inputs and targets, pre-training texts): "
                  f"{corpus['distinct_texts']} distinct; length in words median {words.get('median')}, "
                  f"90th percentile {words.get('p90')}, longest {words.get('max')}; vocabulary "
                  f"{corpus['vocabulary_words']} words (lower-cased, commas and full stops stripped)."]
    return "\n".join(lines)


def _weak_spots(result: dict) -> list[str]:
    """Measured weak spots of the describer and of the lexicon check, as markdown bullets."""
    lines = []
    never = [v for v in result["vocabulary"] if v["takes"] == 0]
    rare = [v for v in result["vocabulary"] if 0 < v["takes"] < 10]
    patterns = {v["phrase"]: next(p for g, ph, p in VOCABULARY if g == v["group"] and ph == v["phrase"])
                for v in never}
    users = sorted({f"{c['entry']} \"{c['clause']}\"" for c in result["lexicon_checks"]
                    if c["verdict"] != "unclaimed" and any(re.search(p, c["clause"]) for p in patterns.values())})
    if never:
        lines.append(f"- Never written on any of the {result['takes']} takes (no detector, or one that never "
                     "fires on this data): " + ", ".join(f"\"{v['phrase']}\" ({v['group']})" for v in never)
                     + ". The language model never sees them next to real motion" + (
                         "; Bandai entries that still say one (the measurement supports it): " + "; ".join(users)
                         if users else "") + ".")
    if rare:
        lines.append("- Written on fewer than 10 takes: " + ", ".join(
            f"\"{v['phrase']}\" ({v['group']}, {v['takes']})" for v in rare) + ".")
    walk = {(r["dataset"], r["style"]): r for r in result["styles"]["walk"]}
    chimpira = walk.get((1, "chimpira"))
    if chimpira is not None:
        rel = chimpira["relative"]
        lines.append(f"- Hands in the pockets: the chimpira walks swing the arms {rel['arm_swing']:.2f}× as much "
                     f"as normal with the hand {rel['hand_height']:+.2f} arm lengths higher, so either the "
                     "performer did not keep the hands in the pockets or a pocket pose swings like a free arm; "
                     "the describer has no pocket test (hand beside the hip, forearm still), and the lexicon "
                     "no longer claims it for chimpira.")
    stops = result["stop_phrases"]
    stoppers = [f"{r['style']} (dataset {r['dataset']})" for r in result["styles"]["walk"]
                if np.isfinite(r["relative"]["stopping"]) and r["relative"]["stopping"] >= TEXT_EVIDENCE_SHARE]
    if stops["texts"]:
        lines.append(f"- \"stops and starts\": the describer wrote it on {stops['texts']} takes, of which "
                     f"{stops['with_stop']} have a measured stop (a still phase between two moving ones; "
                     f"{stops['stops']} takes have one); the others come from a path split into more than "
                     "three direction phases (diagonal walks that wobble between forward and forward-left). "
                     + (f"Styles that stop on {TEXT_EVIDENCE_SHARE:.0%} more of their walk takes than normal: "
                        + ", ".join(stoppers) + "." if stoppers else
                        "No Bandai style stops on its walks measurably more often than normal, so the lexicon "
                        "no longer claims it."))
    missing = result["missing_steps"]
    ids = missing["walk"]["take_ids"] + missing["run"]["take_ids"]
    lines.append(f"- No steps found (cadence and step length 0, left out of their medians): "
                 f"{missing['walk']['missing']} of {missing['walk']['takes']} walk-content takes and "
                 f"{missing['run']['missing']} of {missing['run']['takes']} run takes"
                 + (f" ({', '.join(ids)})" if ids else "") + ". The foot-contact test (ankle or toe low and "
                 "slow) finds no landing in them"
                 + (f"; {sum(f'_{REFERENCE_STYLE}_' in i for i in ids)} of them are {REFERENCE_STYLE} takes, so "
                    "the styles of those contents lose that statistic or rest on one reference take (the "
                    "dataset-1 run table has no cadence or step length)" if any(f"_{REFERENCE_STYLE}_" in i
                                                                                 for i in ids) else "")
                 + ".")
    checks = [c for c in result["lexicon_checks"] if c["verdict"] == "supported" and c["text_share"] is not None]
    silent = [c for c in checks if c["text_share"] - c["normal_text_share"] < TEXT_EVIDENCE_SHARE]
    if checks:
        examples = sorted(silent, key=lambda c: -abs(STATISTIC[c["statistic"]].colour(c["relative"])))[:4]
        lines.append(f"- Relative claims, absolute words: the lexicon's clauses say how a style differs from "
                     f"normal, the describer's words are absolute classes. {len(silent)} of the {len(checks)} "
                     f"supported claims are phrases the describer writes on less than {TEXT_EVIDENCE_SHARE:.0%} "
                     "more of the style's takes than of normal's, e.g. " + "; ".join(
                         f"{c['entry']} \"{c['clause']}\" ({_measured(c)}, written on "
                         f"{c['text_share']:.0%} against {c['normal_text_share']:.0%})" for c in examples)
                     + ". Composed texts will name these changes; the describer's texts of the same takes "
                     "often will not.")
    normal = {d: walk.get((d, REFERENCE_STYLE)) for d in DATASET_SOURCES}
    styled = [r for (d, s), r in walk.items() if d == 1 and s != REFERENCE_STYLE]
    if normal[1] is not None and normal[2] is not None and styled:
        sway = [normal[d]["median"]["sway"] for d in (1, 2)]
        roll = [normal[d]["median"]["roll_range_deg"] for d in (1, 2)]
        lines.append(
            f"- Small, steady reference for dataset 1: each dataset-1 style row rests on about 5 walk-content "
            f"takes against {normal[1]['takes']} normal ones (one or two per content). Dataset-1 normal walks "
            f"sway {sway[0]:.2f} m at the pelvis and {roll[0]:.0f}° in the trunk (dataset 2: {sway[1]:.2f} m, "
            f"{roll[1]:.0f}°), and the median dataset-1 style sways "
            f"{np.median([r['relative']['sway'] for r in styled]):.1f}× and "
            f"{np.median([r['relative']['roll_range_deg'] for r in styled]):.1f}× as much as normal, hence the "
            f"{DATASET_MARGINS[(1, 'sway')]:g}× margin for dataset-1 sway claims (`DATASET_MARGINS`). "
            f"Dataset-2 rows rest on {min(r['takes'] for (d, _), r in walk.items() if d == 2)}-"
            f"{max(r['takes'] for (d, _), r in walk.items() if d == 2)} takes.")
    return lines


def text_space_markdown(result: dict, agreement_markdown: Callable[[list[dict]], str],
                        image: str = "text_space_styles.png") -> str:
    """The report docs/text_space.md from a `run_text_space_bench` result.

    `agreement_markdown` renders `agreement_table` rows (the describer bench's table,
    `smoogpt.cli.text_commands.agreement_markdown`); `image` is the heatmap's path
    relative to the report.
    """
    th = result["thresholds"]
    test_rows, all_rows = result["agreement"]["test"]["rows"], result["agreement"]["all"]["rows"]
    missing = [r["property"] for r in all_rows if r["property"] not in {t["property"] for t in test_rows}]
    checks = result["lexicon_checks"]
    verdicts: dict[str, int] = defaultdict(int)
    for c in checks:
        verdicts[c["verdict"]] += 1
    walk_desc = "; ".join(f"dataset {d}: {', '.join(c)}" for d, c in WALK_CONTENTS.items())
    run_desc = "; ".join(f"dataset {d}: {', '.join(c)}" for d, c in RUN_CONTENTS.items())
    rules = ", ".join(f"\"{r.phrase}\" → {r.expectation()}" for r in CLAIM_RULES[:6])
    out = [
        "# The text space: body-part texts, the describer and the style lexicon",
        "",
        f"Written by `{result.get('command', 'python -m smoogpt bench text-space')}` "
        f"(smoogpt/eval/text_space_bench.py, CLI in smoogpt/cli/text_space_commands.py) on {result['takes']} "
        f"takes, describer seed {result['seed']}; every number below comes from that run.",
        "",
        *(_separation_section(result) if result.get("style_separation") else []),
        "## What the text space is",
        "",
        "SMooGPT does not map a style name straight to motion. It says what each of the six body parts "
        "(root, backbone, left arm, right arm, left leg, right leg) does in a short lower-case text of one "
        "controlled vocabulary (\"moves forward slowly\", \"rounded back, head down\", \"small swing, "
        "elbow slightly bent\", \"walks with very short steps\"), composes a content's part texts with a "
        "style's part texts, and generates each part's motion tokens from its text. The texts come from two "
        "places that must speak the same language: the kinematic describer (smoogpt/text/describer.py), which "
        "measures a motion (smoogpt/text/kinematics.py) and writes its part texts, and the style lexicon "
        "(assets/lexicon/styles.json), which gives each named style six part texts (\"moves as the content "
        "needs\" where the style leaves a part alone). The describer's texts of real takes are what the "
        "language model learns from; the lexicon's texts are what it is given for a named style. This report "
        "checks the describer against the content labels, the lexicon's Bandai styles against what the "
        "describer measures on the takes of those styles, and counts the corpus.",
        "",
        "## The describer's thresholds in brief",
        "",
        "Content decisions compare one measured number with a field of `Thresholds` in "
        "smoogpt/text/kinematics.py; bodies are first scaled to HumanML3D's leg length, so metres mean the "
        "same for every performer. The qualities a style changes are graded against the train split "
        "(the calibrated boundaries above; `smoogpt/text/calibration.py`).",
        "",
        f"- root: still below {th['still_speed']} m/s; \"slowly\" below {th['slow_speed']} m/s mean moving "
        f"speed, \"quickly\" from {th['fast_speed']} m/s, a run from {th['run_speed']} m/s (or enough flight); "
        f"\"pelvis held low\" below {th['crouch_ratio']} × the standing pelvis height, \"pelvis high\" above "
        f"{th['high_pelvis_ratio']} ×. Graded: bounce (no / slight / clear / strong bounce), pelvis sway "
        "(slight sway / sways side to side).",
        f"- backbone (pelvis→neck pitch): \"leans forward strongly\" from {th['lean_strong_deg']:g}°, "
        f"\"leans back\" below {th['lean_back_deg']:g}°, \"hunched\" when the upper spine pitches "
        f"{th['hunch_deg']:g}° more than the lower trunk. Graded: lean (upright / leans forward slightly / leans "
        "forward about N degrees), chest (chest lifted / – / slightly rounded back / rounded back), head (head up "
        "/ – / head slightly down / head down), trunk roll (torso rocks slightly / side to side), shoulder "
        "rotation while walking (stiff / – / shoulders rotate).",
        f"- arms: a swing needs {th['swing_min']} m of forward wrist travel; hand height levels from (wrist − "
        "shoulder height) / arm length. Graded: swing size (very small / small / moderate / wide / very wide "
        "swing), elbow (bent / slightly bent / – / straight), carriage (arm held close / – / arm held out).",
        f"- legs: \"knee lifted high\" from {th['knee_lift_deg']:g}° thigh flexion; feet cross over on "
        f"{th['cross_share']:.0%} of contacts; \"shuffles\" below {th['shuffle_clearance']} m toe clearance; "
        f"\"on the toes\" on {th['toes_share']:.0%} of contact frames with the heel up. Graded: step length "
        "(very short / short / normal / long / very long steps), cadence (steps slowly / – / steps quickly), "
        "knee (leg straight / – / knee slightly bent / knee bent), stance (narrow / – / wide stance).",
        "",
        "## Describer agreement with the content labels",
        "",
        "Share of takes whose texts say what the content label implies (`agreement_table` in "
        f"smoogpt/text/describer.py). Test split ({result['agreement']['test']['takes']} takes):",
        "",
        agreement_markdown(test_rows),
        "",
        f"All takes ({result['agreement']['all']['takes']}):",
        "",
        agreement_markdown(all_rows),
        "",
    ]
    if missing:
        out += [f"The test split has no rows for {', '.join(missing)}: every dataset-1 content × style group "
                "except walk has a single take, and single-take groups go to train (and the held-out styles "
                "old, elderly, giant and musical are in heldout_test, not test).", ""]
    out += [
        "## Styles against normal",
        "",
        "For each style, content and dataset: the median over takes of each describer statistic, divided by "
        "(×) or minus (±) the `normal` median of the same content and dataset; then the median over the "
        f"contents. Walk contents ({walk_desc}); the `normal` rows give its absolute medians. Cadence and step "
        "length leave out takes where no steps were found.",
        "",
        style_table_markdown(result["styles"]["walk"]),
        "",
        f"![Bandai styles against normal, walk contents]({image})",
        "",
        f"Run contents ({run_desc}); the lexicon check below uses the walk contents only:",
        "",
        style_table_markdown(result["styles"]["run"]),
        "",
        "Contents done on the spot (" + "; ".join(f"dataset {d}: {', '.join(c)}"
                                                   for d, c in IN_PLACE_CONTENTS.items())
        + "), where the style's backbone and arm texts apply too:",
        "",
        style_table_markdown(result["styles"]["in_place"], IN_PLACE_KEYS),
        "",
        "## The lexicon against the measurements",
        "",
        "Each clause of a Bandai entry's part texts that one of `CLAIM_RULES` reads claims that one statistic "
        f"differs from normal by a margin ({rules}, ...). Against each dataset the entry comes from: "
        "✓ the margin is met; ✓ (texts) the statistic is in between but the describer writes the phrase on "
        f"{TEXT_EVIDENCE_SHARE:.0%} more of the style's takes than of normal's; ~ in between; ✗ the other way "
        "by the margin (or outside a band). Totals: "
        + ", ".join(f"{n} {k}" for k, n in sorted(verdicts.items())) + ".",
        "",
    ]
    if result.get("lexicon_changes"):
        out += ["### What changed in the Bandai entries", "",
                f"Against the previous lexicon (`{result.get('previous_lexicon')}`), each clause checked against "
                "these measurements:", ""]
        out += _changes_markdown(result["lexicon_changes"]) + [""]
    out += ["### Claims now", "", _claims_markdown(checks), ""]
    if verdicts.get("unclaimed"):
        out += ["### Measured but not said", "",
                "Effects at least one rule margin large that an entry does not claim; left out where the "
                "datasets of a merged entry disagree (active, feminine), where a dataset-1 effect rests on a "
                "very still normal, or to keep the texts short:", "",
                _unclaimed_markdown(checks), ""]
    in_place = result.get("in_place_checks") or []
    if in_place:
        held = sum(c["verdict"].startswith("supported") for c in in_place)
        against = [f"{c['entry']} \"{c['clause']}\" ({_measured(c)})" for c in in_place
                   if c["verdict"] == "contradicted"]
        out += ["### The backbone claims on the spot", "",
                f"The same backbone clauses checked against the in-place contents: {held} of {len(in_place)} "
                "hold there as well" + (", contradicted: " + "; ".join(against) if against else "") + ".", ""]
    out += ["## Corpus statistics", "", f"From `{result['corpus_dir']}/stats.json`:", "",
            _corpus_markdown(result["corpus"], result["corpus_dir"]), ""]
    match = result.get("corpus_lexicon")
    if match and match["records"]:
        if match["current"] < match["records"]:
            out += [f"Only {match['current']} of the corpus's {match['records']} compose records whose style "
                    "input is a lexicon entry carry that entry's current part texts: the corpus was built from "
                    "an earlier lexicon. Rebuild it (`python -m smoogpt corpus build --out runs/corpus`) before "
                    "training the language model.", ""]
        else:
            out += [f"All {match['records']} compose records whose style input is a lexicon entry carry its "
                    "current part texts.", ""]
    out += ["## Known weak spots", "", *_weak_spots(result), ""]
    return "\n".join(out)
