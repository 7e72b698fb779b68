"""HumanML3D motion representation: joint positions ↔ 263-d features, and normalisation.

    features = features_from_joints(joints)      # (T, 22, 3) metres, Y up → (T-1, 263)
    joints = joints_from_features(features)      # (T, 263) → (T, 22, 3)

`features_from_joints` follows HumanML3D's recipe (retarget to its uniform skeleton, put
on the floor, move to the origin, face +Z at frame 0, then root rotation velocity, root
linear velocity in the root frame, root height, root-relative positions, 6-D joint
rotations by inverse kinematics, joint velocities, foot contacts), so features made here
can be mixed with HumanML3D's. `joints_from_features` is HumanML3D's recovery from the
root-relative positions.

Facing estimate: the body's forward direction at frame t is up × (right hip − left hip +
right shoulder − left shoulder), normalised, then Gaussian-smoothed over time with
σ = `HEADING_SMOOTHING_FRAMES` (HumanML3D's σ of 20 frames). Unlike HumanML3D we use the
smoothed estimate at frame 0 as well (HumanML3D forces an identity root rotation at frame
0, which makes its clip 012314 jump 12° between frames 0 and 1). Heading-invariant
quantities (heights, radial distances, speeds, contacts) do not depend on this choice;
the X/Z split of root-frame vectors and the rotation channels do.

Rotations about the vertical axis are written by hand as angle arithmetic (cos/sin about
Y): they are a one-parameter group, and the HumanML3D format stores them as half-angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from smoogpt import skeleton as sk
from smoogpt.errors import MotionFileError

HEADING_SMOOTHING_FRAMES = 20.0
_UP = np.array([0.0, 1.0, 0.0])


# --- rotations about the vertical axis ------------------------------------------------
def rotate_about_y(vectors: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Rotate (..., 3) vectors by `angle` radians about +Y (right-handed: +Z turns to +X).

    `angle` broadcasts against vectors[..., 0].
    """
    angle = np.asarray(angle, dtype=np.float64)
    cos, sin = np.cos(angle), np.sin(angle)
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    return np.stack([x * cos + z * sin, y, -x * sin + z * cos], axis=-1)


def heading_angle(forward: np.ndarray) -> np.ndarray:
    """Angle (radians) of the rotation about +Y that takes horizontal `forward` (..., 3) to +Z."""
    return -np.arctan2(forward[..., 0], forward[..., 2])


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap radians into (-π, π]."""
    return np.pi - np.mod(np.pi - angle, 2 * np.pi)


def forward_directions(joints: np.ndarray, smooth: bool = True) -> np.ndarray:
    """Unit horizontal facing direction per frame from hips and shoulders: (T, 22, 3) → (T, 3)."""
    f = sk.FACE_JOINTS
    across = (joints[:, f["r_hip"]] - joints[:, f["l_hip"]]) + (joints[:, f["r_shoulder"]] - joints[:, f["l_shoulder"]])
    across = across / np.linalg.norm(across, axis=-1, keepdims=True).clip(1e-8)
    forward = np.cross(_UP, across)
    if smooth and len(forward) > 1:
        forward = gaussian_filter1d(forward, HEADING_SMOOTHING_FRAMES, axis=0, mode="nearest")
    forward[:, 1] = 0.0
    return forward / np.linalg.norm(forward, axis=-1, keepdims=True).clip(1e-8)


def facing_yaw(joints: np.ndarray, smoothing_frames: float = 3.0) -> np.ndarray:
    """(T,) unwrapped facing yaw, radians, + = to the body's left (+Z turning towards +X),
    from hips and shoulders smoothed over `smoothing_frames` only: the features' heading
    (σ = HEADING_SMOOTHING_FRAMES, as HumanML3D's) averages a spin's facings to nothing."""
    facing = forward_directions(joints, smooth=False)
    if smoothing_frames > 0 and len(facing) > 1:
        facing = gaussian_filter1d(facing, smoothing_frames, axis=0, mode="nearest")
    return np.unwrap(np.arctan2(facing[:, 0], facing[:, 2]))


# --- skeleton canonicalisation ----------------------------------------------------------
def validate_joints(joints: np.ndarray, min_frames: int = 2) -> np.ndarray:
    """Check a (T, 22, 3) joint array and return it as float64; MotionFileError otherwise."""
    joints = np.asarray(joints)
    if joints.ndim != 3 or joints.shape[1:] != (sk.NUM_JOINTS, 3):
        raise MotionFileError(f"expected joints of shape (T, {sk.NUM_JOINTS}, 3), got {joints.shape}")
    if len(joints) < min_frames:
        raise MotionFileError(f"a motion needs at least {min_frames} frames, got {len(joints)}")
    if not np.issubdtype(joints.dtype, np.number) or not np.isfinite(joints).all():
        raise MotionFileError("joint positions contain NaN, infinity or non-numeric values")
    return joints.astype(np.float64)


def uniform_skeleton(joints: np.ndarray) -> np.ndarray:
    """Retarget (T, 22, 3) joints to HumanML3D's target bone lengths, keeping bone directions.

    The root trajectory is scaled by the ratio of leg lengths (right hip→knee→ankle), as
    HumanML3D does, so translation and body size stay in proportion. Rebuilding each bone
    along its direction equals HumanML3D's IK→FK retargeting in positions.
    """
    joints = np.asarray(joints, dtype=np.float64)
    bone = joints[:, 1:] - joints[:, list(sk.PARENTS[1:])]
    length = np.linalg.norm(bone, axis=-1)                      # (T, 21)
    source_leg = np.median(length[:, 4] + length[:, 7])          # joints 5 and 8 (bones 4, 7)
    target_leg = sk.BONE_LENGTHS[5] + sk.BONE_LENGTHS[8]
    scale = target_leg / max(source_leg, 1e-8)
    out = np.empty_like(joints)
    out[:, 0] = joints[:, 0] * scale
    direction = bone / length[..., None].clip(1e-8)
    for j in range(1, sk.NUM_JOINTS):  # PARENTS is topologically ordered
        out[:, j] = out[:, sk.PARENTS[j]] + direction[:, j - 1] * sk.BONE_LENGTHS[j]
    return out


def canonicalize(joints: np.ndarray) -> np.ndarray:
    """Retarget, put on the floor, move the root to the XZ origin and face +Z at frame 0."""
    positions = uniform_skeleton(validate_joints(joints, min_frames=1))
    positions[..., 1] -= positions[..., 1].min()
    positions -= positions[0, 0] * np.array([1.0, 0.0, 1.0])
    angle0 = heading_angle(forward_directions(positions[:1], smooth=False)[0])
    return rotate_about_y(positions, angle0)


def foot_contacts(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """HumanML3D foot contacts: squared per-frame displacement under the threshold.

    positions (T, 22, 3) → left (T-1, 2), right (T-1, 2) as float (ankle, foot).
    """
    step = np.diff(positions, axis=0)
    speed2 = (step ** 2).sum(-1)
    threshold = sk.FOOT_CONTACT_VELOCITY_THRESHOLD
    left = (speed2[:, list(sk.FOOT_JOINTS_LEFT)] < threshold).astype(np.float64)
    right = (speed2[:, list(sk.FOOT_JOINTS_RIGHT)] < threshold).astype(np.float64)
    return left, right


def _shortest_arc(u: np.ndarray, v: np.ndarray) -> Rotation:
    """Rotations taking unit vectors u (T, 3) to unit vectors v (T, 3); scipy has no batched form."""
    axis = np.cross(u, v)
    sin = np.linalg.norm(axis, axis=-1)
    cos = (u * v).sum(-1)
    angle = np.arctan2(sin, cos)
    # Antiparallel bones: any axis perpendicular to u works; pick one deterministically.
    fallback = np.cross(u, np.where(np.abs(u[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    axis = np.where(sin[:, None] > 1e-9, axis, fallback)
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True).clip(1e-12)
    return Rotation.from_rotvec(axis * angle[:, None])


def local_rotations(positions: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """HumanML3D-style inverse kinematics: (T, 22, 3), heading (T,) → rotation matrices (T, 22, 3, 3).

    Joint 0 holds the root rotation (about Y by `heading`); joint j holds the rotation of its
    bone relative to the accumulated rotation of its chain, so that forward kinematics with
    REST_DIRECTIONS × BONE_LENGTHS reproduces the positions.
    """
    num_frames = len(positions)
    root = Rotation.from_rotvec(np.outer(heading, _UP))
    local = [None] * sk.NUM_JOINTS
    local[0] = root
    for chain in sk.KINEMATIC_CHAINS:
        accumulated = root
        for parent, child in zip(chain[:-1], chain[1:]):
            bone = positions[:, child] - positions[:, parent]
            bone /= np.linalg.norm(bone, axis=-1, keepdims=True).clip(1e-8)
            rest = np.repeat(sk.REST_DIRECTIONS[child][None], num_frames, axis=0)
            world = _shortest_arc(rest, bone)
            local[child] = accumulated.inv() * world
            accumulated = world
    return np.stack([r.as_matrix() for r in local], axis=1)


# --- features ↔ joints ----------------------------------------------------------------
def features_from_joints(joints: np.ndarray) -> np.ndarray:
    """Joint positions (T, 22, 3) in metres, Y up, SMPL order → HumanML3D features (T-1, 263) float32."""
    positions = canonicalize(validate_joints(joints, min_frames=2))
    left_contact, right_contact = foot_contacts(positions)

    heading = heading_angle(forward_directions(positions))                # (T,)
    root_velocity = rotate_about_y(np.diff(positions[:, 0], axis=0), heading[1:])
    rot_velocity = wrap_angle(np.diff(heading)) / 2.0                     # HumanML3D stores half-angles

    relative = positions.copy()
    relative[..., [0, 2]] -= positions[:, :1, [0, 2]]
    relative = rotate_about_y(relative, heading[:, None])
    joint_velocity = rotate_about_y(np.diff(positions, axis=0), heading[:-1, None])
    rotations = local_rotations(positions, heading)
    rot6d = np.concatenate([rotations[..., 0], rotations[..., 1]], axis=-1)  # first two columns

    n = len(positions) - 1
    features = np.concatenate([
        rot_velocity[:, None],
        root_velocity[:, [0, 2]],
        relative[:-1, 0, 1:2],
        relative[:-1, 1:].reshape(n, -1),
        rot6d[:-1, 1:].reshape(n, -1),
        joint_velocity.reshape(n, -1),
        left_contact, right_contact,
    ], axis=-1)
    assert features.shape[1] == sk.FEATURE_DIM
    return features.astype(np.float32)


def validate_features(features: np.ndarray) -> np.ndarray:
    """Check a (T, 263) feature array and return it as float64; MotionFileError otherwise."""
    features = np.asarray(features)
    if features.ndim != 2 or features.shape[1] != sk.FEATURE_DIM:
        raise MotionFileError(f"expected features of shape (T, {sk.FEATURE_DIM}), got {features.shape}")
    if len(features) < 1:
        raise MotionFileError("a motion needs at least one frame")
    if not np.issubdtype(features.dtype, np.number) or not np.isfinite(features).all():
        raise MotionFileError("features contain NaN, infinity or non-numeric values")
    return features.astype(np.float64)


def root_trajectory(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Recover the heading angle (T,) and root position (T, 3) from features (T, 263)."""
    rot_velocity = features[:, 0]
    half_angle = np.concatenate([[0.0], np.cumsum(rot_velocity[:-1])])
    heading = 2.0 * half_angle
    step = np.zeros((len(features), 3))
    step[1:, [0, 2]] = features[:-1, 1:3]
    step = rotate_about_y(step, -heading)
    position = np.cumsum(step, axis=0)
    position[:, 1] = features[:, 3]
    return heading, position


def joints_from_features(features: np.ndarray) -> np.ndarray:
    """HumanML3D features (T, 263) → joint positions (T, 22, 3) float32, from root-relative positions."""
    features = validate_features(features)
    heading, root = root_trajectory(features)
    relative = features[:, sk.RIC_START:sk.ROT_START].reshape(len(features), sk.NUM_JOINTS - 1, 3)
    world = rotate_about_y(relative, -heading[:, None])
    world[..., 0] += root[:, None, 0]
    world[..., 2] += root[:, None, 2]
    return np.concatenate([root[:, None], world], axis=1).astype(np.float32)


def mirror_joints(joints: np.ndarray) -> np.ndarray:
    """Mirror a motion left↔right: negate X and swap left/right joints. (T, 22, 3) → (T, 22, 3)."""
    mirrored = np.asarray(joints)[:, list(sk.MIRROR_JOINTS)].copy()
    mirrored[..., 0] *= -1
    return mirrored


# --- normalisation ----------------------------------------------------------------------
@dataclass(frozen=True)
class Normalizer:
    """Per-feature mean/std of a dataset: normalize(x) = (x - mean) / std, shape (263,) each."""

    mean: np.ndarray
    std: np.ndarray

    # Near-constant features keep at least this share of their group's mean std, so they are
    # not blown up into noise.
    MIN_STD_SHARE = 0.05

    @classmethod
    def fit(cls, features: np.ndarray) -> "Normalizer":
        """Fit on stacked features (N, 263)."""
        features = np.asarray(features, dtype=np.float64)
        mean = features.mean(0)
        std = features.std(0)
        for group in sk.FEATURE_GROUPS.values():
            floor = cls.MIN_STD_SHARE * std[group].mean() + 1e-6
            std[group] = np.maximum(std[group], floor)
        return cls(mean.astype(np.float32), std.astype(np.float32))

    def normalize(self, features):
        return (features - self.mean) / self.std

    def denormalize(self, features):
        return features * self.std + self.mean

    def save(self, directory: str | Path) -> None:
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        np.save(directory / "mean.npy", self.mean)
        np.save(directory / "std.npy", self.std)

    @classmethod
    def load(cls, directory: str | Path) -> "Normalizer":
        directory = Path(directory)
        mean = np.load(directory / "mean.npy", allow_pickle=False)
        std = np.load(directory / "std.npy", allow_pickle=False)
        if mean.shape != (sk.FEATURE_DIM,) or std.shape != (sk.FEATURE_DIM,):
            raise MotionFileError(f"normaliser in {directory} has shapes {mean.shape}, {std.shape}")
        return cls(mean.astype(np.float32), std.astype(np.float32))
