"""`bench fidelity`: does the generated motion do what its part texts say?

    prompts = load_prompts()                                    # assets/bench/fidelity_prompts.json
    results = run_fidelity(pipeline, ["lm", "retrieval", "rag"], prompts, seconds=6.0, seeds=(0,))
    write_fidelity_report(results, Path("docs/fidelity.json"), Path("docs/fidelity.md"))

Two measurements per generator, on the same prompt suite:

1. **Prompt suite pass**: each request (a content and a style, optionally one part text
   replaced by an edit) names a few *predicates*, the things a user would check by eye on
   the result: "the left hand is above the head", "it goes backward", "both hands are held
   forward at chest height" (the zombie pose). A predicate is a small pure numpy function
   of the joints (T, 22, 3), metres, Y up, FPS; each one's threshold is documented below
   and calibrated so that the real Bandai Namco take that shows the property passes
   (tests/test_fidelity.py checks each on a real take that shows it and one that does
   not). The score is the share of all (prompt, seed, predicate) checks that hold.
2. **Read-back agreement**: the kinematic describer (`smoogpt.text.describer.describe`,
   first wordings) reads the generated motion back into six part texts; each clause of the
   requested (composed or edited) texts, split by `smoogpt.text.composition.split_clauses`,
   agrees when the read-back text of that part has a clause of the same slot whose
   normalised text (`normalise_clause`) is equal. Reported overall and per slot
   ("root.travel", "arm.gesture", ...). It is strict: "turns left by about 90 degrees" does
   not agree with a read-back "turns left by about 45 degrees".

Also `seconds_per_6s_clip`: the median wall time of the call that produced each evaluated
motion (`stylize` for a plain request, the `generate` after the edit for an edited one),
divided by (clip seconds / 6).

Generators: each name is passed as `generator=name` to `SMooGPT.stylize` / `generate`. A
pipeline whose methods take no `generator` keyword has one generator, the language model:
only "lm" runs then (without the keyword) and other names are listed as skipped.

Frames are read in the body's own frame: the facing at frame 0 comes from the hips and the
up axis (forward = (left hip − right hip) × up); the performer's left is up × forward, +X
when facing +Z (SMPL / HumanML3D). Predicates that the describer's measurements already
cover (`smoogpt.motion.kinematics.measure`: turn, speed, lean, hand-above-head share, waving
bursts, hands on the hips, side reach, pelvis height, bows, punches) use those numbers.
"""

from __future__ import annotations

import inspect
import json
import re
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from tqdm import tqdm

from smoogpt import skeleton as sk
from smoogpt.motion.representation import forward_directions
from smoogpt.paths import ASSETS_DIR
from smoogpt.eval.bench.report import write_report
from smoogpt.text.composition import split_clauses
from smoogpt.motion.kinematics import THRESHOLDS, measure

DEFAULT_PROMPTS = ASSETS_DIR / "bench" / "fidelity_prompts.json"
REFERENCE_SECONDS = 6.0
DEFAULT_GENERATORS = ("lm", "retrieval", "rag")
# Requests drawn as filmstrips (one PNG per generator, one row each), when in the run.
FILMSTRIP_PROMPTS = ("walk_backward", "walk_zombie", "walk_old", "wave_right", "edit_left_arm_above_head")
FILMSTRIP_FRAMES = 8

J = sk.JOINT_INDEX
UP = np.array([0.0, 1.0, 0.0])
SIDES = ("left", "right")
DIRECTIONS = ("forward", "backward", "left", "right")

# --- thresholds (metres, seconds, degrees, shares of frames) -----------------------------
TRAVEL_PER_6S = 0.5          # m of net pelvis displacement along the asked axis per 6 s of clip
TRAVEL_CONE_DEG = 67.5       # ... and the net displacement within this angle of that axis
STAY_RADIUS = 0.5            # m: the pelvis never farther than this (horizontally) from its start
TURN_MIN_DEG = 45.0          # net heading change of the facing, with the asked sign
ABOVE_HEAD_SHARE = 0.3       # share of frames the wrist is above the head joint
RAISED_SHARE = 0.3           # share of frames the wrist is above its shoulder
DOWN_SHARE = 0.9             # share of frames the wrist is below its shoulder
WAVE_SHARE = 0.2             # share of frames in a side-to-side burst with the wrist above the shoulder
CHEST_FORWARD = 0.25         # m: both wrists this far in front of the chest (spine3) ...
POSE_SHARE = THRESHOLDS.pose_share   # ... between pelvis and head height, in this share of frames (0.6)
SIDE_REACH = THRESHOLDS.reach_side   # median outward wrist − shoulder, in arm lengths (0.7)
HIP_SHARE = THRESHOLDS.pose_share    # share of frames the hand rests on the hip (0.6)
KICK_REACH = THRESHOLDS.kick_reach   # m: the kicking ankle ahead of / outward from its hip (0.25)
KICK_MIN_FRAMES = 2          # frames (0.1 s) the foot is above the other knee, reaching out
CROUCH_RATIO = THRESHOLDS.crouch_ratio   # median pelvis height / standing pelvis height below (0.88)
UPRIGHT_DEG = THRESHOLDS.lean_slight_deg  # |median trunk pitch| below this is upright (10°)
SWAY_MIN = THRESHOLDS.sway_min       # m: p2p lateral pelvis oscillation (0.09)


# --- body frame ---------------------------------------------------------------------------
def initial_axes(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(forward, left) unit horizontal axes at frame 0: forward = (left hip − right hip) × up,
    left = up × forward (+X when facing +Z, the SMPL / HumanML3D convention)."""
    across = joints[0, J["left_hip"]] - joints[0, J["right_hip"]]
    across = np.array([across[0], 0.0, across[2]])
    across /= max(float(np.linalg.norm(across)), 1e-8)
    forward = np.cross(across, UP)
    return forward, np.cross(UP, forward)


def _frame_axes(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame (forward, left) axes (T, 3) from hips and shoulders, lightly smoothed."""
    forward = forward_directions(joints)
    return forward, np.cross(UP, forward)


def _sides(side: str) -> tuple[str, ...]:
    if side == "both":
        return SIDES
    if side not in SIDES:
        raise ValueError(f"side must be 'left', 'right' or 'both', got {side!r}")
    return (side,)


def _seconds(joints: np.ndarray) -> float:
    return len(joints) / sk.FPS


# --- predicates ---------------------------------------------------------------------------
def travel_distance(joints: np.ndarray, direction: str) -> float:
    """Net pelvis displacement (m) from the first to the last frame along the initial
    facing ("forward" / "backward") or lateral ("left" / "right") axis; + = that way."""
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
    forward, left = initial_axes(joints)
    axis = {"forward": forward, "backward": -forward, "left": left, "right": -left}[direction]
    return float((joints[-1, 0] - joints[0, 0]) @ axis)


def travels(joints: np.ndarray, direction: str) -> bool:
    """The pelvis ends up more than TRAVEL_PER_6S (0.5 m) per 6 s of clip away along the
    direction's axis, and its net displacement lies within TRAVEL_CONE_DEG (67.5°) of that
    axis (so a diagonal walk counts for both its directions, a slightly turned forward walk
    not for a side)."""
    along = travel_distance(joints, direction)
    net = joints[-1, 0] - joints[0, 0]
    net = float(np.hypot(net[0], net[2]))
    return bool(along > TRAVEL_PER_6S * _seconds(joints) / REFERENCE_SECONDS
                and along >= net * np.cos(np.radians(TRAVEL_CONE_DEG)))


def max_drift(joints: np.ndarray) -> float:
    """Farthest horizontal pelvis distance from its first-frame position (m)."""
    offset = joints[:, 0] - joints[0, 0]
    return float(np.hypot(offset[:, 0], offset[:, 2]).max())


def stays_in_place(joints: np.ndarray) -> bool:
    """The pelvis never leaves a STAY_RADIUS (0.5 m) circle around where it started."""
    return max_drift(joints) <= STAY_RADIUS


def heading_change_deg(joints: np.ndarray) -> float:
    """Net heading change of the facing (degrees, + = to the left): `RootStats.turn_deg`."""
    return float(measure(joints).root.turn_deg)


def turns(joints: np.ndarray, side: str) -> bool:
    """The facing turns to `side` by more than TURN_MIN_DEG (45°) net."""
    if side not in SIDES:
        _bad_side(side)
    turn = heading_change_deg(joints)
    return bool(turn > TURN_MIN_DEG) if side == "left" else bool(turn < -TURN_MIN_DEG)


def _bad_side(side):
    raise ValueError(f"side must be 'left' or 'right', got {side!r}")


def mean_speed(joints: np.ndarray) -> float:
    """Mean horizontal pelvis speed over the moving frames (m/s): `RootStats.speed` (0 when
    the pelvis never moves faster than 0.25 m/s)."""
    return float(measure(joints).root.speed)


def speed_below(joints: np.ndarray, mps: float) -> bool:
    """Moves slower than `mps` (mean_speed)."""
    return mean_speed(joints) < mps


def speed_above(joints: np.ndarray, mps: float) -> bool:
    """Moves faster than `mps` (mean_speed)."""
    return mean_speed(joints) > mps


def lean_deg(joints: np.ndarray) -> float:
    """Median forward pitch of the trunk (pelvis → neck) from vertical, degrees (+ = forward):
    `BackboneStats.lean_deg`."""
    return float(measure(joints).backbone.lean_deg)


def leans_forward(joints: np.ndarray, deg: float) -> bool:
    """The trunk leans forward by at least `deg` degrees (median over the clip)."""
    return lean_deg(joints) >= deg


def upright(joints: np.ndarray) -> bool:
    """The trunk leans neither forward nor back by UPRIGHT_DEG (10°) or more (median)."""
    return abs(lean_deg(joints)) < UPRIGHT_DEG


def hand_above_head(joints: np.ndarray, side: str) -> float:
    """Share of frames the wrist is above the head joint (by the describer's 6 cm margin:
    `ArmStats.above_head_share`); "both": the smaller share. Holds at ≥ ABOVE_HEAD_SHARE (0.3)."""
    stats = measure(joints)
    return min(stats.part(f"{s}_arm").above_head_share for s in _sides(side))


def _above_shoulder(joints: np.ndarray, side: str) -> np.ndarray:
    return joints[:, J[f"{side}_wrist"], 1] > joints[:, J[f"{side}_shoulder"], 1]


def hand_raised(joints: np.ndarray, side: str) -> float:
    """Share of frames the wrist is above its shoulder; "both": the smaller share. Holds at
    ≥ RAISED_SHARE (0.3: a raise that comes down again counts)."""
    return min(float(_above_shoulder(joints, s).mean()) for s in _sides(side))


def hand_stays_down(joints: np.ndarray, side: str) -> float:
    """Share of frames the wrist is below its shoulder; "both": the smaller share. Holds at
    ≥ DOWN_SHARE (0.9)."""
    return min(float((~_above_shoulder(joints, s)).mean()) for s in _sides(side))


def waves(joints: np.ndarray, side: str) -> float:
    """Share of frames inside a waving burst — the describer's detector: the forearm
    oscillates side to side, regularly, at 0.5–4 Hz, with the hand up — in which the wrist is
    also above its shoulder; "both": the smaller share. Holds at ≥ WAVE_SHARE (0.2)."""
    stats = measure(joints)
    shares = []
    for s in _sides(side):
        burst = np.zeros(len(joints), dtype=bool)
        for phase in stats.part(f"{s}_arm").wave_phases:
            if phase.label == "wave":
                burst[phase.start:phase.end] = True
        shares.append(float((burst & _above_shoulder(joints, s)).mean()))
    return min(shares)


def hands_forward_at_chest(joints: np.ndarray) -> float:
    """The zombie pose: share of frames in which both wrists are more than CHEST_FORWARD
    (0.25 m) in front of the chest (spine3) along the body's facing and between pelvis and
    head height. Holds at ≥ POSE_SHARE (0.6)."""
    forward, _ = _frame_axes(joints)
    chest = joints[:, J["spine3"]]
    ok = np.ones(len(joints), dtype=bool)
    for s in SIDES:
        wrist = joints[:, J[f"{s}_wrist"]]
        ahead = ((wrist - chest) * forward).sum(-1)
        ok &= (ahead > CHEST_FORWARD) & (wrist[:, 1] > joints[:, 0, 1]) & (wrist[:, 1] < joints[:, J["head"], 1])
    return float(ok.mean())


def arms_out_to_the_side(joints: np.ndarray, side: str = "both") -> float:
    """Median outward reach of the wrist from its shoulder, in arm lengths
    (`ArmStats.side_reach`); "both": the smaller. Holds at ≥ SIDE_REACH (0.7, the
    describer's "extended to the side")."""
    stats = measure(joints)
    return min(stats.part(f"{s}_arm").side_reach for s in _sides(side))


def hands_on_hips(joints: np.ndarray, side: str = "both") -> float:
    """Share of frames the hand rests on the hip with the elbow bent (`ArmStats.hip_share`:
    wrist within 16 cm of a point 10 cm above the hip joint); "both": the smaller. Holds at
    ≥ HIP_SHARE (0.6)."""
    stats = measure(joints)
    return min(stats.part(f"{s}_arm").hip_share for s in _sides(side))


def kick_frames(joints: np.ndarray, side: str) -> int:
    """Frames in which this leg's foot (ankle or toe, the higher) is above the other leg's
    knee while the ankle reaches at least KICK_REACH (0.25 m) ahead of or out from its hip
    (a foot swung up behind in a run does not reach out)."""
    if side not in SIDES:
        _bad_side(side)
    other = "right" if side == "left" else "left"
    forward, left = _frame_axes(joints)
    foot = np.maximum(joints[:, J[f"{side}_ankle"], 1], joints[:, J[f"{side}_foot"], 1])
    above = foot > joints[:, J[f"{other}_knee"], 1]
    reach = joints[:, J[f"{side}_ankle"]] - joints[:, J[f"{side}_hip"]]
    ahead = (reach * forward).sum(-1)
    outward = (reach * left).sum(-1) * (1.0 if side == "left" else -1.0)
    return int((above & (np.maximum(ahead, outward) >= KICK_REACH)).sum())


def kicks(joints: np.ndarray, side: str) -> bool:
    """The foot rises above the other leg's knee height, reaching out, for at least
    KICK_MIN_FRAMES frames (see kick_frames)."""
    return kick_frames(joints, side) >= KICK_MIN_FRAMES


def pelvis_height_ratio(joints: np.ndarray) -> float:
    """Median pelvis height / the body's standing pelvis height (`RootStats.pelvis_height_ratio`)."""
    return float(measure(joints).root.pelvis_height_ratio)


def crouched(joints: np.ndarray) -> bool:
    """The pelvis is held low: pelvis_height_ratio below CROUCH_RATIO (0.88)."""
    return pelvis_height_ratio(joints) < CROUCH_RATIO


def bow_count(joints: np.ndarray) -> int:
    """Bows: trunk pitch peaks of at least 18° that come back up by 10°, standing
    (`BackboneStats.bows`)."""
    return int(measure(joints).backbone.bows)


def bows(joints: np.ndarray) -> bool:
    """The trunk bows forward and straightens again at least once."""
    return bow_count(joints) >= 1


def punch_count(joints: np.ndarray, side: str = "either") -> int:
    """Punches (`ArmStats.punches`: the arm goes from bent to straight faster than 1.2 m/s,
    ending in front at chest height or higher) of one arm, or of the two ("either")."""
    stats = measure(joints)
    return sum(stats.part(f"{s}_arm").punches for s in (SIDES if side == "either" else _sides(side)))


def punches(joints: np.ndarray, side: str = "either") -> bool:
    """At least one punch with that arm (or either arm)."""
    return punch_count(joints, side) >= 1


def sway(joints: np.ndarray) -> float:
    """Peak-to-peak side-to-side pelvis oscillation (m, `RootStats.sway`)."""
    return float(measure(joints).root.sway)


def sways(joints: np.ndarray) -> bool:
    """The pelvis sways from side to side by at least SWAY_MIN (0.09 m) peak to peak."""
    return sway(joints) >= SWAY_MIN


@dataclass(frozen=True)
class Predicate:
    """A named check: `check(joints, **args)` returns a bool, or a number that holds at
    `at_least`; `value` gives the number reported beside a bool check."""

    check: Callable
    says: str
    at_least: float | None = None
    value: Callable | None = None
    sides: tuple[str, ...] = ("left", "right", "both")   # the `side` arguments it takes, if any

    def evaluate(self, joints: np.ndarray, args: dict) -> tuple[bool, float]:
        out = self.check(joints, **args)
        if self.at_least is not None:
            return bool(out >= self.at_least), float(out)
        number = self.value(joints, **args) if self.value is not None else float(out)
        return bool(out), float(number)


PREDICATES: dict[str, Predicate] = {
    "travels": Predicate(travels, "goes {direction} (> 0.5 m per 6 s, net)", value=travel_distance),
    "stays_in_place": Predicate(stays_in_place, "stays within 0.5 m of where it starts", value=max_drift),
    "turns": Predicate(turns, "turns {side} by more than 45°", value=lambda j, side: heading_change_deg(j),
                       sides=SIDES),
    "speed_below": Predicate(speed_below, "moves slower than {mps} m/s", value=lambda j, mps: mean_speed(j)),
    "speed_above": Predicate(speed_above, "moves faster than {mps} m/s", value=lambda j, mps: mean_speed(j)),
    "leans_forward": Predicate(leans_forward, "leans forward by {deg}° or more", value=lambda j, deg: lean_deg(j)),
    "upright": Predicate(upright, "keeps the trunk upright (|lean| < 10°)", value=lean_deg),
    "hand_above_head": Predicate(hand_above_head, "{side} hand above the head (≥ 30% of frames)",
                                 at_least=ABOVE_HEAD_SHARE),
    "hand_raised": Predicate(hand_raised, "{side} hand above the shoulder (≥ 30% of frames)", at_least=RAISED_SHARE),
    "hand_stays_down": Predicate(hand_stays_down, "{side} hand stays below the shoulder (≥ 90% of frames)",
                                 at_least=DOWN_SHARE),
    "waves": Predicate(waves, "waves the {side} hand side to side above the shoulder (≥ 20% of frames)",
                       at_least=WAVE_SHARE),
    "hands_forward_at_chest": Predicate(hands_forward_at_chest, "both hands held forward at chest height "
                                        "(≥ 60% of frames)", at_least=POSE_SHARE),
    "arms_out_to_the_side": Predicate(arms_out_to_the_side, "{side} arm out to the side (median reach ≥ 0.7 arm)",
                                      at_least=SIDE_REACH),
    "hands_on_hips": Predicate(hands_on_hips, "{side} hand on the hip (≥ 60% of frames)", at_least=HIP_SHARE),
    "kicks": Predicate(kicks, "kicks with the {side} leg (foot above the other knee)", value=kick_frames,
                       sides=SIDES),
    "crouched": Predicate(crouched, "crouched (pelvis below 0.88 of standing height)", value=pelvis_height_ratio),
    "bows": Predicate(bows, "bows and straightens", value=bow_count),
    "punches": Predicate(punches, "punches ({side} arm)", value=punch_count, sides=SIDES + ("either",)),
    "sways": Predicate(sways, "sways from side to side (≥ 0.09 m)", value=sway),
}


def predicate_words(spec: dict) -> str:
    """What a predicate spec checks, in words ("goes backward (> 0.5 m per 6 s, net)")."""
    args = {"side": "either", **spec.get("args", {})}
    return PREDICATES[spec["name"]].says.format(**args)


def evaluate(joints: np.ndarray, spec: dict) -> dict:
    """One predicate spec {"name", "args"} on joints → {"name", "args", "holds", "value"}."""
    predicate = PREDICATES[spec["name"]]
    joints = np.asarray(joints, dtype=np.float64)
    holds, value = predicate.evaluate(joints, dict(spec.get("args", {})))
    return {"name": spec["name"], "args": dict(spec.get("args", {})), "holds": holds, "value": round(value, 4)}


# --- the prompt suite ---------------------------------------------------------------------
def load_prompts(path: str | Path | None = None) -> list[dict]:
    """The requests of a prompt file, validated (see validate_prompts)."""
    data = json.loads(Path(path or DEFAULT_PROMPTS).read_text())
    prompts = list(data["prompts"])
    validate_prompts(prompts)
    return prompts


def validate_prompts(prompts: list[dict]) -> None:
    """Raise ValueError unless every request has a unique id, a content and a style text, an
    edit that is null or {"part" in PART_NAMES, "text"}, and predicates that exist and
    accept their arguments."""
    seen = set()
    for i, p in enumerate(prompts):
        where = f"prompt {i} ({p.get('id')!r})"
        missing = [k for k in ("id", "content", "style", "edit", "predicates", "why") if k not in p]
        if missing:
            raise ValueError(f"{where}: missing {missing}")
        if p["id"] in seen:
            raise ValueError(f"{where}: duplicate id")
        seen.add(p["id"])
        if not (isinstance(p["content"], str) and p["content"].strip() and isinstance(p["style"], str)
                and p["style"].strip()):
            raise ValueError(f"{where}: content and style must be non-empty texts")
        edit = p["edit"]
        if edit is not None and not (isinstance(edit, dict) and edit.get("part") in sk.PART_NAMES
                                     and isinstance(edit.get("text"), str) and edit["text"].strip()):
            raise ValueError(f"{where}: edit must be null or {{'part': one of {list(sk.PART_NAMES)}, 'text': ...}}")
        if not p["predicates"]:
            raise ValueError(f"{where}: no predicates")
        for spec in p["predicates"]:
            name = spec.get("name")
            if name not in PREDICATES:
                raise ValueError(f"{where}: unknown predicate {name!r}; known: {sorted(PREDICATES)}")
            try:
                inspect.signature(PREDICATES[name].check).bind(None, **spec.get("args", {}))
            except TypeError as error:
                raise ValueError(f"{where}: predicate {name} does not take {spec.get('args')}: {error}") from None
            side = spec.get("args", {}).get("side")
            if side is not None and side not in PREDICATES[name].sides:
                raise ValueError(f"{where}: predicate {name}: bad side {side!r}; it takes {PREDICATES[name].sides}")
            direction = spec.get("args", {}).get("direction")
            if direction is not None and direction not in DIRECTIONS:
                raise ValueError(f"{where}: predicate {name}: bad direction {direction!r}")


# --- read-back agreement ------------------------------------------------------------------
# The normaliser: the describer's alternative wordings of one clause (smoogpt.text.describer
# picks one of several per clause) and the lexicon's few variants become one wording, so that
# only what a clause says counts. Three steps, each a list of regular expressions applied in
# order: _TEXT_RULES on a whole part text (wordings that differ in their commas: "walks,
# taking short steps" = "walks with short steps"), then per clause _THEN_RULES (before a
# leading "then " is dropped) and _CLAUSE_RULES.
_TEXT_RULES: tuple[tuple[str, str], ...] = (
    (r"\b(walks|runs)((?: [a-z]+)*?), taking ((?:very )?short|normal|(?:very )?long) (?:steps|strides)\b", r"\1\2 with \3 steps"),
    (r"\bbows forward about \d+ degrees((?: [a-z]+)*?), then straightens\b", r"bows forward\1 then straightens"),
    (r"\bbends forward into a bow((?: [a-z]+)*?), then straightens\b", r"bows forward\1 then straightens"),
)
_THEN_RULES: tuple[tuple[str, str], ...] = (
    (r"^then (comes to a stop|stands still)$", "then stops"),
    (r"^then (lowers it again|brings it back down)$", "then lowers it"),
)
_CLAUSE_RULES: tuple[tuple[str, str], ...] = (
    # "now and then" makes a clause intermittent, which the describer does not grade: the
    # motion that does the clause does it now and then too
    (r"\s+now and then$", ""),
    # root
    (r"\s*\(about \d+ degrees\)", ""),                        # "(about 15 degrees)" qualifies a lean
    (r"\b(travels|goes)\b", "moves"),
    (r"\bahead\b", "forward"),
    (r"\bbackwards\b", "backward"),
    (r"\bsideways to the\b", "to the"),
    (r"\bdiagonally (forward|backward) to the (left|right)\b", r"\1 and to the \2"),
    (r"\bat (a steady|an even) pace\b", "at a moderate pace"),
    (r"\bat a slow pace\b", "slowly"),
    (r"\b(at full speed|very fast)\b", "very quickly"),
    (r"\b(at a fast pace|fast)\b", "quickly"),
    (r"^(stays in one spot|remains in place|does not leave the spot)$", "stays in place"),
    (r"^taking small steps$", "shifting its feet"),
    (r"^shifts a little\b", "takes a small step"),
    (r"^(stops and starts again|keeps stopping and starting)$", "stops and starts"),
    (r"^turns about (\d+) degrees to the (left|right)$", r"turns \2 by about \1 degrees"),
    (r"^turns to the (left|right) by about (\d+) degrees$", r"turns \1 by about \2 degrees"),
    (r"^turns back and forth several times$", "turns one way and the other several times"),
    (r"^spins to the (left|right) several times$", r"turns around to the \1 several times"),
    (r"^hops up and down\b", "hops"),
    (r"^bobs up and down\b", "bounces up and down"),
    (r"^bounces (up and down|clearly) with each step$", "clear bounce"),
    (r"^bounces strongly with each step$", "strong bounce"),
    (r"^bounces slightly$", "slight bounce"),
    (r"^sways slightly$", "slight sway"),
    (r"^keeps the pelvis (low|high)$", r"pelvis held \1"),
    (r"^pelvis high$", "pelvis held high"),
    (r"^sways from side to side$", "sways side to side"),
    (r"^rocks from side to side$", "torso rocks side to side"),
    # backbone
    (r"^(keeps the back upright|holds the torso upright|starts upright|straightens up)$", "upright"),
    (r"^leans a little forward$", "leans forward slightly"),
    (r"^leans far forward$", "leans forward strongly"),
    (r"^leans back a little$", "leans back slightly"),
    (r"^hunched over$", "hunched"),
    (r"^head (tilted|held|looks) (down|up)$", r"head \2"),
    (r"^shoulders turn with the steps$", "shoulders rotate"),
    (r"^(chest out|lifts the chest)$", "chest lifted"),
    (r"^turns the shoulders to the (left|right)$", r"twists to the \1"),
    (r"^the torso does not rotate$", "no rotation"),
    (r"^tilts to the (left|right)$", r"leans to the \1"),
    # arms
    (r"\bthe (left|right) arm\b", r"the \1 hand"),
    (r"^lifts\b", "raises"),
    (r"^keeps the (left|right) hand raised\b", r"holds the \1 hand raised"),
    # a hand held up is the pose of the same height (the part says which hand)
    (r"^holds the (?:left|right) hand raised (above the head|to head height|to shoulder height)$", r"raised \1"),
    (r"^keeps it up$", "holds it there"),
    (r"^(lowers it again|brings it back down)$", "lowers it"),
    (r"\bwaves (it from side to side|the hand side to side|side to side)\b", "waves it side to side"),
    (r"\bwith a (small|large) motion\b", r"in \1 movements"),
    (r"^throws a punch forward\b", "punches forward"),
    (r"^flaps up and down like a wing$", "flaps up and down"),
    (r"^(arm stretched forward|stretched out forward)$", "extended forward"),
    (r"^(arm stretched to the side|stretched out to the side)$", "extended to the side"),
    (r"^arm straight$", "elbow straight"),
    (r"^bent at the elbow$", "elbow bent"),
    (r"^(hangs loosely at the side|rests at the side)$", "hangs relaxed at the side"),
    (r"^hand held (at|raised|low)\b", r"hand \1"),
    (r"^rests the hand on the hip$", "hand on the hip"),
    (r"^hand held behind the back$", "held behind the back"),
    (r"^forearm folded across the chest$", "folded across the chest"),
    (r"^does not move$", "held still"),
    (r"\bin sync with\b", "together with"),
    (r"\bin turn with\b", "alternating with"),
    (r"^swings (forward and back|back and forth) with the steps$", "swings with the steps"),
    (r"^arm kept close$", "arm held close"),
    (r"^arm held out from the body$", "arm held out"),
    # legs
    (r"^(stays planted on the ground|stands in place)$", "stands still"),
    (r"^takes ((?:very )?short|normal|(?:very )?long) steps((?: [a-z]+)*)$", r"walks\2 with \1 steps"),
    (r"\bwith ((?:very )?short|normal|(?:very )?long) strides\b", r"with \1 steps"),
    (r"^quick steps$", "steps quickly"),
    (r"^slow steps$", "steps slowly"),
    (r"^raises the knee high$", "lifts the knee high"),
    (r"^leg straight and stiff$", "legs straight and stiff"),
    (r"^legs? flexed$", "knee bent"),
    (r"^feet set wide apart$", "wide stance"),
    (r"^shuffles the feet$", "shuffles"),
    (r"^drags the foot along the ground$", "drags the foot"),
    (r"^stays on the (toes|heels)$", r"on the \1"),
    (r"^(high|low) kick$", r"\1"),
)
# Clauses a described pose implies, which the describer then leaves out: it reads a hand on
# the hip only with the elbow under THRESHOLDS.elbow_bent_deg, and a folded forearm only under
# folded_elbow_deg, so either is an "elbow bent" (it writes no elbow for these poses).
# A hand held raised to a height is a hand at that height.
_IMPLIED = {"hand on the hip": (("elbow", "elbow bent"),), "folded across the chest": (("elbow", "elbow bent"),),
            **{f"raised to {level} height": (("hand_height", f"hand at {level} height"),)
               for level in ("chest", "shoulder", "head")}}
# The qualifiers a described clause may add to what a request leaves open. A request may
# also write one as a clause of its own ("waves side to side, quickly, large"): it then
# agrees with the described clause that carries it.
_QUALIFIERS = re.compile(r"\b(?:quickly|slowly|in (?:small|large) movements)\b")
_QUALIFIER_WORD = re.compile(r"\b(quickly|slowly|small|large)\b")
_TEXT = tuple((re.compile(p), r) for p, r in _TEXT_RULES)
_THEN = tuple((re.compile(p), r) for p, r in _THEN_RULES)
_CLAUSE = tuple((re.compile(p), r) for p, r in _CLAUSE_RULES)


def _tidy(text: str) -> str:
    return " ".join(str(text).lower().split()).strip()


def normalise_text(text: str) -> str:
    """A part text with the multi-clause rewordings of _TEXT_RULES applied (lower case)."""
    text = _tidy(text)
    for pattern, replacement in _TEXT:
        text = pattern.sub(replacement, text)
    return text


def normalise_clause(text: str) -> str:
    """One clause in one wording: lower case, single spaces, no trailing full stop, the
    _THEN_RULES, no leading "then ", then every rewrite of _CLAUSE_RULES in order (the
    describer's alternative wordings become its first wording; "(about N degrees)" after a
    lean is dropped, a turn's angle is kept: it is what the clause says)."""
    clause = _tidy(text).rstrip(".").strip()
    for pattern, replacement in _THEN:
        clause = pattern.sub(replacement, clause)
    if clause.startswith("then "):
        clause = clause[5:]
    for pattern, replacement in _CLAUSE:
        clause = " ".join(pattern.sub(replacement, clause).split())
    return clause


def _group(part: str) -> str:
    return "arm" if part.endswith("_arm") else "leg" if part.endswith("_leg") else part


def part_clauses(part: str, text: str) -> list[tuple[str, str, str]]:
    """(clause as written, normalised clause, slot) of a part text; the slot is that of the
    normalised clause, so two wordings of one clause always share it."""
    out = []
    for clause in split_clauses(part, normalise_text(text or "")):
        norm = normalise_clause(clause.text)
        named = split_clauses(part, norm)
        out.append((clause.text, norm, named[0].slot if named else clause.slot))
    return out


def read_back(requested: dict[str, str], described: dict[str, str]) -> list[dict]:
    """Each requested clause of six part texts against the read-back (described) texts:
    [{"part", "slot" ("<group>.<slot>", e.g. "root.travel"), "clause", "agreed"}]. A clause
    agrees when the described text of its part has a clause of the same slot whose
    normalised text is equal, or equal once the speed or size the described clause adds is
    left out (a request to wave "side to side" leaves the speed open: a quick wave does it),
    or is a speed or size written on its own that the described clause carries, or is implied by a described pose (_IMPLIED: a hand on the hip has its elbow bent)."""
    rows = []
    for part in sk.PART_NAMES:
        have: dict[str, set[str]] = defaultdict(set)
        for _, norm, slot in part_clauses(part, described.get(part, "")):
            have[slot].update({norm, " ".join(_QUALIFIERS.sub("", norm).split())})
            have[slot].update(_QUALIFIER_WORD.findall(" ".join(_QUALIFIERS.findall(norm))))
            for slot_implied, clause_implied in _IMPLIED.get(norm, ()):
                have[slot_implied].add(clause_implied)
        for text, norm, slot in part_clauses(part, requested.get(part, "")):
            rows.append({"part": part, "slot": f"{_group(part)}.{slot}", "clause": text,
                         "agreed": norm in have[slot]})
    return rows


# --- the runner ---------------------------------------------------------------------------
def _takes_generator(method) -> bool:
    parameters = inspect.signature(method).parameters
    return "generator" in parameters or "config" in parameters   # config: a GenerationConfig


def accepts_generator(pipeline) -> bool:
    """Whether both pipeline.stylize and pipeline.generate can be told the generator (a
    `generator` keyword, or a GenerationConfig `config`)."""
    try:
        return all(_takes_generator(getattr(pipeline, m)) for m in ("stylize", "generate"))
    except (TypeError, ValueError, AttributeError):
        return False


def default_generator(pipeline) -> str | None:
    """The generator the pipeline uses when none is named: the default of its `generator`
    keyword, else its `default_generator` attribute; "lm" for a pipeline that cannot be
    told one (the language model is its only generator)."""
    if not accepts_generator(pipeline):
        return "lm"
    parameter = inspect.signature(pipeline.stylize).parameters.get("generator")
    if parameter is not None and isinstance(parameter.default, str):
        return parameter.default
    value = getattr(pipeline, "default_generator", None)
    return value if isinstance(value, str) else None


def _style_hint(pipeline, stylization) -> dict:
    """{"style_hint": ..., "content_hint": ...} for a generate call after an edit, as stylize
    would pass them (the memory style of the reasoned style, the grounded content), when
    generate takes them; else {}."""
    if "style_hint" not in inspect.signature(pipeline.generate).parameters or not hasattr(pipeline, "memory_style"):
        return {}
    grounded = getattr(stylization.style, "grounded_to", None)
    hints = {"style_hint": pipeline.memory_style(grounded) if grounded is not None else None}
    if "content_hint" in inspect.signature(pipeline.generate).parameters:
        hints["content_hint"] = getattr(stylization.content, "grounded_to", None)
    return hints


def _generate(pipeline, prompt: dict, generator: str, keyword: bool, seconds: float, seed: int):
    """(requested texts, Generation, wall seconds of the call that made it) for one request:
    stylize; with an edit, the composed texts with the edit's part replaced are generated
    again (the time is that of this second call)."""
    extra = {"generator": generator} if keyword else {}
    start = time.perf_counter()
    result = pipeline.stylize(content=prompt["content"], style=prompt["style"], seconds=seconds, seed=seed, **extra)
    wall = time.perf_counter() - start
    parts, generation = dict(result.composed), result.generation
    if prompt["edit"] is not None:
        parts[prompt["edit"]["part"]] = prompt["edit"]["text"]
        hint = _style_hint(pipeline, result) if keyword else {}
        start = time.perf_counter()
        generation = pipeline.generate(parts, seconds=seconds, seed=seed, **extra, **hint)
        wall = time.perf_counter() - start
    return parts, generation, wall


def _share(values) -> float | None:
    values = list(values)
    return round(float(np.mean(values)), 4) if values else None


def score_generator(pipeline, generator: str, prompts: list[dict], keyword: bool, seconds: float = 6.0,
                    seeds=(0,), progress: bool = True, keep: tuple[str, ...] = ()) -> tuple[dict, dict]:
    """One generator on the prompt suite → (its results, {prompt id: (joints, row) of the
    first seed that ran} for the ids in `keep`)."""
    from smoogpt.text.describer import describe

    per_prompt, checks, clauses, clauses_shown, walls, kept = [], [], [], [], [], {}
    token_times = []      # the token step alone (retrieval: the memory lookup)
    for prompt in tqdm(prompts, desc=f"fidelity ({generator})", disable=not progress, dynamic_ncols=True):
        for seed in seeds:
            row = {"id": prompt["id"], "seed": int(seed), "content": prompt["content"], "style": prompt["style"],
                   "edit": prompt["edit"]}
            try:
                parts, generation, wall = _generate(pipeline, prompt, generator, keyword, seconds, seed)
                joints, clip_seconds = np.asarray(generation.joints), float(generation.seconds)
                evaluated = [evaluate(joints, spec) for spec in prompt["predicates"]]
                described = describe(joints, canonical=True, max_clauses=None, max_words=None)
                shown = describe(joints, canonical=True)       # as a user would read it (clause and word limits)
            except Exception as error:   # a failure is a result: every predicate of the request fails
                row["error"] = f"{type(error).__name__}: {error}"
                row["predicates"] = [{"name": s["name"], "args": dict(s.get("args", {})), "holds": False, "value": None}
                                     for s in prompt["predicates"]]
                checks += [False] * len(prompt["predicates"])
                per_prompt.append(row)
                continue
            walls.append(wall / (clip_seconds / REFERENCE_SECONDS))
            timings = getattr(generation, "timings", None) or {}
            if "generate_tokens" in timings:
                token_times.append(float(timings["generate_tokens"]))
            agreement = read_back(parts, described["parts"])
            agreement_shown = read_back(parts, shown["parts"])
            checks += [e["holds"] for e in evaluated]
            clauses += agreement
            clauses_shown += agreement_shown
            row.update({"requested": parts, "read_back": described["parts"], "read_back_shown": shown["parts"],
                        "predicates": evaluated,
                        "passed": sum(e["holds"] for e in evaluated), "read_back_agreement":
                        _share(r["agreed"] for r in agreement), "clauses": agreement,
                        "seconds": round(wall, 4), "clip_seconds": round(clip_seconds, 3),
                        "generator_used": getattr(generation, "generator", generator)})
            if prompt["id"] in keep and prompt["id"] not in kept:
                kept[prompt["id"]] = (joints, row)
            per_prompt.append(row)
    slots: dict[str, list[bool]] = defaultdict(list)
    for row in clauses:
        slots[row["slot"]].append(row["agreed"])
    result = {
        "read_back_agreement": _share(r["agreed"] for r in clauses),
        # the same against the texts as the app shows them (at most MAX_CLAUSES per part: a
        # clause the describer finds but does not show counts as not read back)
        "read_back_agreement_shown_texts": _share(r["agreed"] for r in clauses_shown),
        "prompt_suite_pass": _share(checks),
        "seconds_per_6s_clip": round(float(np.median(walls)), 4) if walls else None,
        # median ms of the token step (retrieval: the memory lookup; lm and rag: decoding too)
        "token_step_ms": round(1000 * float(np.median(token_times)), 1) if token_times else None,
        "prompts": len(prompts), "seeds": [int(s) for s in seeds], "checks": len(checks),
        "clauses": len(clauses), "errors": sum(1 for r in per_prompt if "error" in r),
        "per_predicate": _per_predicate(per_prompt),
        "per_slot": {slot: {"share": _share(v), "clauses": len(v)} for slot, v in sorted(slots.items())},
        "per_prompt": per_prompt,
    }
    return result, kept


def _per_predicate(rows: list[dict]) -> dict:
    by_name: dict[str, list[bool]] = defaultdict(list)
    for row in rows:
        for e in row["predicates"]:
            by_name[e["name"]].append(e["holds"])
    return {name: {"share": _share(v), "checks": len(v)} for name, v in sorted(by_name.items())}


def run_fidelity(pipeline, generators, prompts: list[dict] | None = None, seconds: float = 6.0, seeds=(0,),
                 progress: bool = True, filmstrip_dir: str | Path | None = None,
                 filmstrip_prompts: tuple[str, ...] = FILMSTRIP_PROMPTS,
                 prompts_file: str | Path | None = None) -> dict:
    """Every generator on every request and seed → the results dict (module docstring).

    prompts: requests (default: load_prompts()); prompts_file: where they came from, for the
    report (default DEFAULT_PROMPTS). filmstrip_dir: where to write fidelity_<generator>.png
    (the requests of `filmstrip_prompts` that are in the run, first seed; None: no pictures)."""
    prompts = load_prompts() if prompts is None else list(prompts)
    validate_prompts(prompts)
    keyword = accepts_generator(pipeline)
    results = {"default_generator": default_generator(pipeline), "generator_keyword": keyword,
               "seconds": float(seconds), "seeds": [int(s) for s in seeds],
               "prompts_file": _relative(Path(prompts_file or DEFAULT_PROMPTS)), "prompts": len(prompts),
               "predicates": {name: " ".join(p.check.__doc__.split("\n\n")[0].split())
                              for name, p in PREDICATES.items()},
               "generators": {}, "skipped_generators": {}}
    for name in generators:
        if not keyword and name != "lm":
            results["skipped_generators"][name] = ("the pipeline's stylize/generate take no `generator` keyword: "
                                                   "the language model is its only generator")
            continue
        unavailable = _unavailable(pipeline, name) if keyword else None
        if unavailable:
            results["skipped_generators"][name] = unavailable
            continue
        keep = tuple(filmstrip_prompts) if filmstrip_dir is not None else ()
        scored, kept = score_generator(pipeline, name, prompts, keyword, seconds, seeds, progress, keep)
        if filmstrip_dir is not None and kept:
            path = Path(filmstrip_dir) / f"fidelity_{name}.png"
            write_filmstrip(kept, path, name)
            scored["filmstrip"] = _relative(path)
        results["generators"][name] = scored
    return results


def _unavailable(pipeline, generator: str) -> str | None:
    """Why the pipeline cannot run `generator` (its InputError on a 1-s neutral request, e.g.
    no part-motion memory loaded), or None when it can."""
    from smoogpt.errors import InputError
    from smoogpt.text.lexicon import NEUTRAL_PART_TEXT

    try:
        pipeline.generate({p: NEUTRAL_PART_TEXT for p in sk.PART_NAMES}, seconds=1.0, seed=0, generator=generator)
    except InputError as error:
        return str(error)
    return None


def _relative(path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(ASSETS_DIR.parent))
    except ValueError:
        return str(path)


def write_filmstrip(kept: dict, path: Path, generator: str, n: int = FILMSTRIP_FRAMES) -> Path:
    """Stick-figure rows (side view) of the kept requests, labelled with the share of their
    predicates that held; the file name says the generator."""
    from smoogpt.render.filmstrip import stick_figure_strip

    rows = []
    for prompt_id, (joints, row) in kept.items():
        held = f"{row['passed']}/{len(row['predicates'])}"
        rows.append((f"{prompt_id}\n{held} checks", joints))
    return stick_figure_strip(rows, path, n=n)


# --- report -------------------------------------------------------------------------------
def _fmt(value, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def fidelity_markdown(results: dict) -> str:
    """The report: one row per generator, then predicates and slots per generator, then the
    failed checks of each request."""
    lines = ["# Fidelity (`bench fidelity`): does the motion do what its part texts say?", "",
             f"Requests: `{results['prompts_file']}` ({results['prompts']} in this run; seeds "
             f"{', '.join(str(s) for s in results['seeds'])}; {results['seconds']:g}-s clips). "
             f"Default generator: {results['default_generator'] or '–'}. Prompt suite pass: share of the "
             "requests' predicate checks that hold. Read-back agreement: share of the requested clauses the "
             "kinematic describer writes back, same slot and wording after normalising, with every clause the "
             "describer finds (a lexicon clause the describer has no words for, such as \"toes turned out\", never "
             "agrees; a described clause that only adds a speed or size the request leaves open, as \"waves it side "
             "to side quickly\" for \"waves it side to side\", agrees). *Shown texts*: the same against the texts "
             "as the app shows them, at most four clauses a part and under 60 words a set, so a clause found but not shown does not agree. "
             "Token step: median time to make the six token streams (retrieval: the memory lookup).", "",
             "| generator | prompt suite pass | read-back agreement | read-back, shown texts | s / 6-s clip "
             "| token step, ms | checks | clauses | errors |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, r in results["generators"].items():
        lines.append(f"| {name} | {_fmt(r['prompt_suite_pass'])} | {_fmt(r['read_back_agreement'])} | "
                     f"{_fmt(r.get('read_back_agreement_shown_texts'))} | "
                     f"{_fmt(r['seconds_per_6s_clip'])} | {_fmt(r.get('token_step_ms'), 1)} | {r['checks']} | "
                     f"{r['clauses']} | {r['errors']} |")
    for name, reason in results.get("skipped_generators", {}).items():
        lines.append(f"| {name} | skipped: {reason} | | | | | | | |")
    generators = list(results["generators"])
    if generators:
        names = sorted({p for r in results["generators"].values() for p in r["per_predicate"]})
        lines += ["", "## Per predicate (share of checks that hold)", "",
                  "| predicate | " + " | ".join(generators) + " |", "|---|" + "---:|" * len(generators)]
        for p in names:
            cells = [results["generators"][g]["per_predicate"].get(p) for g in generators]
            lines.append(f"| `{p}` | " + " | ".join("–" if c is None else f"{_fmt(c['share'])} ({c['checks']})"
                                                    for c in cells) + " |")
        slots = sorted({s for r in results["generators"].values() for s in r["per_slot"]})
        lines += ["", "## Read-back agreement per clause slot", "",
                  "| slot | " + " | ".join(generators) + " |", "|---|" + "---:|" * len(generators)]
        for s in slots:
            cells = [results["generators"][g]["per_slot"].get(s) for g in generators]
            lines.append(f"| {s} | " + " | ".join("–" if c is None else f"{_fmt(c['share'])} ({c['clauses']})"
                                                  for c in cells) + " |")
    for name, r in results["generators"].items():
        if r.get("filmstrip"):
            lines += ["", f"![{name}: five requests]({Path(r['filmstrip']).name})"]
        failed = [row for row in r["per_prompt"] if "error" in row or row["passed"] < len(row["predicates"])]
        if failed:
            lines += ["", f"## Failed checks ({name})", ""]
            for row in failed:
                if "error" in row:
                    lines.append(f"- `{row['id']}` (seed {row['seed']}): error {row['error']}")
                    continue
                misses = [f"{predicate_words(e)} [{e['value']}]" for e in row["predicates"] if not e["holds"]]
                lines.append(f"- `{row['id']}` (seed {row['seed']}): " + "; ".join(misses))
    return "\n".join(lines) + "\n"


def write_fidelity_report(results: dict, json_path: Path | None, markdown_path: Path | None) -> list[Path]:
    return write_report(results, json_path or None, fidelity_markdown(results) if markdown_path else None,
                        markdown_path or None)


__all__ = ["PREDICATES", "Predicate", "evaluate", "load_prompts", "validate_prompts", "normalise_clause",
           "read_back", "accepts_generator", "default_generator", "score_generator", "run_fidelity",
           "write_filmstrip", "fidelity_markdown", "write_fidelity_report"] + [
    "travels", "stays_in_place", "turns", "speed_below", "speed_above", "leans_forward", "upright",
    "hand_above_head", "hand_raised", "hand_stays_down", "waves", "hands_forward_at_chest",
    "arms_out_to_the_side", "hands_on_hips", "kicks", "crouched", "bows", "punches", "sways"]
