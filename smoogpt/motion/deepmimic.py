"""DeepMimic humanoid motions (JSON) read into our 22 joints.

    joints, report = read_deepmimic(json_text)     # (T, 22, 3) metres, Y up, 20 fps

The format (xbpeng/DeepMimic `data/motions/humanoid3d_*.txt`): a JSON object with
`"Frames"`, a list of rows of 44 numbers: the frame's duration (s), the root position
x y z (m) and orientation quaternion w x y z (world frame), then per joint relative to its
parent: chest q4, neck q4, right_hip q4, right_knee angle, right_ankle q4, right_shoulder
q4, right_elbow angle, left_hip q4, left_knee angle, left_ankle q4, left_shoulder q4,
left_elbow angle. Knees and elbows are revolute about their local z; wrists are fixed.
Frame i plays at the sum of the earlier frames' durations (rates differ per clip: 16 to
120 fps; one clip has an uneven frame). Quaternions are not all unit length in the files:
they are normalised.

Forward kinematics: world = world(parent) · Translate(offset) · Rotate(q), the offsets of
`characters/humanoid3d.txt` (`JOINTS` below). The character faces +x with its right side at
+z (a right-handed body), so the whole motion is turned −90° about Y: it then faces +Z with
its left side at +X, as SMPL does. The humanoid has no head, toe or collar joints: a head
point 0.10 m above the neck and a toe point at the front of the foot box (0.12 m ahead of
and 0.045 m below the ankle) are added; `retarget`'s "deepmimic" scheme places the rest.
"""

from __future__ import annotations

import json

import numpy as np
from scipy.spatial.transform import Rotation

from smoogpt import skeleton as sk
from smoogpt.errors import MotionFileError
from smoogpt.motion.retarget import LocalMotion, RetargetReport, retarget_local

ROW_WIDTH = 44
MAX_FRAMES = 100_000

# (name, parent, offset from the parent in its frame (m), kind) in ID order, from
# characters/humanoid3d.txt; kinds: "root", "spherical" (q4), "revolute" (1 angle), "fixed".
JOINTS: tuple[tuple[str, int, tuple[float, float, float], str], ...] = (
    ("root", -1, (0.0, 0.0, 0.0), "root"),
    ("chest", 0, (0.0, 0.236151, 0.0), "spherical"),
    ("neck", 1, (0.0, 0.223894, 0.0), "spherical"),
    ("right_hip", 0, (0.0, 0.0, 0.084887), "spherical"),
    ("right_knee", 3, (0.0, -0.421546, 0.0), "revolute"),
    ("right_ankle", 4, (0.0, -0.40987, 0.0), "spherical"),
    ("right_shoulder", 1, (-0.02405, 0.2435, 0.18311), "spherical"),
    ("right_elbow", 6, (0.0, -0.274788, 0.0), "revolute"),
    ("right_wrist", 7, (0.0, -0.258947, 0.0), "fixed"),
    ("left_hip", 0, (0.0, 0.0, -0.084887), "spherical"),
    ("left_knee", 9, (0.0, -0.421546, 0.0), "revolute"),
    ("left_ankle", 10, (0.0, -0.40987, 0.0), "spherical"),
    ("left_shoulder", 1, (-0.02405, 0.2435, -0.18311), "spherical"),
    ("left_elbow", 12, (0.0, -0.274788, 0.0), "revolute"),
    ("left_wrist", 13, (0.0, -0.258947, 0.0), "fixed"),
)
# Points the humanoid lacks, rigid in a joint's frame: (name, parent joint, offset).
EXTRA_POINTS = (
    ("head_top", 2, (0.0, 0.10, 0.0)),
    ("right_toe", 5, (0.12, -0.045, 0.0)),
    ("left_toe", 11, (0.12, -0.045, 0.0)),
)
_WIDTH = {"root": 7, "spherical": 4, "revolute": 1, "fixed": 0}
assert 1 + sum(_WIDTH[kind] for *_, kind in JOINTS) == ROW_WIDTH
# +x forward, +z right  →  +Z forward, +X left: a −90° turn about Y.
TO_CANONICAL = Rotation.from_euler("y", -90, degrees=True).as_matrix()


class DeepMimicError(MotionFileError):
    """A DeepMimic motion file that cannot be read."""


def parse_deepmimic(text: str, source: str = "DeepMimic JSON", max_frames: int = MAX_FRAMES) -> np.ndarray:
    """The (F, 44) frame rows of a DeepMimic motion JSON; DeepMimicError for malformed JSON,
    missing "Frames", rows of the wrong width, non-numbers, NaN or inf."""
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise DeepMimicError(f"{source}: malformed JSON ({error.msg} at line {error.lineno}, column {error.colno})"
                             ) from None
    if not isinstance(document, dict) or "Frames" not in document:
        raise DeepMimicError(f"{source}: a DeepMimic motion is a JSON object with a \"Frames\" list")
    frames = document["Frames"]
    if not isinstance(frames, list) or len(frames) < 2:
        raise DeepMimicError(f"{source}: \"Frames\" must be a list of at least 2 frames")
    if len(frames) > max_frames:
        raise DeepMimicError(f"{source}: {len(frames)} frames; at most {max_frames} are read")
    for i, row in enumerate(frames):
        if not isinstance(row, list) or len(row) != ROW_WIDTH:
            width = len(row) if isinstance(row, list) else type(row).__name__
            raise DeepMimicError(f"{source}: frame {i} has {width} values; a humanoid3d frame has {ROW_WIDTH} "
                                 "(duration, root position 3, root quaternion 4, then the joints)")
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row):
            raise DeepMimicError(f"{source}: frame {i} holds a value that is not a number")
    rows = np.asarray(frames, dtype=np.float64)
    bad = ~np.isfinite(rows)
    if bad.any():
        i, column = map(int, np.argwhere(bad)[0])
        raise DeepMimicError(f"{source}: frame {i}, column {column} is NaN or inf")
    return rows


def _quaternions(wxyz: np.ndarray, what: str, source: str) -> np.ndarray:
    norms = np.linalg.norm(wxyz, axis=-1)
    if np.any(norms < 1e-6):
        raise DeepMimicError(f"{source}: {what} has a zero quaternion in frame {int(np.argmax(norms < 1e-6))}")
    unit = wxyz / norms[:, None]
    return Rotation.from_quat(unit[:, [1, 2, 3, 0]]).as_matrix()


def local_motion_from_deepmimic(rows: np.ndarray, source: str = "DeepMimic JSON") -> LocalMotion:
    """The frame rows (F, 44) as a LocalMotion turned to face +Z (see the module docstring)."""
    durations = rows[:-1, 0]                  # the last frame's duration is never played
    if np.any(durations <= 0):
        raise DeepMimicError(f"{source}: frame {int(np.argmax(durations <= 0))} has a duration ≤ 0 s")
    times = np.concatenate([[0.0], np.cumsum(durations)])
    frames = len(rows)
    names = [name for name, *_ in JOINTS] + [name for name, *_ in EXTRA_POINTS]
    parents = [parent for _, parent, *_ in JOINTS] + [parent for _, parent, _ in EXTRA_POINTS]
    offsets = np.array([offset for _, _, offset, _ in JOINTS] + [offset for *_, offset in EXTRA_POINTS])
    translations = np.broadcast_to(offsets, (frames, len(names), 3)).copy()
    rotations = np.broadcast_to(np.eye(3), (frames, len(names), 3, 3)).copy()
    column = 1
    for j, (name, _, _, kind) in enumerate(JOINTS):
        if kind == "root":
            translations[:, j] = rows[:, 1:4] @ TO_CANONICAL.T
            rotations[:, j] = TO_CANONICAL @ _quaternions(rows[:, 4:8], "the root", source)
        elif kind == "spherical":
            rotations[:, j] = _quaternions(rows[:, column:column + 4], name, source)
        elif kind == "revolute":
            rotations[:, j] = Rotation.from_euler("z", rows[:, column:column + 1]).as_matrix()
        column += _WIDTH[kind]
    return LocalMotion(tuple(names), tuple(parents), translations, rotations, times)


def read_deepmimic(text: str, target_fps: float = sk.FPS, source: str = "DeepMimic JSON",
                   max_frames: int = MAX_FRAMES) -> tuple[np.ndarray, RetargetReport]:
    """(T, 22, 3) SMPL joints (metres, Y up, facing +Z at rest) at `target_fps` and a
    RetargetReport from a DeepMimic motion JSON text."""
    rows = parse_deepmimic(text, source, max_frames)
    return retarget_local(local_motion_from_deepmimic(rows, source), target_fps, scheme="deepmimic", up_known=True)
