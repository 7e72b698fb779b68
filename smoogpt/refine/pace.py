"""Pace control: a generated walk as slow, as short-stepped and as quick-stepping as its part texts say.

    controlled, report = control_pace(joints, parts)     # (T, 22, 3) → (T, 22, 3), PaceReport
    report.stride_factor, report.speed_before, report.speed_after, report.reason

Why this exists: the language model does not read pace or step-length words. Its root
stream for "moves forward at a slow pace", "... at an even pace" and "... at a fast pace"
is the same code for code, and the loss of a slow walk's root codes is equal to three
decimals under the three prompts (docs/lm.md), even after a tuning run on slowed and
shorter-stepped walks. So the pipeline enforces what the texts ask after decoding.

What it does: it reads the root text's pace (`slowly`, `at a slow pace` / `quickly`, `at a
fast pace`) and the legs' step length (`short` / `long` steps or strides) with the clause
grammar of `smoogpt.text.composition`, measures the walk with the describer's kinematics
(`smoogpt.motion.kinematics.measure`), and when the measurement contradicts the text it
rescales the stride with `smoogpt.motion.gait.scale_stride` (the cadence stays, planted
feet stay planted, knees by two-bone IK) to a value inside the category the text names,
with the describer's own thresholds: slow → 0.8 × `Thresholds.slow_speed`; a step length
("very short", "short", "normal", "long", "very long" steps) → the middle of that grade of
the describer's calibration (`smoogpt.text.calibration`, walks), so the describer reads
the controlled walk back with the asked word; a walk asked to be slow *and* short-stepped
keeps its step in that grade and is played slower for the rest of the pace (the stride alone
would make very short steps); a slowed walk whose cadence is hurried (above CALM_CADENCE)
is also played slower (`change_tempo`, at most down to MIN_TEMPO, cropped back to the
clip's length), so an old man does not shuffle at 140 steps a minute. Fast / long steps
lengthen the stride at most by MAX_LENGTHEN or to LENGTHEN_TO steps (a longer stride than
the leg reaches would slide the feet), and never past the slow pace the root asks for (a slow walk whose steps are
lengthened is played slower to stay slow). The legs' cadence ("steps slowly" / "steps
quickly", the describer's cadence grades) is set by the tempo after the pace and before the
step length: where the root asks a pace, the stride keeps it, so a slow walk that steps
quickly takes very short steps (the three claims cannot all hold: a short step at a quick
cadence is not slow). Played faster, the walk's last gait cycle is repeated to make up the
frames (`smoogpt.motion.gait.extend_walk`), up to MAX_TEMPO; a fast walk asked for a step
grade keeps its step in the grade and is played faster for the rest of the pace, and any
edit that would make the walk read as a run backs off (the tempo first). Before generation,
`feasible_gait_texts` moves a composed step grade to one the asked pace and cadence allow
(speed ≈ SPEED_PER_STEP_RATE × step × cadence). Motions that do not walk
(standing, running, too few steps) and walks already in the asked category are left as
they are.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass

import numpy as np

from smoogpt.motion.gait import MAX_FACTOR as MAX_STRIDE, change_tempo, extend_walk, gait_period, scale_stride
from smoogpt.text.composition import split_clauses
from smoogpt.motion.kinematics import THRESHOLDS, Thresholds, measure

STEP_WORDS = ("very short", "short", "normal", "long", "very long")   # the describer's step grades

SLOW_MARGIN = 0.8        # slow / short targets sit this far inside the describer's category
FAST_MARGIN = 1.1        # fast / long targets sit this far above the threshold
TOLERANCE = 1.1          # a walk within 10 % of its slow / short target is left as it is
MAX_SHORTEN, MAX_LENGTHEN = 0.35, 1.25
# ...or further, up to steps of this length (m: a normal walk's, which any leg reaches; the
# memory's styled walks take 0.3 m steps where their texts say "short")
LENGTHEN_TO = 0.62
STEP_INNER = 0.25       # a step target sits in the middle half of its grade
# "Very short" has no lower edge in the describer, and none here (its floor is this share of
# its upper edge): a walk asked for very short steps that takes them is left as it is, and a
# longer one goes to 0.28 m. At 0.8 (a floor of 0.44 m) pace control lengthened the real very
# short steps of the styles that take them (train walks: sad 0.29 m, not-confident 0.32 m) and
# an old man's 0.32-m steps to 0.46–0.50 m, then slowed the cadence to 70 steps/min to stay
# slow: the style classifier read those walks as sad or normal.
VERY_SHORT_FLOOR = 0.0
CALM_CADENCE, MIN_TEMPO = 115.0, 0.7   # steps/min of an unhurried walk (Bandai normal walks: 95–115)
# A walk asked to be slow with steps of a grade may be played this much slower (a 140 steps/min
# retrieved walk asked slow and short-stepped: 0.5 gives 70 steps/min with short steps)
MIN_TEMPO_FOR_STEPS = 0.5
# A walk asked to step quickly may be played this much faster (its last gait cycle repeated
# to make up the frames: `extend_walk`); cadence targets sit this far inside their grade
MAX_TEMPO = 2.0
CADENCE_MARGIN = 1.08
# How far toward the asked stride and tempo an edit that made a walk read as a run is retried.
HOLD_WALK_SHARES = (0.8, 0.6, 0.4, 0.2, 0.0)
# Walking speed / (step length × steps per second) on the train split's walks: median 1.026,
# 10th–90th percentile 1.00–1.05. With it, a pace and a cadence bound the step length.
SPEED_PER_STEP_RATE = 1.03
_SLOW = re.compile(r"\b(slowly|slow pace)\b")
_FAST = re.compile(r"\b(quickly|fast pace|fast|at full speed)\b")
_STEPS = re.compile(r"\b(very short|short|small|normal|long|big|very long) (steps|strides)\b")
_STEP_SYNONYMS = {"small": "short", "big": "long"}
_RUN = re.compile(r"\b(runs|jogs|sprints|hops|jumps)\b")
_CADENCE = re.compile(r"\b(?:steps (slowly|quickly)|(slow|quick) steps)\b")


@dataclass(frozen=True)
class PaceRequest:
    """What the texts ask: pace "slow" | "fast" | None, steps one of STEP_WORDS or None,
    cadence "slow" | "quick" | None (the legs' "steps slowly" / "steps quickly")."""

    travels: bool
    walks: bool
    pace: str | None
    steps: str | None
    cadence: str | None = None


@dataclass(frozen=True)
class PaceReport:
    """What control_pace measured and did (speeds m/s, step lengths m)."""

    request: dict
    stride_factor: float
    tempo: float
    speed_before: float
    speed_after: float
    step_before: float
    step_after: float
    cadence_before: float
    cadence_after: float
    reason: str

    def to_json(self) -> dict:
        return asdict(self)


def pace_request(parts: dict[str, str]) -> PaceRequest:
    """The pace and step length the root and leg texts ask for."""
    root = split_clauses("root", parts.get("root") or "")
    travels = any(c.slot == "travel" for c in root) and not any(c.slot == "stay" for c in root)
    root_text = " ".join(c.text for c in root if c.slot == "travel")
    legs = [parts.get(p) or "" for p in ("left_leg", "right_leg")]
    # A walk when a leg walks (the reasoner can give the other leg a run) and the root does not run.
    walks = any(re.search(r"\b(walks|takes|taking|steps)\b", leg) and not _RUN.search(leg) for leg in legs) \
        and not _RUN.search(parts.get("root") or "")
    pace = "slow" if _SLOW.search(root_text) else "fast" if _FAST.search(root_text) else None
    asked = [_STEP_SYNONYMS.get(m.group(1), m.group(1)) for leg in legs if (m := _STEPS.search(leg))]
    # "normal steps" asks for nothing: it is what a walk the content names already takes.
    asked = [a for a in asked if a != "normal"]
    # Two legs asking different lengths: the shorter one (a slow or short request wins).
    steps = min(asked, key=STEP_WORDS.index) if asked else None
    cadences = {("slow" if "slow" in (m.group(1) or m.group(2)) else "quick")
                for leg in legs if (m := _CADENCE.search(leg))}
    cadence = "slow" if "slow" in cadences else cadences.pop() if cadences else None   # slow wins, as for steps
    return PaceRequest(travels, walks, pace, steps, cadence)


def cadence_range(cadence: str, calibration=None) -> tuple[float, float]:
    """(lowest, highest) steps per minute the describer calls stepping `cadence` ("slow" or "quick")."""
    from smoogpt.text.calibration import load_calibration

    slow_below, quick_from = (calibration or load_calibration()).edges["walk"]["cadence"]
    return (0.0, float(slow_below)) if cadence == "slow" else (float(quick_from), np.inf)


def step_range(steps: str, calibration=None) -> tuple[float, float]:
    """(shortest, longest) step length in metres that the describer calls `steps` steps."""
    from smoogpt.text.calibration import load_calibration

    edges = (calibration or load_calibration()).edges["walk"]["step_length"]
    grade = STEP_WORDS.index(steps)
    low = edges[grade - 1] if grade > 0 else VERY_SHORT_FLOOR * edges[0]
    high = edges[grade] if grade < len(edges) else FAST_MARGIN * edges[-1]
    return float(low), float(high)


def _step_grade_edges(calibration=None) -> list[tuple[float, float]]:
    # The describer's reading of each STEP_WORDS grade, (from, below) in metres.
    from smoogpt.text.calibration import load_calibration

    edges = [0.0, *(calibration or load_calibration()).edges["walk"]["step_length"], np.inf]
    return [(float(edges[i]), float(edges[i + 1])) for i in range(len(STEP_WORDS))]


def feasible_step_grade(pace: str, cadence: str, steps: str, thresholds: Thresholds = THRESHOLDS,
                        calibration=None) -> str:
    """The step grade nearest `steps` (one of STEP_WORDS) that a walk can take at pace `pace`
    ("slow" | "fast") stepping at `cadence` ("slow" | "quick"): speed ≈ SPEED_PER_STEP_RATE ×
    step × steps per second, so a slow walk that steps quickly takes very short steps."""
    speed_low, speed_high = (0.0, thresholds.slow_speed) if pace == "slow" else (thresholds.fast_speed, np.inf)
    slowest, fastest = cadence_range(cadence, calibration)
    shortest = speed_low / (SPEED_PER_STEP_RATE * fastest / 60.0) if np.isfinite(fastest) else 0.0
    longest = speed_high / (SPEED_PER_STEP_RATE * slowest / 60.0) if slowest > 0 else np.inf
    allowed = [i for i, (low, high) in enumerate(_step_grade_edges(calibration)) if low < longest and high > shortest]
    asked = STEP_WORDS.index(steps)
    return STEP_WORDS[min(allowed, key=lambda i: abs(i - asked))] if allowed else steps


def feasible_gait_texts(parts: dict[str, str], thresholds: Thresholds = THRESHOLDS) -> dict[str, str]:
    """The part texts with the legs' step grade moved to the nearest one the root's pace and
    the legs' cadence allow together (`feasible_step_grade`): three claims a walk cannot
    make at once would leave one unmet whatever the generator does. The two legs of a walk
    take one step length (the shorter where they name two), and a run asked to go slowly goes
    at a moderate pace. Texts that ask none of these, and walks already feasible, come back
    as they are."""
    request = pace_request(parts)
    runs = any(re.search(r"\bruns\b", parts.get(leg) or "") for leg in ("left_leg", "right_leg"))
    if request.travels and not request.walks and runs and request.pace == "slow":
        # A run is never slow: the slowest runs of the data (proud, sad, tired, 1.6–1.9 m/s)
        # read "at a moderate pace", which is what a slow style's run becomes.
        from smoogpt.text.reasoning import set_pace

        return {**parts, "root": set_pace(parts["root"], "moderate")}
    if not (request.travels and request.walks):
        return dict(parts)
    found = {leg: _STEPS.search(parts.get(leg) or "") for leg in ("left_leg", "right_leg")}
    asked = {leg: _STEP_SYNONYMS.get(m.group(1), m.group(1)) for leg, m in found.items() if m}
    if not asked:
        return dict(parts)
    # One walk, one step length: where the legs name two, the shorter (what control_pace makes).
    grade = min(asked.values(), key=STEP_WORDS.index)
    if request.pace and request.cadence:
        grade = feasible_step_grade(request.pace, request.cadence, grade, thresholds)
    out = dict(parts)
    for leg, match in found.items():
        if match is not None and asked[leg] != grade:
            text = parts[leg]
            out[leg] = f"{text[:match.start()]}{grade} {match.group(2)}{text[match.end():]}"
    return out


def control_pace(joints: np.ndarray, parts: dict[str, str],
                 thresholds: Thresholds = THRESHOLDS) -> tuple[np.ndarray, PaceReport]:
    """(T, 22, 3) generated joints + the part texts they were generated from → joints with
    the stride rescaled where the texts ask for another pace or step length, and a report."""
    request = pace_request(parts)
    stats = measure(joints, thresholds)
    speed, step = stats.root.speed, float(np.mean([stats.left_leg.step_length, stats.right_leg.step_length]))
    steps_taken = stats.left_leg.steps + stats.right_leg.steps

    def report(factor: float, tempo: float, after: np.ndarray | None, reason: str) -> PaceReport:
        measured = stats if after is None else measure(after, thresholds)
        after_step = float(np.mean([measured.left_leg.step_length, measured.right_leg.step_length]))
        return PaceReport(asdict(request), factor, tempo, speed, measured.root.speed, step, after_step,
                          stats.left_leg.cadence, measured.left_leg.cadence, reason)

    if not (request.travels and request.walks) or (request.pace is None and request.steps is None
                                                    and request.cadence is None):
        return joints, report(1.0, 1.0, None, "the texts ask for no pace, step length or cadence of a walk")
    if (speed < thresholds.still_speed or speed >= thresholds.run_speed
            or steps_taken < 2 * thresholds.gait_min_steps or step <= 0):
        return joints, report(1.0, 1.0, None, "the generated motion does not walk")
    speed_goal = step_goal = 1.0             # wanted factors on the speed and on the step length
    max_lengthen = min(MAX_STRIDE, max(MAX_LENGTHEN, LENGTHEN_TO / step))
    why = []
    if request.pace == "slow" and speed > TOLERANCE * SLOW_MARGIN * thresholds.slow_speed:
        speed_goal = SLOW_MARGIN * thresholds.slow_speed / speed
        why.append(f"root asks slow: {speed:.2f} m/s")
    low, high = step_range(request.steps) if request.steps else (0.0, np.inf)
    one_leg_only = False      # only a leg is out of the grade: the stride alone moves
    if step > high:
        step_goal = 0.5 * (low + high) / step
        why.append(f"legs ask {request.steps} steps: {step:.2f} m")
    elif request.steps and np.isfinite(high) and step >= low and (
            _a_leg_outside(stats, low, high) or not _in_middle_half(step, low, high)):
        # The two legs' mean is in the grade, but one leg is not (the describer grades each
        # leg) or the mean is near an edge, where the later edits push it out: the stride goes
        # to the grade's middle (either way, by the branches below).
        step_goal, one_leg_only = 0.5 * (low + high) / step, True
        why.append(f"legs ask {request.steps} steps: {stats.left_leg.step_length:.2f} / "
                   f"{stats.right_leg.step_length:.2f} m")
    tempo, period = 1.0, 0       # period: frames of the gait cycle repeated when played faster
    if speed_goal < 1.0 or step_goal < 1.0:   # a slow or short request wins over a fast or long one
        stride_only = one_leg_only and speed_goal == 1.0
        speed_goal = min(speed_goal, step_goal)
        if stats.left_leg.cadence > CALM_CADENCE and not stride_only:
            # a hurried cadence is slowed too, not only the stride
            tempo = max(MIN_TEMPO, CALM_CADENCE / stats.left_leg.cadence, speed_goal)
        factor = max(MAX_SHORTEN, min(step_goal, speed_goal / tempo))
        if request.steps and request.pace == "slow":
            # Slow *and* short: shortening the stride alone to the slow speed makes very short
            # steps. The step stays inside the asked grade (its middle half) and the cadence
            # slows for the rest, as far as MIN_TEMPO_FOR_STEPS allows; past that, the pace wins.
            inner_low, inner_high = low + STEP_INNER * (high - low), high - STEP_INNER * (high - low)
            if np.isfinite(high):
                # The grade's middle, so that later edits (bent knees, a wider stance) that move
                # the measured step a little keep it in the grade; nearer its short edge only
                # where the cadence would otherwise slow past MIN_TEMPO_FOR_STEPS.
                stride = 0.5 * (low + high) / step
                if speed_goal / stride < MIN_TEMPO_FOR_STEPS:
                    stride = float(np.clip(speed_goal / MIN_TEMPO_FOR_STEPS, inner_low / step, inner_high / step))
            else:
                stride = factor
            slower = float(np.clip(speed_goal / stride, MIN_TEMPO_FOR_STEPS, 1.0))
            tempo = min(tempo, slower)
            factor = max(MAX_SHORTEN, min(max_lengthen, stride))
            if factor * tempo > TOLERANCE * speed_goal:
                factor = max(MAX_SHORTEN, speed_goal / tempo)
    else:
        if request.pace == "fast" and speed < thresholds.fast_speed:
            speed_goal = FAST_MARGIN * thresholds.fast_speed / speed
            why.append(f"root asks fast: {speed:.2f} m/s")
        if step < low:
            step_goal = 0.5 * (low + high) / step
            why.append(f"legs ask {request.steps} steps: {step:.2f} m")
        factor = min(max_lengthen, max(speed_goal, step_goal))
        if request.pace == "fast" and speed_goal > 1.0 and request.steps and np.isfinite(high):
            # Fast *and* stepped: lengthening the stride alone to the fast speed makes very long
            # steps. The step goes to (or stays in) its grade and the cadence quickens for the
            # rest of the pace, the last gait cycle repeated (a walk played so fast that it
            # reads as a run is backed off below).
            stride = step_goal if step < low else 1.0
            period = gait_period(joints, stats.left_leg.cadence)
            tempo = float(np.clip(speed_goal / stride, 1.0, MAX_TEMPO if period else 1.0))
            factor = float(np.clip(stride, MAX_SHORTEN, max_lengthen))
        slow_limit = SLOW_MARGIN * thresholds.slow_speed
        if request.pace == "slow" and factor > 1.0 and speed * factor > slow_limit:
            # longer steps must not make a slow walk fast: the cadence slows for them (to
            # MIN_TEMPO_FOR_STEPS, or MIN_TEMPO without a step request), and past that the steps stay shorter
            tempo = max(MIN_TEMPO_FOR_STEPS if request.steps else MIN_TEMPO, slow_limit / (speed * factor))
            factor = min(factor, max(1.0, slow_limit / (speed * tempo)))
    cadence_set = False
    if request.cadence is not None:
        # The legs' cadence comes after the root's pace and before the step length: the
        # tempo moves the cadence into its grade, and a pace the root asks for is kept by the
        # stride (a slow walk stepping quickly takes very short steps, as old people do).
        slowest, fastest = cadence_range(request.cadence)
        cadence = stats.left_leg.cadence
        if cadence > 0 and not slowest <= cadence * tempo < fastest:
            goal = fastest / CADENCE_MARGIN if request.cadence == "slow" else slowest * CADENCE_MARGIN
            period = period or gait_period(joints, cadence)
            ceiling = MAX_TEMPO if period else 1.0     # no cycle to repeat: it cannot be played faster
            new_tempo = float(np.clip(goal / cadence, MIN_TEMPO_FOR_STEPS, ceiling))
            # Without a pace the steps keep their length; a slow walk stays as slow; a fast one
            # is not made faster than its pace needs.
            if request.pace == "slow":
                factor = float(np.clip(factor * tempo / new_tempo, MAX_SHORTEN, max_lengthen))
            elif request.pace == "fast":
                factor = float(np.clip(min(factor, speed_goal / new_tempo), MAX_SHORTEN, max_lengthen))
            tempo, cadence_set = new_tempo, True
            why.append(f"legs ask to step {'slowly' if request.cadence == 'slow' else 'quickly'}: "
                       f"{cadence:.0f} steps/min")
    if factor == 1.0 and tempo == 1.0:
        return joints, report(1.0, 1.0, None, "the generated walk already has the asked pace and steps")
    controlled = _apply(joints, factor, tempo, period)
    if request.steps and np.isfinite(high) and not (cadence_set and request.pace == "slow"):
        # The measured step does not scale exactly with the stride (the knees, a slower tempo):
        # a step outside the middle half of its grade is corrected once, toward the middle, so
        # the small changes later edits make keep it in the grade.
        measured = measure(controlled, thresholds)
        after = float(np.mean([measured.left_leg.step_length, measured.right_leg.step_length]))
        margin = STEP_INNER * (high - low) if np.isfinite(low) else 0.0
        if after > 0 and (not low + margin <= after <= high - margin or _a_leg_outside(measured, low, high)):
            corrected = float(np.clip(factor * 0.5 * (low + high) / after, MAX_SHORTEN, max_lengthen))
            # ...unless that undoes the pace the root asks for (then the pace wins)
            undoes_slow = request.pace == "slow" and measured.root.speed * corrected / factor >= thresholds.slow_speed
            undoes_fast = (request.pace == "fast" and corrected < factor
                           and measured.root.speed >= thresholds.fast_speed)
            if not (undoes_slow or undoes_fast):
                factor = corrected
                controlled = _apply(joints, factor, tempo, period)
    if stats.root.gait == "walk" and measure(controlled, thresholds).root.gait == "run":
        # Played so fast, or with so long a stride, that the feet leave the ground together (or
        # step at a jogging cadence): the describer reads a run. The edit backs off until the
        # walk stays a walk; the legs' "walks" outweighs the rest of the pace.
        # The tempo gives way first (a jogging cadence), then the stride with it.
        tries = [(factor, 1.0 + share * (tempo - 1.0)) for share in HOLD_WALK_SHARES[:-1]]
        tries += [(1.0 + share * (factor - 1.0), 1.0) for share in HOLD_WALK_SHARES]
        for tried_factor, tried_tempo in tries:
            candidate = _apply(joints, tried_factor, tried_tempo, period)
            if measure(candidate, thresholds).root.gait == "walk":
                factor, tempo, controlled = tried_factor, tried_tempo, candidate
                why.append("backed off to stay a walk")
                break
    done = f"stride × {factor:.2f}" + (f", tempo × {tempo:.2f}" if round(tempo, 2) != 1.0 else "")
    return controlled, report(float(factor), float(tempo), controlled, "; ".join(why) + f" → {done}")


def _in_middle_half(step: float, low: float, high: float) -> bool:
    # The shortest grade has no lower edge (VERY_SHORT_FLOOR 0): a boxer's 3-cm shuffle is
    # very short steps as it is, and stretching it to the grade's middle walked it off.
    margin = STEP_INNER * (high - low)
    return (low <= 0.0 or low + margin <= step) and step <= high - margin


def _a_leg_outside(stats, low: float, high: float) -> bool:
    """Whether either leg's measured step lies outside [low, high) metres."""
    return any(not low <= leg.step_length < high for leg in (stats.left_leg, stats.right_leg))


def _apply(joints: np.ndarray, factor: float, tempo: float, period: int = 0) -> np.ndarray:
    """The stride scaled and the tempo changed; a faster tempo repeats the walk's last gait
    cycle (`period` frames) to make up the frames it needs."""
    controlled = scale_stride(joints, factor)
    if tempo > 1.0:
        needed = int(np.ceil((len(joints) - 1) * tempo)) + 1
        controlled = extend_walk(controlled, needed, period)
    if tempo != 1.0:    # played at the new tempo, cropped back to the asked duration
        controlled = change_tempo(controlled, tempo)[:len(joints)]
    return controlled
