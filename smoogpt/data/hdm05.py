"""Everyday clips of the HDM05 database (ASF/AMC, 120 fps): 31 clips of 9 contents. CC BY-SA 3.0.

    specs = list_clips(unpack_source(FOLDER))
    joints = read_clip(specs[0], root)              # (T, 22, 3) at 20 fps (smoogpt.motion.asf_amc)

ShareAlike: anything made from these clips must stay CC BY-SA 3.0, so their cache has its
own folder and manifest (`.cache/smoogpt-open/hdm05/`), never mixed into a file with
other sources. Files are Latin-1 with CRLF line ends; each actor has its own ASF.
"""

from __future__ import annotations

from pathlib import Path

from smoogpt.data.clips import ClipSpec

SOURCE = "hdm05"
FOLDER = "hdm05"
LICENCE = "CC BY-SA 3.0"
CREDIT = ("The data used in this project was obtained from HDM05. Müller et al., Documentation Mocap Database "
          "HDM05, Tech. report CG-2007-2, Universität Bonn, 2007.")
FPS = 120.0


def list_clips(root: Path) -> list[ClipSpec]:
    specs = []
    for path in sorted((root / "amc").glob("*/*.amc")):
        clip_id = path.stem.removesuffix("_120")
        hdm_class = clip_id.split("_")[2]
        specs.append(ClipSpec(SOURCE, clip_id, str(path.relative_to(root)), LICENCE, FPS, path.parent.name,
                              f"HDM05 {hdm_class} (actor {clip_id.split('_')[1]})"))
    return specs


def actor_asf(spec: ClipSpec) -> str:
    return f"asf/HDM_{spec.clip_id.split('_')[1]}.asf"


def read_clip(spec: ClipSpec, root: Path):
    """(joints (T, 22, 3) at 20 fps, RetargetReport)."""
    from smoogpt.motion.asf_amc import read_asf_amc

    asf = (root / actor_asf(spec)).read_text(encoding="latin-1")
    amc = (root / spec.file).read_text(encoding="latin-1")
    return read_asf_amc(asf, amc, fps=spec.fps, skip_frames=spec.skip_frames, asf_name=actor_asf(spec),
                        amc_name=spec.file)
