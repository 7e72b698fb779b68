"""Acclaim ASF/AMC motion files (the CMU and HDM05 format): a strict reader with forward kinematics.

    skeleton = parse_asf(asf_text)                  # bones: direction, length, axis, dof; hierarchy
    frames = parse_amc(amc_text, skeleton)          # per bone (F, dof) values
    local = local_motion_from_asf_amc(skeleton, frames, fps=120)   # → retarget.LocalMotion
    joints, report = read_asf_amc(asf_text, amc_text, fps=120)     # (T, 22, 3) metres, 20 fps

The format (Acclaim's ASF/AMC, as Vicon, CMU and HDM05 write it):
- ASF sections `:units` (`length` L: one length unit is 1/L inch, so metres = units ×
  0.0254 / L; `angle deg|rad`), `:root` (`order` of the AMC root values, `axis` order and
  `orientation` angles), `:bonedata` (per bone: `name`, `direction` — a unit vector in the
  world frame of the rest pose —, `length`, `axis a b c XYZ`, optional `dof rx ry rz`) and
  `:hierarchy` (lines `parent child child ...`).
- AMC: header lines (`:FULLY-SPECIFIED`, `:DEGREES` or `:RADIANS`), then per frame its
  number on a line followed by one line per bone with dof: `bone v1 v2 ...` in the bone's
  dof order (the root: its `order`).

Rotations (column vectors). A bone's `axis` gives C, the orientation of its local frame
in the rest pose's world frame: for `axis a b c XYZ`, C = Rz(c)·Ry(b)·Rx(a) (the rotations
applied about x, then y, then z — Acclaim writes row vectors, v·Cx·Cy·Cz). Its AMC values
give M the same way, in the order the dof line lists them. The bone's rotation relative
to its parent, in world-frame coordinates, is L = C·M·C⁻¹, so its world rotation relative
to the rest pose is W = W_parent·L, and the bone's end = its start + W·(direction · length).
A bone starts where its parent ends; the root's bones start at the root translation.
In `retarget.LocalMotion` terms: one joint per bone at the bone's start (named after the
bone; the root is "root"), with translation = the parent bone's vector and rotation L,
plus an end joint "<bone>_end" for each leaf bone.

Everything a file can get wrong (no `:bonedata`, a bone without `direction`, a child
named in `:hierarchy` that no bone defines, a truncated or non-numeric frame, NaN or inf)
raises `AsfAmcError` (a MotionFileError) naming the line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from smoogpt import skeleton as sk
from smoogpt.errors import MotionFileError
from smoogpt.motion.retarget import LocalMotion, RetargetReport, retarget_local

MAX_FRAMES = 200_000
MAX_BONES = 200
INCH = 0.0254
_ROTATION_DOFS = {"rx": "x", "ry": "y", "rz": "z"}
_TRANSLATION_DOFS = {"tx": 0, "ty": 1, "tz": 2}


class AsfAmcError(MotionFileError):
    """An ASF or AMC file that cannot be read: malformed, inconsistent or too large."""


@dataclass(frozen=True)
class Bone:
    """One ASF bone: `direction` (3,) unit vector in the rest pose's world frame, `length`
    in ASF units, `axis` (3,) angles with `axis_order` (e.g. "xyz"), `dof` its AMC channels."""

    name: str
    direction: np.ndarray
    length: float
    axis: np.ndarray
    axis_order: str
    dof: tuple[str, ...]


@dataclass(frozen=True)
class AsfSkeleton:
    """A parsed ASF: bones in file order, the root's channel order and axis, the parent of
    each bone ("root" for the root's children), units."""

    bones: dict[str, Bone]
    parent: dict[str, str]
    root_order: tuple[str, ...]
    root_axis: np.ndarray
    root_axis_order: str
    length_unit: float          # the ASF `:units length` value
    angle_unit: str             # "deg" or "rad"

    @property
    def metres_per_unit(self) -> float:
        return INCH / self.length_unit

    def order(self) -> list[str]:
        """Bone names, every parent before its children (depth first from the root)."""
        children: dict[str, list[str]] = {}
        for child, parent in self.parent.items():
            children.setdefault(parent, []).append(child)
        out, stack = [], list(reversed(children.get("root", [])))
        while stack:
            name = stack.pop()
            out.append(name)
            stack.extend(reversed(children.get(name, [])))
        return out


def _clean_lines(text: str) -> list[tuple[int, str]]:
    """(line number, content) of the non-empty lines, comments (#...) removed."""
    out = []
    for number, line in enumerate(text.replace("\r\n", "\n").replace("\r", "\n").split("\n"), start=1):
        line = line.split("#", 1)[0].strip()
        if line:
            out.append((number, line))
    return out


def _floats(values: list[str], what: str, number: int, source: str) -> np.ndarray:
    try:
        out = np.array([float(v) for v in values], dtype=np.float64)
    except ValueError:
        raise AsfAmcError(f"{source} line {number}: {what} must be numbers, got {' '.join(values)!r}") from None
    if not np.all(np.isfinite(out)):
        raise AsfAmcError(f"{source} line {number}: {what} contains NaN or inf")
    return out


def _axis_order(token: str, number: int, source: str) -> str:
    order = token.lower()
    if sorted(order) != ["x", "y", "z"]:
        raise AsfAmcError(f"{source} line {number}: axis order must be a permutation of XYZ, got {token!r}")
    return order


def parse_asf(text: str, source: str = "ASF") -> AsfSkeleton:
    """Parse an ASF skeleton; AsfAmcError for anything missing or malformed."""
    lines = _clean_lines(text)
    sections: dict[str, list[tuple[int, str]]] = {}
    current = None
    for number, line in lines:
        if line.startswith(":"):
            keyword, _, rest = line[1:].partition(" ")
            current = keyword.lower()
            sections.setdefault(current, [])
            if rest.strip():
                sections[current].append((number, rest.strip()))
        elif current is not None:
            sections[current].append((number, line))
    for required in ("bonedata", "hierarchy"):
        if required not in sections:
            raise AsfAmcError(f"{source}: no ':{required}' section: not an Acclaim ASF skeleton")

    length_unit, angle_unit = 1.0, "deg"
    for number, line in sections.get("units", []):
        words = line.split()
        if len(words) >= 2 and words[0].lower() == "length":
            length_unit = float(_floats(words[1:2], "units length", number, source)[0])
            if length_unit <= 0:
                raise AsfAmcError(f"{source} line {number}: units length must be positive")
        elif len(words) >= 2 and words[0].lower() == "angle":
            angle_unit = words[1].lower()[:3]
            if angle_unit not in ("deg", "rad"):
                raise AsfAmcError(f"{source} line {number}: angle unit must be deg or rad, got {words[1]!r}")

    root_order: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis, root_axis_order = np.zeros(3), "xyz"
    for number, line in sections.get("root", []):
        words = line.split()
        key = words[0].lower()
        if key == "order":
            root_order = tuple(w.lower() for w in words[1:])
            unknown = [w for w in root_order if w not in _ROTATION_DOFS and w not in _TRANSLATION_DOFS]
            if unknown or len(set(root_order)) != len(root_order):
                raise AsfAmcError(f"{source} line {number}: root order must list TX TY TZ RX RY RZ, got {line!r}")
        elif key == "axis" and len(words) == 2:
            root_axis_order = _axis_order(words[1], number, source)
        elif key == "orientation":
            root_axis = _floats(words[1:4], "root orientation", number, source)
            if len(root_axis) != 3:
                raise AsfAmcError(f"{source} line {number}: root orientation needs 3 angles")

    bones: dict[str, Bone] = {}
    block: dict[str, tuple[int, list[str]]] | None = None
    begin_line = 0
    for number, line in sections["bonedata"]:
        words = line.split()
        key = words[0].lower()
        if key == "begin":
            block, begin_line = {}, number
        elif key == "end":
            if block is None:
                raise AsfAmcError(f"{source} line {number}: 'end' without 'begin' in :bonedata")
            bone = _bone(block, begin_line, source)
            if bone.name in bones or bone.name == "root":
                raise AsfAmcError(f"{source} line {begin_line}: bone {bone.name!r} defined twice")
            bones[bone.name] = bone
            if len(bones) > MAX_BONES:
                raise AsfAmcError(f"{source}: more than {MAX_BONES} bones")
            block = None
        elif block is not None and key != "limits" and not line.startswith("("):
            block[key] = (number, words[1:])
    if block is not None:
        raise AsfAmcError(f"{source}: the last bone of :bonedata has no 'end' (truncated file?)")
    if not bones:
        raise AsfAmcError(f"{source}: ':bonedata' defines no bones")

    parent: dict[str, str] = {}
    for number, line in sections["hierarchy"]:
        words = line.split()
        if words[0].lower() in ("begin", "end"):
            continue
        for name in [words[0]] + words[1:]:
            if name != "root" and name not in bones:
                raise AsfAmcError(f"{source} line {number}: :hierarchy names bone {name!r}, which :bonedata "
                                  f"does not define")
        for child in words[1:]:
            if child in parent or child == "root":
                raise AsfAmcError(f"{source} line {number}: bone {child!r} has two parents in :hierarchy")
            parent[child] = words[0]
    skeleton = AsfSkeleton(bones, parent, root_order, root_axis, root_axis_order, length_unit, angle_unit)
    reached = set(skeleton.order())
    unattached = [name for name in bones if name not in reached]
    if unattached:
        raise AsfAmcError(f"{source}: bones not connected to the root in :hierarchy: {', '.join(unattached[:10])}")
    return skeleton


def _bone(block: dict[str, tuple[int, list[str]]], begin: int, source: str) -> Bone:
    for key in ("name", "direction", "length", "axis"):
        if key not in block:
            raise AsfAmcError(f"{source} line {begin}: a bone has no '{key}'")
    number, words = block["name"]
    if len(words) != 1:
        raise AsfAmcError(f"{source} line {number}: a bone name must be one word")
    name = words[0]
    number, words = block["direction"]
    direction = _floats(words, f"direction of {name}", number, source)
    if len(direction) != 3:
        raise AsfAmcError(f"{source} line {number}: direction of {name} needs 3 numbers")
    number, words = block["length"]
    length = _floats(words[:1], f"length of {name}", number, source)
    if len(length) != 1 or length[0] < 0:
        raise AsfAmcError(f"{source} line {number}: length of {name} must be one number ≥ 0")
    number, words = block["axis"]
    if len(words) != 4:
        raise AsfAmcError(f"{source} line {number}: axis of {name} needs 3 angles and an order (e.g. '0 0 20 XYZ')")
    axis = _floats(words[:3], f"axis of {name}", number, source)
    axis_order = _axis_order(words[3], number, source)
    dof: tuple[str, ...] = ()
    if "dof" in block:
        number, words = block["dof"]
        dof = tuple(w.lower() for w in words)
        bad = [w for w in dof if w not in _ROTATION_DOFS]
        if bad or len(set(dof)) != len(dof) or not dof:
            raise AsfAmcError(f"{source} line {number}: dof of {name} must be rotations rx/ry/rz "
                              f"(bone translations and 'l' are not supported), got {' '.join(words)!r}")
    norm = float(np.linalg.norm(direction))
    unit = direction / norm if norm > 0 else direction
    return Bone(name, unit, float(length[0]), axis, axis_order, dof)


_FRAME_NUMBER = re.compile(r"^\d+$")


def parse_amc(text: str, skeleton: AsfSkeleton, source: str = "AMC",
              max_frames: int = MAX_FRAMES) -> dict[str, np.ndarray]:
    """Per bone with dof (and "root"), its (F, n) values in radians (root translations in
    ASF units). AsfAmcError for a truncated, incomplete or non-numeric file."""
    expected = {"root": len(skeleton.root_order)}
    expected.update({name: len(bone.dof) for name, bone in skeleton.bones.items() if bone.dof})
    radians = skeleton.angle_unit == "rad"
    frames: list[dict[str, np.ndarray]] = []
    current: dict[str, np.ndarray] | None = None
    frame_line = 0
    header_done = False

    def finish(number: int) -> None:
        missing = [name for name in expected if name not in current]
        if missing:
            raise AsfAmcError(f"{source} line {number}: frame {len(frames) + 1} (from line {frame_line}) lacks "
                              f"the bones {', '.join(missing[:8])}{' ...' if len(missing) > 8 else ''} "
                              f"(truncated file?)")
        frames.append(current)

    for number, line in _clean_lines(text):
        if line.startswith(":"):
            if header_done:
                raise AsfAmcError(f"{source} line {number}: header line {line!r} after the first frame")
            keyword = line[1:].split()[0].upper() if line[1:].split() else ""
            if keyword == "DEGREES":
                radians = False
            elif keyword == "RADIANS":
                radians = True
            continue
        if _FRAME_NUMBER.match(line):
            header_done = True
            if current is not None:
                finish(number)
            if len(frames) >= max_frames:
                raise AsfAmcError(f"{source}: more than {max_frames} frames")
            if int(line) != len(frames) + 1 and not (not frames and int(line) == 0):
                raise AsfAmcError(f"{source} line {number}: frame number {line} where {len(frames) + 1} was expected")
            current, frame_line = {}, number
            continue
        if current is None:
            raise AsfAmcError(f"{source} line {number}: bone values before the first frame number: {line[:60]!r}")
        words = line.split()
        name = words[0]
        if name not in expected:
            raise AsfAmcError(f"{source} line {number}: bone {name!r} has no dof in the ASF skeleton")
        if name in current:
            raise AsfAmcError(f"{source} line {number}: bone {name!r} appears twice in frame {len(frames) + 1}")
        values = _floats(words[1:], f"the values of {name}", number, source)
        if len(values) != expected[name]:
            raise AsfAmcError(f"{source} line {number}: {name} has {len(values)} values, its dof needs "
                              f"{expected[name]} (truncated line?)")
        current[name] = values
    if current is None:
        raise AsfAmcError(f"{source}: no frames (an AMC file lists a frame number, then one line per bone)")
    finish(number)
    out = {name: np.stack([frame[name] for frame in frames]) for name in expected}
    to_radians = 1.0 if radians else np.pi / 180.0
    root_rotations = [i for i, channel in enumerate(skeleton.root_order) if channel in _ROTATION_DOFS]
    out["root"][:, root_rotations] *= to_radians
    for name in expected:
        if name != "root":
            out[name] = out[name] * to_radians
    return out


def _axis_matrix(angles: np.ndarray, order: str, radians: bool) -> np.ndarray:
    return Rotation.from_euler(order, angles if radians else np.radians(angles)).as_matrix()


def local_motion_from_asf_amc(skeleton: AsfSkeleton, values: dict[str, np.ndarray], fps: float,
                              skip_frames: int = 0) -> LocalMotion:
    """The ASF/AMC motion as a LocalMotion in metres (see the module docstring)."""
    radians = skeleton.angle_unit == "rad"
    frames = len(values["root"]) - skip_frames
    if frames < 1:
        raise AsfAmcError(f"cannot skip {skip_frames} of {len(values['root'])} frames")
    order = skeleton.order()
    names = ["root"] + order
    index = {name: i for i, name in enumerate(names)}
    parents = [-1] + [index[skeleton.parent[name]] for name in order]
    translations = np.zeros((frames, len(names), 3))
    rotations = np.broadcast_to(np.eye(3), (frames, len(names), 3, 3)).copy()

    root = values["root"][skip_frames:]
    for column, channel in enumerate(skeleton.root_order):
        if channel in _TRANSLATION_DOFS:
            translations[:, 0, _TRANSLATION_DOFS[channel]] = root[:, column]
    rot_columns = [c for c, channel in enumerate(skeleton.root_order) if channel in _ROTATION_DOFS]
    if rot_columns:
        sequence = "".join(_ROTATION_DOFS[skeleton.root_order[c]] for c in rot_columns)
        axis = _axis_matrix(skeleton.root_axis, skeleton.root_axis_order, radians)
        motion = Rotation.from_euler(sequence, root[:, rot_columns]).as_matrix()
        rotations[:, 0] = axis @ motion @ axis.T

    for name in order:
        bone = skeleton.bones[name]
        j = index[name]
        parent = skeleton.parent[name]
        if parent != "root":
            above = skeleton.bones[parent]
            translations[:, j] = above.direction * above.length
        if bone.dof:
            axis = _axis_matrix(bone.axis, bone.axis_order, radians)
            sequence = "".join(_ROTATION_DOFS[d] for d in bone.dof)
            motion = Rotation.from_euler(sequence, values[name][skip_frames:]).as_matrix()
            rotations[:, j] = axis @ motion @ axis.T

    has_children = set(skeleton.parent.values())
    leaves = [name for name in order if name not in has_children]
    for name in leaves:
        names.append(f"{name}_end")
        parents.append(index[name])
    if leaves:
        ends = np.stack([skeleton.bones[name].direction * skeleton.bones[name].length for name in leaves])
        translations = np.concatenate([translations, np.broadcast_to(ends, (frames, len(leaves), 3))], axis=1)
        rotations = np.concatenate([rotations, np.broadcast_to(np.eye(3), (frames, len(leaves), 3, 3))], axis=1)
    return LocalMotion(tuple(names), tuple(parents), translations * skeleton.metres_per_unit, rotations,
                       np.arange(frames) / float(fps))


def read_asf_amc(asf_text: str, amc_text: str, fps: float, target_fps: float = sk.FPS, skip_frames: int = 0,
                 asf_name: str = "ASF", amc_name: str = "AMC", max_frames: int = MAX_FRAMES
                 ) -> tuple[np.ndarray, RetargetReport]:
    """(T, 22, 3) SMPL joints (metres, Y up, `target_fps`) and a RetargetReport from ASF and
    AMC texts. AMC files carry no frame rate: `fps` is the capture rate (CMU and HDM05: 120)."""
    if not (np.isfinite(fps) and fps > 0):
        raise AsfAmcError(f"the AMC frame rate must be positive, got {fps}")
    skeleton = parse_asf(asf_text, asf_name)
    values = parse_amc(amc_text, skeleton, amc_name, max_frames)
    if len(values["root"]) - skip_frames < 2:
        raise AsfAmcError(f"{amc_name}: {len(values['root'])} frames: too few for a motion")
    return retarget_local(local_motion_from_asf_amc(skeleton, values, fps, skip_frames), target_fps,
                          scheme="acclaim", up_known=True)
