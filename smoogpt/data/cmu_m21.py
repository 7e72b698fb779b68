"""CMU content clips on a 21-joint CMU BVH skeleton (Semi-Motion-Style-Transfer's m21 content): 12 files, 60 fps.

    specs = list_clips(unpack_source(FOLDER))
    joints = read_clip(specs[0], root)              # (T, 22, 3) at 20 fps (retarget's "cmu" rig)

Labels from the file names and what the README saw in the motion. Some files are long
sequences of several actions (jumping-jack: jumping jacks, then squats and arm
stretches): flagged in `caveat`; cutting them into segments is not done here.
"""

from __future__ import annotations

from pathlib import Path

from smoogpt.data.clips import CMU_CREDIT, ClipSpec

SOURCE = "cmu-m21"
FOLDER = "cmu-m21-content"
LICENCE = "MIT (zzzark/Semi-Motion-Style-Transfer); CMU terms: free for research and products, not to be resold as data"
CREDIT = CMU_CREDIT
FPS = 60.0
# file stem → (label, description, caveat)
CLIPS = {
    "box-1": ("boxing", "boxing in place", ""),
    "box-2": ("boxing", "boxing in place", ""),
    "box-3": ("boxing", "boxing in place (another subject)", ""),
    "dance": ("dance", "dance with small hops", ""),
    "female-walk": ("walk", "straight walk (named female walk; same subject as walk)", ""),
    "jump-across": ("long-jump", "one long jump across, 5 m", ""),
    "jump": ("jump-in-place", "about 18 jumps in place", ""),
    "jumping-jack": ("jumping-jacks", "jumping jacks, then squats and arm stretches",
                     "several actions: about 0–4 s jumping jacks, 8–12 s squats, later arm stretches"),
    "kick": ("kick", "right-leg kick while stepping forward", ""),
    "swim": ("mime-swimming", "swimming strokes mimed while standing", ""),
    "walk": ("walk", "straight walk", ""),
    "wipe": ("wipe-window", "wiping with raised hands (a window), in place", ""),
}


def list_clips(root: Path) -> list[ClipSpec]:
    specs = []
    for path in sorted((root / "content").glob("*.bvh")):
        label, description, caveat = CLIPS.get(path.stem, (path.stem, path.stem, "not in the known file list"))
        specs.append(ClipSpec(SOURCE, path.stem, f"content/{path.name}", LICENCE, FPS, label, description,
                              caveat=caveat))
    return specs


def read_clip(spec: ClipSpec, root: Path):
    """(joints (T, 22, 3) at 20 fps, RetargetReport); the source is documented Y up."""
    from smoogpt.motion.bvh import read_bvh
    from smoogpt.motion.retarget import retarget_bvh

    return retarget_bvh(read_bvh(root / spec.file), fps=spec.fps, skip_frames=spec.skip_frames, up_known=True)
