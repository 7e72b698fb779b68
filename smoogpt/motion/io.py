"""Reading a motion a user hands us: BVH, ASF+AMC, DeepMimic JSON, or .npy of 263-d features or of (T, 22, 3) joints.

    motion = load_motion_file("clip.bvh")     # LoadedMotion(features (T, 263), joints (T, 22, 3), kind)
    motion = load_motion_file("take.zip")     # a .zip or .tar holding one .asf and one .amc (120 fps)
    motion = load_motion_file("run.txt")      # a DeepMimic humanoid3d motion JSON

The one entry point for user files, used by the CLI, the app and the pipeline. The type
is decided by the file's content, not its name (a BVH starts with HIERARCHY, a .npy with
the NumPy magic, a zip with PK, a tar with its ustar header or a gzip/xz/bzip2 magic, a
DeepMimic motion with "{"); size and duration are capped; pickled arrays are never loaded.
Every failure is a `MotionFileError` with a message that says what was wrong.

ASF/AMC uploads: an Acclaim motion is two files (the skeleton .asf and the motion .amc),
and a Gradio file box or a CLI argument carries one file, so they come packed together as
one .zip or .tar (any compression Python's tarfile reads) with exactly one member ending
in .asf and one ending in .amc (folders inside are fine; other members are ignored, at
most `MAX_ARCHIVE_MEMBERS`; unpacked sizes are capped by `max_bytes` before anything is
read). AMC files carry no frame rate: `amc_fps` (default 120, the CMU and HDM05 rate).
Texts are read as Latin-1 (HDM05's comment lines are), any line ends.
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
MAX_ARCHIVE_MEMBERS = 64
DEFAULT_AMC_FPS = 120.0    # CMU and HDM05 capture rate; AMC files do not store one
_NPY_MAGIC = b"\x93NUMPY"
_COMPRESSED_MAGICS = (b"\x1f\x8b", b"\xfd7zXZ\x00", b"BZh")


@dataclass(frozen=True)
class LoadedMotion:
    """A user motion at 20 fps and what the file was.

    features: (T, 263). joints: the joints as read — retargeted from a BVH or the given
    (T+1, 22, 3) array, in the file's own placement — or, for a features file, recovered
    from the features (T, 22, 3).
    """

    features: np.ndarray
    joints: np.ndarray
    kind: str  # "bvh", "asf_amc", "deepmimic", "features" or "joints"
    # How the file was read, for the user: the rig, frame rate, units and fixes of a BVH
    # (smoogpt.motion.retarget.RetargetReport), or the array's shape; plus "seconds".
    info: dict = field(default_factory=dict, compare=False)

    @property
    def seconds(self) -> float:
        return len(self.features) / sk.FPS


def sniff_kind(head: bytes) -> str:
    """'bvh', 'npy', 'zip', 'tar' or 'json' from a file's first bytes (512 are enough for a
    tar header); MotionFileError for anything else."""
    if head.startswith(_NPY_MAGIC):
        return "npy"
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if text.upper().startswith(b"HIERARCHY"):
        return "bvh"
    if head.startswith(b"PK\x03\x04"):
        return "zip"
    if head[257:262] == b"ustar" or head.startswith(_COMPRESSED_MAGICS):
        return "tar"
    if text.startswith(b"{"):
        return "json"
    raise MotionFileError("not a motion file: expected a .bvh, a DeepMimic motion JSON, a .zip/.tar holding one .asf "
                          "and one .amc, or a .npy file (a BVH starts with HIERARCHY, a .npy with the NumPy header); "
                          "the type is read from the content, not the name")


def _archive_members(data: bytes, kind: str, name: str, max_bytes: int) -> dict[str, tuple[str, bytes]]:
    """{'asf': (member name, bytes), 'amc': (...)} from a zip or tar upload."""
    import tarfile
    import zipfile

    found: dict[str, list[tuple[str, object]]] = {"asf": [], "amc": []}
    try:
        if kind == "zip":
            archive = zipfile.ZipFile(io.BytesIO(data))
            entries = [(info.filename, info.file_size, info) for info in archive.infolist() if not info.is_dir()]
        else:
            archive = tarfile.open(fileobj=io.BytesIO(data))
            entries = [(info.name, info.size, info) for info in archive.getmembers() if info.isfile()]
    except (zipfile.BadZipFile, tarfile.TarError, EOFError, OSError) as error:
        raise MotionFileError(f"{name}: unreadable {kind} archive ({error})") from None
    if len(entries) > MAX_ARCHIVE_MEMBERS:
        raise MotionFileError(f"{name}: the archive holds {len(entries)} files; at most {MAX_ARCHIVE_MEMBERS} "
                              "(one .asf and one .amc are needed)")
    for member, size, info in entries:
        suffix = member.lower().rsplit(".", 1)[-1]
        if suffix in found:
            if size > max_bytes:
                raise MotionFileError(f"{name}: {member} unpacks to {size / 2**20:.1f} MB; motion files are limited "
                                      f"to {max_bytes / 2**20:.0f} MB")
            found[suffix].append((member, info))
    for suffix, members in found.items():
        if len(members) != 1:
            listed = ", ".join(m for m, _ in members) or "none"
            raise MotionFileError(f"{name}: an ASF/AMC archive must hold exactly one .{suffix} file; found {listed}")
    out = {}
    try:
        for suffix, [(member, info)] in found.items():
            handle = archive.open(info) if kind == "zip" else archive.extractfile(info)
            out[suffix] = (member, handle.read(max_bytes + 1))
    except (zipfile.BadZipFile, tarfile.TarError, EOFError, OSError, RuntimeError) as error:
        raise MotionFileError(f"{name}: unreadable {kind} archive member ({error})") from None
    if sum(len(content) for _, content in out.values()) > max_bytes:
        raise MotionFileError(f"{name}: the .asf and .amc together exceed {max_bytes / 2**20:.0f} MB")
    return out


def _load_asf_amc(data: bytes, kind: str, name: str, max_bytes: int, max_seconds: float,
                  amc_fps: float) -> LoadedMotion:
    from smoogpt.motion.asf_amc import local_motion_from_asf_amc, parse_amc, parse_asf
    from smoogpt.motion.retarget import retarget_local

    members = _archive_members(data, kind, name, max_bytes)
    (asf_name, asf_bytes), (amc_name, amc_bytes) = members["asf"], members["amc"]
    skeleton = parse_asf(asf_bytes.decode("latin-1"), asf_name)
    # a bound on the work before the duration check: twice the longest accepted clip
    values = parse_amc(amc_bytes.decode("latin-1"), skeleton, amc_name, max_frames=int(2 * max_seconds * amc_fps) + 2)
    seconds = (len(values["root"]) - 1) / amc_fps
    if seconds > max_seconds:
        raise MotionFileError(f"{amc_name} is {seconds:.1f} s long at {amc_fps:g} fps; at most {max_seconds:.0f} s "
                              "are accepted")
    joints, report = retarget_local(local_motion_from_asf_amc(skeleton, values, amc_fps), scheme="acclaim",
                                    up_known=True)
    return _check_length(LoadedMotion(features_from_joints(joints), joints.astype(np.float32), "asf_amc",
                                      {**report.to_json(), "asf": asf_name, "amc": amc_name}), max_seconds)


def _load_deepmimic(data: bytes, name: str, max_seconds: float) -> LoadedMotion:
    from smoogpt.motion.deepmimic import local_motion_from_deepmimic, parse_deepmimic
    from smoogpt.motion.retarget import retarget_local

    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise MotionFileError(f"{name}: a DeepMimic motion must be UTF-8 JSON text") from None
    rows = parse_deepmimic(text, name)
    local = local_motion_from_deepmimic(rows, name)
    if local.duration > max_seconds:
        raise MotionFileError(f"{name} is {local.duration:.1f} s long; at most {max_seconds:.0f} s are accepted")
    joints, report = retarget_local(local, scheme="deepmimic", up_known=True)
    return _check_length(LoadedMotion(features_from_joints(joints), joints.astype(np.float32), "deepmimic",
                                      report.to_json()), max_seconds)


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
                     max_seconds: float = MAX_SECONDS, amc_fps: float = DEFAULT_AMC_FPS) -> LoadedMotion:
    """Read a BVH (any supported skeleton, unit and frame rate), an ASF+AMC archive, a
    DeepMimic motion JSON or a .npy motion file."""
    path = Path(path)
    if not path.is_file():
        raise MotionFileError(f"no such file: {path}")
    size = path.stat().st_size
    if size > max_bytes:
        raise MotionFileError(f"{path.name} is {size / 2**20:.1f} MB; motion files are limited to "
                              f"{max_bytes / 2**20:.0f} MB")
    data = path.read_bytes()
    kind = sniff_kind(data[:512])
    if kind in ("zip", "tar"):
        if not (np.isfinite(amc_fps) and amc_fps > 0):
            raise MotionFileError(f"the AMC frame rate must be positive, got {amc_fps}")
        return _load_asf_amc(data, kind, path.name, max_bytes, max_seconds, float(amc_fps))
    if kind == "json":
        return _load_deepmimic(data, path.name, max_seconds)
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
