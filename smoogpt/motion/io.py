"""Reading a motion a user hands us: BVH, or .npy of 263-d features or of (T, 22, 3) joints.

    motion = load_motion_file("clip.bvh")     # LoadedMotion(features (T, 263), joints (T, 22, 3), kind)

The one entry point for user files, used by the CLI, the app and the pipeline. The type
is decided by the file's content, not its name (a BVH starts with HIERARCHY, a .npy with
the NumPy magic); size and duration are capped; pickled arrays are never loaded. Every
failure is a `MotionFileError` with a message that says what was wrong.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.errors import MotionFileError
from smoogpt.motion.representation import (features_from_joints, joints_from_features, validate_features,
                                           validate_joints)

MAX_FILE_BYTES = 20 * 1024 * 1024
MAX_SECONDS = 60.0
MIN_FRAMES = 8             # 0.4 s at 20 fps: shorter clips carry no style
_NPY_MAGIC = b"\x93NUMPY"


@dataclass(frozen=True)
class LoadedMotion:
    """A user motion at 20 fps and what the file was.

    features: (T, 263). joints: the joints as read — retargeted from a BVH or the given
    (T+1, 22, 3) array, in the file's own placement — or, for a features file, recovered
    from the features (T, 22, 3).
    """

    features: np.ndarray
    joints: np.ndarray
    kind: str  # "bvh", "features" or "joints"
    # How the file was read, for the user: the rig, frame rate, units and fixes of a BVH
    # (smoogpt.motion.retarget.RetargetReport), or the array's shape; plus "seconds".
    info: dict = field(default_factory=dict, compare=False)

    @property
    def seconds(self) -> float:
        return len(self.features) / sk.FPS


def sniff_kind(head: bytes) -> str:
    """'bvh' or 'npy' from a file's first bytes; MotionFileError for anything else."""
    if head.startswith(_NPY_MAGIC):
        return "npy"
    if head.lstrip(b"\xef\xbb\xbf \t\r\n").upper().startswith(b"HIERARCHY"):
        return "bvh"
    raise MotionFileError("not a motion file: expected a .bvh or .npy file (a BVH starts with HIERARCHY, "
                          "a .npy with the NumPy header); the type is read from the content, not the name")


def _from_array(array: np.ndarray) -> LoadedMotion:
    if array.ndim == 2 and array.shape[1] == sk.FEATURE_DIM:
        features = validate_features(array).astype(np.float32)
        return LoadedMotion(features, joints_from_features(features), "features",
                            {"array": f"({len(features)}, {sk.FEATURE_DIM}) features, taken to be {sk.FPS} fps"})
    if array.ndim == 3 and array.shape[1:] == (sk.NUM_JOINTS, 3):
        joints = validate_joints(array)
        return LoadedMotion(features_from_joints(joints), joints.astype(np.float32), "joints",
                            {"array": f"({len(joints)}, {sk.NUM_JOINTS}, 3) joints in metres, taken to be {sk.FPS} fps"})
    raise MotionFileError(f"expected a motion array of (T, {sk.FEATURE_DIM}) features or (T, {sk.NUM_JOINTS}, 3) "
                          f"joints in metres; got shape {array.shape}")


def load_motion_array(array: np.ndarray, max_seconds: float = MAX_SECONDS) -> LoadedMotion:
    """Features (T, 263) or joints (T, 22, 3) already in memory, checked like a file."""
    array = np.asarray(array)
    if not np.issubdtype(array.dtype, np.number):
        raise MotionFileError(f"motion arrays must be numeric, got dtype {array.dtype}")
    return _check_length(_from_array(array), max_seconds)


def _check_length(motion: LoadedMotion, max_seconds: float) -> LoadedMotion:
    if len(motion.features) < MIN_FRAMES:
        raise MotionFileError(f"the motion is too short: {len(motion.features)} frames at {sk.FPS} fps "
                              f"(at least {MIN_FRAMES} needed)")
    if motion.seconds > max_seconds:
        raise MotionFileError(f"the motion is {motion.seconds:.1f} s long; at most {max_seconds:.0f} s are accepted")
    return motion


def load_motion_file(path: str | os.PathLike, max_bytes: int = MAX_FILE_BYTES,
                     max_seconds: float = MAX_SECONDS) -> LoadedMotion:
    """Read a BVH (any supported skeleton, unit and frame rate) or a .npy motion file."""
    path = Path(path)
    if not path.is_file():
        raise MotionFileError(f"no such file: {path}")
    size = path.stat().st_size
    if size > max_bytes:
        raise MotionFileError(f"{path.name} is {size / 2**20:.1f} MB; motion files are limited to "
                              f"{max_bytes / 2**20:.0f} MB")
    data = path.read_bytes()
    kind = sniff_kind(data[:64])
    if kind == "npy":
        try:
            array = np.load(io.BytesIO(data), allow_pickle=False)
        except ValueError as error:  # object arrays need pickle: refused
            raise MotionFileError(f"{path.name}: not a plain numeric .npy array ({error})") from None
        except Exception as error:
            raise MotionFileError(f"{path.name}: unreadable .npy file ({type(error).__name__}: {error})") from None
        return load_motion_array(array, max_seconds)
    from smoogpt.motion.bvh import parse_bvh
    from smoogpt.motion.retarget import retarget_bvh

    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise MotionFileError(f"{path.name}: a BVH file must be text (UTF-8 or ASCII)") from None
    motion = parse_bvh(text, source=path.name)
    if motion.duration > max_seconds:
        raise MotionFileError(f"{path.name} is {motion.duration:.1f} s long; at most {max_seconds:.0f} s are accepted")
    joints, report = retarget_bvh(motion)
    return _check_length(LoadedMotion(features_from_joints(joints), joints.astype(np.float32), "bvh",
                                      report.to_json()), max_seconds)
