"""CMU salsa, Indian dance and martial arts (the acRNN sample BVH): 15 files on a Poser/DAZ rig.

    specs = list_clips(unpack_source(FOLDER))
    joints = read_clip(specs[0], root)              # (T, 22, 3) at 20 fps (retarget's "poser" rig)

Every header says 120 fps, but salsa is really 60 fps (CMU subjects 60/61; the repository's
readme says so): salsa is read at 60 fps, the others at 120. Frame 0 is a T-pose and the
next frames snap into the motion: the first 10 frames are skipped (as the repository's own
training code does). Salsa 24 and 28 are very likely the partners in the same takes as 09
and 13: each pair shares a split group, so one take is never in both splits.
"""

from __future__ import annotations

from pathlib import Path

from smoogpt.data.clips import CMU_CREDIT, ClipSpec

SOURCE = "cmu-acrnn"
FOLDER = "cmu-acrnn"
LICENCE = "MIT (papagina/Auto_Conditioned_RNN_motion); CMU terms: free for research and products, not to be resold as data"
CREDIT = CMU_CREDIT
TRUE_FPS = {"salsa": 60.0, "indian": 120.0, "martial": 120.0}
LABELS = {"salsa": "salsa-dance", "indian": "indian-dance", "martial": "martial-arts"}
SKIP_FRAMES = 10
PARTNER_OF = {"salsa-24": "salsa-09", "salsa-28": "salsa-13"}


def list_clips(root: Path) -> list[ClipSpec]:
    specs = []
    for kind in TRUE_FPS:
        for path in sorted((root / kind).glob("*.bvh")):
            clip_id = f"{kind}-{path.stem}"
            note = "header says 120 fps; read at the true 60 fps" if kind == "salsa" else ""
            specs.append(ClipSpec(SOURCE, clip_id, f"{kind}/{path.name}", LICENCE, TRUE_FPS[kind], LABELS[kind],
                                  f"{kind} {path.stem} (CMU, via acRNN)", skip_frames=SKIP_FRAMES,
                                  group=PARTNER_OF.get(clip_id, clip_id), caveat=note))
    return specs


def read_clip(spec: ClipSpec, root: Path):
    """(joints (T, 22, 3) at 20 fps, RetargetReport); the source is documented Y up."""
    from smoogpt.motion.bvh import read_bvh
    from smoogpt.motion.retarget import retarget_bvh

    return retarget_bvh(read_bvh(root / spec.file), fps=spec.fps, skip_frames=spec.skip_frames, up_known=True)
