"""DeepMimic humanoid reference motions: 23 JSON clips (20 short cycles, 3 long), 16–120 fps.

    specs = list_clips(unpack_source(FOLDER))
    joints = read_clip(specs[0], root)              # (T, 22, 3) at 20 fps (smoogpt.motion.deepmimic)

Labels from the file names (humanoid3d_<name>); the frame rate recorded is the clip's
median (frames carry their own durations, resampled by the reader).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from smoogpt.data.clips import ClipSpec

SOURCE = "deepmimic"
FOLDER = "deepmimic"
LICENCE = "MIT (xbpeng/DeepMimic, Xue Bin Peng 2018); capture source unconfirmed"
CREDIT = "Motion clips from DeepMimic (Xue Bin Peng, github.com/xbpeng/DeepMimic, MIT licence)"
LABELS = {"long_zombie": "zombie-walk", "stealthy_walk0": "stealthy-walk", "stealthy_walk1": "stealthy-walk",
          "getup_facedown": "get-up-face-down", "getup_faceup": "get-up-face-up"}


def list_clips(root: Path) -> list[ClipSpec]:
    specs = []
    for path in sorted((root / "motions").rglob("humanoid3d_*.txt")):
        name = path.stem.removeprefix("humanoid3d_")
        durations = [row[0] for row in json.loads(path.read_text())["Frames"][:-1]]
        fps = round(1.0 / float(np.median(durations)), 2)
        label = LABELS.get(name, name.replace("_", "-"))
        specs.append(ClipSpec(SOURCE, name, str(path.relative_to(root)), LICENCE, fps, label,
                              f"DeepMimic {name}" + (" (long recording)" if path.parent.name == "long" else "")))
    return specs


def read_clip(spec: ClipSpec, root: Path):
    """(joints (T, 22, 3) at 20 fps, RetargetReport)."""
    from smoogpt.motion.deepmimic import read_deepmimic

    return read_deepmimic((root / spec.file).read_text(), source=spec.file)
