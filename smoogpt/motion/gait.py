"""Gait variants of recorded walks: the same walk with shorter strides or a slower tempo.

    slower = change_tempo(joints, rate=0.7)          # plays 0.7× as fast: longer clip, lower cadence
    shorter = scale_stride(joints, factor=0.6)       # steps 0.6× as long, same cadence, feet planted
    variant = gait_variant(joints, stride=0.75, tempo=0.8)
    longer = extend_walk(joints, 300, gait_period(joints, cadence))   # its last cycle repeated

Why: every walk the language model may train on is brisk (Bandai's slow walks, the elderly
takes, are held out), so "moves forward slowly" and "short steps" had almost no motion
behind them and the generator wrote a normal walk for an old man. These variants give the
describer slow, short-stepped walks to describe; the LM trains on those pairs.

`scale_stride` keeps the cadence and shortens each step: the root's forward velocity (in
the body's facing frame) is scaled by `factor`, the upper body moves rigidly with the root,
each ankle's forward offset from the pelvis is scaled by `factor` (so a planted foot stays
planted: the pelvis and the ankle offset shrink together), the foot joint follows its
ankle, and the knee is placed by two-bone IK in the plane of the original bend. Written by
hand because no library edits a stride this way on a 22-joint position skeleton.

`change_tempo` resamples joint positions linearly in time (positions, not rotations: the
features are recomputed from positions, which re-fits the bones). `extend_walk` continues a
walk by its last gait cycle (the period that best repeats the pose relative to the pelvis and
facing), turned and moved to carry on from the last frame, so a walk can be played faster
than it was decoded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.motion.representation import (forward_directions, heading_angle, rotate_about_y,
                                            validate_joints, wrap_angle)

J = sk.JOINT_INDEX
_LEGS = (("left_hip", "left_knee", "left_ankle", "left_foot"),
         ("right_hip", "right_knee", "right_ankle", "right_foot"))
MIN_FACTOR, MAX_FACTOR = 0.3, 2.0


def _check_factor(value: float, what: str) -> float:
    value = float(value)
    if not MIN_FACTOR <= value <= MAX_FACTOR:
        raise InputError(f"{what} must lie in [{MIN_FACTOR}, {MAX_FACTOR}], got {value:g}")
    return value


def change_tempo(joints: np.ndarray, rate: float) -> np.ndarray:
    """(T, 22, 3) → (T', 22, 3) played `rate` times as fast; T' = floor((T-1)/rate) + 1."""
    joints = validate_joints(joints)
    rate = _check_factor(rate, "tempo rate")
    times = np.arange(0.0, len(joints) - 1 + 1e-9, rate)          # sample times in source frames
    low = np.floor(times).astype(int).clip(0, len(joints) - 1)
    high = np.minimum(low + 1, len(joints) - 1)
    weight = (times - low)[:, None, None]
    return (1.0 - weight) * joints[low] + weight * joints[high]


def gait_period(joints: np.ndarray, cadence: float) -> int:
    """Frames of one gait cycle (two steps) at the end of a walk: near 2 × 60 / cadence
    seconds, the shift that best repeats the last frames' pose relative to the pelvis and
    facing (0 when the walk is shorter than two cycles or has no cadence)."""
    joints = validate_joints(joints)
    if cadence <= 0:
        return 0
    guess = 2.0 * 60.0 / cadence * sk.FPS
    low, high = max(4, int(0.75 * guess)), int(np.ceil(1.25 * guess))
    compare = max(2, int(0.25 * guess))                   # frames compared per candidate shift
    if len(joints) < high + compare + 1:
        return 0
    local = _body_local(joints)
    end = local[-compare:]
    errors = [np.mean(np.linalg.norm(local[-compare - p:len(local) - p] - end, axis=-1)) for p in range(low, high + 1)]
    return low + int(np.argmin(errors))


def extend_walk(joints: np.ndarray, frames: int, period: int) -> np.ndarray:
    """(T, 22, 3) → (frames, 22, 3): a walk continued past its end by repeating its last gait
    cycle (`period` frames), each copy turned and moved so that it carries on from where the
    walk ends. Lets a walk be played faster than it was decoded without running out of motion."""
    joints = validate_joints(joints)
    if frames <= len(joints):
        return joints[:frames].copy()
    if not 2 <= period < len(joints):
        raise InputError(f"a gait period of {period} frames cannot extend a {len(joints)}-frame walk")
    out = joints
    while len(out) < frames:
        source = out[-period - 1:]                        # the last cycle, with the frame before it
        heading = heading_angle(forward_directions(out))
        # the turn that takes the cycle's first facing to the walk's last one
        turn = float(wrap_angle(heading[-period - 1] - heading[-1]))
        ground = np.array([1.0, 0.0, 1.0])
        cycle = rotate_about_y(source[1:] - source[0, J["pelvis"]] * ground, turn) + out[-1, J["pelvis"]] * ground
        out = np.concatenate([out, cycle])
    return out[:frames]


def _body_local(joints: np.ndarray) -> np.ndarray:
    """Joints relative to the pelvis's ground point, turned so that each frame faces +Z."""
    rel = joints - joints[:, J["pelvis"]][:, None] * np.array([1.0, 0.0, 1.0])
    return rotate_about_y(rel, heading_angle(forward_directions(joints))[:, None])


def two_bone_ik(hip: np.ndarray, ankle: np.ndarray, knee_ref: np.ndarray, thigh: np.ndarray,
                shin: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Two-bone IK per frame (a leg's knee, or an arm's elbow between shoulder and wrist):
    knee with |knee-hip| = thigh and |ankle-knee| = shin, bent towards the reference knee
    (towards `forward` where the reference limb is straight). All (T, 3) except the (T,)
    lengths."""
    span = ankle - hip
    dist = np.linalg.norm(span, axis=-1)
    dist = np.clip(dist, np.abs(thigh - shin) + 1e-6, thigh + shin - 1e-6)
    axis = span / np.linalg.norm(span, axis=-1, keepdims=True).clip(1e-9)
    bend = knee_ref - hip
    bend = bend - (bend * axis).sum(-1, keepdims=True) * axis       # part of the bend off the hip→ankle line
    bend_norm = np.linalg.norm(bend, axis=-1, keepdims=True)
    fallback = forward - (forward * axis).sum(-1, keepdims=True) * axis
    fallback = fallback / np.linalg.norm(fallback, axis=-1, keepdims=True).clip(1e-9)
    bend = np.where(bend_norm > 1e-6, bend / bend_norm.clip(1e-9), fallback)
    along = (thigh ** 2 - shin ** 2 + dist ** 2) / (2.0 * dist)
    across = np.sqrt(np.clip(thigh ** 2 - along ** 2, 0.0, None))
    return hip + along[:, None] * axis + across[:, None] * bend


def scale_stride(joints: np.ndarray, factor: float) -> np.ndarray:
    """(T, 22, 3) → (T, 22, 3) with every step `factor` times as long at the same cadence."""
    joints = validate_joints(joints)
    factor = _check_factor(factor, "stride factor")
    if factor == 1.0:
        return joints.copy()
    forward = forward_directions(joints)                            # (T, 3) unit, horizontal
    pelvis = joints[:, J["pelvis"]] * np.array([1.0, 0.0, 1.0])
    velocity = np.diff(pelvis, axis=0)
    ahead = (velocity * forward[1:]).sum(-1, keepdims=True) * forward[1:]
    new_velocity = velocity - (1.0 - factor) * ahead
    new_pelvis = pelvis[:1] + np.concatenate([np.zeros((1, 3)), np.cumsum(new_velocity, axis=0)])
    shift = new_pelvis - pelvis                                     # (T, 3) horizontal
    out = joints + shift[:, None]
    for hip_name, knee_name, ankle_name, foot_name in _LEGS:
        hip, knee, ankle, foot = J[hip_name], J[knee_name], J[ankle_name], J[foot_name]
        offset = (joints[:, ankle] - joints[:, J["pelvis"]]) * np.array([1.0, 0.0, 1.0])
        ahead_offset = (offset * forward).sum(-1, keepdims=True) * forward
        new_ankle = joints[:, ankle] + shift - (1.0 - factor) * ahead_offset
        out[:, ankle] = new_ankle
        out[:, foot] = new_ankle + (joints[:, foot] - joints[:, ankle])
        thigh = np.linalg.norm(joints[:, knee] - joints[:, hip], axis=-1)
        shin = np.linalg.norm(joints[:, ankle] - joints[:, knee], axis=-1)
        out[:, knee] = two_bone_ik(out[:, hip], new_ankle, joints[:, knee] + shift, thigh, shin, forward)
    return out


def gait_variant(joints: np.ndarray, stride: float = 1.0, tempo: float = 1.0) -> np.ndarray:
    """Stride scaled first (on the recorded cadence), then the tempo changed."""
    out = scale_stride(joints, stride)
    return change_tempo(out, tempo) if float(tempo) != 1.0 else out


def plant_feet(fitted: np.ndarray, reference: np.ndarray, smoothing_frames: float = 1.5) -> np.ndarray:
    """`fitted` (T, 22, 3), a motion refitted with other bone lengths, with each foot put back
    where `reference` has it while `reference` has that foot on the ground (the describer's
    contacts): the ankle at the reference ankle (as far as the fitted leg reaches), the knee
    by two-bone IK bending as before, the foot bone along the reference foot. Every bone keeps
    its fitted length. Why: fitting decoded joints to one rigid skeleton moves the feet by
    about 2 cm (the errors add up along pelvis → hip → knee → ankle), enough to push a planted
    foot through the floor or lift it off, so a walk read as a run (shipped pipeline: contact
    share 0.52 → 0.39 on one walk, flight share 0 → 0.13)."""
    from scipy.ndimage import gaussian_filter1d

    from smoogpt.motion.kinematics import foot_contacts

    fitted = validate_joints(fitted).astype(np.float64)
    reference = validate_joints(reference).astype(np.float64)
    if fitted.shape != reference.shape:
        raise InputError(f"fitted {fitted.shape} and reference {reference.shape} differ in shape")
    contacts = foot_contacts(reference)
    forward = forward_directions(fitted)
    out = fitted.copy()
    for side, (hip, knee, ankle, toe) in zip(("left", "right"), _LEGS):
        h, k, a, t = J[hip], J[knee], J[ankle], J[toe]
        weight = gaussian_filter1d(contacts[side].astype(np.float64), smoothing_frames, mode="nearest")
        weight = np.clip(weight * (contacts[side] | (weight > 0.05)), 0.0, 1.0)[:, None]
        if not weight.any():
            continue
        thigh = np.linalg.norm(fitted[:, k] - fitted[:, h], axis=-1)
        shin = np.linalg.norm(fitted[:, a] - fitted[:, k], axis=-1)
        foot = np.linalg.norm(fitted[:, t] - fitted[:, a], axis=-1, keepdims=True)
        target = fitted[:, a] + weight * (reference[:, a] - fitted[:, a])
        out[:, k] = two_bone_ik(fitted[:, h], target, fitted[:, k], thigh, shin, forward)
        reach = target - out[:, k]
        out[:, a] = out[:, k] + reach / np.linalg.norm(reach, axis=-1, keepdims=True).clip(1e-9) * shin[:, None]
        fitted_dir = fitted[:, t] - fitted[:, a]
        reference_dir = reference[:, t] - reference[:, a]
        unit = lambda v: v / np.linalg.norm(v, axis=-1, keepdims=True).clip(1e-9)
        direction = unit((1.0 - weight) * unit(fitted_dir) + weight * unit(reference_dir))
        out[:, t] = out[:, a] + direction * foot
    return out.astype(np.float32)


# Foot holding: a generated foot that is on the floor may creep, never slide. The metric that
# judges it (smoogpt.eval.metrics.fs_ratio) counts a toe within 5 cm of the floor moving faster
# than 0.5 m/s; the hold keeps a low toe under CREEP_SPEED_MPS with margin on both.
HOLD_HEIGHT_M = 0.06            # a toe this close to the clip's floor is on the ground
CREEP_SPEED_MPS = 0.2           # the fastest a toe on the ground is let move
MAX_HOLD_OFFSET_M = 0.25        # the furthest a held foot is kept from where the motion put it
RELEASE_PER_FRAME = 0.7         # in the air, the held offset shrinks by this factor per frame
LANDED_SPEED_MPS = 0.5          # a toe on the floor slower than this has landed (is planted)
LIFTED_SPEED_MPS = 0.8          # ... and faster than this it has left on a low swing


@dataclass(frozen=True)
class FootHold:
    """What `hold_sliding_feet` changed: per foot, the frames moved and the largest offset."""

    held_frames: dict[str, int]
    max_offset_m: dict[str, float]

    def to_json(self) -> dict:
        return {"held_frames": dict(self.held_frames),
                "max_offset_m": {k: round(v, 4) for k, v in self.max_offset_m.items()}}


def _held_offsets(toe: np.ndarray, low: np.ndarray, fps: float) -> np.ndarray:
    """(T, 3) horizontal offsets that keep a toe's ground steps under the creep speed: on each
    low → low step the toe moves as the motion moves it, cut to the creep speed (the rest
    becomes an offset, and what a slower step leaves of the creep speed takes it back); in
    the air the offset eases back by RELEASE_PER_FRAME a frame."""
    creep = CREEP_SPEED_MPS / float(fps)
    landed = LANDED_SPEED_MPS / float(fps)
    lifted = LIFTED_SPEED_MPS / float(fps)
    offsets = np.zeros_like(toe)
    held = toe[0].copy()
    planted = False
    for t in range(1, len(toe)):
        step = toe[t] - toe[t - 1]
        step[1] = 0.0
        length = float(np.linalg.norm(step))
        # a foot coming down low and fast is still swinging (a real walk's toe skims the floor
        # before it lands); it is planted from the first slow step on until it leaves the floor
        planted = bool(low[t] and low[t - 1] and (planted or length < landed) and length < lifted)
        if planted:
            if length > creep:
                step *= creep / length
            held = held + step
            held[1] = toe[t, 1]
            offset = held - toe[t]
            # what the creep speed leaves of this step takes the offset back towards zero
            spare, norm = creep - min(length, creep), float(np.linalg.norm(offset))
            if spare > 0.0 and norm > 0.0:
                offset = offset * max(0.0, 1.0 - spare / norm)
        else:
            offset = offsets[t - 1] * RELEASE_PER_FRAME
        norm = float(np.linalg.norm(offset))
        if norm > MAX_HOLD_OFFSET_M:
            offset *= MAX_HOLD_OFFSET_M / norm
        offsets[t] = offset
        held = toe[t] + offset
    return offsets


def hold_sliding_feet(joints: np.ndarray, fps: float = sk.FPS) -> tuple[np.ndarray, FootHold]:
    """(T, 22, 3) joints → (joints with every sliding foot held on the floor, FootHold).

    Only what slides is changed: a foot whose toe is on the floor (within HOLD_HEIGHT_M of
    the clip's lowest toe) and moves over the floor faster than CREEP_SPEED_MPS is held back
    to that speed; the ankle moves with the toe, the knee is placed by two-bone IK between the
    hip (unmoved) and the ankle, each bone keeps its length, and in the air the foot eases back
    to where the motion has it. A foot that does not slide, and every joint above the legs,
    stays exactly where it was. Why: decoded part tokens carry the root and the feet in
    different streams, so a generated foot skates where the real take's foot stood (bench all,
    open contents: box 7.5x, jump 11x its real takes' foot skating)."""
    joints = validate_joints(joints)
    out = joints.astype(np.float64).copy()
    toes = [J[leg[3]] for leg in _LEGS]
    floor = float(joints[:, toes, 1].min())
    held_frames, max_offsets = {}, {}
    for side, (hip, knee, ankle, toe) in zip(("left", "right"), _LEGS):
        h, k, a, t = J[hip], J[knee], J[ankle], J[toe]
        low = joints[:, t, 1] - floor < HOLD_HEIGHT_M
        offsets = _held_offsets(joints[:, t].astype(np.float64), low, fps)
        moved = np.linalg.norm(offsets, axis=-1) > 1e-6
        held_frames[side] = int(moved.sum())
        max_offsets[side] = float(np.linalg.norm(offsets, axis=-1).max()) if len(offsets) else 0.0
        if not moved.any():
            continue
        source = joints.astype(np.float64)
        thigh = np.linalg.norm(source[:, k] - source[:, h], axis=-1)
        shin = np.linalg.norm(source[:, a] - source[:, k], axis=-1)
        target = source[:, a] + offsets
        knee_at = two_bone_ik(source[:, h], target, source[:, k], thigh, shin, forward_directions(joints))
        reach = target - knee_at
        ankle_at = knee_at + reach / np.linalg.norm(reach, axis=-1, keepdims=True).clip(1e-9) * shin[:, None]
        foot = source[:, t] - source[:, a]
        out[moved, k] = knee_at[moved]
        out[moved, a] = ankle_at[moved]
        out[moved, t] = ankle_at[moved] + foot[moved]
    return out.astype(joints.dtype), FootHold(held_frames, max_offsets)


FLOOR_TOLERANCE_M = 0.03        # a foot or hand may sink this far below the floor before it is lifted
_LIMBS = _LEGS + (("left_shoulder", "left_elbow", "left_wrist", None),
                  ("right_shoulder", "right_elbow", "right_wrist", None))


def lift_limbs_to_floor(joints: np.ndarray, floor: float = 0.0) -> tuple[np.ndarray, int]:
    """(T, 22, 3) joints → (joints with no ankle, toe or wrist more than FLOOR_TOLERANCE_M
    below `floor`, frames changed). A sunken limb is bent instead: its end is raised by what
    it sank (eased over neighbouring frames), the knee or elbow is placed by two-bone IK from
    the unmoved hip or shoulder, and every bone keeps its length. Why: a decoded body whose
    hip and thigh stretch (seen: 0.07-0.28 m for one hip bone while a body lay down) is fitted
    to one rigid skeleton with a leg and a hand through the floor, and the floor, the lowest
    point of the clip, then lifted the whole lying body 0.3 m into the air."""
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    joints = validate_joints(joints)
    out = joints.astype(np.float64).copy()
    changed = np.zeros(len(joints), bool)
    up = np.array([0.0, 1.0, 0.0])
    for root, middle, end, tip in _LIMBS:
        r, m, e = J[root], J[middle], J[end]
        lowest = out[:, e, 1] if tip is None else np.minimum(out[:, e, 1], out[:, J[tip], 1])
        sunk = np.clip(float(floor) - FLOOR_TOLERANCE_M - lowest, 0.0, None)
        if not (sunk > 0).any():
            continue
        lift = gaussian_filter1d(maximum_filter1d(sunk, 3, mode="nearest"), 1.0, mode="nearest")
        lift = np.maximum(lift, sunk)                                  # every sunken frame fully out
        moved = lift > 1e-4
        source = out.copy()
        upper = np.linalg.norm(source[:, m] - source[:, r], axis=-1)
        lower = np.linalg.norm(source[:, e] - source[:, m], axis=-1)
        target = source[:, e] + lift[:, None] * up
        middle_at = two_bone_ik(source[:, r], target, source[:, m], upper, lower, forward_directions(joints))
        reach = target - middle_at
        end_at = middle_at + reach / np.linalg.norm(reach, axis=-1, keepdims=True).clip(1e-9) * lower[:, None]
        out[moved, m] = middle_at[moved]
        out[moved, e] = end_at[moved]
        if tip is not None:
            out[moved, J[tip]] = end_at[moved] + (source[moved, J[tip]] - source[moved, e])
        changed |= moved
    return out.astype(joints.dtype), int(changed.sum())
