"""CMU mocap (subjects 1–7) on the Character Creator / iClone rig: 56 BVH files, 60 fps.

    specs = list_clips(unpack_source(FOLDER))       # ClipSpec per file, labelled from the CMU description
    joints = read_clip(specs[0], root)              # (T, 22, 3) at 20 fps (retarget's "character_creator" rig)

Labels come from each trial's CMU `Motion Description` (`cmu_index.csv`) by the first
matching keyword rule. Frame 0 of 007_03–007_12 is a T-pose at the origin: skipped. The
four RL_BoneRoot exports (002_01–002_03, 007_01) keep their hip at a fixed height: they are
kept, flagged in `caveat`.
"""

from __future__ import annotations

import csv
from pathlib import Path

from smoogpt.data.clips import CMU_CREDIT, ClipSpec

SOURCE = "cmu-iclone"
FOLDER = "cmu-iclone"
LICENCE = ("none: the converting repository (DragonForgedTheArtist/IClone-CMU-Mocap) has no licence; "
           "CMU terms: free for research and products, not to be resold as data")
CREDIT = CMU_CREDIT
FPS = 60.0
T_POSE_FIRST_FRAME = {f"007_{n:02d}" for n in range(3, 13)}
FIXED_HIP_HEIGHT = {"002_01", "002_02", "002_03", "007_01"}
# (keyword in the CMU description, label), first match wins.
LABEL_RULES = (
    ("playground", "playground"), ("uneven terrain", "walk-uneven-terrain"), ("basketball", "basketball-dribble"),
    ("dance", "ballet"), ("swordplay", "swordplay"), ("punch", "punch"), ("wash", "wash-self"),
    ("bend over", "bend-and-scoop"), ("run", "run"), ("jump", "jump"), ("walk", "walk"),
)


def _label(description: str) -> str:
    text = description.lower()
    return next((label for keyword, label in LABEL_RULES if keyword in text), "other")


def list_clips(root: Path) -> list[ClipSpec]:
    """One ClipSpec per BVH under root/bvh, with its CMU description."""
    descriptions = {}
    with open(root / "cmu_index.csv", newline="", encoding="utf-8") as handle:
        for row in csv.DictReader(handle):
            descriptions[(int(row["Subject"]), int(row["Trial #"]))] = row["Motion Description"].strip()
    specs = []
    for path in sorted((root / "bvh").glob("*.bvh")):
        subject, trial = (int(part) for part in path.stem.split("_"))
        description = descriptions.get((subject, trial), "")
        caveat = ("RL_BoneRoot export: the hip stays at a fixed height (feet may float or sink)"
                  if path.stem in FIXED_HIP_HEIGHT else "")
        specs.append(ClipSpec(SOURCE, path.stem, f"bvh/{path.name}", LICENCE, FPS, _label(description),
                              f"CMU {subject}_{trial:02d}: {description}",
                              skip_frames=1 if path.stem in T_POSE_FIRST_FRAME else 0, caveat=caveat))
    return specs


def read_clip(spec: ClipSpec, root: Path):
    """(joints (T, 22, 3) at 20 fps, RetargetReport); the source is documented Y up."""
    from smoogpt.motion.bvh import read_bvh
    from smoogpt.motion.retarget import retarget_bvh

    return retarget_bvh(read_bvh(root / spec.file), fps=spec.fps, skip_frames=spec.skip_frames, up_known=True)
