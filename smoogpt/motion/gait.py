"""Gait variants of recorded walks: the same walk with shorter strides or a slower tempo.

    slower = change_tempo(joints, rate=0.7)          # plays 0.7× as fast: longer clip, lower cadence
    shorter = scale_stride(joints, factor=0.6)       # steps 0.6× as long, same cadence, feet planted
    variant = gait_variant(joints, stride=0.75, tempo=0.8)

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
features are recomputed from positions, which re-fits the bones).
"""

from __future__ import annotations

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.motion.representation import forward_directions, validate_joints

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
