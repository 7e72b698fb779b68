"""Graded claims: the qualities the describer writes as grades of a statistic calibrated on
the train split (`smoogpt.text.calibration`), claimed and enforced on the whole clip.

    claims = graded_claims(parts)          # [Claim(part, clause, "grade:elbow_deg", 3, 3, 1.0), ...]
    holds(claim, joints)                   # would the describer write the claim's words back?
    joints = move_to_grade(joints, claim)  # the statistic moved into the asked grade's band

| clause (part) | statistic | edit |
|---|---|---|
| no / slight / clear / strong bounce (root) | `bounce`: the pelvis's up-and-down with the steps, peak to peak | the pelvis's oscillation about its smoothed height is scaled: everything above the knees moves with it, the knees by two-bone IK (an upward shift only as far as the legs reach) |
| slight sway / sways side to side (root) | `sway`: the pelvis's side-to-side oscillation | the same, across the body |
| chest lifted / slightly rounded back / rounded back / hunched (backbone) | `hunch_deg`: upper-spine pitch − lower-trunk pitch | everything above the upper spine turns about it, forward or back |
| head up / head slightly down / head down (backbone) | `head_pitch_deg`: neck → head pitch | the head turns about the neck |
| stiff / shoulders rotate (backbone) | `twist_range_deg`: the shoulders' turn against the hips, peak to peak | the upper body's turn about the vertical is scaled |
| torso rocks slightly / side to side (backbone) | `roll_range_deg`: the trunk's side-to-side tilt, peak to peak | the upper body's tilt about the forward axis is scaled |
| elbow bent / slightly bent / straight (arm) | `elbow_deg`: the median elbow angle (a gesturing arm: `peak_elbow_deg`, at its peak, against the fixed thresholds) | the forearm turns about the elbow in the arm's plane |
| very small … very wide swing (arm) | `arm_swing`: forward wrist peak-to-peak while walking | the arm's forward-back swing about the shoulder is scaled |
| narrow / wide stance (leg) | `stance_width`: the feet's median distance across the body | both feet move apart (or together) across the body, the knees by two-bone IK |
| shuffles / drags the foot (leg) | `clearance`: the median peak toe height of the foot's swings, under the describer's fixed threshold (shuffles: both feet under 5 cm; drags: one foot under half the other's) | the foot's lift above its planted height is scaled down, ankle and toe together, the foot keeping its length, the knee by two-bone IK |
| leg straight / knee slightly bent / knee bent (leg) | `knee_flexion_deg`: the median knee bend while the foot is planted | the body above the knees goes down (or up, as far as the legs reach) and the knees are placed by two-bone IK between the hips and the unmoved ankles |

The grade is read the way the describer reads it: the calibration's boundaries for the
motion's own family (walk, run, in place), so a claim holds exactly when the describer would
write its words back. Each edit keeps every bone's length (a rotation of a subtree about a
joint, or leg IK); only the knee, stance and clearance edits move joints of the legs, and only
the stance edit (sideways, as much all through the clip) and the clearance edit (a swinging
foot lower) move the feet, so a planted foot stays planted. The target is the middle of the
grade's band (past the edge, by a quarter of the boundaries' spread, for the open first and
last grades; a clearance claim aims at CLEARANCE_AIM × its threshold).

With a style (a claim's `style`, issue 35), the band is the grade's band intersected with
what that style's real train takes show (`smoogpt.refine.style_bands`, `within_style`); where
the two do not meet, the style's real takes contradict the words and either is met, so a real
style's bounce, sway or arm carriage is never pulled toward normal. A failing claim with a
style band is moved the least that meets it (`STYLE_AIM` inside the band), not to its middle.

Written by hand: the describer's grades are this project's own vocabulary.
"""

from __future__ import annotations

import re

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.ndimage import gaussian_filter1d

from smoogpt import skeleton as sk
from smoogpt.motion.kinematics import THRESHOLDS, MotionStats, measure
from smoogpt.refine.claims import Claim

J = sk.JOINT_INDEX
HUNCHED = "hunched"
# The feet's clearance, against the describer's fixed thresholds: both feet's swing toe
# height under THRESHOLDS.shuffle_clearance ("shuffles"), or one foot's under
# THRESHOLDS.drag_ratio × the other's ("drags the foot").
SHUFFLES, DRAGS = "shuffles", "drags"
# "legs straight and stiff": the knee's 95th-percentile bend under THRESHOLDS.stiff_knee_deg
# while stepping (the describer's test); the swing knee is straightened to STIFF_AIM × it.
STIFF_LEGS, STIFF_AIM = "stiff legs", 0.85
# An arm that "hangs relaxed at the side" on a walk swings under THRESHOLDS.swing_min (else
# the describer says "very small swing"); one "held still" moves its wrist (relative to the
# shoulder, 90th percentile) under THRESHOLDS.still_arm_speed. Both aim at STILL_AIM × it.
HANGS, HELD_STILL, STILL_AIM = "hangs", "held still", 0.6
MAX_CIRCUMDUCTION_DEG = 35.0          # how far a stiff leg may swing out to clear the floor
CLEARANCE_AIM = 0.6                   # a lowered foot aims this far inside the threshold
# Clause → (statistic, grade), in the describer's words (smoogpt.text.describer's _CHEST,
# _HEAD, _ELBOW, _SWING). The longer wording first: "slightly rounded back" before "rounded back".
_WORDS: dict[str, tuple[tuple[str, str, int | str], ...]] = {
    "root": ((r"^no bounce$", "bounce", 0), (r"^(?:slight bounce|bounces slightly)$", "bounce", 1),
             (r"^(?:clear bounce|bounces clearly with each step)$", "bounce", 2),
             (r"^(?:strong bounce|bounces strongly with each step)$", "bounce", 3),
             (r"^(?:slight sway|sways slightly)$", "sway", 1), (r"^sways (?:from )?side to side$", "sway", 2)),
    "backbone": ((r"^chest lifted$", "hunch_deg", 0), (r"^slightly rounded back$", "hunch_deg", 2),
                 (r"^rounded back$", "hunch_deg", 3), (r"^hunched(?: over)?$", "hunch_deg", HUNCHED),
                 (r"^head (?:held )?up$", "head_pitch_deg", 0), (r"^head slightly down$", "head_pitch_deg", 2),
                 (r"^head (?:tilted )?down$", "head_pitch_deg", 3),
                 (r"^stiff$", "twist_range_deg", 0), (r"^shoulders (?:rotate|turn with the steps)$", "twist_range_deg", 2),
                 (r"^torso rocks slightly$", "roll_range_deg", 1),
                 (r"^(?:torso rocks|rocks from) side to side$", "roll_range_deg", 2)),
    "arm": ((r"^(?:elbow bent|bent at the elbow)$", "elbow_deg", 0), (r"^elbow slightly bent$", "elbow_deg", 1),
            (r"^(?:elbow straight|arm straight)$", "elbow_deg", 3),
            (r"^very small swing$", "arm_swing", 0), (r"^small swing$", "arm_swing", 1),
            (r"^moderate swing$", "arm_swing", 2), (r"^wide swing$", "arm_swing", 3),
            (r"^very wide swing$", "arm_swing", 4),
            (r"^(?:hangs relaxed|hangs loosely|rests) at the side$", "arm_swing", HANGS),
            (r"^(?:held still|does not move)$", "speed", HELD_STILL)),
    "leg": ((r"^leg straight$", "knee_flexion_deg", 0), (r"^knee slightly bent$", "knee_flexion_deg", 2),
            (r"^knee bent$", "knee_flexion_deg", 3),
            (r"^narrow stance$", "stance_width", 0), (r"^(?:wide stance|feet set wide apart)$", "stance_width", 2),
            (r"^legs? straight and stiff$", "knee_peak_deg", STIFF_LEGS),
            (r"^shuffles(?: the feet)?$", "clearance", SHUFFLES),
            (r"^drags the foot(?: along the ground)?$", "clearance_ratio", DRAGS)),
}
# A gesturing arm's elbow is read at its peak against fixed thresholds: bent, (nothing), straight.
GESTURE_ELBOW_GRADES = (0, 2, 3)
ELBOW_LIMITS = (25.0, 177.0)         # degrees an edited elbow stays within
SWING_FACTOR_LIMITS = (0.3, 3.0)
OPEN_BAND_MARGIN = 0.25              # of the boundaries' spread, past an open band's edge
ROUNDS = 3                           # re-measure and correct the residual this many times


def gesturing(text: str) -> bool:
    """Whether an arm text names a gesture, the describer's words for an arm that raises, is
    held up, waves or punches (it then reads the elbow at the gesture's peak)."""
    return bool(_GESTURE.search(text or ""))


_GESTURE = re.compile(r"\b(?:raises|lifts|holds the \w+ (?:hand|arm)|keeps the \w+ (?:hand|arm)|waves|punches|"
                      r"throws a punch|flaps)\b")


def graded_claims(parts: dict[str, str]) -> list:
    """The graded claims of six part texts (clauses of the module docstring's table)."""
    from smoogpt.text.composition import split_clauses

    claims = []
    for part in ("root", "backbone", "left_arm", "right_arm", "left_leg", "right_leg"):
        text = parts.get(part) or ""
        group = part.split("_")[-1] if "_" in part else part
        gesture = group == "arm" and gesturing(text)
        for clause in split_clauses(part, text):
            for pattern, statistic, grade in _WORDS[group]:
                if not re.search(pattern, clause.text):
                    continue
                if statistic == "arm_swing" and gesture:
                    break           # a gesturing arm does not swing with the steps (nor hangs)
                if statistic == "elbow_deg" and gesture:
                    if grade not in GESTURE_ELBOW_GRADES:
                        break       # the describer has no "slightly bent" for a gesture
                    statistic = "peak_elbow_deg"
                if grade == HUNCHED:
                    claims.append(Claim(part, clause.text, "stat:hunch_deg", THRESHOLDS.hunch_deg, np.inf, 1.0))
                elif grade == SHUFFLES:
                    claims.append(Claim(part, clause.text, "stat:clearance", -np.inf, THRESHOLDS.shuffle_clearance, 1.0))
                elif grade == STIFF_LEGS:
                    claims.append(Claim(part, clause.text, "stat:knee_peak_deg", -np.inf, THRESHOLDS.stiff_knee_deg, 1.0))
                elif grade == HANGS:
                    claims.append(Claim(part, clause.text, "stat:arm_swing", -np.inf, THRESHOLDS.swing_min, 1.0))
                elif grade == HELD_STILL:
                    claims.append(Claim(part, clause.text, "stat:speed", -np.inf, THRESHOLDS.still_arm_speed, 1.0))
                elif grade == DRAGS:
                    claims.append(Claim(part, clause.text, "stat:clearance_ratio", -np.inf, THRESHOLDS.drag_ratio, 1.0))
                else:
                    claims.append(Claim(part, clause.text, f"grade:{statistic}", grade, grade, 1.0))
                break
    return claims


def _family(stats: MotionStats) -> str:
    from smoogpt.text.calibration import family_of

    return family_of(stats, THRESHOLDS)


def _statistic(claim, stats: MotionStats) -> float:
    statistic = claim.quantity.split(":", 1)[1]
    if statistic in ("bounce", "sway"):
        return float(getattr(stats.root, statistic))
    if statistic in ("hunch_deg", "head_pitch_deg", "twist_range_deg", "roll_range_deg"):
        return float(getattr(stats.backbone, statistic))
    limb = stats.part(claim.part)
    if statistic == "clearance_ratio":       # this foot's swing height against the other's
        other = stats.part(("right_" if claim.part.startswith("left") else "left_") + "leg")
        return float(limb.clearance / other.clearance) if other.clearance > 1e-6 else 1.0
    return float(limb.swing if statistic == "arm_swing" else getattr(limb, statistic))


# Statistics a style's real takes bound (smoogpt.refine.style_bands, by the same names).
STYLE_BOUND = frozenset({"bounce", "sway", "hunch_deg", "head_pitch_deg", "twist_range_deg", "roll_range_deg",
                         "elbow_deg", "arm_swing", "knee_flexion_deg", "stance_width", "lean_deg"})
STYLE_AIM = 0.2          # a failing claim with a style band is moved this share of the band inside it


def style_band(claim, stats: MotionStats) -> tuple[float, float] | None:
    """(q10, q90) of the claim's statistic over its style's real train windows of this
    motion's family, or None (no style, no band for it, or a statistic no band bounds)."""
    statistic = claim.quantity.split(":", 1)[-1]
    if getattr(claim, "style", None) is None or statistic not in STYLE_BOUND:
        return None
    from smoogpt.refine.style_bands import load_style_bands

    bands = load_style_bands()
    return None if bands is None else bands.band(claim.style, _family(stats), statistic,
                                                 getattr(claim, "strength", 1.0))


def within_style(low: float, high: float, band: tuple[float, float] | None,
                 value: float | None = None) -> tuple[float, float]:
    """The clause's band [low, high) intersected with the style's. Where they do not meet, the
    style's real takes contradict the words, and either is met: the one nearer `value` is the
    band (so a motion is moved only when it is outside both, and then the least)."""
    if band is None:
        return low, high
    inner = max(low, band[0]), min(high, band[1])
    if inner[0] < inner[1]:
        return inner
    style = float(band[0]), float(band[1])
    if value is None:
        return style

    def distance(b: tuple[float, float]) -> float:
        return 0.0 if b[0] <= value < b[1] else min(abs(value - b[0]), abs(value - b[1]))

    return min(((low, high), style), key=distance)


def _band(claim, stats: MotionStats) -> tuple[float, float]:
    """[low, high) of the claim's statistic for its grade, in this motion's family, within
    what its style's real takes show (`within_style`)."""
    band = style_band(claim, stats)
    value = None if band is None else _statistic(claim, stats)
    return within_style(*_clause_band(claim, stats), band, value)


def _style_target(claim, stats: MotionStats, value: float) -> float | None:
    """With a style band: the nearest value inside the claim's band, STYLE_AIM of its width
    in (the least move that meets the claim, so the style's own value is kept as far as the
    words allow); None without one."""
    if style_band(claim, stats) is None:
        return None
    low, high = _band(claim, stats)
    if not (np.isfinite(low) and np.isfinite(high)):
        return None         # the clause's own open band was nearer: its usual target
    margin = STYLE_AIM * (high - low)
    return float(np.clip(value, low + margin, high - margin))


def _clause_band(claim, stats: MotionStats) -> tuple[float, float]:
    """[low, high) of the claim's statistic for its grade's words alone."""
    statistic = claim.quantity.split(":", 1)[1]
    if claim.quantity.startswith("stat:"):
        return claim.low, claim.high
    if statistic == "peak_elbow_deg":
        edges = (THRESHOLDS.elbow_bent_deg, THRESHOLDS.elbow_straight_deg)
        grade = GESTURE_ELBOW_GRADES.index(int(claim.low))
    else:
        from smoogpt.text.calibration import load_calibration

        edges = tuple(load_calibration().edges[_family(stats)][statistic])
        grade = int(claim.low)
    low = edges[grade - 1] if grade > 0 else -np.inf
    high = edges[grade] if grade < len(edges) else np.inf
    if statistic == "hunch_deg" and grade == len(edges):
        high = THRESHOLDS.hunch_deg          # at or beyond it the describer says "hunched"
    return low, high


def holds(claim, joints: np.ndarray, stats: MotionStats | None = None) -> bool:
    """Whether the describer would write the claim's words for this motion."""
    stats = stats or measure(np.asarray(joints, dtype=np.float32))
    low, high = _band(claim, stats)
    return bool(low <= _statistic(claim, stats) < high) and not _held_twist(claim, stats)


def _held_twist(claim, stats: MotionStats) -> bool:
    """A trunk rotation claim the describer cannot write: it says "twists to the left" instead
    of "stiff" or "shoulders rotate" while the shoulders stay turned against the hips."""
    return claim.quantity == "grade:twist_range_deg" and abs(stats.backbone.twist_deg) >= THRESHOLDS.twist_deg


def _target(low: float, high: float, spread: float, statistic: str) -> float:
    if statistic in ("clearance", "clearance_ratio"):
        return CLEARANCE_AIM * high
    if statistic == "speed" or (statistic == "arm_swing" and not np.isfinite(low)):
        return STILL_AIM * high
    if statistic == "knee_peak_deg":
        return STIFF_AIM * high
    if np.isfinite(low) and np.isfinite(high):
        return 0.5 * (low + high)
    target = high - OPEN_BAND_MARGIN * spread if np.isfinite(high) else low + OPEN_BAND_MARGIN * spread
    if statistic in ("elbow_deg", "peak_elbow_deg") and target > ELBOW_LIMITS[1]:
        target = 0.5 * (low + ELBOW_LIMITS[1])       # "straight": between the edge and fully straight
    return target


def target_value(claim, joints: np.ndarray, stats: MotionStats | None = None) -> float:
    """The value an edit aims the claim's statistic at, for this motion's family."""
    stats = stats or measure(np.asarray(joints, dtype=np.float32))
    aimed = _style_target(claim, stats, _statistic(claim, stats))
    if aimed is not None:
        return aimed
    low, high = _band(claim, stats)
    return _target(low, high, _spread(claim, stats), claim.quantity.split(":", 1)[1])


def _spread(claim, stats: MotionStats) -> float:
    statistic = claim.quantity.split(":", 1)[1]
    if statistic == "peak_elbow_deg":
        return THRESHOLDS.elbow_straight_deg - THRESHOLDS.elbow_bent_deg
    if statistic in ("clearance", "clearance_ratio", "knee_peak_deg", "speed"):
        return float(claim.high)             # (not used: _target aims inside the threshold)
    from smoogpt.text.calibration import load_calibration

    edges = load_calibration().edges[_family(stats)][statistic]
    return float(edges[-1] - edges[0]) if len(edges) > 1 else 10.0


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True).clip(1e-9)


def _body_axes(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward (T, 3), left (T, 3), up (3,)): the body's horizontal facing frame."""
    from smoogpt.motion.representation import forward_directions

    forward = forward_directions(joints).astype(np.float64)
    forward[:, 1] = 0.0
    forward = _unit(forward)
    up = np.array([0.0, 1.0, 0.0])
    return forward, np.cross(up, forward), up


def _subtree(root: str, include_root: bool) -> list[int]:
    out = [J[root]]
    for j in range(sk.NUM_JOINTS):
        if sk.PARENTS[j] in out and j not in out:
            out.append(j)
    return out if include_root else out[1:]


def _pitch_subtree(joints: np.ndarray, pivot: str, delta_deg: float) -> np.ndarray:
    """The joints below `pivot` turned about it by `delta_deg` of forward pitch (+ = forward)."""
    _, left, _ = _body_axes(joints)
    turn = Rotation.from_rotvec(left * np.radians(delta_deg))      # about the left axis: up tips forward
    out = joints.copy()
    centre = joints[:, J[pivot]]
    for j in _subtree(pivot, include_root=False):
        out[:, j] = centre + turn.apply(joints[:, j] - centre)
    return out


def _turn_elbow(joints: np.ndarray, side: str, delta_deg: float) -> np.ndarray:
    """The forearm turned about the elbow, in the arm's plane, opening the angle by `delta_deg`."""
    s, e, w = (J[f"{side}_{n}"] for n in ("shoulder", "elbow", "wrist"))
    forward, _, _ = _body_axes(joints)
    to_shoulder = _unit(joints[:, s] - joints[:, e])
    forearm = joints[:, w] - joints[:, e]
    length = np.linalg.norm(forearm, axis=-1, keepdims=True)
    normal = np.cross(to_shoulder, _unit(forearm))
    # A straight arm has no plane: it bends forward (the forearm swings to the front).
    fallback = _unit(np.cross(to_shoulder, forward))
    normal = np.where(np.linalg.norm(normal, axis=-1, keepdims=True) > 0.05, _unit(normal), fallback)
    angle = np.arccos(np.clip((to_shoulder * _unit(forearm)).sum(-1), -1.0, 1.0))
    angle = np.clip(angle + np.radians(delta_deg), *np.radians(ELBOW_LIMITS))
    direction = to_shoulder * np.cos(angle)[:, None] + np.cross(normal, to_shoulder) * np.sin(angle)[:, None]
    out = joints.copy()
    out[:, w] = joints[:, e] + direction * length
    return out


def _scale_swing(joints: np.ndarray, side: str, factor: float) -> np.ndarray:
    """The arm's forward-back swing about the shoulder scaled by `factor` (its mean pitch kept)."""
    s = J[f"{side}_shoulder"]
    forward, left, up = _body_axes(joints)
    arm = joints[:, J[f"{side}_wrist"]] - joints[:, s]
    pitch = np.arctan2((arm * forward).sum(-1), -(arm @ up))         # + = hand ahead of the shoulder
    extra = (factor - 1.0) * (pitch - pitch.mean())
    turn = Rotation.from_rotvec(-left * extra[:, None])              # about the left axis: down swings forward
    out = joints.copy()
    for j in (J[f"{side}_elbow"], J[f"{side}_wrist"]):
        out[:, j] = joints[:, s] + turn.apply(joints[:, j] - joints[:, s])
    return out


def _damp_arm(joints: np.ndarray, side: str, factor: float) -> np.ndarray:
    """The arm's motion about its mean pose (elbow and wrist, in the body's facing frame
    relative to the shoulder) scaled by `factor`, bone lengths kept: an arm held stiller."""
    forward, left, up = _body_axes(joints)
    frame = np.stack([forward, left, np.broadcast_to(up, forward.shape)], axis=1)    # (T, 3 axes, 3)
    out = joints.copy()
    parent = J[f"{side}_shoulder"]
    for name in ("elbow", "wrist"):
        joint = J[f"{side}_{name}"]
        offset = joints[:, joint] - joints[:, parent]
        length = np.linalg.norm(offset, axis=-1, keepdims=True)
        local = np.einsum("tij,tj->ti", frame, offset)
        damped = local.mean(axis=0) + factor * (local - local.mean(axis=0))
        world = np.einsum("tij,ti->tj", frame, damped)
        out[:, joint] = out[:, parent] + world * length / np.maximum(np.linalg.norm(world, axis=-1, keepdims=True), 1e-9)
        parent = joint
    return out


def _scale_upper_body(joints: np.ndarray, axis: str, factor: float, recentre: bool = False) -> np.ndarray:
    """The upper body's oscillation about the pelvis scaled by `factor`: its turn against the
    hips about the vertical ("twist"), or its side tilt about the forward axis ("roll");
    recentre: the mean turn or tilt is taken out too (the shoulders face where the hips do)."""
    forward, left, up = _body_axes(joints)
    pelvis = joints[:, J["pelvis"]]
    if axis == "twist":
        yaw = lambda v: np.arctan2(v[:, 0], v[:, 2])
        shoulders = joints[:, J["left_shoulder"]] - joints[:, J["right_shoulder"]]
        hips = joints[:, J["left_hip"]] - joints[:, J["right_hip"]]
        angle = np.angle(np.exp(1j * (yaw(shoulders) - yaw(hips))))      # wrapped to (-π, π]
        extra = (factor - 1.0) * (angle - angle.mean()) - (angle.mean() if recentre else 0.0)
        turn = Rotation.from_rotvec(up[None, :] * extra[:, None])          # about +Y: the shoulders turn left
    else:
        trunk = joints[:, J["neck"]] - pelvis
        angle = np.arctan2((trunk * left).sum(-1), trunk @ up)             # + = tilted to the left
        extra = (factor - 1.0) * (angle - angle.mean()) - (angle.mean() if recentre else 0.0)
        turn = Rotation.from_rotvec(-forward * extra[:, None])             # about −forward: up tips left
    out = joints.copy()
    for j in _subtree("spine1", include_root=True):
        out[:, j] = pelvis + turn.apply(joints[:, j] - pelvis)
    return out


MAX_DROP, MAX_RAISE = 0.15, 0.05      # m the body above the knees may go down / up
RAISE_SMOOTHING_FRAMES = 2.0          # σ of a frame-by-frame rise (frames at 20 fps)
STIFF_MAX_RAISE = 0.12                # m a stiff-legged walk's body may rise over bent planted knees
REACH_SLACK = 0.002                   # m a raised leg stays short of straight
PLANTED_PERCENTILE = 5                # a joint's planted height: this percentile of its heights
KEEP_STEPS_LIMITS = (0.8, 1.25)       # how far _keep_steps may rescale a stride
SHORTFALL_PERCENTILE = 98             # the body goes down as far as the lowered foot needs, but for a few frames
PLANTED_MARGIN = 0.01                 # m above the describer's contact heights a foot still counts as planted
PLANTED_SPEED_MARGIN = 1.2            # × the describer's contact speed under which it does


def _lower_body(joints: np.ndarray, drop: float) -> np.ndarray:
    """Everything above the knees `drop` m lower (negative: higher), the knees by two-bone IK
    between the moved hips and the unmoved ankles (bending the way they bent)."""
    return _shift_body(joints, np.array([0.0, -drop, 0.0])[None, :].repeat(len(joints), 0))


def _reachable(joints: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """`shift` (T, 3) scaled down, frame by frame, to the largest share (of 1, ¾, ½, ¼, 0) that
    keeps both hips within their leg's reach of the unmoved ankles."""
    limits = []
    for side in ("left", "right"):
        hip, knee, ankle = (joints[:, J[f"{side}_{n}"]] for n in ("hip", "knee", "ankle"))
        length = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1) - REACH_SLACK
        limits.append((hip, ankle, np.maximum(length, np.linalg.norm(hip - ankle, axis=-1))))
    scale = np.zeros(len(joints))
    for share in (0.25, 0.5, 0.75, 1.0):
        fits = np.all([np.linalg.norm(hip + share * shift - ankle, axis=-1) <= limit
                       for hip, ankle, limit in limits], axis=0)
        scale = np.where(fits, share, scale)
    return shift * scale[:, None]


def _shift_body(joints: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Everything above the knees moved by `shift` (T, 3), the knees by two-bone IK between
    the moved hips and the unmoved ankles (bending the way they bent)."""
    from smoogpt.motion.gait import two_bone_ik

    forward, _, _ = _body_axes(joints)
    legs = {J[f"{s}_{n}"] for s in ("left", "right") for n in ("knee", "ankle", "foot")}
    out = joints.copy()
    moved = [j for j in range(sk.NUM_JOINTS) if j not in legs]
    out[:, moved] += shift[:, None, :]
    for side in ("left", "right"):
        hip, knee, ankle = J[f"{side}_hip"], J[f"{side}_knee"], J[f"{side}_ankle"]
        thigh = np.linalg.norm(joints[:, knee] - joints[:, hip], axis=-1)
        shin = np.linalg.norm(joints[:, ankle] - joints[:, knee], axis=-1)
        out[:, knee] = two_bone_ik(out[:, hip], joints[:, ankle], joints[:, knee], thigh, shin, forward)
    return out


def _raise_room(joints: np.ndarray, limit: float = MAX_RAISE) -> np.ndarray:
    """(T,) how far (m) the body above the knees can go up in each frame before a leg would
    have to stretch (at most `limit`, never below 0)."""
    room = np.full(len(joints), limit)
    for side in ("left", "right"):
        hip, knee, ankle = (joints[:, J[f"{side}_{n}"]] for n in ("hip", "knee", "ankle"))
        length = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1) - REACH_SLACK
        span = hip - ankle
        horizontal = np.hypot(span[:, 0], span[:, 2])
        # the hip may rise while its distance to the ankle stays within the leg's length
        top = np.sqrt(np.clip(length ** 2 - horizontal ** 2, 0.0, None)) - span[:, 1]
        room = np.minimum(room, top)
    return np.clip(room, 0.0, limit)


def _highest_raise(joints: np.ndarray) -> float:
    """How far (m) the body above the knees can go up, the same in every frame."""
    return float(_raise_room(joints).min())


def _raise_by_frame(joints: np.ndarray, rise: float) -> np.ndarray:
    """Everything above the knees up by `rise` m where the legs reach that far, less where
    they do not (a leg straight at the heel strike), smoothed over RAISE_SMOOTHING_FRAMES;
    the knees by two-bone IK between the raised hips and the unmoved ankles."""
    room = _raise_room(joints, max(rise, MAX_RAISE))
    lift = np.minimum(gaussian_filter1d(np.minimum(room, rise), RAISE_SMOOTHING_FRAMES, mode="nearest"), room)
    shift = np.zeros((len(joints), 3))
    shift[:, 1] = lift
    return _shift_body(joints, shift)


def _flexion_drop(joints: np.ndarray, wanted_change_deg: float, side: str) -> float:
    """The pelvis drop (m) that bends this knee by about `wanted_change_deg` (from the leg's
    geometry: d(hip–ankle distance) = −thigh·shin·sin(bend)/distance · d(bend))."""
    hip, knee, ankle = (joints[:, J[f"{side}_{n}"]] for n in ("hip", "knee", "ankle"))
    thigh, shin = np.linalg.norm(knee - hip, axis=-1), np.linalg.norm(ankle - knee, axis=-1)
    distance = np.linalg.norm(ankle - hip, axis=-1).clip(1e-3)
    bend = np.pi - np.arccos(np.clip(((hip - knee) * (ankle - knee)).sum(-1) / (thigh * shin).clip(1e-9), -1, 1))
    rate = np.median(thigh * shin * np.sin(bend).clip(0.05, None) / distance)      # m per radian
    return float(rate * np.radians(wanted_change_deg))


def _widen_stance(joints: np.ndarray, change: float) -> np.ndarray:
    """Both feet `change`/2 m further out to their side (negative: in), the knees by two-bone
    IK; where a straight leg cannot reach that far the foot comes as close as it reaches (a
    few millimetres higher at a heel strike)."""
    from smoogpt.motion.gait import two_bone_ik

    forward, left, _ = _body_axes(joints)
    out = joints.copy()
    for side, sign in (("left", 1.0), ("right", -1.0)):
        hip, knee, ankle, toe = (J[f"{side}_{n}"] for n in ("hip", "knee", "ankle", "foot"))
        thigh = np.linalg.norm(joints[:, knee] - joints[:, hip], axis=-1)
        shin = np.linalg.norm(joints[:, ankle] - joints[:, knee], axis=-1)
        span = joints[:, ankle] + sign * 0.5 * change * left - joints[:, hip]
        distance = np.linalg.norm(span, axis=-1, keepdims=True)
        target = joints[:, hip] + span * np.minimum(1.0, (thigh + shin - REACH_SLACK)[:, None] / distance.clip(1e-9))
        out[:, toe] = joints[:, toe] + (target - joints[:, ankle])
        out[:, ankle] = target
        out[:, knee] = two_bone_ik(joints[:, hip], target, joints[:, knee], thigh, shin, forward)
    return out


def _lower_swing(joints: np.ndarray, side: str, factor: float) -> np.ndarray:
    """One foot's lift above its planted height scaled by `factor` (< 1: it skims the floor):
    ankle and toe heights are scaled, the foot keeps its length, the knee by two-bone IK.
    A walk's legs are nearly straight, so a foot kept low needs a lower pelvis: the body above
    the knees first goes down as far as the lowered foot is out of reach (at most MAX_DROP),
    bending both knees. A planted foot does not move."""
    from smoogpt.motion.gait import two_bone_ik

    hip, knee, ankle, toe = (J[f"{side}_{n}"] for n in ("hip", "knee", "ankle", "foot"))
    wanted = joints.copy()
    for joint in (ankle, toe):
        planted = np.percentile(joints[:, joint, 1], PLANTED_PERCENTILE)
        lift = np.clip(joints[:, joint, 1] - planted, 0.0, None)
        wanted[:, joint, 1] = joints[:, joint, 1] - (1.0 - factor) * lift
    thigh = np.linalg.norm(joints[:, knee] - joints[:, hip], axis=-1)
    shin = np.linalg.norm(joints[:, ankle] - joints[:, knee], axis=-1)
    short = np.linalg.norm(wanted[:, ankle] - joints[:, hip], axis=-1) - (thigh + shin - REACH_SLACK)
    drop = float(np.clip(np.percentile(short, SHORTFALL_PERCENTILE), 0.0, MAX_DROP))
    out = _lower_body(joints, drop) if drop > 1e-4 else joints.copy()
    forward, _, _ = _body_axes(out)
    foot = np.linalg.norm(joints[:, toe] - joints[:, ankle], axis=-1, keepdims=True)
    span = wanted[:, ankle] - out[:, hip]
    distance = np.linalg.norm(span, axis=-1, keepdims=True)
    reached = out[:, hip] + span * np.minimum(1.0, (thigh + shin - REACH_SLACK)[:, None] / distance.clip(1e-9))
    moved = (wanted[:, ankle] != joints[:, ankle]).any(-1) | (reached != wanted[:, ankle]).any(-1)
    # where the leg cannot reach, the foot stays higher; the toe keeps the foot's length
    out[:, ankle] = np.where(moved[:, None], reached, out[:, ankle])
    out[:, toe] = out[:, ankle] + _unit(wanted[:, toe] - wanted[:, ankle] + 1e-12) * foot
    out[:, knee] = two_bone_ik(out[:, hip], out[:, ankle], out[:, knee], thigh, shin, forward)
    return out


def _stiffen_knee(joints: np.ndarray, side: str, cap_deg: float) -> np.ndarray:
    """A stiff-legged swing: wherever the knee bends more than `cap_deg` and the foot is off
    the floor, the shin turns about the knee to that bend, and the straighter leg swings out
    about the hip (circumduction, as people with stiff knees walk) just far enough to keep
    the ankle as high as it was, so the foot still clears the floor. Planted feet and the
    frames under the cap do not move; bones keep their lengths."""
    hip, knee, ankle, toe = (J[f"{side}_{n}"] for n in ("hip", "knee", "ankle", "foot"))
    forward, left, up = _body_axes(joints)
    outward = left if side == "left" else -left
    thigh_v, shin_v = joints[:, hip] - joints[:, knee], joints[:, ankle] - joints[:, knee]
    flexion = 180.0 - np.degrees(np.arccos(np.clip((_unit(thigh_v) * _unit(shin_v)).sum(-1), -1.0, 1.0)))
    # A foot low enough for the describer's contact test, by its heel or its toes (a toe-off
    # bends the knee with the toes down), is left where it is.
    flat_ankle = np.percentile(joints[:, [J["left_ankle"], J["right_ankle"]], 1], PLANTED_PERCENTILE)
    ground = np.array([1.0, 0.0, 1.0])
    slow = lambda j: np.linalg.norm(np.gradient(joints[:, j] * ground, axis=0), axis=-1) * sk.FPS \
        < PLANTED_SPEED_MARGIN * THRESHOLDS.contact_speed
    planted = (((joints[:, ankle, 1] < flat_ankle + THRESHOLDS.contact_ankle_height + PLANTED_MARGIN) & slow(ankle))
               | ((joints[:, toe, 1] < THRESHOLDS.contact_toe_height + PLANTED_MARGIN) & slow(toe)))
    turn = np.where(planted, 0.0, np.radians(np.clip(flexion - cap_deg, 0.0, None)))
    if not turn.any():
        return joints
    # the shin (and the foot with it) turns away from the thigh, in the leg's plane
    axis = _unit(np.cross(thigh_v, shin_v))
    straighten = Rotation.from_rotvec(axis * turn[:, None])
    out = joints.copy()
    for j in (ankle, toe):
        out[:, j] = joints[:, knee] + straighten.apply(joints[:, j] - joints[:, knee])
    # the leg swings out about the hip until the ankle is back at its height above the hip
    reach = out[:, ankle] - joints[:, hip]
    side_part, up_part = (reach * outward).sum(-1), reach @ up
    radius = np.hypot(side_part, up_part).clip(1e-6)
    wanted = (joints[:, ankle] - joints[:, hip]) @ up
    phase = np.arctan2(up_part, side_part)
    swing_out = np.arcsin(np.clip(wanted / radius, -1.0, 1.0)) - phase
    swing_out = np.where((up_part < wanted) & (turn > 0), swing_out, 0.0)
    swing_out = np.clip(np.nan_to_num(swing_out), 0.0, np.radians(MAX_CIRCUMDUCTION_DEG))
    lift_axis = _unit(np.cross(-up[None, :], outward))                 # turns "down" toward "out"
    circumduct = Rotation.from_rotvec(lift_axis * swing_out[:, None])
    for j in (knee, ankle, toe):
        out[:, j] = joints[:, hip] + circumduct.apply(out[:, j] - joints[:, hip])
    return out


def _keep_steps(joints: np.ndarray, before: MotionStats) -> np.ndarray:
    """A foot kept low touches down earlier by the describer's contact test (low and slow), so
    its steps measure shorter: the stride is scaled back to the step length `before` had (the
    feet's heights and the cadence stay; `smoogpt.motion.gait.scale_stride`)."""
    from smoogpt.motion.gait import scale_stride

    step = lambda s: 0.5 * (s.left_leg.step_length + s.right_leg.step_length)
    now = step(measure(joints.astype(np.float32)))
    if now <= 0 or step(before) <= 0 or abs(step(before) / now - 1.0) < 0.02:
        return joints
    return scale_stride(joints, float(np.clip(step(before) / now, *KEEP_STEPS_LIMITS)))


def _scale_oscillation(joints: np.ndarray, statistic: str, factor: float) -> np.ndarray:
    """The pelvis's bounce (vertical) or sway (across the body) about its smoothed path scaled
    by `factor`, everything above the knees moving with it (`_shift_body`)."""
    from scipy.ndimage import gaussian_filter1d

    _, left, up = _body_axes(joints)
    pelvis = joints[:, J["pelvis"]]
    wobble = pelvis - gaussian_filter1d(pelvis, THRESHOLDS.oscillation_detrend_s * sk.FPS, axis=0, mode="nearest")
    axis = up[None, :] if statistic == "bounce" else left
    along = (wobble * axis).sum(-1, keepdims=True)
    return _shift_body(joints, _reachable(joints, (factor - 1.0) * along * axis))


def move_to_grade(joints: np.ndarray, claim) -> np.ndarray:
    """Joints whose statistic lies in the claim's band (as near as the edit gets in ROUNDS)."""
    out = np.asarray(joints, dtype=np.float64)
    statistic = claim.quantity.split(":", 1)[1]
    side = claim.part.split("_")[0]
    for round_index in range(ROUNDS):
        stats = measure(out.astype(np.float32))
        low, high = _band(claim, stats)
        value = _statistic(claim, stats)
        held_twist = _held_twist(claim, stats)
        if low <= value < high and not held_twist:
            break
        target = _style_target(claim, stats, value)
        if target is None:
            target = _target(low, high, _spread(claim, stats), statistic)
        if statistic == "hunch_deg":
            out = _pitch_subtree(out, "spine3", target - value)
        elif statistic == "head_pitch_deg":
            out = _pitch_subtree(out, "neck", target - value)
        elif statistic in ("elbow_deg", "peak_elbow_deg"):
            out = _turn_elbow(out, side, target - value)
        elif statistic == "knee_flexion_deg":
            drop = _flexion_drop(out, target - value, side)
            if drop < 0 and -drop > _highest_raise(out) + 1e-4:
                # Straightening past what the most stretched frame allows: the body rises
                # frame by frame as far as the legs reach there (the measure is the median
                # bend of the planted foot, which the frames with room carry).
                raised = _raise_by_frame(out, min(-drop, MAX_RAISE))
                if np.abs(raised - out).max() < 1e-4:
                    break           # the legs cannot straighten any further
                out = raised
                continue
            drop = float(np.clip(drop, -_highest_raise(out), MAX_DROP))
            if abs(drop) < 1e-4:
                break               # the legs cannot straighten any further
            out = _lower_body(out, drop)
        elif statistic in ("bounce", "sway") and value > 1e-3:
            out = _scale_oscillation(out, statistic, float(np.clip(target / value, *SWING_FACTOR_LIMITS)))
        elif statistic == "knee_peak_deg":
            if round_index == 0 and value > high:
                # The swing edit leaves planted feet alone, so a knee bent while the foot is
                # down keeps the percentile up: first the body rises frame by frame as far as
                # the legs reach, which straightens the planted knees.
                rise = -_flexion_drop(out, target - value, side)
                if rise > 0:
                    out = _raise_by_frame(out, min(rise, STIFF_MAX_RAISE))
            # each round straightens a little further: the 95th percentile lags the cap
            out = _stiffen_knee(out, side, target - (value - target) * round_index)
        elif statistic in ("clearance", "clearance_ratio") and value > 1e-3:
            lowered = _lower_swing(out, side, float(np.clip(target / value, SWING_FACTOR_LIMITS[0], 1.0)))
            out = _keep_steps(lowered, stats)
        elif statistic == "stance_width":
            widened = _widen_stance(out, target - value)
            if widened is out:
                break
            out = widened
        elif statistic == "speed" and value > 1e-3:
            out = _damp_arm(out, side, float(np.clip(target / value, SWING_FACTOR_LIMITS[0], 1.0)))
        elif statistic in ("twist_range_deg", "roll_range_deg") and value > 1e-3:
            axis = "twist" if statistic == "twist_range_deg" else "roll"
            factor = 1.0 if low <= value < high else float(np.clip(target / value, *SWING_FACTOR_LIMITS))
            out = _scale_upper_body(out, axis, factor, recentre=held_twist)
        elif value > 1e-3:
            out = _scale_swing(out, side, float(np.clip(target / value, *SWING_FACTOR_LIMITS)))
        else:
            break                   # nothing swings: there is no swing to scale
    return out
