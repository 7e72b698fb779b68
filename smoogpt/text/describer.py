"""The kinematic describer: a motion → one global sentence and six body-part texts.

    texts = describe(joints, seed=0)         # joints (T, 22, 3) or features (T, 263)
    texts["global"]                          # "a person walks forward slowly while waving the left hand"
    texts["parts"]["left_arm"]               # "raises the left hand above the head, waves it ..."
    texts = describe_stats(measure(joints))  # from already measured MotionStats
    # how often the texts agree with the content labels: smoogpt.eval.bench.describer.agreement_table

No language model can write SMooGPT's part texts offline, so they are grounded in the
numbers `smoogpt.motion.kinematics.measure` takes from the motion. Every decision compares a
measured number with a field of `Thresholds`; the words come from the controlled
vocabulary that the style lexicon shares (lower case, one to three short clauses per part,
no style labels), so that content and style texts can be composed.

Paraphrases: each clause has several wordings, picked by a `random.Random` seeded with
(seed, the part's side-neutral name: "root", "backbone", "arm", "leg", "global", and the
clip's frame count, so that clips described with one seed still vary). The same motion
and seed always give the same texts; the global RNG is never touched. Because the
left and the right arm draw from the same stream and measurement is mirror-symmetric,
describing `mirror_joints(j)` gives the left/right-swapped texts (`swap_sides`).
"""

from __future__ import annotations

import random
import re
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.errors import MotionFileError
from smoogpt.motion.representation import joints_from_features
from smoogpt.motion.kinematics import ARM_LEVELS, THRESHOLDS, ArmStats, LegStats, MotionStats, Thresholds, measure
# The word limit of a six-text set and the side swap are the clause grammar's (the module
# below the describer that composition, the lexicon and calibration also read).
from smoogpt.text.clause_grammar import SET_WORD_LIMIT, fit_word_limit, swap_sides  # noqa: F401
from smoogpt.text.action_clauses import action_clauses, global_phrases, merge_part_text
from smoogpt.text.path_clauses import leg_phrase, path_phrase

from smoogpt.text.grades import Calibration, load_calibration

ARM_PARTS = {"left": "left_arm", "right": "right_arm"}
LEG_PARTS = {"left": "left_leg", "right": "right_leg"}
MAX_CLAUSES = 4
# Paths no Bandai take has (smoogpt.text.path_clauses): a circle is travel whose facing turns
# at least this far over at least this much ground; stepping on the spot is both feet landing
# after a swing at least this often with the toes this high, without travelling.
CIRCLE_MIN_DEG = 300.0
CIRCLE_MIN_PATH_M = 2.0
IN_PLACE_MIN_STEPS = 2
IN_PLACE_MIN_CLEARANCE = 0.06


# --- input ------------------------------------------------------------------------------
def motion_to_joints(motion: np.ndarray) -> np.ndarray:
    """Joints (T, 22, 3) from joints (returned as they are) or 263-d features (T, 263).

    Raises MotionFileError for any other shape.
    """
    motion = np.asarray(motion)
    if motion.ndim == 3 and motion.shape[1:] == (sk.NUM_JOINTS, 3):
        return motion
    if motion.ndim == 2 and motion.shape[1] == sk.FEATURE_DIM:
        return joints_from_features(motion)
    raise MotionFileError(f"expected joints of shape (T, {sk.NUM_JOINTS}, 3) or features of shape "
                          f"(T, {sk.FEATURE_DIM}), got an array of shape {motion.shape}")


def _rng(seed: int, key: str, frames: int) -> random.Random:
    # String seeds hash with SHA-512 inside `random`, independent of PYTHONHASHSEED. The
    # frame count (mirror-invariant) varies the wording between clips at one seed.
    return random.Random(f"smoogpt-describer:{seed}:{key}:{frames}")


class _FirstWording(random.Random):
    """Always the first of a clause's wordings: one canonical text per measured motion, so
    texts of takes that do the same thing compare equal (the content templates use it)."""

    def randrange(self, *args, **kwargs) -> int:
        return 0


def _pick(rng: random.Random, options: Sequence[str]) -> str:
    return options[rng.randrange(len(options))]


# How many clauses a part text keeps (MAX_CLAUSES: short texts a person reads and edits; None:
# every clause the describer finds, for checking a motion against a request, bench fidelity).
_CLAUSE_LIMIT: ContextVar[int | None] = ContextVar("describer_clause_limit", default=MAX_CLAUSES)


def _join(clauses: Sequence[str]) -> str:
    kept = [c for c in clauses if c]
    limit = _CLAUSE_LIMIT.get()
    return ", ".join(kept if limit is None else kept[:limit])


class _Grader:
    """Grades of the calibrated qualities for one motion: `g("arm_swing", 0.4)` → 0 … n,
    against the train-split distribution of the motion's family (smoogpt.text.calibration)."""

    def __init__(self, stats: MotionStats, th: Thresholds, calibration: "Calibration | None"):
        self.calibration = calibration if calibration is not None else load_calibration()
        self.family = family_of(stats, th)

    def __call__(self, name: str, value: float) -> int:
        return self.calibration.grade(self.family, name, value)


# Words of each grade, lowest first; None says nothing (the middle of the distribution).
_BOUNCE = (("no bounce",), ("slight bounce", "bounces slightly"), ("clear bounce", "bounces clearly with each step"),
           ("strong bounce", "bounces strongly with each step"))
_SWAY = (None, ("slight sway", "sways slightly"), ("sways side to side", "sways from side to side"))
_CHEST = (("chest lifted",), None, ("slightly rounded back",), ("rounded back",))
_HEAD = (("head up", "head held up"), None, ("head slightly down",), ("head down", "head tilted down"))
_ROLL = (None, ("torso rocks slightly",), ("torso rocks side to side", "rocks from side to side"))
_ROTATION = (("stiff",), None, ("shoulders rotate", "shoulders turn with the steps"))
_SWING = ("very small", "small", "moderate", "wide", "very wide")
_ELBOW = (("elbow bent", "bent at the elbow"), ("elbow slightly bent",), None, ("elbow straight", "arm straight"))
_CARRY = (("arm held close", "arm kept close"), None, ("arm held out", "arm held out from the body"))
_STEP = ("very short", "short", "normal", "long", "very long")
_CADENCE = (("steps slowly", "slow steps"), None, ("steps quickly", "quick steps"))
_KNEE = (("leg straight",), None, ("knee slightly bent",), ("knee bent",))
_STANCE = (("narrow stance",), None, ("wide stance", "feet set wide apart"))
# (Each grade's wordings share their graded words, so any wording reads back as the first.)


def _graded(rng: random.Random, words: Sequence, grade: int) -> str:
    options = words[grade]
    return "" if options is None else _pick(rng, options)


def _degrees(angle: float) -> int:
    """Round an angle (degrees, unsigned) the way people say it: to 15 below 90, else to 45."""
    angle = abs(angle)
    step = 15 if angle < 90 else 45
    return int(step * round(angle / step))


def _count_word(n: int) -> str:
    return {1: "once", 2: "twice", 3: "three times"}.get(n, "several times")


# --- facts shared by the part texts and the global sentence ----------------------------
_LEVEL_TO = {"chest": "to chest height", "shoulder": "to shoulder height", "head": "to head height",
             "above_head": "above the head"}
_LEVEL_AT = {"low": "low at the side", "hip": "at hip height", "chest": "at chest height",
             "shoulder": "at shoulder height", "head": "at head height", "above_head": "raised above the head"}


@dataclass(frozen=True)
class _Arm:
    """What one arm does, decided from its ArmStats (side-neutral apart from `side`)."""

    side: str
    raises: int          # separate raises of the hand (0 = none)
    peak: str            # highest level held (ARM_LEVELS)
    starts_low: bool
    ends_low: bool
    held_up: bool        # at shoulder height or higher for the whole clip
    waves: bool
    punches: int
    flaps: bool


def _rank(level: str) -> int:
    return ARM_LEVELS.index(level)


def _arm_facts(a: ArmStats, moving: bool, th: Thresholds) -> _Arm:
    raise_rank = _rank(th.raise_min_level)
    if moving:
        # While walking, arms carried at chest height swing with the gait; only a hand
        # lifted to the shoulder or higher counts as raised.
        raise_rank = max(raise_rank, _rank("shoulder"))
    phases = a.phases
    up = [_rank(p.label) >= raise_rank for p in phases]
    raises = sum(1 for i, u in enumerate(up) if u and (i == 0 or not up[i - 1]))
    held_up = all(up) and _rank(a.peak_level) >= _rank("shoulder") and sum(
        p.frames for p in phases if _rank(p.label) >= _rank("shoulder")) * 2 >= sum(p.frames for p in phases)
    if all(up):
        # Up for the whole clip: held there, not raised (a hand held at chest height is a pose).
        raises = 0
    return _Arm(side=a.side, raises=raises, peak=a.peak_level, starts_low=not up[0], ends_low=not up[-1],
                held_up=held_up,
                # Repeated punches swing the forearm regularly too; they are the stronger reading.
                waves=any(p.label == "wave" for p in a.wave_phases) and a.punches < th.punch_over_wave,
                punches=a.punches, flaps=a.flap_share >= th.flap_share)


def _turns(stats: MotionStats, th: Thresholds) -> list[float]:
    """Turns to describe, degrees (+ = left): the facing's turning phases, else the path's net turn.

    A walk along a curve can keep facing a little off its path, so when the facing shows
    no turn the travel direction's change stands in.
    """
    r = stats.root
    if r.turns:
        return list(r.turns)
    if abs(r.path_turn_deg) >= th.turn_min_deg and abs(r.path_turn_deg) > abs(r.turn_deg):
        return [r.path_turn_deg]
    return [r.turn_deg] if abs(r.turn_deg) >= th.turn_min_deg else []


def _phase_kind(stats: MotionStats, i: int, th: Thresholds) -> str:
    """"still", "step" or "travel" for root phase i.

    A moving phase covering less than `min_travel` is a small step, unless it is next to
    another moving phase (then it is a short stretch of a longer walk).
    """
    phases, distances = stats.root.phases, stats.root.phase_distances
    if phases[i].label == "still":
        return "still"
    if distances[i] >= th.min_travel:
        return "travel"
    neighbours = [k for k in (i - 1, i + 1) if 0 <= k < len(phases)]
    return "travel" if any(phases[k].label != "still" for k in neighbours) else "step"


def _travels(stats: MotionStats, th: Thresholds) -> bool:
    """Whether the body goes somewhere (a few shuffled steps do not count; a circle, which
    ends where it began, does)."""
    return _circles(stats) != 0 or any(_phase_kind(stats, i, th) == "travel" for i in range(len(stats.root.phases)))


def _circles(stats: MotionStats) -> int:
    """Whole circles walked (signed: + to the left), 0 when the motion walks none: the
    facing turns CIRCLE_MIN_DEG or more while the body keeps moving over CIRCLE_MIN_PATH_M."""
    r = stats.root
    if r.moving_share < 0.5 or r.distance < CIRCLE_MIN_PATH_M or abs(r.turn_deg) < CIRCLE_MIN_DEG:
        return 0
    return int(np.sign(r.turn_deg)) * max(1, int(round(abs(r.turn_deg) / 360.0)))


def _steps_in_place(stats: MotionStats, th: Thresholds) -> bool:
    """Both feet keep lifting and landing while the body does not travel (marching, jogging
    or turning on the spot); kicks and hops are other actions."""
    if stats.root.hops or _travels(stats, th):
        return False
    return all(leg.steps >= IN_PLACE_MIN_STEPS and leg.clearance >= IN_PLACE_MIN_CLEARANCE and not leg.kicks
               for leg in (stats.left_leg, stats.right_leg))


def _in_place_gait(stats: MotionStats, th: Thresholds) -> str:
    return "run" if stats.left_leg.cadence >= th.jog_cadence or stats.root.flight_share >= th.run_flight_share else "walk"


def travels_in(stats: MotionStats, th: Thresholds = THRESHOLDS) -> bool:
    """Whether the measured motion travels (public for smoogpt.text.calibration)."""
    return _travels(stats, th)


def family_of(stats: MotionStats, th: Thresholds = THRESHOLDS) -> str:
    """"walk", "run" or "in_place" for a measured motion (its root's gait and travel): the
    family whose calibrated grades the describer reads it against."""
    if not travels_in(stats, th):
        return "in_place"
    return "run" if stats.root.gait == "run" else "walk"


def _travel_share(stats: MotionStats, th: Thresholds) -> float:
    frames = sum(p.frames for i, p in enumerate(stats.root.phases) if _phase_kind(stats, i, th) == "travel")
    return frames / max(1, stats.frames)


# --- root -------------------------------------------------------------------------------
_DIRECTION_WORDS = {
    "forward": ("forward", "ahead"),
    "backward": ("backward", "backwards"),
    "left": ("to the left", "sideways to the left"),
    "right": ("to the right", "sideways to the right"),
    "forward_left": ("forward and to the left", "diagonally forward to the left"),
    "forward_right": ("forward and to the right", "diagonally forward to the right"),
    "backward_left": ("backward and to the left", "diagonally backward to the left"),
    "backward_right": ("backward and to the right", "diagonally backward to the right"),
}
_SPEED_WORDS = {
    "slow": ("slowly", "at a slow pace"),
    "moderate": ("at a moderate pace", "at a steady pace", "at an even pace"),
    "fast": ("quickly", "at a fast pace", "fast"),
    "very_fast": ("very quickly", "at full speed", "very fast"),
}
_STILL_ROOT = ("stays in place", "stays in one spot", "remains in place", "does not leave the spot")


def _speed_class(speed: float, th: Thresholds) -> str:
    if speed < th.slow_speed:
        return "slow"
    if speed < th.fast_speed:
        return "moderate"
    if speed < th.sprint_speed:
        return "fast"
    return "very_fast"


@dataclass(frozen=True)
class _Step:
    """One item of the root's plan: what the pelvis does for a while."""

    kind: str            # "still", "step" (a small shift) or "travel"
    direction: str       # DIRECTIONS label ("" when still)
    speed: float         # m/s


@dataclass(frozen=True)
class _Plan:
    steps: list[_Step]
    stops: bool          # several travel phases with stops between, summarised by the longest
    zigzag: bool         # travel alternating between diagonal left and diagonal right


def _root_plan(stats: MotionStats, th: Thresholds) -> _Plan:
    """The root phases as a short plan of at most three steps.

    Neighbouring still phases merge. Three or more travel phases in a row alternating
    between the left and the right diagonal are one zigzag travel. More than three
    items collapse into the longest travel (or one still item), flagged as stopping
    and starting.
    """
    r = stats.root
    items: list[tuple[_Step, int]] = []
    for i, phase in enumerate(r.phases):
        kind = _phase_kind(stats, i, th)
        step = _Step(kind, "" if kind == "still" else phase.label, r.phase_speeds[i])
        if items and items[-1][0].kind == kind == "still":
            items[-1] = (items[-1][0], items[-1][1] + phase.frames)
        else:
            items.append((step, phase.frames))
    travel = [(step, frames) for step, frames in items if step.kind == "travel"]
    sides = ["left" if "left" in step.direction else "right" if "right" in step.direction else "" for step, _ in travel]
    if (len(travel) >= 3 and len(travel) == len(items) and all(sides)
            and all(a != b for a, b in zip(sides[:-1], sides[1:]))):
        base = "backward" if all(step.direction.startswith("backward") for step, _ in travel) else "forward"
        speed = sum(step.speed * frames for step, frames in travel) / sum(frames for _, frames in travel)
        return _Plan([_Step("travel", base, speed)], stops=False, zigzag=True)
    if len(items) <= 3:
        return _Plan([step for step, _ in items], stops=False, zigzag=False)
    if not travel:
        return _Plan([_Step("still", "", 0.0)], stops=True, zigzag=False)
    return _Plan([max(travel, key=lambda item: item[1])[0]], stops=True, zigzag=False)


def _main_direction(stats: MotionStats, th: Thresholds) -> str:
    """Direction of the longest travel phase ("forward" when there is none)."""
    travel = [(p.frames, p.label) for i, p in enumerate(stats.root.phases) if _phase_kind(stats, i, th) == "travel"]
    return max(travel, key=lambda item: item[0])[1] if travel else "forward"


def _turn_phrase(turns: Sequence[float], rng: random.Random, th: Thresholds) -> str:
    """"turns left by about 90 degrees", "turns right ..., then turns left ...", or a summary."""
    if len(turns) > 2:
        sides = {("left" if t > 0 else "right") for t in turns}
        if len(sides) == 2:
            # No side words: "left and right" would not read the same mirrored.
            return _pick(rng, ("turns one way and the other several times", "turns back and forth several times"))
        turns = [sum(turns)]
    phrases = []
    for turn in turns:
        side = "left" if turn > 0 else "right"
        if abs(turn) > th.spin_deg:
            phrases.append(_pick(rng, (f"turns around to the {side} several times", f"spins to the {side} several times")))
            continue
        n = _degrees(turn)
        phrases.append(_pick(rng, (f"turns {side} by about {n} degrees", f"turns about {n} degrees to the {side}",
                                   f"turns to the {side} by about {n} degrees")))
    return ", then ".join(phrases)


def _path_clauses(stats: MotionStats, rng: random.Random, th: Thresholds) -> list[str] | None:
    """The root's travel and turn clauses of a path no take has (a circle, steps or a turn
    on the spot), or None."""
    r = stats.root
    circles = _circles(stats)
    if circles:
        speed = _pick(rng, _SPEED_WORDS[_speed_class(r.speed, th)])
        return [f"moves forward {speed}", path_phrase("circle", 360.0 * circles, "run" if r.gait == "run" else "walk")]
    if not _steps_in_place(stats, th):
        return None
    turns = _turns(stats, th)
    if turns and len({t > 0 for t in turns}) == 1:
        return [path_phrase("spot_turn", float(np.sign(sum(turns))) * _degrees(sum(turns)))]
    return [path_phrase("in_place", gait=_in_place_gait(stats, th))]


def _root_text(stats: MotionStats, rng: random.Random, th: Thresholds, g: _Grader) -> str:
    r = stats.root
    clauses: list[str] = []
    path = _path_clauses(stats, rng, th)
    if path is not None:
        clauses += path
        return _join(clauses + _root_qualities(stats, rng, th, g))
    plan = _root_plan(stats, th)
    pieces = []
    for step in plan.steps:
        where = _DIRECTION_WORDS.get(step.direction, ("",))
        if step.kind == "still":
            pieces.append(_pick(rng, _STILL_ROOT) if not plan.stops else
                          _pick(rng, ("stays in place, shifting its feet", "stays in place, taking small steps")))
        elif step.kind == "step":
            pieces.append(_pick(rng, (f"takes a small step {where[0]}", f"shifts a little {where[0]}")))
        else:
            speed = _SPEED_WORDS[_speed_class(step.speed, th)]
            zigzag = " in a zigzag" if plan.zigzag else ""
            pieces.append(f"{_pick(rng, ('moves', 'travels', 'goes'))} {_pick(rng, where)}{zigzag} {_pick(rng, speed)}")
    clauses.append(", then ".join(pieces))
    if plan.stops and plan.steps[0].kind == "travel":
        clauses.append(_pick(rng, ("stops and starts", "stops and starts again", "keeps stopping and starting")))
    turns = _turns(stats, th)
    if turns:
        clauses.append(_turn_phrase(turns, rng, th))
    return _join(clauses + _root_qualities(stats, rng, th, g))


def _root_qualities(stats: MotionStats, rng: random.Random, th: Thresholds, g: _Grader) -> list[str]:
    """The root's clauses after its travel and turns: hops, pelvis height, bounce, sway."""
    r = stats.root
    clauses: list[str] = []
    if r.hops:
        clauses.append(_pick(rng, ("hops", "hops up and down")) + ("" if r.hops == 1 else f" {_count_word(r.hops)}"))
    if r.pelvis_height_ratio < th.crouch_ratio:
        clauses.append(_pick(rng, ("pelvis held low, crouched", "keeps the pelvis low, crouched")))
    elif r.pelvis_height_ratio > th.high_pelvis_ratio:
        clauses.append(_pick(rng, ("pelvis high", "keeps the pelvis high")))
    if g.family != "in_place":
        clauses.append(_graded(rng, _BOUNCE, g("bounce", r.bounce)))
    clauses.append(_graded(rng, _SWAY, g("sway", r.sway)))
    return clauses


# --- backbone ---------------------------------------------------------------------------
def _round5(angle: float) -> int:
    return int(5 * round(abs(angle) / 5))


def _backbone_text(stats: MotionStats, rng: random.Random, th: Thresholds, g: _Grader) -> str:
    bb = stats.backbone
    clauses: list[str] = []
    labels = [p.label for p in bb.phases]
    if bb.bows:
        extra = "" if bb.bows == 1 else f" {_count_word(bb.bows)}"
        angle = _round5(bb.lean_peak_deg)
        clauses.append(_pick(rng, (f"bows forward{extra} then straightens",
                                   f"bows forward about {angle} degrees{extra}, then straightens",
                                   f"bends forward into a bow{extra}, then straightens")))
    elif len(labels) > 1 and labels[-1] != labels[0] and "upright" in labels[:1]:
        end = bb.phases[-1].label
        clauses.append(f"{_pick(rng, ('upright', 'starts upright'))}, then "
                       f"{_lean_phrase(end, bb.lean_peak_deg, rng)}")
    else:
        lean = g("lean_deg", bb.lean_deg)
        if bb.lean_deg >= th.lean_strong_deg:
            clauses.append(_lean_phrase("lean_strong", bb.lean_deg, rng))
        elif lean and bb.lean_deg >= 2.5:
            clauses.append(_lean_phrase("lean_slight" if lean == 1 else "lean", bb.lean_deg, rng))
        elif bb.lean_deg <= th.lean_back_deg:
            clauses.append(_lean_phrase("lean_back", bb.lean_deg, rng))
        else:
            clauses.append(_pick(rng, ("upright", "keeps the back upright", "holds the torso upright")))
    if bb.hunch_deg >= th.hunch_deg:
        clauses.append(_pick(rng, ("hunched", "hunched over")))
    else:
        clauses.append(_graded(rng, _CHEST, g("hunch_deg", bb.hunch_deg)))
    clauses.append(_graded(rng, _HEAD, g("head_pitch_deg", bb.head_pitch_deg)))
    if abs(bb.side_lean_deg) >= th.side_lean_deg:
        side = "left" if bb.side_lean_deg > 0 else "right"
        clauses.append(_pick(rng, (f"leans to the {side}", f"tilts to the {side}")))
    if abs(bb.twist_deg) >= th.twist_deg:
        side = "left" if bb.twist_deg > 0 else "right"
        clauses.append(_pick(rng, (f"twists to the {side}", f"turns the shoulders to the {side}")))
    elif g.family != "in_place" and _travel_share(stats, th) >= th.stiff_travel_share:
        clauses.append(_graded(rng, _ROTATION, g("twist_range_deg", bb.twist_range_deg)))
    clauses.append(_graded(rng, _ROLL, g("roll_range_deg", bb.roll_range_deg)))
    return _join(clauses)


def _lean_phrase(label: str, angle: float, rng: random.Random) -> str:
    n = _round5(angle)
    if label == "lean_strong":
        return _pick(rng, (f"leans forward strongly (about {n} degrees)", f"leans far forward (about {n} degrees)",
                           "leans forward strongly"))
    if label == "lean_slight":
        return _pick(rng, ("leans forward slightly", "leans a little forward"))
    if label == "lean":
        return f"leans forward about {max(5, n)} degrees"
    if label == "lean_back":
        return _pick(rng, ("leans back slightly", "leans back a little"))
    return _pick(rng, ("upright", "straightens up"))


# --- arms -------------------------------------------------------------------------------
def _wave_phrase(a: ArmStats, rng: random.Random, th: Thresholds) -> str:
    verb = _pick(rng, ("waves it side to side", "waves it from side to side", "waves the hand side to side"))
    if a.wave_hz >= th.wave_fast_hz:
        verb += " " + _pick(rng, ("quickly", "fast"))
    elif a.wave_hz and a.wave_hz < th.wave_slow_hz:
        verb += " " + _pick(rng, ("slowly", "at a slow pace"))
    if a.wave_size < th.wave_small:
        verb += " " + _pick(rng, ("in small movements", "with a small motion"))
    elif a.wave_size > th.wave_large:
        verb += " " + _pick(rng, ("in large movements", "with a large motion"))
    return verb


def _arm_pose_clauses(a: ArmStats, rng: random.Random, th: Thresholds) -> list[str]:
    """Held poses and posture of an arm that is not raised: hip, back, chest, reach, elbow."""
    if a.hip_share >= th.pose_share:
        return [_pick(rng, ("hand on the hip", "rests the hand on the hip"))]
    if a.behind_share >= th.pose_share:
        return [_pick(rng, ("held behind the back", "hand held behind the back"))]
    if a.folded_share >= th.pose_share:
        return [_pick(rng, ("folded across the chest", "forearm folded across the chest"))]
    clauses = []
    if a.forward_reach >= th.reach_forward:
        clauses.append(_pick(rng, ("extended forward", "stretched out forward")))
    elif a.side_reach >= th.reach_side:
        clauses.append(_pick(rng, ("extended to the side", "stretched out to the side")))
    if a.level != "low" or clauses:
        clauses.append(_pick(rng, (f"hand {_LEVEL_AT[a.level]}", f"hand held {_LEVEL_AT[a.level]}")))
    return clauses


def _action_phrase(f: _Arm, a: ArmStats, rng: random.Random, th: Thresholds) -> str:
    """What a hand does while it is up: waving or punching ("" for neither)."""
    if f.waves:
        return _wave_phrase(a, rng, th)
    if f.punches:
        extra = "" if f.punches == 1 else f" {_count_word(f.punches)}"
        return _pick(rng, (f"punches forward{extra}", f"throws a punch forward{extra}"))
    return ""


def _gesture_details(a: ArmStats, f: _Arm, other: ArmStats, other_f: _Arm, rng: random.Random,
                     th: Thresholds, moving: bool = False) -> list[str]:
    """Reach or elbow of a gesturing arm, and how it moves with the other arm."""
    clauses = []
    if f.peak in ("chest", "shoulder", "head") and a.peak_forward_reach >= th.reach_forward:
        clauses.append(_pick(rng, ("extended forward", "arm stretched forward")))
    elif f.peak in ("chest", "shoulder", "head") and a.peak_side_reach >= th.reach_side:
        clauses.append(_pick(rng, ("extended to the side", "arm stretched to the side")))
    # The elbow too, after a reach: an arm can reach out with the elbow straight or bent.
    if a.peak_elbow_deg >= th.elbow_straight_deg:
        clauses.append(_pick(rng, ("elbow straight", "arm straight")))
    elif a.peak_elbow_deg < th.elbow_bent_deg:
        clauses.append(_pick(rng, ("elbow bent", "bent at the elbow")))
    if (other_f.raises or other_f.held_up) and a.together >= th.together_corr:
        clauses.append(_pick(rng, (f"together with the {other.side} arm", f"in sync with the {other.side} arm")))
    elif (other_f.raises or other_f.held_up) and a.together <= th.alternate_corr and not moving:
        # (While walking the arms alternate anyway: not worth the words.)
        clauses.append(_pick(rng, (f"alternating with the {other.side} arm", f"in turn with the {other.side} arm")))
    return clauses


def _arm_text(stats: MotionStats, side: str, rng: random.Random, th: Thresholds, g: _Grader) -> str:
    a = stats.part(ARM_PARTS[side])
    other = stats.part(ARM_PARTS["right" if side == "left" else "left"])
    moving = _travels(stats, th)
    f, other_f = _arm_facts(a, moving, th), _arm_facts(other, moving, th)
    hand = _pick(rng, (f"the {side} hand", f"the {side} arm"))
    clauses: list[str] = []
    if f.raises >= 2:
        verb, target = _pick(rng, ("raises", "lifts")), _LEVEL_TO.get(f.peak, "")
        clauses += [f"{verb} {hand} {target} and lowers it {_count_word(f.raises)}", _action_phrase(f, a, rng, th)]
    elif f.raises:
        verb, target = _pick(rng, ("raises", "lifts")), _LEVEL_TO.get(f.peak, "")
        pieces = [f"{verb} {hand} {target}" if f.starts_low else f"holds {hand} {_LEVEL_AT[f.peak]}"]
        action = _action_phrase(f, a, rng, th)
        if action:
            pieces.append(action)
        if f.ends_low:
            pieces.append(_pick(rng, ("then lowers it", "then lowers it again", "then brings it back down")))
        elif f.starts_low and not action:
            pieces.append(_pick(rng, ("holds it there", "keeps it up")))
        clauses.append(", ".join(pieces))
    elif f.held_up:
        clauses += [_pick(rng, (f"holds {hand} raised {_LEVEL_TO[f.peak]}", f"keeps {hand} raised {_LEVEL_TO[f.peak]}")),
                    _action_phrase(f, a, rng, th)]
    elif f.waves:
        clauses += [f"holds {hand} {_LEVEL_AT[f.peak]}", _action_phrase(f, a, rng, th)]
    elif f.punches:
        clauses.append(_action_phrase(f, a, rng, th))
    elif f.flaps:
        return _pick(rng, ("flaps up and down", "flaps up and down like a wing"))
    else:
        return _join(_arm_rest_clauses(a, moving, rng, th, g))
    clauses = [c for c in clauses if c] + _gesture_details(a, f, other, other_f, rng, th, moving)
    if a.speed < th.still_arm_speed and not (f.waves or f.punches):
        # A raised pose held without moving, said as of a resting arm (a wrist-only wave is slow too).
        clauses.append(_pick(rng, ("held still", "does not move")))
    return _join(clauses)


def _arm_rest_clauses(a: ArmStats, moving: bool, rng: random.Random, th: Thresholds, g: _Grader) -> list[str]:
    """An arm that does not gesture: swinging with the gait, hanging, or held in a pose."""
    posed = max(a.hip_share, a.behind_share, a.folded_share) >= th.pose_share
    pose = _arm_pose_clauses(a, rng, th)
    clauses = []
    posture = [] if posed else [_graded(rng, _ELBOW, g("elbow_deg", a.elbow_deg)),
                                _graded(rng, _CARRY, g("side_reach", a.side_reach))]
    if any(c.startswith("elbow") or c == "arm straight" for c in pose):
        posture = posture[1:]
    if moving and a.swing >= th.swing_min and not posed:
        # "wide swing" says that the arm swings with the steps and how far.
        clauses.append(f"{_SWING[g('arm_swing', a.swing)]} swing")
        if a.together >= th.together_corr:
            # Arms swing against each other in a normal gait; together is worth saying.
            other = "right" if a.side == "left" else "left"
            clauses.append(_pick(rng, (f"together with the {other} arm", f"in sync with the {other} arm")))
        return clauses + pose + posture
    if not posed and not (pose and pose[0].startswith(("hand", "extended", "stretched"))):
        # Low at the side: say so before any elbow detail.
        clauses.append(_pick(rng, ("hangs relaxed at the side", "hangs loosely at the side", "rests at the side")))
    clauses += pose + posture
    if a.speed < th.still_arm_speed:
        clauses.append(_pick(rng, ("held still", "does not move")))
    return clauses


# --- legs -------------------------------------------------------------------------------
def _step_phrase(stats: MotionStats, leg: LegStats, rng: random.Random, th: Thresholds, g: _Grader) -> str:
    direction = _main_direction(stats, th)
    where = "" if direction == "forward" else " " + _DIRECTION_WORDS[direction][0]
    size = _STEP[g("step_length", leg.step_length)] if leg.step_length > 0 else "normal"
    if stats.root.gait == "run":
        return _pick(rng, (f"runs{where} with {size} steps", f"runs{where}, taking {size} strides"))
    return _pick(rng, (f"walks{where} with {size} steps", f"walks{where}, taking {size} steps",
                       f"takes {size} steps{where}"))


def _leg_text(stats: MotionStats, side: str, rng: random.Random, th: Thresholds, g: _Grader) -> str:
    leg = stats.part(LEG_PARTS[side])
    other = stats.part(LEG_PARTS["right" if side == "left" else "left"])
    clauses: list[str] = []
    still_words = ("stands still", "stays planted on the ground", "stands in place")
    stepping = _travels(stats, th)
    in_place = _steps_in_place(stats, th)
    if leg.kicks:
        extra = "" if leg.kicks == 1 else f" {_count_word(leg.kicks)}"
        where = "forward" if leg.kick_direction == "forward" else "to the side"
        height = "high" if leg.kick_height >= th.kick_high else "low"
        clauses.append(_pick(rng, (f"kicks {where}{extra}, {height}", f"kicks {where}{extra}, {height} kick")))
    if stepping:
        step = _step_phrase(stats, leg, rng, th, g)
        kinds = [item.kind for item in _root_plan(stats, th).steps]
        if kinds[0] == "still" and kinds[-1] != "still":
            step = f"{_pick(rng, still_words)}, then {step}"
        elif kinds[0] != "still" and kinds[-1] == "still":
            step = f"{step}, then {_pick(rng, ('stops', 'comes to a stop', 'stands still'))}"
        clauses.append(step)
        if stats.root.gait == "walk" and leg.cadence > 0:
            clauses.append(_graded(rng, _CADENCE, g("cadence", leg.cadence)))
    elif in_place:
        clauses.append(leg_phrase(_in_place_gait(stats, th)))
    elif not leg.kicks:
        clauses.append(_pick(rng, still_words))
    if leg.knee_lift_deg >= th.knee_lift_deg and not leg.kicks:
        clauses.append(_pick(rng, ("lifts the knee high", "raises the knee high")))
    if stepping and leg.knee_peak_deg < th.stiff_knee_deg:
        clauses.append(_pick(rng, ("legs straight and stiff", "leg straight and stiff")))
    else:
        clauses.append(_graded(rng, _KNEE, g("knee_flexion_deg", leg.knee_flexion_deg)))
    if leg.cross_share >= th.cross_share and stepping:
        clauses.append("feet cross over")
    else:
        clauses.append(_graded(rng, _STANCE, g("stance_width", leg.stance_width)))
    if stepping and leg.steps >= th.gait_min_steps:
        both_low = max(leg.clearance, other.clearance) < th.shuffle_clearance
        if both_low:
            clauses.append(_pick(rng, ("shuffles", "shuffles the feet")))
        elif leg.clearance < th.drag_ratio * other.clearance:
            clauses.append(_pick(rng, ("drags the foot", "drags the foot along the ground")))
        if (other.stance_s > 0 and leg.stance_s < th.limp_ratio * other.stance_s
                and min(leg.steps, other.steps) >= th.limp_min_steps):
            clauses.append("limps, short stance on this leg")
    if leg.toes_share >= th.toes_share:
        clauses.append(_pick(rng, ("on the toes", "stays on the toes")))
    elif leg.heels_share >= th.heels_share:
        clauses.append(_pick(rng, ("on the heels", "stays on the heels")))
    return _join(clauses)


# --- global -----------------------------------------------------------------------------
def _locomotion(stats: MotionStats, rng: random.Random, th: Thresholds) -> tuple[str, bool]:
    """The global verb phrase of the root ("walks forward slowly") and whether it travels."""
    r = stats.root
    circles = _circles(stats)
    if circles:
        side = "left" if circles > 0 else "right"
        count = "" if abs(circles) == 1 else f" {_count_word(abs(circles))}"
        return f"{'runs' if r.gait == 'run' else 'walks'} in a circle to the {side}{count}", True
    if _steps_in_place(stats, th):
        turns = _turns(stats, th)
        if turns and len({t > 0 for t in turns}) == 1:
            side = "left" if sum(turns) > 0 else "right"
            return f"turns on the spot to the {side} by about {_degrees(sum(turns))} degrees", False
        return ("jogs on the spot" if _in_place_gait(stats, th) == "run" else "steps on the spot"), False
    plan = _root_plan(stats, th)
    pieces = []
    for step in plan.steps:
        if step.kind == "still" or (step.kind == "step" and len(plan.steps) == 1):
            pieces.append(_pick(rng, ("stands in place", "stands still", "stays in place")))
            continue
        where = _pick(rng, _DIRECTION_WORDS[step.direction])
        if step.kind == "step":
            pieces.append(f"takes a small step {where}")
            continue
        speed = _speed_class(step.speed, th)
        if r.gait == "run":
            verb = "runs" if speed != "very_fast" else _pick(rng, ("sprints", "runs very fast"))
            adverb = ""
        else:
            verb = "walks"
            adverb = {"slow": _pick(rng, (" slowly", " at a slow pace")), "moderate": "",
                      "fast": _pick(rng, (" quickly", " briskly")), "very_fast": " very quickly"}[speed]
        zigzag = " in a zigzag" if plan.zigzag else ""
        pieces.append(f"{verb} {where}{zigzag}{adverb}" + (", stopping and starting" if plan.stops else ""))
    phrase = ", then ".join(pieces)
    turns = _turns(stats, th)
    if len(turns) > 1:
        sides = [("left" if t > 0 else "right") for t in turns]
        phrase += (" and turns " + " then ".join(sides)) if len(turns) == 2 else " and turns several times"
    elif turns:
        turn = turns[0]
        side = "left" if turn > 0 else "right"
        if abs(turn) > th.spin_deg:
            phrase += " and turns around several times"
        else:
            phrase += _pick(rng, (f" and turns {side}", f", turning {side}",
                                  f" and turns {side} by about {_degrees(turn)} degrees"))
    return phrase, _travels(stats, th)


def _activities(stats: MotionStats, th: Thresholds) -> list[tuple[str, str]]:
    """(finite, gerund) phrases of what the body does besides moving; ordered by kind, not side."""
    moving = _travels(stats, th)
    facts = {side: _arm_facts(stats.part(ARM_PARTS[side]), moving, th) for side in ARM_PARTS}
    acts: list[tuple[str, str]] = []
    if stats.backbone.bows:
        acts.append(("bows", "bowing"))

    def hands(pred) -> str:
        sides = [s for s in ("left", "right") if pred(facts[s])]
        if len(sides) == 2:
            return "both hands"
        return f"the {sides[0]} hand" if sides else ""

    waving = hands(lambda f: f.waves)
    if waving:
        acts.append((f"waves {waving}", f"waving {waving}"))
    raising = hands(lambda f: (f.raises or f.held_up) and not f.waves)
    if raising:
        peak = max((facts[s].peak for s in facts if (facts[s].raises or facts[s].held_up) and not facts[s].waves),
                   key=_rank)
        where = " above the head" if peak == "above_head" else ""
        if any(facts[s].raises for s in facts):
            acts.append((f"raises {raising}{where}", f"raising {raising}{where}"))
        else:
            acts.append((f"holds {raising} up{where}", f"holding {raising} up{where}"))
    punching = hands(lambda f: f.punches and not f.waves)
    if punching:
        acts.append((f"punches with {punching}", f"punching with {punching}"))
    legs = [s for s in ("left", "right") if stats.part(LEG_PARTS[s]).kicks]
    if legs:
        leg = "both legs" if len(legs) == 2 else f"the {legs[0]} leg"
        acts.append((f"kicks with {leg}", f"kicking with {leg}"))
    return acts


def _global_text(stats: MotionStats, rng: random.Random, th: Thresholds) -> str:
    subject = _pick(rng, ("a person", "someone", "the person"))
    loco, moving = _locomotion(stats, rng, th)
    acts = _activities(stats, th)[:2]
    if not acts:
        return f"{subject} {loco}"
    finite = " and ".join(a for a, _ in acts)
    gerund = " and ".join(g for _, g in acts)
    if moving:
        return _pick(rng, (f"{subject} {loco} while {gerund}", f"{subject} {loco}, {gerund}",
                           f"{subject} {loco} and {finite}"))
    return _pick(rng, (f"{subject} {finite}", f"{subject} {loco} and {finite}", f"{subject} {loco} while {gerund}"))


# --- public API -------------------------------------------------------------------------
def describe_stats(stats: MotionStats, seed: int = 0, thresholds: Thresholds = THRESHOLDS,
                   canonical: bool = False, calibration: "Calibration | None" = None,
                   max_clauses: int | None = MAX_CLAUSES, max_words: int | None = SET_WORD_LIMIT) -> dict:
    """Texts of measured MotionStats: {"global": str, "parts": {part: str for PART_NAMES}}.

    canonical=True always takes the first wording of every clause (seed is ignored).
    `calibration` grades the qualities (default: the shipped describer calibration).
    max_clauses: the clauses kept per part text, in the describer's order (None: all).
    max_words: the six texts together stay under this many words, the last clauses of the
    wordiest parts dropped first (None: no limit; for texts no person reads, such as the
    part-motion memory's keys and the training corpus)."""
    token = _CLAUSE_LIMIT.set(max_clauses)
    try:
        texts = _describe_stats(stats, seed, thresholds, canonical, calibration)
    finally:
        _CLAUSE_LIMIT.reset(token)
    if max_words is not None:
        texts["parts"] = fit_word_limit(texts["parts"], max_words)
    return texts


def _describe_stats(stats: MotionStats, seed: int, thresholds: Thresholds, canonical: bool,
                    calibration: "Calibration | None") -> dict:
    th, n = thresholds, stats.frames
    g = _Grader(stats, th, calibration)

    def rng(key: str) -> random.Random:
        return _FirstWording() if canonical else _rng(seed, key, n)

    parts = {
        "root": _root_text(stats, rng("root"), th, g),
        "backbone": _backbone_text(stats, rng("backbone"), th, g),
        "left_arm": _arm_text(stats, "left", rng("arm"), th, g),
        "right_arm": _arm_text(stats, "right", rng("arm"), th, g),
        "left_leg": _leg_text(stats, "left", rng("leg"), th, g),
        "right_leg": _leg_text(stats, "right", rng("leg"), th, g),
    }
    # Whole-body actions (jumps, squats, lying, throws …): their clause first in each part.
    moving = _travels(stats, th)
    busy = {side: moving or _arm_facts(stats.part(ARM_PARTS[side]), moving, th).waves for side in ARM_PARTS}
    actions = action_clauses(stats.actions, rng, busy)
    whole_body = bool(actions["root"])
    parts = {p: merge_part_text(p, actions[p], parts[p], _CLAUSE_LIMIT.get(), whole_body) for p in parts}
    global_text = _global_action_text(stats, actions, busy, rng("global")) or _global_text(stats, rng("global"), th)
    return {"global": global_text, "parts": {p: parts[p] for p in sk.PART_NAMES}}


def _global_action_text(stats: MotionStats, actions: dict[str, list[str]], busy: dict[str, bool],
                        rng: random.Random) -> str:
    """"a person jumps up and down on the spot three times" from the actions ("" without)."""
    phrases = global_phrases(stats.actions, actions["root"], busy)
    if not phrases:
        return ""
    return f"{_pick(rng, ('a person', 'someone', 'the person'))} " + " and ".join(phrases)


def describe(motion: np.ndarray, seed: int = 0, thresholds: Thresholds = THRESHOLDS,
             canonical: bool = False, calibration: "Calibration | None" = None,
             max_clauses: int | None = MAX_CLAUSES, max_words: int | None = SET_WORD_LIMIT) -> dict:
    """Describe a motion: joints (T, 22, 3) metres, Y up, at FPS, or features (T, 263).

    Returns {"global": str, "parts": {"root", "backbone", "left_arm", "right_arm",
    "left_leg", "right_leg": str}}. Raises MotionFileError for other shapes.
    canonical=True: the first wording of every clause (see describe_stats); max_clauses:
    the clauses kept per part (None: every one found); max_words: the word limit of the six
    texts together (None: none).
    """
    return describe_stats(measure(motion_to_joints(motion), thresholds), seed, thresholds, canonical, calibration,
                          max_clauses, max_words)


# --- agreement with content labels ------------------------------------------------------
_RAISED = re.compile(r"\b(raises|lifts|raised|holds the \w+ (hand|arm) (raised|at (head|shoulder) height))\b")
_WAVES = re.compile(r"\bwaves\b")
_STILL = re.compile(r"\b(stays in place|stays in one spot|remains in place|does not leave the spot)\b")


def says_raised(text: str) -> bool:
    """An arm text that says the hand goes up (raises, lifts, held raised)."""
    return bool(_RAISED.search(text))


def says_waving(text: str) -> bool:
    return bool(_WAVES.search(text))


def says_direction(root_text: str, direction: str) -> bool:
    """A root text that moves in `direction` ("forward", "backward", "left", "right")."""
    words = {"forward": ("forward", "ahead"), "backward": ("backward",), "left": ("to the left",),
             "right": ("to the right",)}[direction]
    moves = re.findall(r"\b(?:moves|travels|goes) ([a-z ]+?)(?:,|$| at| slowly| quickly| fast| very)", root_text)
    return any(w in m for m in moves for w in words)


def says_turning(root_text: str, side: str) -> bool:
    return bool(re.search(rf"\bturns (?:on the spot )?(?:to the )?{side}\b|\bturns about \d+ degrees to the {side}\b"
                          rf"|\bin a (?:full )?circle to the {side}\b", root_text))


def says_moving(root_text: str) -> bool:
    return bool(re.search(r"\b(moves|travels|goes)\b", root_text)) and not _STILL.fullmatch(root_text)


def says_bowing(backbone_text: str) -> bool:
    return bool(re.search(r"\bbow", backbone_text))
