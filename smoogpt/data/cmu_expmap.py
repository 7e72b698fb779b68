"""CMU mocap as exponential maps (Li et al., CVPR 2018): 26 CSV files of 6 actions, 120 fps.

    specs = list_clips(unpack_source(FOLDER))
    joints = read_clip(specs[0], root)              # (T, 22, 3) at 20 fps (smoogpt.motion.expmap)

Row 0 of every file is a reference pose, not motion: skipped. The label is the action
folder; the repository's own train/test folder is kept in the clip id and description
(our split is drawn like every other source's).
"""

from __future__ import annotations

from pathlib import Path

from smoogpt.data.clips import CMU_CREDIT, ClipSpec

SOURCE = "cmu-expmap"
FOLDER = "cmu-expmap"
LICENCE = ("MIT (chaneyddtt/Convolutional-Sequence-to-Sequence-Model-for-Human-Dynamics, Li Chen 2018); "
           "CMU terms: free for research and products, not to be resold as data")
CREDIT = CMU_CREDIT + " Li et al., Convolutional Sequence to Sequence Model for Human Dynamics, CVPR 2018."
FPS = 120.0
REFERENCE_ROWS = 1


def list_clips(root: Path) -> list[ClipSpec]:
    specs = []
    for path in sorted(root.glob("*/*/*.txt")):
        folder, action = path.parent.parent.name, path.parent.name
        specs.append(ClipSpec(SOURCE, f"{folder}-{path.stem}", str(path.relative_to(root)), LICENCE, FPS,
                              action.replace("_", "-"), f"{action} (the repository's {folder} split)",
                              skip_frames=REFERENCE_ROWS))
    return specs


def read_clip(spec: ClipSpec, root: Path):
    """(joints (T, 22, 3) at 20 fps, RetargetReport)."""
    from smoogpt.motion.expmap import read_expmap

    return read_expmap((root / spec.file).read_text(), fps=spec.fps, skip_rows=spec.skip_frames,
                       source=spec.file)
