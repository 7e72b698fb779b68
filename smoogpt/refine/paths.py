"""The path constraint: the path a Root text names, imposed on whatever gait the memory gave.

    joints, report = impose_path(joints, "moves forward at a moderate pace, walks in a full circle to the left")
    report.kind, report.yaw_after_deg, report.closure     # "circle", ≈ 360, end-to-start / path length

Why: the Bandai takes walk straight (forward, back, a little to a side), turn about 90
degrees or run; none walks a circle, turns on the spot, side-steps or marches in place. The
path is not a quality of the gait, so it is made here from the gait the memory has
(`smoogpt.text.path_clauses` names the paths and asks retrieval for that gait).

How, per frame, with the source's facing yaw ψ(t) (smoothed) and its pelvis ground point:
1. **Target heading and root.** The target heading is H(t) = ψ(0) + θ(t): a circle or a
   curve turns θ in proportion to the distance walked (dθ/ds constant: a true arc, a closed
   circle), a turn on the spot ramps θ smoothly over the middle of the clip, the straight
   kinds keep θ = 0. The pelvis's slow path travels along H (circle, curve), across it
   (sideways, at `SIDEWAYS_SPEED_SHARE` of the source's speed), against it (backward,
   `BACKWARD_SPEED_SHARE`) or not at all (on the spot); the pelvis's own sway and bob about
   its slow path are kept, turned with the body.
2. **Body.** Each frame's body turns about its pelvis by H(t) − ψ(t) and moves to the new root.
3. **Feet.** Stance comes from the source's foot contacts (`kinematics.foot_contacts`). Each
   stance keeps the source foot's own motion on the ground (heel to toe) under one rigid
   transform, that of its middle frame, so a planted foot stays world-fixed; for the kinds
   that do not walk forward (on the spot, sideways, backward) it also lands at the foot's
   neutral stance offset from the pelvis (the source's median lateral and forward offset in
   stance) instead of a forward stride. Swing feet follow the transformed source foot (or
   the neutral offset, with the source's lift) and blend from where the last stance left the
   foot to where the next one holds it. Legs are solved by two-bone IK (`gait.two_bone_ik`:
   thigh and shin keep their lengths, the knee bends towards the source knee) and the
   ankle→toe bone is carried rigidly.
A Root text that names no path, or names a direction the source already travels in (a
backward walk asked to move backward), leaves the joints untouched (the same array).

Written by hand: no library edits a position skeleton's root path with planted feet.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from smoogpt import skeleton as sk
from smoogpt.motion.gait import two_bone_ik
from smoogpt.motion.kinematics import THRESHOLDS, Thresholds, foot_contacts, measure
from smoogpt.motion.representation import facing_yaw, forward_directions, rotate_about_y, validate_joints
from smoogpt.text.path_clauses import PathClause, path_phrase, read_path

J = sk.JOINT_INDEX
_LEGS = {"left": ("left_hip", "left_knee", "left_ankle", "left_foot"),
         "right": ("right_hip", "right_knee", "right_ankle", "right_foot")}
HEADING_SMOOTHING_S = 0.4      # σ of the source facing's smoothing (the gait's wobble stays in the body)
TREND_SMOOTHING_S = 0.5        # σ of the pelvis path's slow part (sway and bob are the rest)
SPOT_TURN_SPAN = (0.15, 0.85)  # a turn on the spot happens over this share of the clip
SPOT_TURN_ENDS = 10            # frames the source's start and end facing are averaged over
SIDEWAYS_SPEED_SHARE = 0.6     # side-steps travel at this share of the source walk's speed ...
SIDEWAYS_MIN_SPEED = 0.35      # m/s ... and no slower: at 0.3 and 0.2 m/s the describer read the side-steps back as steps on the spot (bench fidelity)
BACKWARD_SPEED_SHARE = 0.45     # ...backward steps at this share
# A source already travelling within this of the asked direction is kept (45° kept the data's
# walk-left takes, which go forward and to the left at 50°: a diagonal, not a side-step).
DIRECTION_TOLERANCE_DEG = 25.0
MIN_STEPS = 2                  # landings (both feet) a source needs to be walked along a path
MIN_STANCE_FRAMES = 2          # shorter contact runs are noise, not a stance
# On the spot the swing foot's lift above its stance height is scaled so (a walk's swing barely
# clears the floor when it no longer travels; marching lifts the knee).
# (a side-step's swing foot travels about 0.4 m across: lifted less, it skims the floor)
LIFT_GAIN = {"in_place": 1.6, "spot_turn": 1.6, "sideways": 2.5, "backward": 1.6}
_STRIDE_KINDS = ("circle", "curve")     # feet keep the source's stride; the others stand at neutral


@dataclass(frozen=True)
class PathReport:
    """What `impose_path` did; angles in degrees (+ = left), distances in metres."""

    kind: str
    degrees: float
    clause: str
    imposed: bool
    reason: str
    yaw_before_deg: float        # net facing change over the clip
    yaw_after_deg: float
    travel_before_m: float       # end-to-start distance of the pelvis on the ground
    travel_after_m: float
    path_before_m: float         # length of the pelvis's slow path
    path_after_m: float
    closure_after: float         # travel_after / path_after (0: back where it started)
    slide_before_mps: float      # mean horizontal toe speed while the foot is on the ground
    slide_after_mps: float

    def to_json(self) -> dict:
        return {k: (round(v, 3) if isinstance(v, float) else v) for k, v in asdict(self).items()}


# --- measuring ----------------------------------------------------------------------------
def _yaw(joints: np.ndarray) -> np.ndarray:
    """(T,) unwrapped facing yaw, radians, + = left (+Z turning towards +X)."""
    f = forward_directions(joints)
    return np.unwrap(np.arctan2(f[:, 0], f[:, 2]))


def _ahead(heading: np.ndarray) -> np.ndarray:
    """(T, 3) unit ground vectors of yaw `heading` (radians, + = left from +Z)."""
    return np.stack([np.sin(heading), np.zeros_like(heading), np.cos(heading)], axis=-1)


def _ground(points: np.ndarray) -> np.ndarray:
    return points * np.array([1.0, 0.0, 1.0])


def _smooth(values: np.ndarray, seconds: float) -> np.ndarray:
    """Gaussian smoothing along time whose ends continue the signal's trend (an odd
    reflection about the end values): a walk's smoothed path keeps moving at its ends,
    where padding with the end value would hold it back by tens of centimetres."""
    sigma = seconds * sk.FPS
    pad = min(len(values) - 1, int(np.ceil(3 * sigma)))
    if pad < 1:
        return values.astype(np.float64)
    head = 2 * values[:1] - values[pad:0:-1]
    tail = 2 * values[-1:] - values[-2:-pad - 2:-1]
    padded = np.concatenate([head, values, tail])
    return gaussian_filter1d(padded.astype(np.float64), sigma, axis=0, mode="nearest")[pad:pad + len(values)]


def _trend(joints: np.ndarray) -> np.ndarray:
    return _smooth(_ground(joints[:, J["pelvis"]]), TREND_SMOOTHING_S)


def _slide(joints: np.ndarray) -> float:
    """Mean horizontal speed (m/s) of each toe over the frame steps it is on the ground."""
    contacts = foot_contacts(joints)
    speeds = []
    for side, (_, _, _, toe) in _LEGS.items():
        on = contacts[side][:-1] & contacts[side][1:]
        step = np.linalg.norm(np.diff(joints[:, J[toe]][:, [0, 2]], axis=0), axis=-1) * sk.FPS
        speeds.append(step[on])
    both = np.concatenate(speeds)
    return float(both.mean()) if len(both) else 0.0


def _summary(joints: np.ndarray) -> dict:
    yaw = _yaw(joints)
    trend = _trend(joints)
    path = float(np.linalg.norm(np.diff(trend, axis=0), axis=-1).sum())
    pelvis = joints[:, J["pelvis"]]
    travel = float(np.linalg.norm((pelvis[-1] - pelvis[0])[[0, 2]]))
    return {"yaw": float(np.degrees(yaw[-1] - yaw[0])), "travel": travel, "path": path, "slide": _slide(joints)}


def _report(path: PathClause, imposed: bool, reason: str, before: dict, after: dict) -> PathReport:
    return PathReport(path.kind, path.degrees, path.clause, imposed, reason, before["yaw"], after["yaw"],
                      before["travel"], after["travel"], before["path"], after["path"],
                      after["travel"] / after["path"] if after["path"] > 1e-6 else 0.0,
                      before["slide"], after["slide"])


# --- the target path ----------------------------------------------------------------------
def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _turn_profile(path: PathClause, frames: int, speed: np.ndarray) -> np.ndarray:
    """θ(t), radians, the heading's turn since frame 0."""
    total = np.radians(path.degrees) if path.kind in ("circle", "curve", "spot_turn") else 0.0
    if path.kind in ("circle", "curve"):
        walked = np.concatenate([[0.0], np.cumsum(speed[:-1])])
        return total * walked / max(walked[-1], 1e-9)
    if path.kind == "spot_turn":
        start, end = (share * (frames - 1) for share in SPOT_TURN_SPAN)
        return total * _smoothstep((np.arange(frames) - start) / max(end - start, 1.0))
    return np.zeros(frames)


def _travel_velocity(path: PathClause, heading: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """(T, 3) ground velocity of the pelvis's slow path, m/s."""
    ahead = _ahead(heading)                                                        # (T, 3)
    if path.kind in ("circle", "curve"):
        return ahead * speed[:, None]
    if path.kind == "sideways":
        side = rotate_about_y(ahead, np.sign(path.degrees) * np.pi / 2)
        return side * max(SIDEWAYS_SPEED_SHARE * speed.mean(), SIDEWAYS_MIN_SPEED)
    if path.kind == "backward":
        return -ahead * (BACKWARD_SPEED_SHARE * speed.mean())
    return np.zeros_like(ahead)


def _stances(contact: np.ndarray) -> list[tuple[int, int]]:
    """(first, end) frames of each contact run of at least MIN_STANCE_FRAMES."""
    runs, start = [], None
    for i, c in enumerate(np.append(contact, False)):
        if c and start is None:
            start = i
        elif not c and start is not None:
            if i - start >= MIN_STANCE_FRAMES:
                runs.append((start, i))
            start = None
    return runs


def _blend_between(free: np.ndarray, held: np.ndarray, runs: list[tuple[int, int]],
                   pace: np.ndarray | None = None) -> np.ndarray:
    """Per frame: `held` inside the runs; outside, `free` plus a correction blended from the
    last run's end offset (held − free there) to the next run's start offset. pace (T,) ≥ 0:
    how much of the blend each frame does (None: evenly in time, eased at both ends)."""
    out = free.copy()
    if not runs:
        return out
    n = len(free)
    for first, end in runs:
        out[first:end] = held[first:end]
    offset_end = [held[end - 1] - free[end - 1] for _, end in runs]
    offset_start = [held[first] - free[first] for first, _ in runs]
    out[:runs[0][0]] = free[:runs[0][0]] + offset_start[0]
    out[runs[-1][1]:] = free[runs[-1][1]:] + offset_end[-1]
    for k in range(len(runs) - 1):
        a, b = runs[k][1] - 1, runs[k + 1][0]            # last held frame, next held frame
        if b - a < 2:
            continue
        if pace is None:
            alpha = _smoothstep((np.arange(a + 1, b) - a) / (b - a))
        else:
            done = np.cumsum(pace[a + 1:b + 1])
            alpha = done[:-1] / max(done[-1], 1e-12)
        alpha = alpha.reshape((-1,) + (1,) * (free.ndim - 1))
        out[a + 1:b] = free[a + 1:b] + (1.0 - alpha) * offset_end[k] + alpha * offset_start[k + 1]
    return out


def _place_feet(source: np.ndarray, body: np.ndarray, path: PathClause, turn: np.ndarray, slow_path: np.ndarray,
                heading: np.ndarray, source_ground: np.ndarray) -> np.ndarray:
    """`body` (the turned and moved source) with each leg re-solved for planted feet (step 3)."""
    contacts = foot_contacts(source)
    out = body.copy()
    stride = path.kind in _STRIDE_KINDS
    ground_pelvis = _ground(source[:, J["pelvis"]])
    source_yaw = heading - turn                                   # ψ(t): heading = ψ + turn
    for side, names in _LEGS.items():
        hip, knee, ankle, toe = (J[n] for n in names)
        runs = _stances(contacts[side])
        # the source foot in its own body frame (lateral, up, forward about the pelvis ground point)
        local_ankle = rotate_about_y(source[:, ankle] - ground_pelvis, -source_yaw)
        toe_vector = rotate_about_y(source[:, toe] - source[:, ankle], -source_yaw)
        foot_length = np.linalg.norm(toe_vector, axis=-1, keepdims=True)
        if stride:
            free_ankle = body[:, ankle]
            free_toe_vector = toe_vector
        else:
            # Steps that do not go forward: the ankle swings up and down over its neutral stance
            # offset (lifted higher on the spot, as marching does) and the foot stays level in
            # the air; a forward walk's toe-off and heel-strike pitch would sweep the toe over
            # the floor of a foot that no longer travels.
            on = contacts[side] if contacts[side].any() else np.ones(len(source), bool)
            neutral = np.median(local_ankle[on], axis=0) * np.array([1.0, 0.0, 1.0])
            base = float(np.median(local_ankle[on, 1]))
            lift = base + LIFT_GAIN.get(path.kind, 1.0) * (local_ankle[:, 1] - base)
            free_ankle = (slow_path + rotate_about_y(np.broadcast_to(neutral, heading.shape + (3,)), heading)
                          + lift[:, None] * np.array([0.0, 1.0, 0.0]))
            flat = np.median(toe_vector[on], axis=0)
            free_toe_vector = _blend_between(np.broadcast_to(flat, toe_vector.shape).copy(), toe_vector,
                                             _stances(contacts[side]))
            free_toe_vector *= foot_length / np.linalg.norm(free_toe_vector, axis=-1, keepdims=True).clip(1e-9)
        held_ankle = free_ankle.copy()
        held_yaw = heading.copy()
        for first, end in runs:
            mid = (first + end - 1) // 2
            delta = heading[mid] - source_yaw[mid]                     # the stance's one rigid turn
            moved = rotate_about_y(source[first:end, ankle] - source_ground[mid], delta) + body_root(body, mid)
            correction = _ground(free_ankle[mid] - (rotate_about_y(source[mid, ankle] - source_ground[mid], delta)
                                                    + body_root(body, mid))) if not stride else 0.0
            held_ankle[first:end] = moved + correction
            held_yaw[first:end] = source_yaw[first:end] + delta
        # Feet that no longer swing forward move across the floor while they are high (the
        # blend paced by the lift), so a low foot does not slide.
        pace = None if stride else np.clip(free_ankle[:, 1] - base, 0.0, None) ** 2 + 1e-6
        ankle_target = _blend_between(free_ankle, held_ankle, runs, pace)
        foot_yaw = _blend_between(heading, held_yaw, runs)
        thigh = np.linalg.norm(source[:, knee] - source[:, hip], axis=-1)
        shin = np.linalg.norm(source[:, ankle] - source[:, knee], axis=-1)
        out[:, knee] = two_bone_ik(body[:, hip], ankle_target, body[:, knee], thigh, shin,
                                   _ahead(heading))
        reach = ankle_target - out[:, knee]
        out[:, ankle] = out[:, knee] + reach / np.linalg.norm(reach, axis=-1, keepdims=True).clip(1e-9) * shin[:, None]
        out[:, toe] = out[:, ankle] + rotate_about_y(free_toe_vector, foot_yaw)
    return out


def body_root(body: np.ndarray, frame: int) -> np.ndarray:
    """The ground point under the pelvis of `body` at `frame`."""
    return _ground(body[frame, J["pelvis"]])


# --- the constraint -------------------------------------------------------------------------
def walk_forward(joints: np.ndarray, thresholds: Thresholds = THRESHOLDS) -> tuple[np.ndarray, PathReport | None]:
    """A walk that travels another way than it faces (the data's diagonal walks to a side, a
    walk backward) re-aimed to travel where it faces, its feet planted anew (a curve of 0°);
    joints that travel forward already, stand still or take no steps come back as they are
    (the same array, report None). The style of a reference walk survives it: the style
    classifier reads giant and musical walks to the side re-aimed as giant and musical (5 of 6)."""
    source = validate_joints(joints)
    stats = measure(source.astype(np.float64), thresholds)
    if stats.root.direction == "still" or abs(stats.root.direction_deg) <= DIRECTION_TOLERANCE_DEG:
        return joints, None
    out, report = impose_path(source, path_phrase("curve", 0.0), thresholds)
    return (out, report) if report is not None and report.imposed else (joints, None)


def impose_path(joints: np.ndarray, root_text: str | None,
                thresholds: Thresholds = THRESHOLDS) -> tuple[np.ndarray, PathReport | None]:
    """(T, 22, 3) joints + the Root text → joints walking the named path, and a report (None,
    with the very same array back, when the text names no path; see the module docstring)."""
    path = read_path(root_text)
    if path is None:
        return joints, None
    source = validate_joints(joints).astype(np.float64)
    before = _summary(source)
    contacts = foot_contacts(source)
    landings = sum(len(_stances(c)) for c in contacts.values())
    stats = measure(source, thresholds)
    if path.kind in ("sideways", "backward"):
        wanted = 180.0 if path.kind == "backward" else path.degrees
        error = abs((stats.root.direction_deg - wanted + 180.0) % 360.0 - 180.0)
        if stats.root.direction != "still" and error <= DIRECTION_TOLERANCE_DEG:
            return joints, _report(path, False, f"the motion already travels {path.kind} "
                                                f"({stats.root.direction_deg:+.0f}° to its facing)", before, before)
    if landings < MIN_STEPS and path.kind != "spot_turn":
        return joints, _report(path, False, "the motion takes no steps to walk a path with", before, before)

    n = len(source)
    source_yaw = _smooth(_yaw(source), HEADING_SMOOTHING_S)
    trend = _trend(source)
    speed = np.linalg.norm(np.gradient(trend, axis=0), axis=-1) * sk.FPS         # (T,) m/s
    sway = rotate_about_y(_ground(source[:, J["pelvis"]]) - trend, -source_yaw)    # in the body frame
    turn_so_far = _turn_profile(path, n, speed)
    if path.kind == "spot_turn":
        # Only the turn the source lacks is added, smoothly, to the facing it has: a spin that
        # already turns as far keeps its own quick turns (replacing them by the smooth profile
        # left a flip of over 180° in a few frames that the features read backward). The
        # source's turn is read at 0.15 s (`facing_yaw`): the 1-s heading averages a spin away.
        quick = facing_yaw(source)
        ends = max(1, min(n // 4, SPOT_TURN_ENDS))
        source_turn = float(quick[-ends:].mean() - quick[:ends].mean())
        missing = max(0.0, 1.0 - source_turn / np.radians(path.degrees))
        heading = source_yaw + turn_so_far * missing
    else:
        heading = source_yaw[0] + turn_so_far
    velocity = _travel_velocity(path, heading, speed)
    slow_path = trend[0] + np.concatenate([np.zeros((1, 3)), np.cumsum(velocity[:-1], axis=0) / sk.FPS])
    root = slow_path + rotate_about_y(sway, heading)
    turn = heading - source_yaw                                                    # (T,) each frame's extra turn
    source_ground = _ground(source[:, J["pelvis"]])
    body = rotate_about_y(source - source_ground[:, None], turn[:, None]) + root[:, None]
    if landings < MIN_STEPS:      # a turn on the spot of a body that does not step: the feet pivot
        out, reason = body, "the motion takes no steps: the body turns on its feet"
    else:
        out = _place_feet(source, body, path, turn, slow_path, heading, source_ground)
        reason = f"{path.kind} imposed on {landings} stances"
    out = out.astype(np.float32)
    return out, _report(path, True, reason, before, _summary(out))


__all__ = ["PathReport", "impose_path", "walk_forward"]


STAY_RADIUS = 0.5        # m: a root that says it stays may wander this far (bench fidelity's stays_in_place)
DRIFT_SMOOTH_S = 1.0     # s: the drift removed is the pelvis's path smoothed over this window
# The describer's in-place actions (a squat, jumping jacks) stay where they are without saying so.
_STAYS = re.compile(r"\b(?:stays in place|stays in one spot|remains in place|does not leave the spot|on the spot|"
                    r"lowers into a squat|squats down|does jumping jacks|does star jumps)\b")
_TRAVELS = re.compile(r"\b(?:moves|travels|goes|walks|runs|jogs|crawls|jumps forward|jumps backward)\b(?! on the spot)")


def hold_in_place(joints: np.ndarray, root_text: str | None) -> tuple[np.ndarray, dict | None]:
    """A Root text that stays in place, on a motion whose pelvis wanders more than STAY_RADIUS
    from where it starts (a decoded squat or jump drifting): the pelvis's slow horizontal path
    (smoothed over DRIFT_SMOOTH_S) is taken off the whole body, so the action stays where it
    began with its own sway and bob. Only a violation is edited: a motion that stays, or a text
    that travels, is returned as it is (the same array)."""
    text = root_text or ""
    if not _STAYS.search(text) or _TRAVELS.search(text) or len(joints) < 2:
        return joints, None
    ground = joints[:, 0, [0, 2]] - joints[0, 0, [0, 2]]
    drift_before = float(np.linalg.norm(ground, axis=-1).max())
    if drift_before <= STAY_RADIUS:
        return joints, None
    width = max(1, int(DRIFT_SMOOTH_S * 20))
    kernel = np.ones(width) / width
    padded = np.pad(ground, ((width // 2, width - 1 - width // 2), (0, 0)), mode="edge")
    slow = np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(2)], axis=-1)
    slow -= slow[0]
    out = np.array(joints, dtype=np.float64, copy=True)
    out[:, :, 0] -= slow[:, None, 0]
    out[:, :, 2] -= slow[:, None, 1]
    after = out[:, 0, [0, 2]] - out[0, 0, [0, 2]]
    return out.astype(joints.dtype), {"kind": "held in place", "drift_before_m": round(drift_before, 3),
                                      "drift_after_m": round(float(np.linalg.norm(after, axis=-1).max()), 3)}
