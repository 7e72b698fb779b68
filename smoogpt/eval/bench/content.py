"""`bench content`: does an everyday content sentence come out doing what it says?

    sentences = load_sentences()                          # assets/bench/content_sentences.json
    results = run_content_bench(pipeline, sentences, styles=("old", "happy"))
    write_content_report(results, Path("docs/content.json"), Path("docs/content.md"))

Each sentence (written for this bench, frozen; a third of them, `heldback`, written before any
run and never tuned on) names the content it asks for and one or more *predicates* a person
would check by eye on the 22 joints: both feet leave the ground (a jump), the pelvis drops
and stays low (sitting down), the facing turns by the angle (a turn), the path closes on
itself (a circle), the wrists meet (a clap), the feet lift while the pelvis stays put
("on the spot"). The predicates of `bench fidelity` (travel, staying in place, hands above the
head, punches, kicks, waves, crouching) are reused; the ones here are new. Every threshold is
written beside its predicate.

A sentence passes when all its predicates hold. A result that honestly says the content is
not known (the pipeline's note) and stands calmly is counted apart (`honest_share`): it is
not a pass, but it is not a wrong motion either. Each sentence runs with the default style
and with two more styles (`styled_pass_share`).

Written by hand: no library checks body motion against everyday action words.
"""

from __future__ import annotations

import json
import time
from collections import defaultdict
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from tqdm import tqdm

from smoogpt import skeleton as sk
from smoogpt.eval.bench.fidelity import PREDICATES as FIDELITY_PREDICATES, Predicate, kicks, max_drift, stays_in_place
from smoogpt.motion.representation import facing_yaw, forward_directions, heading_angle
from smoogpt.paths import ASSETS_DIR

DEFAULT_SENTENCES = ASSETS_DIR / "bench" / "content_sentences.json"
DEFAULT_STYLE = "normal"
J = sk.JOINT_INDEX
FEET = [J["left_ankle"], J["right_ankle"], J["left_foot"], J["right_foot"]]
SIDES = ("left", "right")
UP = np.array([0.0, 1.0, 0.0])

AIRBORNE_CLEARANCE = 0.06   # m: every foot joint this far above the floor = off the ground
AIRBORNE_MIN_FRAMES = 2     # 0.1 s at 20 fps: a flight, not noise
LIFT_CLEARANCE = 0.05       # m: one foot lifted (stepping on the spot)
HELD_FOOT_CLEARANCE = 0.10  # m: the held foot of a hop stays this high ...
HELD_FOOT_SHARE = 0.6       # ... in this share of frames
LOW_END_SECONDS = 0.5       # the window "ends low" / "starts low" looks at
RISEN_SECONDS = 0.25        # "rises again": standing over the clip's last quarter second (a real
                            # get-up clip ends just as the pelvis reaches its height)
KNEE_FLOOR = 0.15           # m: a knee this near the floor kneels ...
KNEE_FLOOR_FRAMES = 20      # ... for a second
HORIZONTAL_DEG = 60.0       # trunk (pelvis → neck) this far from vertical lies or crawls ...
HORIZONTAL_FRAMES = 20      # ... for a second
INVERTED_MARGIN = 0.10      # m: the head this far below the pelvis is upside down
TURN_SHARE = 0.8            # a turn of N degrees holds at 0.8 N
FACING_SMOOTHING_FRAMES = 3  # σ of the facing a turn is read from (0.15 s: a spin stays a spin)
TURN_ENDS_SECONDS = 0.5     # the start and end facing are averaged over this
CIRCLE_DEG = 300.0          # a circle turns at least this far while it walks ...
CIRCLE_MIN_PATH = 2.0       # m ... along a path at least this long ...
CIRCLE_CLOSE_SHARE = 0.35   # ... and ends within this share of its length from its start
SIDEWAYS_CONE_DEG = 35.0    # sideways travel within this of the initial lateral axis ...
SIDEWAYS_PER_6S = 0.5       # m net per 6 s ...
SIDEWAYS_MAX_TURN = 45.0    # ... facing kept within this
MEET_DISTANCE = 0.12        # m: wrists this close meet (a clap) ...
APART_DISTANCE = 0.20       # ... and part by at least this between meetings
THROW_SPEED = 3.0           # m/s: a throwing wrist's peak speed ...
THROW_MAX_PELVIS = 2.0      # ... while the pelvis moves slower than this (not a sprint's swing)
FLOOR_REACH = 0.30          # m: a wrist this near the floor picks something up
CIRCLE_SWEEP_DEG = 300.0    # an arm circle: the wrist sweeps this far round its shoulder ...
SWEEP_IN_PLANE = 0.7        # ... counting frames where the arm lies this much in the side plane
LIVELY_SPEED = 0.6          # m/s: mean speed of wrists and ankles about the pelvis (a dance)
SCRUB_REVERSALS = 4         # side-to-side reversals of a raised hand (wiping) ...
SCRUB_AMPLITUDE = 0.08      # m: ... each at least this far
BOUNCE_AMPLITUDE = 0.12     # m: a dribbling hand's up-down strokes ...
BOUNCE_STROKES = 3          # ... at least this many
CLIMB_RISE = 0.3            # m: the pelvis ends this much higher than it started
CALM_DRIFT = 0.3            # m: a calm idle stays within this of its start ...
CALM_PELVIS_RANGE = 0.08    # m: ... its pelvis height moves less than this


# --- measurements ---------------------------------------------------------------------------
def floor_height(joints: np.ndarray) -> float:
    """The floor: the 2nd percentile of the lowest foot joint over the clip."""
    return float(np.percentile(joints[:, FEET, 1].min(axis=1), 2))


def _runs(mask: np.ndarray, min_frames: int = 1) -> list[tuple[int, int]]:
    """(start, end) of each run of True at least `min_frames` long."""
    runs, start = [], None
    for i, value in enumerate(np.append(mask, False)):
        if value and start is None:
            start = i
        elif not value and start is not None:
            if i - start >= min_frames:
                runs.append((start, i))
            start = None
    return runs


def flights(joints: np.ndarray) -> int:
    """Flights: runs of ≥ AIRBORNE_MIN_FRAMES frames with every foot joint AIRBORNE_CLEARANCE
    (6 cm) above the floor."""
    low = joints[:, FEET, 1].min(axis=1) - floor_height(joints)
    return len(_runs(low > AIRBORNE_CLEARANCE, AIRBORNE_MIN_FRAMES))


def standing_pelvis_height(joints: np.ndarray) -> float:
    """The body's standing pelvis height above the floor: its leg length (hip → knee → ankle,
    median) plus 0.1 m for the ankle and the pelvis above the hips (SMPL: 0.81 + 0.1)."""
    leg = np.median([np.linalg.norm(joints[:, J[f"{s}_knee"]] - joints[:, J[f"{s}_hip"]], axis=-1)
                     + np.linalg.norm(joints[:, J[f"{s}_ankle"]] - joints[:, J[f"{s}_knee"]], axis=-1)
                     for s in SIDES])
    return float(leg) + 0.1


def pelvis_above_floor(joints: np.ndarray) -> np.ndarray:
    return joints[:, 0, 1] - floor_height(joints)


def pelvis_drop(joints: np.ndarray) -> float:
    """How far the pelvis goes down from its high to its low (95th − 5th percentile, m)."""
    height = joints[:, 0, 1]
    return float(np.percentile(height, 95) - np.percentile(height, 5))


def _edge(joints: np.ndarray, last: bool) -> np.ndarray:
    n = max(1, int(LOW_END_SECONDS * sk.FPS))
    return pelvis_above_floor(joints)[-n:] if last else pelvis_above_floor(joints)[:n]


def end_drop(joints: np.ndarray) -> float:
    """How far below standing the pelvis is over the last LOW_END_SECONDS (m)."""
    return standing_pelvis_height(joints) - float(_edge(joints, True).mean())


def start_drop(joints: np.ndarray) -> float:
    return standing_pelvis_height(joints) - float(_edge(joints, False).mean())


def yaw_degrees(joints: np.ndarray) -> np.ndarray:
    """Facing per frame, unwrapped, degrees (+ = to the left, as `RootStats.turn_deg`), smoothed
    over FACING_SMOOTHING_FRAMES only (`facing_yaw`: the features' 1-s heading smoothing reads a
    dancer's full turn in 4 s as 0°)."""
    return np.degrees(facing_yaw(joints, FACING_SMOOTHING_FRAMES))


def net_turn(joints: np.ndarray) -> float:
    """End facing − start facing, each averaged over TURN_ENDS_SECONDS (a step's wobble)."""
    yaw = yaw_degrees(joints)
    ends = max(1, min(len(yaw) // 4, int(round(TURN_ENDS_SECONDS * sk.FPS))))
    return float(yaw[-ends:].mean() - yaw[:ends].mean())


def trunk_tilt_deg(joints: np.ndarray) -> np.ndarray:
    trunk = joints[:, J["neck"]] - joints[:, 0]
    cos = trunk[:, 1] / np.maximum(np.linalg.norm(trunk, axis=-1), 1e-8)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def path_length(joints: np.ndarray) -> float:
    step = np.diff(joints[:, 0, [0, 2]], axis=0)
    return float(np.linalg.norm(step, axis=-1).sum())


def wrist_speed(joints: np.ndarray, side: str) -> np.ndarray:
    return np.linalg.norm(np.diff(joints[:, J[f"{side}_wrist"]], axis=0), axis=-1) * sk.FPS


def _reversals(signal: np.ndarray, amplitude: float) -> int:
    """Turning points of a 1-D signal at least `amplitude` apart (a hysteresis count)."""
    if len(signal) == 0:
        return 0
    count, anchor, direction = 0, signal[0], 0
    for value in signal[1:]:
        if direction >= 0 and value < anchor - amplitude:
            count += direction > 0
            direction, anchor = -1, value
        elif direction <= 0 and value > anchor + amplitude:
            count += direction < 0
            direction, anchor = 1, value
        elif (direction > 0 and value > anchor) or (direction < 0 and value < anchor):
            anchor = value
    return count


# --- predicates -------------------------------------------------------------------------------
def both_feet_leave_ground(joints: np.ndarray, times: int = 1) -> bool:
    return flights(joints) >= times


def hop_value(joints: np.ndarray, side: str = "either") -> float:
    """Share of frames the held foot (the other one) stays HELD_FOOT_CLEARANCE up, for the
    best side when "either"; 0 unless there are at least two flights."""
    if flights(joints) < 2:
        return 0.0
    floor = floor_height(joints)
    shares = {}
    for s in SIDES:
        held = "right" if s == "left" else "left"
        foot = np.minimum(joints[:, J[f"{held}_ankle"], 1], joints[:, J[f"{held}_foot"], 1]) - floor
        shares[s] = float((foot > HELD_FOOT_CLEARANCE).mean())
    return max(shares.values()) if side == "either" else shares[side]


def pelvis_drops(joints: np.ndarray, metres: float) -> bool:
    return pelvis_drop(joints) >= metres


def ends_low(joints: np.ndarray, metres: float) -> bool:
    return end_drop(joints) >= metres


def starts_low(joints: np.ndarray) -> bool:
    return start_drop(joints) >= 0.3


def final_drop(joints: np.ndarray) -> float:
    """How far below standing the pelvis is over the last RISEN_SECONDS (m)."""
    n = max(1, int(RISEN_SECONDS * sk.FPS))
    return standing_pelvis_height(joints) - float(pelvis_above_floor(joints)[-n:].mean())


def rises_again(joints: np.ndarray) -> bool:
    """Ends standing (within 0.12 m of standing over its last RISEN_SECONDS) after going at
    least 0.25 m lower."""
    return final_drop(joints) <= 0.12 and pelvis_drop(joints) >= 0.25


def knee_floor_frames(joints: np.ndarray) -> int:
    floor = floor_height(joints)
    knees = np.minimum(joints[:, J["left_knee"], 1], joints[:, J["right_knee"], 1]) - floor
    return int((knees < KNEE_FLOOR).sum())


def knee_on_floor(joints: np.ndarray) -> bool:
    return knee_floor_frames(joints) >= KNEE_FLOOR_FRAMES


def horizontal_frames(joints: np.ndarray) -> int:
    return int((trunk_tilt_deg(joints) > HORIZONTAL_DEG).sum())


def body_horizontal(joints: np.ndarray) -> bool:
    return horizontal_frames(joints) >= HORIZONTAL_FRAMES


def inverted_frames(joints: np.ndarray) -> int:
    return int((joints[:, J["head"], 1] < joints[:, 0, 1] - INVERTED_MARGIN).sum())


def goes_upside_down(joints: np.ndarray) -> bool:
    return inverted_frames(joints) >= 2


def turns_by(joints: np.ndarray, degrees: float, side: str | None = None) -> bool:
    turn = net_turn(joints)
    if side == "left":
        return turn >= TURN_SHARE * degrees
    if side == "right":
        return -turn >= TURN_SHARE * degrees
    return abs(turn) >= TURN_SHARE * degrees


def walks_in_circle(joints: np.ndarray, side: str | None = None) -> bool:
    turn = net_turn(joints)
    if side == "left" and turn < 0 or side == "right" and turn > 0:
        return False
    length = path_length(joints)
    gap = float(np.linalg.norm(joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]]))
    return abs(turn) >= CIRCLE_DEG and length >= CIRCLE_MIN_PATH and gap <= CIRCLE_CLOSE_SHARE * length


def sideways_distance(joints: np.ndarray, side: str) -> float:
    from smoogpt.eval.bench.fidelity import travel_distance
    return travel_distance(joints, side)


def travels_sideways(joints: np.ndarray, side: str) -> bool:
    along = sideways_distance(joints, side)
    net = joints[-1, 0] - joints[0, 0]
    net = float(np.hypot(net[0], net[2]))
    return bool(along > SIDEWAYS_PER_6S * len(joints) / sk.FPS / 6.0
                and along >= net * np.cos(np.radians(SIDEWAYS_CONE_DEG))
                and abs(net_turn(joints)) <= SIDEWAYS_MAX_TURN)


def foot_lifts(joints: np.ndarray) -> int:
    """The fewer of the two feet's lifts (runs ≥ 2 frames with the foot LIFT_CLEARANCE up)."""
    floor = floor_height(joints)
    counts = []
    for s in SIDES:
        foot = np.minimum(joints[:, J[f"{s}_ankle"], 1], joints[:, J[f"{s}_foot"], 1]) - floor
        counts.append(len(_runs(foot > LIFT_CLEARANCE, 2)))
    return min(counts)


def feet_alternate(joints: np.ndarray) -> bool:
    return foot_lifts(joints) >= 3


def meetings(joints: np.ndarray) -> int:
    """Times the wrists come within MEET_DISTANCE above the pelvis after being APART_DISTANCE apart."""
    gap = np.linalg.norm(joints[:, J["left_wrist"]] - joints[:, J["right_wrist"]], axis=-1)
    raised = np.minimum(joints[:, J["left_wrist"], 1], joints[:, J["right_wrist"], 1]) > joints[:, 0, 1]
    count, apart = 0, True
    for distance, up in zip(gap, raised):
        if apart and distance < MEET_DISTANCE and up:
            count, apart = count + 1, False
        elif distance > APART_DISTANCE:
            apart = True
    return count


def hands_meet(joints: np.ndarray, times: int = 2) -> bool:
    return meetings(joints) >= times


def throw_speed(joints: np.ndarray) -> float:
    """The fastest wrist speed (m/s) with the wrist above the pelvis and the pelvis slower than
    THROW_MAX_PELVIS."""
    pelvis = np.linalg.norm(np.diff(joints[:, 0], axis=0), axis=-1) * sk.FPS
    best = 0.0
    for s in SIDES:
        speed = wrist_speed(joints, s)
        ok = (joints[1:, J[f"{s}_wrist"], 1] > joints[1:, 0, 1]) & (pelvis < THROW_MAX_PELVIS)
        if ok.any():
            best = max(best, float(speed[ok].max()))
    return best


def throws(joints: np.ndarray) -> bool:
    return throw_speed(joints) >= THROW_SPEED


def floor_reach(joints: np.ndarray) -> float:
    floor = floor_height(joints)
    return float(min(joints[:, J["left_wrist"], 1].min(), joints[:, J["right_wrist"], 1].min()) - floor)


def hand_near_floor(joints: np.ndarray) -> bool:
    return floor_reach(joints) <= FLOOR_REACH


def arm_sweep_deg(joints: np.ndarray) -> float:
    """The largest angle (degrees) a wrist sweeps round its shoulder in the body's side plane
    (forward / up), unwrapped: a full arm circle is 360."""
    forward = forward_directions(joints)
    best = 0.0
    for s in SIDES:
        arm = joints[:, J[f"{s}_wrist"]] - joints[:, J[f"{s}_shoulder"]]
        up, ahead = arm[:, 1], (arm * forward).sum(-1)
        # Only frames where the arm lies mostly in the side plane count: an arm held out
        # sideways projects to a short, noisy vector there.
        in_plane = np.hypot(up, ahead) >= SWEEP_IN_PLANE * np.linalg.norm(arm, axis=-1)
        if in_plane.sum() < 2:
            continue
        angle = np.unwrap(np.arctan2(up[in_plane], ahead[in_plane]))
        best = max(best, float(np.degrees(angle.max() - angle.min())))
    return best


def arm_circles(joints: np.ndarray) -> bool:
    return arm_sweep_deg(joints) >= CIRCLE_SWEEP_DEG


def liveliness(joints: np.ndarray) -> float:
    rel = joints[:, [J["left_wrist"], J["right_wrist"], J["left_ankle"], J["right_ankle"]]] - joints[:, :1]
    return float(np.linalg.norm(np.diff(rel, axis=0), axis=-1).mean() * sk.FPS)


def moves_a_lot(joints: np.ndarray) -> bool:
    return liveliness(joints) >= LIVELY_SPEED


def scrub_strokes(joints: np.ndarray) -> int:
    """Side-to-side reversals of a wrist held at chest height or above, in the body frame."""
    forward = forward_directions(joints)
    left = np.cross(UP, forward)
    best = 0
    for s in SIDES:
        wrist = joints[:, J[f"{s}_wrist"]]
        raised = wrist[:, 1] >= joints[:, J["spine3"], 1] - 0.1
        if raised.mean() < 0.3:
            continue
        lateral = ((wrist - joints[:, J["spine3"]]) * left).sum(-1)
        best = max(best, _reversals(lateral[raised], SCRUB_AMPLITUDE))
    return best


def hand_scrubs(joints: np.ndarray) -> bool:
    return scrub_strokes(joints) >= SCRUB_REVERSALS


def bounce_strokes(joints: np.ndarray) -> int:
    best = 0
    for s in SIDES:
        wrist = joints[:, J[f"{s}_wrist"]]
        low = wrist[:, 1] < joints[:, J[f"{s}_shoulder"], 1]
        best = max(best, _reversals(wrist[low, 1], BOUNCE_AMPLITUDE) // 2)
    return best


def hand_bounces(joints: np.ndarray) -> bool:
    return bounce_strokes(joints) >= BOUNCE_STROKES


def kicks_either(joints: np.ndarray) -> bool:
    return kicks(joints, "left") or kicks(joints, "right")


def climb_rise(joints: np.ndarray) -> float:
    n = max(1, int(LOW_END_SECONDS * sk.FPS))
    return float(joints[-n:, 0, 1].mean() - joints[:n, 0, 1].mean())


def climbs(joints: np.ndarray) -> bool:
    return climb_rise(joints) >= CLIMB_RISE


def hand_raised_either(joints: np.ndarray, side: str = "either") -> float:
    shares = [float((joints[:, J[f"{s}_wrist"], 1] > joints[:, J[f"{s}_shoulder"], 1]).mean()) for s in SIDES]
    return max(shares) if side == "either" else shares[SIDES.index(side)]


def calm_standing(joints: np.ndarray) -> bool:
    """A calm idle: within CALM_DRIFT of its start, pelvis height steady, both hands below the shoulders."""
    pelvis = joints[:, 0, 1]
    down = all((joints[:, J[f"{s}_wrist"], 1] < joints[:, J[f"{s}_shoulder"], 1]).mean() >= 0.95 for s in SIDES)
    return bool(max_drift(joints) <= CALM_DRIFT and np.ptp(pelvis) <= CALM_PELVIS_RANGE and down)


PREDICATES: dict[str, Predicate] = {
    **FIDELITY_PREDICATES,
    "both_feet_leave_ground": Predicate(both_feet_leave_ground, "both feet leave the ground together ({times}×)",
                                        value=lambda j, times=1: flights(j)),
    "hops_on_one_foot": Predicate(hop_value, "hops on the {side} foot, the other held up (≥ 60% of frames)",
                                  at_least=HELD_FOOT_SHARE, sides=SIDES + ("either",)),
    "pelvis_drops": Predicate(pelvis_drops, "the pelvis goes down by {metres} m or more",
                              value=lambda j, metres: pelvis_drop(j)),
    "ends_low": Predicate(ends_low, "ends with the pelvis {metres} m or more below standing",
                          value=lambda j, metres: end_drop(j)),
    "starts_low": Predicate(starts_low, "starts with the pelvis 0.3 m or more below standing", value=start_drop),
    "rises_again": Predicate(rises_again, "ends standing after going 0.25 m lower", value=final_drop),
    "knee_on_floor": Predicate(knee_on_floor, "a knee within 15 cm of the floor for a second",
                               value=knee_floor_frames),
    "body_horizontal": Predicate(body_horizontal, "the trunk 60° or more from vertical for a second",
                                 value=horizontal_frames),
    "goes_upside_down": Predicate(goes_upside_down, "the head goes below the pelvis", value=inverted_frames),
    "turns_by": Predicate(turns_by, "turns by {degrees}° (at least 80 %)",
                          value=lambda j, degrees, side=None: net_turn(j)),
    "walks_in_circle": Predicate(walks_in_circle, "walks a closed circle (turns ≥ 300°, ends near its start)",
                                 value=lambda j, side=None: net_turn(j)),
    "travels_sideways": Predicate(travels_sideways, "travels sideways to the {side}, facing kept",
                                  value=sideways_distance, sides=SIDES),
    "feet_alternate": Predicate(feet_alternate, "each foot lifts at least three times", value=foot_lifts),
    "hands_meet": Predicate(hands_meet, "the wrists meet above the pelvis ({times}×)",
                            value=lambda j, times=2: meetings(j)),
    "throws": Predicate(throws, "a hand moves faster than 3 m/s above the pelvis (a throw)", value=throw_speed),
    "hand_near_floor": Predicate(hand_near_floor, "a hand reaches within 0.3 m of the floor", value=floor_reach),
    "arm_circles": Predicate(arm_circles, "a wrist sweeps 300° round its shoulder", value=arm_sweep_deg),
    "moves_a_lot": Predicate(moves_a_lot, "hands and feet move lively about the body (≥ 0.6 m/s)",
                             value=liveliness),
    "hand_scrubs": Predicate(hand_scrubs, "a raised hand rubs side to side (≥ 4 strokes)", value=scrub_strokes),
    "hand_bounces": Predicate(hand_bounces, "a low hand pushes up and down (≥ 3 strokes)", value=bounce_strokes),
    "kicks_either": Predicate(kicks_either, "kicks with either leg", value=lambda j: 0.0),
    "climbs": Predicate(climbs, "the pelvis ends 0.3 m higher than it started", value=climb_rise),
    "hand_raised": Predicate(hand_raised_either, "{side} hand above the shoulder (≥ 30% of frames)",
                             at_least=0.3, sides=SIDES + ("either", "both")),
    "calm_standing": Predicate(calm_standing, "stands calmly in place", value=max_drift),
}


def evaluate(joints: np.ndarray, spec: dict) -> dict:
    predicate = PREDICATES[spec["name"]]
    args = dict(spec.get("args", {}))
    if spec["name"] == "hand_raised" and args.get("side") == "both":
        args["side"] = "either"
    holds, value = predicate.evaluate(np.asarray(joints, dtype=np.float64), args)
    return {"name": spec["name"], "args": dict(spec.get("args", {})), "holds": holds, "value": round(value, 4)}


SHARE_ALIKE_NOTE = "(texts of a CC BY-SA 3.0 HDM05 template: kept in content_templates_hdm05.json, not copied here)"


def shown_parts(pipeline, parts: dict, content: str | None) -> dict | str:
    """The part texts a report may write down: a content whose template comes from the CC BY-SA
    HDM05 shard keeps its texts in that shard's own files, never in a report that also holds
    texts derived from the CC BY-NC Bandai data."""
    reasoner = getattr(pipeline, "content_reasoner", None)
    template = getattr(reasoner, "templates", {}).get(content) if content else None
    if template is not None and str(template.take).startswith("hdm05/"):
        return SHARE_ALIKE_NOTE
    return dict(parts)


def load_sentences(path: str | Path | None = None) -> dict:
    doc = json.loads(Path(path or DEFAULT_SENTENCES).read_text())
    for row in doc["sentences"]:
        for spec in row["predicates"]:
            if spec["name"] not in PREDICATES:
                raise ValueError(f"{row['id']}: unknown predicate {spec['name']!r}")
    return doc


def _honest(stylization, joints: np.ndarray) -> bool:
    u = stylization.content.understanding or {}
    return (not u.get("known", True)) and calm_standing(joints)


def run_content_bench(pipeline, doc: dict, styles: Sequence[str] | None = None, seconds: float = 6.0,
                      seed: int = 0, splits: Sequence[str] = ("tune", "heldback"),
                      keep: Callable[[str, str, np.ndarray], None] | None = None) -> dict:
    """Every sentence × (default style + `styles`) → per-request records and the shares."""
    styles = tuple(doc.get("styles", ())) if styles is None else tuple(styles)
    rows = [r for r in doc["sentences"] if r["split"] in splits]
    records = []
    for row in tqdm(rows, desc="bench content", unit="sentence"):
        for style in (DEFAULT_STYLE,) + styles:
            started = time.perf_counter()
            result = pipeline.stylize(content=row["text"], style=style, seconds=seconds, seed=seed)
            elapsed = time.perf_counter() - started
            joints = result.generation.joints
            checks = [evaluate(joints, spec) for spec in row["predicates"]]
            u = result.content.understanding or {}
            records.append({"id": row["id"], "content": row["content"], "text": row["text"], "split": row["split"],
                            "style": style, "passed": all(c["holds"] for c in checks), "checks": checks,
                            "known": bool(u.get("known", True)), "honest": _honest(result, joints),
                            "note": u.get("note"), "parts": shown_parts(pipeline, result.composed, u.get("content")),
                            "seconds": round(elapsed, 3),
                            "clip_seconds": seconds})
            if keep is not None:
                keep(row["id"], style, joints)
    return summarise(records)


def _share(records) -> float | None:
    records = list(records)
    return round(sum(r["passed"] for r in records) / len(records), 4) if records else None


def summarise(records: list[dict]) -> dict:
    plain = [r for r in records if r["style"] == DEFAULT_STYLE]
    styled = [r for r in records if r["style"] != DEFAULT_STYLE]
    per_content = defaultdict(list)
    for r in plain:
        per_content[r["content"]].append(r)
    return {
        "pass_share": _share(r for r in plain if r["split"] == "tune"),
        "heldback_pass_share": _share(r for r in plain if r["split"] == "heldback"),
        "all_pass_share": _share(plain),
        "styled_pass_share": _share(styled),
        "honest_share": round(sum(r["honest"] for r in plain) / max(1, len(plain)), 4),
        "wrong_share": round(sum(not r["passed"] and not r["honest"] for r in plain) / max(1, len(plain)), 4),
        "per_content": {c: {"pass_share": _share(rs), "n": len(rs), "honest": sum(r["honest"] for r in rs)}
                        for c, rs in sorted(per_content.items())},
        "seconds_per_6s_clip": round(float(np.median([r["seconds"] * 6.0 / r["clip_seconds"] for r in records])), 3)
        if records else None,
        "records": records,
    }


def content_markdown(results: dict, filmstrip: str | None = None) -> str:
    lines = ["# Everyday contents (`bench content`)", "",
             "Sentences: `assets/bench/content_sentences.json` (44 tune, 22 heldback written and frozen before any "
             "run). Each runs with the default style (normal) and with two more styles; a request passes when all "
             "its kinematic predicates hold (`smoogpt/eval/bench/content.py`, thresholds beside each). "
             "`honest` counts results that say the content is not known and stand calmly. What the numbers mean, "
             "the starting commit's figures and the predicates run on real segments: docs/generation.md "
             "(\"Everyday contents beyond Bandai\").", "",
             "| measure | value |", "|---|---|"]
    for key in ("pass_share", "heldback_pass_share", "all_pass_share", "styled_pass_share", "honest_share",
                "wrong_share", "seconds_per_6s_clip"):
        lines.append(f"| {key} | {results.get(key)} |")
    lines += ["", "| content | pass share (default style) | n | honest |", "|---|---|---|---|"]
    for content, row in results["per_content"].items():
        lines.append(f"| {content} | {row['pass_share']} | {row['n']} | {row['honest']} |")
    lines += ["", "## Every request (default style)", "", "| id | split | sentence | passed | checks (value) | note |",
              "|---|---|---|---|---|---|"]
    for r in results["records"]:
        if r["style"] != DEFAULT_STYLE:
            continue
        checks = "; ".join(f"{c['name']} {'✓' if c['holds'] else '✗'} ({c['value']})" for c in r["checks"])
        note = (r["note"] or "").replace("|", "/")[:120]
        lines.append(f"| {r['id']} | {r['split']} | {r['text']} | {'yes' if r['passed'] else 'no'} | {checks} | {note} |")
    undecodable = results.get("undecodable") or {}
    if undecodable:
        lines += ["", "## Held by the data, not reproduced by the tokenizer", "",
                  "These contents are in the open sources' memory shards, but the tokenizer that decodes them loses "
                  "what makes them (measured on their own segments at shard build, `memory build-open`); they are "
                  "said to be not reproducible and get the calm idle instead of a motion that does not do them:", "",
                  "| content | what its decoding loses |", "|---|---|"]
        lines += [f"| {c} | {lost} |" for c, lost in sorted(undecodable.items())]
    if filmstrip:
        lines += ["", "## Eight requests (default style)", "", f"![eight requests]({filmstrip})"]
    return "\n".join(lines) + "\n"


def write_content_report(results: dict, json_path: Path, markdown_path: Path, filmstrip: str | None = None) -> None:
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(results, indent=1) + "\n")
    markdown_path.write_text(content_markdown(results, filmstrip))
