"""Retarget a skeleton (BVH, or any format as a `LocalMotion`) to our 22 SMPL joints:
positions in metres, Y up, at 20 fps.

    joints = load_motion_joints("take.bvh")              # (T, 22, 3)
    joints = bvh_to_smpl_joints(read_bvh(text), target_fps=20)
    joints, report = retarget_local(local_motion)        # ASF/AMC, DeepMimic, exp-map readers

Every reader of `smoogpt.motion` ends in `retarget_local` (steps 1–4 below, done once):
`resample_channels`, `pick_smpl_joints`, `canonical_joints`.

Steps:
1. Resample the local channels in time (30, 60, 24... fps → FPS): linear interpolation
   for translations, Slerp for each joint's local rotation; then forward kinematics, so
   every bone keeps its exact length (interpolating positions would shorten bones).
2. Pick each SMPL joint from the source joints by name, with a naming scheme found
   automatically (`SCHEMES`: SMPL names and their variants, Bandai Namco, Mixamo, CMU
   as converted by cgspeed, Character Creator / iClone, Poser / DAZ, Acclaim ASF bone
   names, DeepMimic's humanoid). Where a source skeleton has no joint at an SMPL joint's
   place, the joint is put on the segment between two source joints (`_Lerp`).
3. Axes: Y up is the BVH convention, but files exported Z-up (or otherwise) are
   recognised from the motion itself (the axis along which the head stands above the
   ankles) and turned Y up. Handedness: with the named left joints at the performer's
   left, (left hip − right hip, ankle → knee, the foot's forward direction) must form a
   right-handed triple, as in SMPL/HumanML3D (left at +X when facing +Z); a mirrored
   (left-handed) file fails this and is mirrored back in X. The motion is otherwise left where and as
   it is: it faces the way the performer faces and keeps the file's floor.
4. Scale: units are unknown (cm, m, inches, arbitrary), so the body is scaled as a
   whole, translation included, to make the mean hip→knee→ankle length equal to the SMPL
   leg length from BONE_LENGTHS. Performers of any height come out with SMPL legs.
"""

from __future__ import annotations

import logging
import os
import re
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from smoogpt import skeleton as sk
from smoogpt.errors import InputError, MotionFileError, UnknownSkeletonError
from smoogpt.motion.bvh import BVHMotion, forward_kinematics, read_bvh

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class _Lerp:
    """A point on the segment from source joint `a` (t = 0) to source joint `b` (t = 1)."""

    a: str
    b: str
    t: float


# Where SMPL's spine2 sits between spine1 and spine3, as a fraction of the way: skeletons
# with two spine joints between pelvis and chest get a spine2 with SMPL's proportions.
_SPINE2_T = sk.BONE_LENGTHS[sk.JOINT_INDEX["spine2"]] / (
    sk.BONE_LENGTHS[sk.JOINT_INDEX["spine2"]] + sk.BONE_LENGTHS[sk.JOINT_INDEX["spine3"]])
# Where SMPL's collar sits between spine3 and the shoulder.
_COLLAR_T = sk.BONE_LENGTHS[sk.JOINT_INDEX["left_collar"]] / (
    sk.BONE_LENGTHS[sk.JOINT_INDEX["left_collar"]] + sk.BONE_LENGTHS[sk.JOINT_INDEX["left_shoulder"]])

_Source = str | _Lerp


def _sided(table: dict[str, _Source]) -> dict[str, _Source]:
    """Complete a table given for the left side and the centre with the right side:
    "{Side}", "{side}" and "{S}" in a source name spell the side "Left", "left" and "L"."""
    out: dict[str, _Source] = {}
    for target, source in table.items():
        if "{" not in target:
            out[target] = source
            continue
        for side in ("left", "right"):
            key = target.format(S=side)
            if isinstance(source, _Lerp):
                out[key] = _Lerp(_side(source.a, side), _side(source.b, side), source.t)
            else:
                out[key] = _side(source, side)
    return out


def _side(name: str, side: str) -> str:
    spellings = {"{Side}": ("Left", "Right"), "{side}": ("left", "right"), "{S}": ("L", "R"), "{s}": ("l", "r")}
    for marker, (left, right) in spellings.items():
        name = name.replace(marker, left if side == "left" else right)
    return name


# Each scheme maps every SMPL joint to a source joint name (alternatives split by "|")
# or to a point between two source joints. Names are compared after `normalize_name`.
SCHEMES: dict[str, dict[str, _Source]] = {
    "smpl": _sided({
        "pelvis": "pelvis", "spine1": "spine1", "spine2": "spine2", "spine3": "spine3",
        "neck": "neck", "head": "head",
        "{S}_hip": "{side}_hip|{S}_Hip", "{S}_knee": "{side}_knee|{S}_Knee",
        "{S}_ankle": "{side}_ankle|{S}_Ankle", "{S}_foot": "{side}_foot|{S}_Foot",
        "{S}_collar": "{side}_collar|{S}_Collar", "{S}_shoulder": "{side}_shoulder|{S}_Shoulder",
        "{S}_elbow": "{side}_elbow|{S}_Elbow", "{S}_wrist": "{side}_wrist|{S}_Wrist",
    }),
    "bandai": _sided({
        "pelvis": "Hips", "spine1": "Spine", "spine2": _Lerp("Spine", "Chest", _SPINE2_T), "spine3": "Chest",
        "neck": "Neck", "head": "Head",
        "{S}_hip": "UpperLeg_{S}", "{S}_knee": "LowerLeg_{S}", "{S}_ankle": "Foot_{S}", "{S}_foot": "Toes_{S}",
        "{S}_collar": "Shoulder_{S}", "{S}_shoulder": "UpperArm_{S}", "{S}_elbow": "LowerArm_{S}",
        "{S}_wrist": "Hand_{S}",
    }),
    "mixamo": _sided({
        "pelvis": "Hips", "spine1": "Spine", "spine2": "Spine1", "spine3": "Spine2", "neck": "Neck", "head": "Head",
        "{S}_hip": "{Side}UpLeg", "{S}_knee": "{Side}Leg", "{S}_ankle": "{Side}Foot", "{S}_foot": "{Side}ToeBase",
        "{S}_collar": "{Side}Shoulder", "{S}_shoulder": "{Side}Arm", "{S}_elbow": "{Side}ForeArm",
        "{S}_wrist": "{Side}Hand",
    }),
    # cgspeed's CMU conversion: LowerBack sits on Hips, Neck and {Side}Shoulder on Spine1,
    # so those joints would give zero-length SMPL bones; Neck1 is the neck's base, and
    # the collar goes between the clavicle's start and the shoulder.
    "cmu": _sided({
        "pelvis": "Hips", "spine1": "Spine", "spine2": _Lerp("Spine", "Spine1", _SPINE2_T), "spine3": "Spine1",
        "neck": "Neck1", "head": "Head",
        "{S}_hip": "{Side}UpLeg", "{S}_knee": "{Side}Leg", "{S}_ankle": "{Side}Foot", "{S}_foot": "{Side}ToeBase",
        "{S}_collar": _Lerp("{Side}Shoulder", "{Side}Arm", _COLLAR_T), "{S}_shoulder": "{Side}Arm",
        "{S}_elbow": "{Side}ForeArm", "{S}_wrist": "{Side}Hand",
    }),
    # Reallusion Character Creator / iClone ("CC_Base_*"; the CMU set of cmu-iclone): the
    # waist sits 8 cm above the hip, Spine01 where SMPL's spine1 is, Spine02 at the chest.
    "character_creator": _sided({
        "pelvis": "CC_Base_Hip", "spine1": "CC_Base_Spine01",
        "spine2": _Lerp("CC_Base_Spine01", "CC_Base_Spine02", _SPINE2_T), "spine3": "CC_Base_Spine02",
        "neck": "CC_Base_NeckTwist01", "head": "CC_Base_Head",
        "{S}_hip": "CC_Base_{S}_Thigh", "{S}_knee": "CC_Base_{S}_Calf", "{S}_ankle": "CC_Base_{S}_Foot",
        "{S}_foot": "CC_Base_{S}_ToeBase", "{S}_collar": "CC_Base_{S}_Clavicle",
        "{S}_shoulder": "CC_Base_{S}_Upperarm", "{S}_elbow": "CC_Base_{S}_Forearm", "{S}_wrist": "CC_Base_{S}_Hand",
    }),
    # Poser / DAZ ("hip", "abdomen", "lThigh", "lShldr"; the CMU set of cmu-acrnn): no toe
    # joint, so the foot's End Site is the toe; the thigh joint (not the buttock) is the hip.
    "poser": _sided({
        "pelvis": "hip", "spine1": "abdomen", "spine2": _Lerp("abdomen", "chest", _SPINE2_T), "spine3": "chest",
        "neck": "neck", "head": "head",
        "{S}_hip": "{s}Thigh", "{S}_knee": "{s}Shin", "{S}_ankle": "{s}Foot", "{S}_foot": "{s}Foot_End",
        "{S}_collar": "{s}Collar", "{S}_shoulder": "{s}Shldr", "{S}_elbow": "{s}ForeArm", "{S}_wrist": "{s}Hand",
    }),
    # Acclaim ASF bone names (CMU, HDM05; also the 38-joint CMU exp-map skeleton): a joint
    # is named after the bone that starts there (smoogpt.motion.asf_amc), as in "cmu".
    "acclaim": _sided({
        "pelvis": "root", "spine1": "upperback", "spine2": _Lerp("upperback", "thorax", _SPINE2_T),
        "spine3": "thorax", "neck": "upperneck", "head": "head",
        "{S}_hip": "{s}femur", "{S}_knee": "{s}tibia", "{S}_ankle": "{s}foot", "{S}_foot": "{s}toes",
        "{S}_collar": _Lerp("{s}clavicle", "{s}humerus", _COLLAR_T), "{S}_shoulder": "{s}humerus",
        "{S}_elbow": "{s}radius", "{S}_wrist": "{s}wrist",
    }),
    # DeepMimic's humanoid (smoogpt.motion.deepmimic): one chest joint where SMPL's spine2
    # is, no collar, head or toe joints; the reader adds "head_top" and "{side}_toe" points.
    "deepmimic": _sided({
        "pelvis": "root", "spine1": _Lerp("root", "chest", 0.55), "spine2": "chest",
        "spine3": _Lerp("chest", "neck", 0.25), "neck": "neck", "head": "head_top",
        "{S}_hip": "{side}_hip", "{S}_knee": "{side}_knee", "{S}_ankle": "{side}_ankle", "{S}_foot": "{side}_toe",
        "{S}_collar": _Lerp("neck", "{side}_shoulder", _COLLAR_T), "{S}_shoulder": "{side}_shoulder",
        "{S}_elbow": "{side}_elbow", "{S}_wrist": "{side}_wrist",
    }),
}
assert all(set(table) == set(sk.JOINT_NAMES) for table in SCHEMES.values())

_PREFIX = re.compile(r"^(?:mixamorig\d*|[mf]avg)(?=.)")  # Mixamo without a colon, SMPL FBX exports


def normalize_name(name: str) -> str:
    """Joint name as compared across schemes: namespace ("mixamorig:") and known rig
    prefixes dropped, lower case, no separators ("L_Hip" → "lhip")."""
    base = name.rsplit(":", 1)[-1]
    base = re.sub(r"[\s_.\-]", "", base).lower()
    return _PREFIX.sub("", base) or base


def _alternatives(source: str) -> list[str]:
    return [normalize_name(alt) for alt in source.split("|")]


def _required(source: _Source) -> list[str]:
    return [source.a, source.b] if isinstance(source, _Lerp) else [source]


def _missing_joints(names, scheme: str) -> list[str]:
    present = {normalize_name(n) for n in names}
    return [s for src in SCHEMES[scheme].values() for s in _required(src)
            if not any(alt in present for alt in _alternatives(s))]


def _scheme_matches(names, scheme: str) -> bool:
    return not _missing_joints(names, scheme)


def detect_scheme(names) -> str:
    """The first of SCHEMES whose joints all occur in `names`; UnknownSkeletonError if none."""
    for scheme in SCHEMES:
        if _scheme_matches(names, scheme):
            return scheme
    expected = "; ".join(
        f"{scheme}: " + ", ".join(dict.fromkeys(s.split("|")[0] for src in table.values() for s in _required(src)))
        for scheme, table in SCHEMES.items())
    found = ", ".join(names[:80]) + (f", ... ({len(names)} joints)" if len(names) > 80 else "")
    raise UnknownSkeletonError(
        f"BVH skeleton not recognised; joints found: {found}. Expected the joint names of one of the "
        f"supported skeletons ({', '.join(SCHEMES)}; case, separators and prefixes like 'mixamorig:' "
        f"do not matter): {expected}")


def _source_index(names, source: str) -> int:
    lookup: dict[str, int] = {}
    for i, n in enumerate(names):
        lookup.setdefault(normalize_name(n), i)  # the first of duplicates after normalising
    return next(lookup[alt] for alt in _alternatives(source) if alt in lookup)


@dataclass(frozen=True, eq=False)
class LocalMotion:
    """A skeleton's motion as local channels, whatever file format it came from.

    names: J joint names; parents: J indices with parents[j] < j (-1 for a root);
    translations: (F, J, 3) each joint's translation in its parent's frame;
    rotations: (F, J, 3, 3) each joint's rotation relative to its parent (column vectors:
    world_R[j] = world_R[parent] · R[j], world_p[j] = world_p[parent] + world_R[parent] · t[j]);
    times: (F,) strictly increasing seconds of the frames.
    `retarget_local` turns it into our 22 joints; BVH, ASF/AMC, DeepMimic and exp-map
    readers all end here, so resampling, axes, handedness and scale are done once.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    translations: np.ndarray
    rotations: np.ndarray
    times: np.ndarray

    @property
    def num_frames(self) -> int:
        return int(self.translations.shape[0])

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def fps(self) -> float:
        """The median frame rate (files with uneven frame times have no single one)."""
        return float(1.0 / np.median(np.diff(self.times))) if self.num_frames > 1 else float("nan")


# Rigs whose exporters write root position channels relative to the root's OFFSET
# (iClone: CC_Base_Hip has OFFSET 0 105.2 0 and a Yposition near 0), not in place of it.
ROOT_OFFSET_ADDED_SCHEMES = ("character_creator",)


def local_motion_from_bvh(motion: BVHMotion, fps: float | None = None, skip_frames: int = 0,
                          root_offset_added: bool = False) -> LocalMotion:
    """A BVH's channels as a LocalMotion, its End Sites added as joints named
    "<joint>_End" (so schemes can use a foot's End Site as the toe). `fps` overrides the
    header's rate (files whose Frame Time is wrong); `skip_frames` drops leading frames
    (T-poses); `root_offset_added` adds a root's OFFSET to its position channels."""
    if skip_frames and skip_frames >= motion.num_frames - 1:
        raise MotionFileError(f"cannot skip {skip_frames} of {motion.num_frames} frames")
    rate = motion.fps if fps is None else float(fps)
    translations = motion.local_translations()
    if root_offset_added:
        for j, parent in enumerate(motion.parents):
            if parent < 0:
                translations[:, j] = motion.offsets[j]
                for col, chan in zip(motion.channel_columns(j), motion.channels[j]):
                    if chan.endswith("position"):
                        translations[:, j, "XYZ".index(chan[0])] += motion.values[:, col]
    translations = translations[skip_frames:]
    rotations = motion.local_rotation_matrices()[skip_frames:]
    frames = len(translations)
    names = list(motion.names)
    parents = list(motion.parents)
    if len(motion.end_site_parents):
        names += [f"{motion.names[p]}_End" for p in motion.end_site_parents]
        parents += list(motion.end_site_parents)
        ends = len(motion.end_site_parents)
        translations = np.concatenate([translations, np.broadcast_to(motion.end_site_offsets, (frames, ends, 3))], 1)
        rotations = np.concatenate([rotations, np.broadcast_to(np.eye(3), (frames, ends, 3, 3))], 1)
    return LocalMotion(tuple(names), tuple(parents), translations, rotations, np.arange(frames) / rate)


def resample_channels(times: np.ndarray, translations: np.ndarray, rotations: np.ndarray, target_fps: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Local translations (T, J, 3) and rotation matrices (T, J, 3, 3) at `target_fps`.

    Target frames sit at times[0] + k / target_fps for every k within the source's span;
    translations are interpolated linearly, rotations by Slerp (exact bone lengths after
    FK, which interpolating positions would not keep). `times` (F,) may be uneven.
    """
    times = np.asarray(times, dtype=np.float64)
    frames, joints = translations.shape[:2]
    if frames == 1:
        return translations, rotations
    if not np.all(np.diff(times) > 0):
        raise MotionFileError("frame times must increase (a frame duration is zero or negative)")
    span = times[-1] - times[0]
    steps = np.diff(times)
    if np.allclose(steps, 1.0 / target_fps, rtol=1e-9, atol=0.0):
        return translations, rotations
    count = int(np.floor(span * target_fps + 1e-6)) + 1
    target_t = np.minimum(times[0] + np.arange(count) / target_fps, times[-1])
    index = np.clip(np.searchsorted(times, target_t, side="right") - 1, 0, frames - 2)
    frac = ((target_t - times[index]) / (times[index + 1] - times[index]))[:, None, None]
    out_trans = translations[index] * (1.0 - frac) + translations[index + 1] * frac
    out_rot = np.empty((count, joints, 3, 3))
    for j in range(joints):
        out_rot[:, j] = Slerp(times, Rotation.from_matrix(rotations[:, j]))(target_t).as_matrix()
    return out_trans, out_rot


def resample_local(motion: BVHMotion, target_fps: float) -> tuple[np.ndarray, np.ndarray]:
    """A BVH's local translations (T, J, 3) and rotation matrices (T, J, 3, 3) at `target_fps`
    (`resample_channels` at the header's frame rate)."""
    return resample_channels(np.arange(motion.num_frames) / motion.fps, motion.local_translations(),
                             motion.local_rotation_matrices(), target_fps)


def _up_rotation(joints: np.ndarray) -> np.ndarray:
    """(3, 3) rotation turning the motion's up axis (the ±axis along which the head stands
    above the ankles, median over frames) onto +Y."""
    ij = sk.JOINT_INDEX
    rise = np.median(joints[:, ij["head"]] - 0.5 * (joints[:, ij["left_ankle"]] + joints[:, ij["right_ankle"]]), axis=0)
    axis = int(np.argmax(np.abs(rise)))
    up = np.zeros(3)
    up[axis] = np.sign(rise[axis]) or 1.0
    if up[1] == 1.0:
        return np.eye(3)
    if up[1] == -1.0:
        return np.diag([1.0, -1.0, -1.0])  # half turn about X
    axis_of_turn = np.cross(up, (0.0, 1.0, 0.0))
    return Rotation.from_rotvec(axis_of_turn * np.pi / 2).as_matrix()


def _is_left_handed(joints: np.ndarray) -> bool:
    """Whether the named left side lies on the performer's right.

    Per leg and frame, the triple (left hip − right hip, ankle → knee, the foot's
    direction ankle → toe made perpendicular to the shin) is right-handed for a
    right-handed body: the foot points forward from the shin whatever the leg or the
    trunk do. (Using the trunk's up vector and the raw foot direction instead fails in
    sprints, where a pointed foot and a leaning trunk flip the sign in many frames.)
    The median over frames decides.
    """
    ij = sk.JOINT_INDEX
    across = joints[:, ij["left_hip"]] - joints[:, ij["right_hip"]]
    total = np.zeros(len(joints))
    for side in ("left", "right"):
        shin = _unit_rows(joints[:, ij[f"{side}_knee"]] - joints[:, ij[f"{side}_ankle"]])
        foot = joints[:, ij[f"{side}_foot"]] - joints[:, ij[f"{side}_ankle"]]
        foot = foot - np.sum(foot * shin, axis=-1, keepdims=True) * shin
        total += np.einsum("ti,ti->t", across, np.cross(shin, foot))
    return float(np.median(total)) < 0.0


def _unit_rows(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _leg_length(joints: np.ndarray) -> float:
    """Mean over both sides of the median hip→knee→ankle length."""
    ij = sk.JOINT_INDEX
    total = 0.0
    for side in ("left", "right"):
        hip, knee, ankle = (joints[:, ij[f"{side}_{j}"]] for j in ("hip", "knee", "ankle"))
        total += np.median(np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1))
    return total / 2.0


SMPL_LEG_LENGTH = float(np.mean([
    sk.BONE_LENGTHS[sk.JOINT_INDEX[f"{side}_knee"]] + sk.BONE_LENGTHS[sk.JOINT_INDEX[f"{side}_ankle"]]
    for side in ("left", "right")]))


def _units(scale: float) -> str:
    """The length unit a BVH was most likely written in, from the scale that gives it SMPL
    legs (performers' heights vary by about ±15 %, so the ranges are wide)."""
    for unit, metres in (("metres", 1.0), ("decimetres", 0.1), ("inches", 0.0254), ("centimetres", 0.01),
                         ("millimetres", 0.001)):
        if 0.75 * metres <= scale <= 1.3 * metres:
            return unit
    return "unknown units"


@dataclass(frozen=True)
class RetargetReport:
    """How a BVH was read: rig, frame rate, length, units and the fixes applied."""

    scheme: str
    source_fps: float
    source_frames: int
    frames: int
    seconds: float
    scale: float
    units: str
    turned_up: bool
    mirrored: bool

    def to_json(self) -> dict:
        return {"rig": self.scheme, "source_fps": round(self.source_fps, 3), "source_frames": self.source_frames,
                "frames": self.frames, "fps": sk.FPS, "seconds": round(self.seconds, 2),
                "scale": float(f"{self.scale:.4g}"), "units": self.units, "turned_y_up": self.turned_up,
                "mirrored": self.mirrored}


def pick_smpl_joints(names, world: np.ndarray, scheme: str) -> np.ndarray:
    """(T, 22, 3) SMPL joints picked by `scheme` from a skeleton's world positions (T, J, 3)."""
    table = SCHEMES[scheme]
    joints = np.empty((len(world), sk.NUM_JOINTS, 3))
    for j, name in enumerate(sk.JOINT_NAMES):
        source = table[name]
        if isinstance(source, _Lerp):
            a, b = world[:, _source_index(names, source.a)], world[:, _source_index(names, source.b)]
            joints[:, j] = a + source.t * (b - a)
        else:
            joints[:, j] = world[:, _source_index(names, source)]
    return joints


def canonical_joints(joints: np.ndarray, fix_axes: bool = True, up_known: bool = False
                     ) -> tuple[np.ndarray, float, bool, bool]:
    """The shared end of every reader: (T, 22, 3) joints turned Y up, un-mirrored and scaled
    to SMPL legs. Returns (joints, scale, turned_up, mirrored). The floor and the facing
    are kept as the file has them. `up_known`: the format defines Y as up (ASF/AMC,
    DeepMimic, a source documented Y up), so the up axis is not guessed from the motion —
    which a clip spent lying or crawling would fool; handedness is still checked."""
    joints = np.array(joints, dtype=np.float64)
    if not np.all(np.isfinite(joints)):
        raise MotionFileError("the motion has non-finite joint positions (NaN or inf in the file's values)")
    turned = mirrored = False
    if fix_axes and not up_known:
        turn = _up_rotation(joints)
        if not np.allclose(turn, np.eye(3)):
            logger.warning("motion is not Y up: turned it so the head is above the feet along +Y")
            joints = joints @ turn.T
            turned = True
    if fix_axes and not up_known:   # a format that defines its axes defines its sides too
        if _is_left_handed(joints):
            logger.warning("motion is mirrored (left joints on the performer's right): mirrored it back in X")
            joints[..., 0] *= -1.0
            mirrored = True
    leg = _leg_length(joints)
    if not leg > 0:
        raise MotionFileError("the skeleton's legs have zero length: cannot tell its scale")
    scale = SMPL_LEG_LENGTH / leg
    return joints * scale, float(scale), turned, mirrored


def retarget_local(motion: LocalMotion, target_fps: float = sk.FPS, fix_axes: bool = True,
                   scheme: str | None = None, up_known: bool = False) -> tuple[np.ndarray, RetargetReport]:
    """(T, 22, 3) SMPL joints in metres, Y up, at `target_fps`, from any LocalMotion, and a
    RetargetReport. `scheme` None finds it from the joint names; `up_known` see
    `canonical_joints`."""
    if not (np.isfinite(target_fps) and target_fps > 0):
        raise InputError(f"target fps must be positive, got {target_fps}")
    if scheme is None:
        scheme = detect_scheme(motion.names)
    elif not _scheme_matches(motion.names, scheme):
        raise UnknownSkeletonError(f"the skeleton lacks joints of the {scheme!r} rig: "
                                   + ", ".join(_missing_joints(motion.names, scheme)[:12]))
    translations, rotations = resample_channels(motion.times, motion.translations, motion.rotations, target_fps)
    world, _ = forward_kinematics(motion.parents, translations, rotations)      # (T, J, 3)
    joints, scale, turned, mirrored = canonical_joints(pick_smpl_joints(motion.names, world, scheme), fix_axes,
                                                       up_known)
    logger.debug("retargeted %s skeleton: %d → %d frames, scale %.5g", scheme, motion.num_frames, len(joints), scale)
    report = RetargetReport(scheme, motion.fps, motion.num_frames, len(joints), (len(joints) - 1) / target_fps,
                            scale, _units(scale), turned, mirrored)
    return joints, report


def retarget_bvh(motion: BVHMotion, target_fps: float = sk.FPS, fix_axes: bool = True, fps: float | None = None,
                 skip_frames: int = 0, up_known: bool = False) -> tuple[np.ndarray, RetargetReport]:
    """(T, 22, 3) SMPL joint positions in metres, Y up, at `target_fps`, from a BVHMotion,
    and a RetargetReport of what was found and fixed.

    T = ⌊duration · target_fps⌋ + 1. `fix_axes=False` trusts the file to be Y up and
    right-handed (see the module docstring for what is checked otherwise). `fps` overrides
    a wrong header rate; `skip_frames` drops leading frames (T-poses); `up_known` trusts
    the file's +Y (a source documented Y up) but still checks handedness.
    Raises UnknownSkeletonError for an unrecognised skeleton, MotionFileError for one
    whose legs have no length.
    """
    if not (np.isfinite(target_fps) and target_fps > 0):
        raise InputError(f"target fps must be positive, got {target_fps}")
    names = tuple(motion.names) + tuple(f"{motion.names[p]}_End" for p in motion.end_site_parents)
    scheme = detect_scheme(names)
    local = local_motion_from_bvh(motion, fps, skip_frames, root_offset_added=scheme in ROOT_OFFSET_ADDED_SCHEMES)
    return retarget_local(local, target_fps, fix_axes, scheme, up_known)


def bvh_to_smpl_joints(motion: BVHMotion, target_fps: float = sk.FPS, fix_axes: bool = True) -> np.ndarray:
    """The joints of `retarget_bvh` without its report."""
    return retarget_bvh(motion, target_fps, fix_axes)[0]


def load_motion_joints(path: str | os.PathLike, target_fps: float = sk.FPS) -> np.ndarray:
    """Read a BVH file and retarget it: (T, 22, 3) metres, Y up, at `target_fps`.

    Raises BVHError (a MotionFileError) for a bad file, UnknownSkeletonError for an
    unrecognised skeleton.
    """
    return bvh_to_smpl_joints(read_bvh(path), target_fps=target_fps)
