"""BVH motion files: a strict reader with forward kinematics, and a writer for our skeleton.

    motion = read_bvh("take.bvh")                 # or read_bvh(bvh_text)
    positions = motion.world_positions()          # (F, J, 3) in the file's units
    rotations = motion.local_rotations()          # one scipy Rotation (F rotations) per joint
    write_bvh("out.bvh", joints, fps=20)          # (T, 22, 3) metres → Blender-loadable BVH

Why hand-written: the PyPI readers (`bvh` 0.3 tokenises and does no kinematics; `pybvh`
and `bvhio` are large toolkits with their own transform classes) raise ValueError,
IndexError or KeyError from deep inside on a damaged file and do not bound the work a
file may ask for. Files reach us from users, so the reader here checks everything and
raises exactly one error type, `BVHError`, with the line at fault, and refuses files over
`MAX_FILE_BYTES` or `MAX_FRAMES` before doing the work.

Conventions of the reader:
- Any hierarchy (several ROOTs allowed), any subset and order of the six channels on any
  joint, End Sites. Joints are numbered in file order (depth-first), so parents[j] < j.
- A joint's local translation is its OFFSET, except that each position channel it has
  replaces the matching OFFSET component (the convention of MotionBuilder-style exports
  such as Bandai Namco's, whose non-root position channels repeat the offsets and whose
  root OFFSET would otherwise be counted twice).
- Rotation channels compose in the order written, as intrinsic rotations:
  "Zrotation Xrotation Yrotation" means R = Rz · Rx · Ry acting on column vectors, and
  world_R[j] = world_R[parent] · R[j]; world_p[j] = world_p[parent] + world_R[parent] · t[j].

The writer (`write_bvh`) turns joint positions of our 22-joint SMPL skeleton into a BVH
by inverse kinematics; `motion_from_joints` documents how the rest pose and the rotations
are chosen.
"""

from __future__ import annotations

import logging
import os
import re
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from smoogpt import skeleton as sk
from smoogpt.errors import InputError, MotionFileError

logger = logging.getLogger(__name__)

MAX_FILE_BYTES = 50 * 1024 * 1024   # larger files are refused before reading them
MAX_FRAMES = 100_000                # ~55 minutes at 30 fps
MAX_JOINTS = 1_000
MIN_FRAME_TIME = 1e-4               # 10 kHz
MAX_FRAME_TIME = 1.0                # 1 fps
CM_PER_M = 100.0                    # the writer's unit: centimetres, as most BVH tools expect

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_CHANNEL_CANON = {name.lower(): name for name in POSITION_CHANNELS + ROTATION_CHANNELS}
_AXIS = {"X": 0, "Y": 1, "Z": 2}
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_FRAME_CHARS = re.compile(r"[^0-9eE+\-.\s]")  # anything else in a frame line is not a number
_FRAMES_LINE = re.compile(r"\s*Frames\s*:\s*(\S*)\s*", re.IGNORECASE)
_FRAME_TIME_LINE = re.compile(r"\s*Frame\s+Time\s*:\s*(\S*)\s*", re.IGNORECASE)


class BVHError(MotionFileError):
    """A BVH file or text that cannot be read: malformed, inconsistent or too large."""


@dataclass(frozen=True, eq=False)
class BVHMotion:
    """A parsed BVH: skeleton and per-frame channel values, in the file's units.

    names:            J joint names.
    parents:          J parent indices, -1 for a root; parents[j] < j.
    offsets:          (J, 3) OFFSET of each joint in its parent's frame.
    channels:         per joint, its channel names in file order (e.g. "Zrotation").
    frame_time:       seconds per frame.
    values:           (F, C) float64 channel values, joints in index order, each joint's
                      channels in its `channels` order; C = total channel count.
    end_site_parents: E joint indices that carry an End Site.
    end_site_offsets: (E, 3) End Site offsets in their joint's frame.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    frame_time: float
    values: np.ndarray
    end_site_parents: tuple[int, ...] = ()
    end_site_offsets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        J = len(self.names)
        if len(self.parents) != J or len(self.channels) != J or np.shape(self.offsets) != (J, 3):
            raise ValueError("names, parents, channels and offsets must describe the same joints")
        if any(not (-1 <= p < j) for j, p in enumerate(self.parents)):
            raise ValueError("parents must come before their children (parents[j] < j)")
        values = np.asarray(self.values, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] != sum(len(c) for c in self.channels):
            raise ValueError(f"values must be (F, {sum(len(c) for c in self.channels)}), got {values.shape}")
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "offsets", np.asarray(self.offsets, dtype=np.float64))
        object.__setattr__(self, "end_site_offsets",
                           np.asarray(self.end_site_offsets, dtype=np.float64).reshape(-1, 3))

    # --- sizes and timing ------------------------------------------------------------
    @property
    def num_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def num_joints(self) -> int:
        return len(self.names)

    @property
    def fps(self) -> float:
        """Frame rate; snapped to the nearest integer when the file's rounded Frame Time
        is within 0.01% of it (Frame Time 0.0333333 → 30.0)."""
        rate = 1.0 / self.frame_time
        nearest = round(rate)
        return float(nearest) if nearest > 0 and abs(rate - nearest) <= 1e-4 * nearest else rate

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.num_frames - 1) / self.fps

    def joint_index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no joint named {name!r}") from None

    def channel_columns(self, joint: int) -> range:
        """Columns of `values` holding joint's channels."""
        start = sum(len(c) for c in self.channels[:joint])
        return range(start, start + len(self.channels[joint]))

    # --- kinematics ----------------------------------------------------------------
    def local_translations(self) -> np.ndarray:
        """(F, J, 3) translation of each joint in its parent's frame (OFFSET, with position
        channels replacing the components they name)."""
        out = np.broadcast_to(self.offsets, (self.num_frames, self.num_joints, 3)).copy()
        for j, chans in enumerate(self.channels):
            cols = self.channel_columns(j)
            for col, chan in zip(cols, chans):
                if chan in POSITION_CHANNELS:
                    out[:, j, _AXIS[chan[0]]] = self.values[:, col]
        return out

    def local_rotation_matrices(self) -> np.ndarray:
        """(F, J, 3, 3) rotation of each joint relative to its parent."""
        out = np.broadcast_to(np.eye(3), (self.num_frames, self.num_joints, 3, 3)).copy()
        for j, chans in enumerate(self.channels):
            for col, chan in zip(self.channel_columns(j), chans):
                if chan in ROTATION_CHANNELS:
                    out[:, j] = out[:, j] @ _axis_rotation(chan[0], np.radians(self.values[:, col]))
        return out

    def local_rotations(self) -> tuple[Rotation, ...]:
        """Per joint, a scipy Rotation holding its F local rotations."""
        matrices = self.local_rotation_matrices()
        return tuple(Rotation.from_matrix(matrices[:, j]) for j in range(self.num_joints))

    def world_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions (F, J, 3) and world rotation matrices (F, J, 3, 3)."""
        return forward_kinematics(self.parents, self.local_translations(), self.local_rotation_matrices())

    def world_positions(self) -> np.ndarray:
        """(F, J, 3) joint positions in the file's units and axes."""
        return self.world_transforms()[0]

    def end_site_positions(self) -> np.ndarray:
        """(F, E, 3) End Site positions."""
        positions, rotations = self.world_transforms()
        idx = list(self.end_site_parents)
        return positions[:, idx] + np.einsum("feij,ej->fei", rotations[:, idx], self.end_site_offsets)

    def scaled(self, factor: float) -> BVHMotion:
        """The same motion in other units: offsets, End Sites and position channels × factor."""
        values = self.values.copy()
        for j, chans in enumerate(self.channels):
            for col, chan in zip(self.channel_columns(j), chans):
                if chan in POSITION_CHANNELS:
                    values[:, col] *= factor
        return replace(self, offsets=self.offsets * factor, values=values,
                       end_site_offsets=self.end_site_offsets * factor)


def _axis_rotation(axis: str, radians: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations by `radians` (F,) about the named axis."""
    c, s = np.cos(radians), np.sin(radians)
    out = np.zeros(radians.shape + (3, 3))
    i = _AXIS[axis]
    j, k = (i + 1) % 3, (i + 2) % 3
    out[..., i, i] = 1.0
    out[..., j, j] = c
    out[..., k, k] = c
    out[..., j, k] = -s
    out[..., k, j] = s
    return out


def forward_kinematics(parents, translations: np.ndarray, rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (F, J, 3) and rotations (F, J, 3, 3) from local ones.

    parents: J indices with parents[j] < j (-1 for roots); translations (F, J, 3) in the
    parent's frame; rotations (F, J, 3, 3) relative to the parent. Vectorised over frames.
    """
    F, J = translations.shape[:2]
    world_rot = np.empty((F, J, 3, 3))
    world_pos = np.empty((F, J, 3))
    for j, p in enumerate(parents):
        if p < 0:
            world_rot[:, j] = rotations[:, j]
            world_pos[:, j] = translations[:, j]
        else:
            world_rot[:, j] = world_rot[:, p] @ rotations[:, j]
            world_pos[:, j] = world_pos[:, p] + np.einsum("fij,fj->fi", world_rot[:, p], translations[:, j])
    return world_pos, world_rot


# --- reading ----------------------------------------------------------------------------
def read_bvh(path_or_text: str | os.PathLike) -> BVHMotion:
    """Read a BVH file, or parse BVH text (a str starting with "HIERARCHY" or holding a line break).

    Raises BVHError for anything unreadable, malformed or larger than the limits.
    """
    if isinstance(path_or_text, str) and (path_or_text.lstrip()[:9].upper() == "HIERARCHY"
                                          or "\n" in path_or_text or len(path_or_text) > 4096):
        return parse_bvh(path_or_text)  # text (a path has no line breaks)
    path = Path(path_or_text)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise BVHError(f"{path}: {size / 2**20:.1f} MB is larger than the "
                           f"{MAX_FILE_BYTES / 2**20:.0f} MB a BVH file may have")
        data = path.read_bytes()
    except (OSError, ValueError) as error:  # ValueError: a NUL byte in the path
        reason = getattr(error, "strerror", None) or error
        raise BVHError(f"cannot read BVH file {str(path)[:200]!r}: {reason}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")  # joint names in a legacy encoding; numbers are ASCII anyway
    return parse_bvh(text, source=str(path))


def parse_bvh(text: str, source: str = "<text>") -> BVHMotion:
    """Parse BVH text; `source` names it in error messages. Raises BVHError."""
    if len(text) > MAX_FILE_BYTES:
        raise BVHError(f"{source}: BVH text is larger than {MAX_FILE_BYTES / 2**20:.0f} MB")
    lines = text.splitlines()
    motion_line = next((i for i, line in enumerate(lines) if line.split()[:1] in (["MOTION"], ["motion"])), None)
    if motion_line is None:
        raise BVHError(f"{source}: no MOTION section (the file is truncated or not a BVH)")
    skeleton = _parse_hierarchy(lines[:motion_line], source)
    frame_time, values = _parse_motion(lines, motion_line, sum(len(c) for c in skeleton["channels"]), source)
    return BVHMotion(frame_time=frame_time, values=values, **skeleton)


class _Tokens:
    """The hierarchy's tokens with their line numbers, consumed front to back."""

    def __init__(self, lines: list[str], source: str) -> None:
        self.items = [(tok, n + 1) for n, line in enumerate(lines) for tok in line.split()]
        self.pos = 0
        self.source = source
        self.last_line = len(lines)

    def error(self, message: str) -> BVHError:
        line = self.items[self.pos][1] if self.pos < len(self.items) else self.last_line
        return BVHError(f"{self.source}, line {line}: {message}")

    def done(self) -> bool:
        return self.pos >= len(self.items)

    def peek(self) -> str | None:
        return None if self.done() else self.items[self.pos][0]

    def next(self, what: str) -> str:
        if self.done():
            raise self.error(f"hierarchy ends early: expected {what} before MOTION")
        self.pos += 1
        return self.items[self.pos - 1][0]

    def expect(self, word: str) -> None:
        tok = self.peek()
        if tok is None or tok.upper() != word.upper():
            raise self.error(f"expected {word!r}, found {'end of hierarchy' if tok is None else repr(tok)}")
        self.pos += 1

    def rest_of_line(self) -> list[str]:
        """The tokens after the last one consumed, up to the end of its line."""
        line = self.items[self.pos - 1][1]
        out = []
        while not self.done() and self.items[self.pos][1] == line:
            out.append(self.items[self.pos][0])
            self.pos += 1
        return out

    def number(self, what: str) -> float:
        tok = self.peek()
        if tok is None or not _NUMBER.fullmatch(tok):
            raise self.error(f"expected a number for {what}, found {'nothing' if tok is None else repr(tok)}")
        self.pos += 1
        value = float(tok)
        if not np.isfinite(value):
            raise self.error(f"{what} is out of range: {tok}")
        return value

    def offset(self, owner: str) -> list[float]:
        self.expect("OFFSET")
        return [self.number(f"the OFFSET of {owner}") for _ in range(3)]


def _parse_hierarchy(lines: list[str], source: str) -> dict:
    tokens = _Tokens(lines, source)
    tokens.expect("HIERARCHY")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    end_parents: list[int] = []
    end_offsets: list[list[float]] = []
    open_joints: list[int] = []   # indices of the joints whose braces are open
    if tokens.peek() is None or tokens.peek().upper() != "ROOT":
        raise tokens.error("expected ROOT after HIERARCHY")
    while not tokens.done():
        keyword = tokens.next("a joint").upper()
        if keyword in ("ROOT", "JOINT"):
            if (keyword == "ROOT") != (not open_joints):
                raise tokens.error("ROOT inside another joint" if keyword == "ROOT" else "JOINT outside any ROOT")
            name_tokens = tokens.rest_of_line()
            if name_tokens and name_tokens[-1] == "{":
                name_tokens.pop()
                tokens.pos -= 1  # leave the brace for expect()
            name = " ".join(name_tokens)
            if not name or "{" in name or "}" in name:
                raise tokens.error(f"{keyword} without a valid name")
            if name in names:
                raise tokens.error(f"duplicate joint name {name!r}")
            if len(names) >= MAX_JOINTS:
                raise tokens.error(f"more than {MAX_JOINTS} joints")
            tokens.expect("{")
            offset = tokens.offset(f"joint {name!r}")
            tokens.expect("CHANNELS")
            count = tokens.number(f"the channel count of {name!r}")
            if count != int(count) or not 0 <= count <= 6:
                raise tokens.error(f"joint {name!r}: channel count must be 0..6, got {count:g}")
            chans = []
            for _ in range(int(count)):
                chan = _CHANNEL_CANON.get(tokens.next(f"a channel name of {name!r}").lower())
                if chan is None:
                    tokens.pos -= 1
                    raise tokens.error(f"joint {name!r}: expected {int(count)} channel names "
                                       f"(Xposition ... Zrotation), found {tokens.peek()!r}")
                if chan in chans:
                    raise tokens.error(f"joint {name!r}: channel {chan} listed twice")
                chans.append(chan)
            names.append(name)
            parents.append(open_joints[-1] if open_joints else -1)
            offsets.append(offset)
            channels.append(tuple(chans))
            open_joints.append(len(names) - 1)
        elif keyword == "END":
            tokens.expect("Site")
            if not open_joints:
                raise tokens.error("End Site outside any joint")
            tokens.expect("{")
            end_offsets.append(tokens.offset(f"the End Site of {names[open_joints[-1]]!r}"))
            tokens.expect("}")
            end_parents.append(open_joints[-1])
        elif keyword == "}":
            if not open_joints:
                tokens.pos -= 1
                raise tokens.error("'}' without a matching '{'")
            open_joints.pop()
        else:
            tokens.pos -= 1
            raise tokens.error(f"unexpected {keyword!r} in the hierarchy (expected JOINT, End Site or '}}')")
    if open_joints:
        raise tokens.error(f"joint {names[open_joints[-1]]!r} is not closed with '}}' before MOTION")
    if not any(channels):
        raise tokens.error("the skeleton has no channels")
    return {"names": tuple(names), "parents": tuple(parents), "offsets": np.array(offsets, dtype=np.float64),
            "channels": tuple(channels), "end_site_parents": tuple(end_parents),
            "end_site_offsets": np.array(end_offsets, dtype=np.float64).reshape(-1, 3)}


def _parse_motion(lines: list[str], motion_line: int, num_channels: int, source: str) -> tuple[float, np.ndarray]:
    rest = [(n + 1, line) for n, line in enumerate(lines) if n > motion_line and line.strip()]
    if len(lines[motion_line].split()) != 1:
        raise BVHError(f"{source}, line {motion_line + 1}: unexpected text after MOTION")
    if len(rest) < 2:
        raise BVHError(f"{source}: the MOTION section needs 'Frames:' and 'Frame Time:' lines")
    (frames_no, frames_line), (time_no, time_line) = rest[0], rest[1]
    match = _FRAMES_LINE.fullmatch(frames_line)
    if not match or not re.fullmatch(r"[0-9]+", match.group(1)):
        raise BVHError(f"{source}, line {frames_no}: expected 'Frames: <count>', found {frames_line.strip()[:60]!r}")
    num_frames = int(match.group(1)) if len(match.group(1)) <= 9 else MAX_FRAMES + 1
    if not 1 <= num_frames <= MAX_FRAMES:
        raise BVHError(f"{source}, line {frames_no}: frame count {num_frames} is outside 1..{MAX_FRAMES}")
    match = _FRAME_TIME_LINE.fullmatch(time_line)
    if not match or not _NUMBER.fullmatch(match.group(1)):
        raise BVHError(f"{source}, line {time_no}: expected 'Frame Time: <seconds>', found {time_line.strip()[:60]!r}")
    frame_time = float(match.group(1))
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise BVHError(f"{source}, line {time_no}: frame time {frame_time:g} s is outside "
                       f"{MIN_FRAME_TIME:g}..{MAX_FRAME_TIME:g} s")
    frames = rest[2:]
    if len(frames) != num_frames:
        problem = "the file is truncated" if len(frames) < num_frames else "extra lines follow the frames"
        raise BVHError(f"{source}: the header says {num_frames} frames but {len(frames)} frame lines follow "
                       f"({problem})")
    rows = []
    for line_no, line in frames:
        row = line.split()
        if len(row) != num_channels:
            raise BVHError(f"{source}, line {line_no}: {len(row)} values, the skeleton has {num_channels} channels")
        rows.append(row)
    bad = next(((n, line) for n, line in frames if _FRAME_CHARS.search(line)), None)
    if bad is None:
        try:
            values = np.array(rows, dtype=np.float64)
        except ValueError:  # right characters, wrong shape ("1..2", "3-4"): find the token
            bad = next(((n, line) for n, line in frames if any(not _NUMBER.fullmatch(t) for t in line.split())),
                       frames[0])
    if bad is not None:
        raise BVHError(f"{source}, line {bad[0]}: non-numeric value {_first_bad_token(bad[1])!r}")
    if not np.isfinite(values).all():
        row = int(np.argwhere(~np.isfinite(values))[0, 0])
        raise BVHError(f"{source}, line {frames[row][0]}: value out of range (overflows to infinity)")
    return frame_time, values


def _first_bad_token(line: str) -> str:
    return next((t for t in line.split() if not _NUMBER.fullmatch(t)), line.strip())[:40]


# --- writing any BVHMotion ----------------------------------------------------------------
def format_bvh(motion: BVHMotion, precision: int = 6) -> str:
    """BVH text for `motion`: plain standard syntax, tab-indented, depth-first joint order."""
    children = [[] for _ in motion.names]
    roots = []
    for j, p in enumerate(motion.parents):
        (children[p] if p >= 0 else roots).append(j)
    ends = [[] for _ in motion.names]
    for e, j in enumerate(motion.end_site_parents):
        ends[j].append(e)

    def fmt(vec) -> str:
        return " ".join(_format_number(v, precision) for v in vec)

    out = ["HIERARCHY"]
    order: list[int] = []
    stack: list[tuple[int, int, bool]] = [(r, 0, False) for r in reversed(roots)]
    while stack:  # iterative depth-first walk; (joint, depth, closing?)
        j, depth, closing = stack.pop()
        pad = "\t" * depth
        if closing:
            for e in ends[j]:
                out += [f"{pad}\tEnd Site", f"{pad}\t{{",
                        f"{pad}\t\tOFFSET {fmt(motion.end_site_offsets[e])}", f"{pad}\t}}"]
            out.append(f"{pad}}}")
            continue
        order.append(j)
        keyword = "ROOT" if motion.parents[j] < 0 else "JOINT"
        chans = motion.channels[j]
        out += [f"{pad}{keyword} {motion.names[j]}", f"{pad}{{", f"{pad}\tOFFSET {fmt(motion.offsets[j])}",
                f"{pad}\tCHANNELS {len(chans)}{''.join(' ' + c for c in chans)}"]
        stack.append((j, depth, True))
        stack.extend((c, depth + 1, False) for c in reversed(children[j]))
    columns = [c for j in order for c in motion.channel_columns(j)]
    out += ["MOTION", f"Frames: {motion.num_frames}", f"Frame Time: {motion.frame_time:.8f}"]
    out += [fmt(row) for row in motion.values[:, columns]]
    return "\n".join(out) + "\n"


def _format_number(value: float, precision: int) -> str:
    text = f"{value:.{precision}f}"
    return "0" if text.lstrip("-").strip("0.") == "" else text  # no "-0.000000"


def save_bvh(path: str | os.PathLike, motion: BVHMotion, precision: int = 6) -> Path:
    """Write `motion` to `path` as BVH text; returns the path."""
    path = Path(path)
    path.write_text(format_bvh(motion, precision), encoding="utf-8")
    return path


# --- our skeleton → BVH by inverse kinematics ------------------------------------------------
def _children(parents) -> list[list[int]]:
    kids: list[list[int]] = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            kids[p].append(j)
    return kids


def _tpose_directions() -> np.ndarray:
    """(22, 3) unit rest direction of each bone of the written skeleton: a T-pose.

    HumanML3D's REST_DIRECTIONS hang the arms down and point the head forward; the BVH
    rest pose instead holds the arms out sideways (each arm bone along its collar's
    direction) and the head up. Single-child joints are rotated by the shortest arc from
    this rest direction, which is singular only when the bone points exactly opposite it:
    for a T-pose that is an arm pointing into the chest, a knee or elbow folded flat
    backwards, or a thigh pointing straight up: poses a body does not reach. (With the arms
    hanging down in the rest pose, raising them overhead would pass through the singularity.)
    """
    directions = sk.REST_DIRECTIONS.copy()
    for side in ("left", "right"):
        lateral = sk.REST_DIRECTIONS[sk.JOINT_INDEX[f"{side}_collar"]]
        for joint in sk.PART_JOINTS[f"{side}_arm"]:
            directions[joint] = lateral
    directions[sk.JOINT_INDEX["head"]] = sk.REST_DIRECTIONS[sk.JOINT_INDEX["neck"]]
    return directions


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors along the last axis, and a mask of those too short to have a direction."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    short = norm[..., 0] < 1e-9
    return v / np.where(short[..., None], 1.0, norm), short


def shortest_arc(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(T, 3, 3) minimal rotations taking the unit vector `source` (3,) onto the directions
    `target` (T, 3). Zero-length targets give the identity; an exactly opposite target gives
    a half turn about an axis perpendicular to `source`."""
    a = source / np.linalg.norm(source)
    b, short = _unit(target)
    b[short] = a
    w = 1.0 + b @ a
    xyz = np.cross(a, b)
    opposite = w < 1e-9
    if opposite.any():
        perp = np.cross(a, np.eye(3)[np.argmin(np.abs(a))])
        xyz[opposite] = perp / np.linalg.norm(perp)
        w[opposite] = 0.0
    return Rotation.from_quat(np.concatenate([xyz, w[:, None]], axis=1)).as_matrix()


def _kabsch(rest: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """(T, 3, 3) rotations R minimising Σ_k w_k |R rest_k − target_tk|²: rest (K, 3), target (T, K, 3)."""
    w = np.ones(len(rest)) if weights is None else np.asarray(weights, dtype=np.float64)
    h = np.einsum("tki,kj,k->tij", target, rest, w)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(u @ vt))
    d[d == 0] = 1.0
    u[:, :, 2] *= d[:, None]
    return u @ vt


CENTRE_CHILD_WEIGHT = 5.0


def _body_frame(lateral: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(T, 3, 3) right-handed frames with columns x = lateral (towards the left), y = up made
    orthogonal to it, z = x × y (forward): the body's canonical axes at rest."""
    x, short = _unit(lateral)
    x[short] = (1.0, 0.0, 0.0)
    y = up - np.sum(up * x, axis=-1, keepdims=True) * x
    y, short = _unit(y)
    if short.any():  # no usable up vector: any perpendicular keeps the frame a rotation
        y[short] = _unit(np.cross(x[short], np.eye(3)[np.argmin(np.abs(x[short]), axis=-1)]))[0]
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def _euler_filter(angles: np.ndarray) -> np.ndarray:
    """Make (T, J, 3) Tait-Bryan angles (degrees) continuous over time.

    Each frame's triple (a, b, c) has a twin (a+180, 180−b, c+180) giving the same rotation,
    and every angle may move by whole turns. Frame by frame, keep whichever twin, shifted by
    whole turns, lies closest to the previous frame: no 360° pops when the character turns
    around, no flips when the middle angle crosses ±90°.
    """
    out = angles.copy()
    twin = angles + np.array([180.0, 0.0, 180.0])
    twin[..., 1] = 180.0 - angles[..., 1]
    for t in range(1, len(angles)):
        prev = out[t - 1]
        a = angles[t] + 360.0 * np.round((prev - angles[t]) / 360.0)
        b = twin[t] + 360.0 * np.round((prev - twin[t]) / 360.0)
        use_twin = np.abs(b - prev).sum(-1) < np.abs(a - prev).sum(-1)
        out[t] = np.where(use_twin[:, None], b, a)
    return out


def _check_joints(joints) -> np.ndarray:
    joints = np.asarray(joints)
    if joints.ndim != 3 or joints.shape[1:] != (sk.NUM_JOINTS, 3) or len(joints) < 1:
        raise InputError(f"expected joint positions of shape (T, {sk.NUM_JOINTS}, 3) with T ≥ 1, got {joints.shape}")
    if not np.issubdtype(joints.dtype, np.number) or not np.isfinite(joints).all():
        raise InputError("joint positions contain NaN, infinity or non-numeric values")
    return joints.astype(np.float64)


def _check_order(rotation_order: str) -> str:
    order = str(rotation_order).upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise InputError(f"rotation order must be a permutation of XYZ (e.g. ZXY), got {rotation_order!r}")
    return order


def motion_from_joints(joints: np.ndarray, fps: float = sk.FPS, rotation_order: str = "ZXY") -> BVHMotion:
    """Inverse kinematics: (T, 22, 3) joint positions in metres (Y up) → BVHMotion in cm.

    Skeleton: our 22 joints with their SMPL names, the root (pelvis) with position and
    rotation channels, every other joint rotation-only, End Sites on the five leaves.

    Rest pose (OFFSETs), chosen per motion so the positions come back:
    - a bone's length is its median length over the motion;
    - children of a single-child joint rest along `_tpose_directions` (a T-pose);
    - children of the two multi-child joints (pelvis: hips + spine1; spine3: neck +
      collars) keep their actual layout: per frame, a body frame is built from two
      vectors (left child − right child, the centre child's bone), each child's bone is
      expressed in it, and the median over frames is the rest offset. The joint's rotation
      is then the least-squares (Kabsch) fit of those three rest offsets to the three
      bones, exact while the three children move rigidly together, as in any FK motion.

    Rotations, parents first: a multi-child joint takes its Kabsch fit; a single-child
    joint the shortest arc from its child's rest direction to the bone seen in the
    parent's frame (so bones do not twist: the twist about a bone cannot be seen in joint
    positions, and shortest arcs keep it continuous); a leaf keeps its parent's rotation.
    Euler angles are then made continuous over time (`_euler_filter`).

    Joint positions are reproduced exactly when every bone keeps a constant length and
    the multi-child groups stay rigid; otherwise (joints predicted frame by frame) bones
    take their median length and the rotations keep their directions.
    """
    joints = _check_joints(joints)
    order = _check_order(rotation_order)
    if not (np.isfinite(fps) and 0 < fps <= 1.0 / MIN_FRAME_TIME):
        raise InputError(f"fps must be in (0, {1.0 / MIN_FRAME_TIME:g}], got {fps}")
    positions = joints * CM_PER_M
    T = len(positions)
    parents = sk.PARENTS
    kids = _children(parents)
    bones = positions - positions[:, [max(p, 0) for p in parents]]        # (T, 22, 3); root row is zero
    lengths = np.median(np.linalg.norm(bones, axis=-1), axis=0)           # (22,)
    rest_dirs = _tpose_directions()
    offsets = np.zeros((sk.NUM_JOINTS, 3))
    world = np.empty((T, sk.NUM_JOINTS, 3, 3))
    local = np.empty((T, sk.NUM_JOINTS, 3, 3))
    for j in range(sk.NUM_JOINTS):  # PARENTS is topologically ordered
        parent_world = world[:, parents[j]] if parents[j] >= 0 else np.broadcast_to(np.eye(3), (T, 3, 3))
        if len(kids[j]) >= 2:
            centre = next(c for c in kids[j] if sk.MIRROR_JOINTS[c] == c)
            left = next(c for c in kids[j] if sk.JOINT_NAMES[c].startswith("left_"))
            frame = _body_frame(bones[:, left] - bones[:, sk.MIRROR_JOINTS[left]], bones[:, centre])
            in_frame = np.einsum("tji,tkj->tki", frame, bones[:, kids[j]])     # frameᵀ · bone
            offsets[kids[j]] = np.median(in_frame, axis=0)
            # The centre child (spine, neck) weighs most: a predicted motion's three children do
            # not move rigidly together, and an even fit tilted the trunk (a bow lost 5°).
            weights = [CENTRE_CHILD_WEIGHT if c == centre else 1.0 for c in kids[j]]
            world[:, j] = _kabsch(offsets[kids[j]], bones[:, kids[j]], weights)
        elif len(kids[j]) == 1:
            child = kids[j][0]
            offsets[child] = rest_dirs[child] * lengths[child]
            seen = np.einsum("tji,tj->ti", parent_world, bones[:, child])     # parentᵀ · bone
            world[:, j] = parent_world @ shortest_arc(rest_dirs[child], seen)
        else:
            world[:, j] = parent_world
        local[:, j] = np.swapaxes(parent_world, -1, -2) @ world[:, j]
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        euler = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_euler(order, degrees=True)
    euler = _euler_filter(euler.reshape(T, sk.NUM_JOINTS, 3))
    rotation_channels = tuple(f"{axis}rotation" for axis in order)
    channels = tuple((POSITION_CHANNELS + rotation_channels) if p < 0 else rotation_channels for p in parents)
    columns = [np.concatenate([positions[:, 0], euler[:, 0]], axis=1)] + [euler[:, j] for j in range(1, sk.NUM_JOINTS)]
    leaves = tuple(j for j in range(sk.NUM_JOINTS) if not kids[j])
    # End Sites continue each leaf's bone by half its length so viewers draw the last bone.
    end_offsets = np.array([0.5 * offsets[j] for j in leaves])
    return BVHMotion(names=sk.JOINT_NAMES, parents=parents, offsets=offsets, channels=channels,
                     frame_time=1.0 / fps, values=np.concatenate(columns, axis=1),
                     end_site_parents=leaves, end_site_offsets=end_offsets)


def rigid_joints(joints: np.ndarray) -> np.ndarray:
    """The motion fitted to one rigid skeleton: `motion_from_joints` (each bone at its median
    length, rotations by IK), then forward kinematics, in metres. What a BVH of `joints`
    holds: joints, features, video and BVH made from this agree to float precision, while
    predicted joints do not keep their bone lengths (seen: hip-bone angles over 118-150°
    within one clip, 9.7 mm between a clip and its BVH)."""
    motion = motion_from_joints(joints)
    world, _ = forward_kinematics(motion.parents, motion.local_translations(), motion.local_rotation_matrices())
    return (world / CM_PER_M).astype(np.float32)


def rigid_motion(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(features (T, 263), joints (T, 22, 3)) of a motion fitted to one rigid skeleton
    (`rigid_joints`), so that the video, joints.npy, the features and the BVH are one
    motion: decoded joints do not keep their bone lengths. The planted feet are put back
    where `joints` has them (`smoogpt.motion.gait.plant_feet`, bone lengths kept), and a limb
    the fit put through the floor is bent back above it (`gait.lift_limbs_to_floor`; the floor:
    y = 0, or lower where the feet mostly stand lower)."""
    from smoogpt.motion.gait import lift_limbs_to_floor, plant_feet
    from smoogpt.motion.representation import features_from_joints, joints_from_features

    planted = plant_feet(rigid_joints(joints), joints)
    feet = planted[:, [sk.FOOT_JOINTS_LEFT[0], sk.FOOT_JOINTS_LEFT[1], sk.FOOT_JOINTS_RIGHT[0],
                       sk.FOOT_JOINTS_RIGHT[1]], 1]
    lifted, _ = lift_limbs_to_floor(planted, floor=min(0.0, float(np.median(feet.min(axis=1)))))
    fitted = features_from_joints(lifted)   # one frame fewer: repeat the last
    features = np.concatenate([fitted, fitted[-1:]]).astype(np.float32)
    return features, joints_from_features(features)


def write_bvh(path: str | os.PathLike, joints: np.ndarray, fps: float = sk.FPS,
              rotation_order: str = "ZXY") -> BVHMotion:
    """Write (T, 22, 3) joint positions (metres, Y up) as a BVH file in centimetres.

    Loadable by Blender's BVH importer and read back by `read_bvh` (whose FK reproduces
    the positions; see `motion_from_joints` for when exactly). Returns the motion written.
    ZXY, the default, keeps a Y-up character's heading in the last, unconstrained angle;
    with XYZ the root is in gimbal lock whenever the character faces ±X, where its angles
    change fast from frame to frame (the rotation itself stays continuous).
    """
    motion = motion_from_joints(joints, fps=fps, rotation_order=rotation_order)
    save_bvh(path, motion)
    logger.debug("wrote %s: %d frames at %g fps", path, motion.num_frames, fps)
    return motion


def write_bvh_from_features(path: str | os.PathLike, features: np.ndarray, fps: float = sk.FPS,
                            rotation_order: str = "ZXY") -> BVHMotion:
    """Write 263-d HumanML3D features (T, 263) as a BVH: joints by `joints_from_features`,
    then `write_bvh`. Predicted joints do not keep exact bone lengths, so the file holds
    each bone at its median length along the predicted directions."""
    from smoogpt.motion.representation import joints_from_features  # the representation is optional here

    return write_bvh(path, joints_from_features(features), fps=fps, rotation_order=rotation_order)
