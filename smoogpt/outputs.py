"""The files of one generated motion, written all at once or not at all.

    write_generation_files("out/", features, joints, texts={...}, timings={...}, video=True)
    # out/motion.npy (T, 263)  out/joints.npy (T, 22, 3)  out/motion.bvh  out/parts.json
    # out/timings.json  out/video.mp4 (optional)  out/filmstrip.png (optional)

Everything is first written to a temporary folder beside `out` and moved in only when every
file exists, so a failure (a bad array, a renderer error, Ctrl-C) leaves no partial set.
Used by the `generate` command and the app's downloads.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.errors import InputError

MOTION_FILE, JOINTS_FILE, BVH_FILE = "motion.npy", "joints.npy", "motion.bvh"
TEXTS_FILE, TIMINGS_FILE, VIDEO_FILE, FILMSTRIP_FILE = "parts.json", "timings.json", "video.mp4", "filmstrip.png"


def _check_arrays(features: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    features = np.asarray(features, dtype=np.float32)
    joints = np.asarray(joints, dtype=np.float32)
    if features.ndim != 2 or features.shape[1] != sk.FEATURE_DIM:
        raise InputError(f"features must be (T, {sk.FEATURE_DIM}), got {features.shape}")
    if joints.shape != (len(features), sk.NUM_JOINTS, 3):
        raise InputError(f"joints must be ({len(features)}, {sk.NUM_JOINTS}, 3), got {joints.shape}")
    if not (np.isfinite(features).all() and np.isfinite(joints).all()):
        raise InputError("the motion has NaN or infinite values; nothing was written")
    return features, joints


def write_generation_files(out_dir: str | os.PathLike, features: np.ndarray, joints: np.ndarray,
                           texts: dict, timings: dict | None = None, video: bool = True,
                           filmstrip: bool = False, title: str | None = None) -> dict[str, Path]:
    """Write one motion's files into out_dir (created; existing files of these names are
    replaced). Returns {kind: path} for the files written.

    Raises:
        InputError: wrong shapes or non-finite values (before anything is written).
    """
    from smoogpt.motion.bvh import write_bvh

    features, joints = _check_arrays(features, joints)
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}-", dir=out_dir.parent))
    try:
        np.save(staging / MOTION_FILE, features)
        np.save(staging / JOINTS_FILE, joints)
        write_bvh(staging / BVH_FILE, joints)
        (staging / TEXTS_FILE).write_text(json.dumps(texts, indent=2, ensure_ascii=False) + "\n")
        (staging / TIMINGS_FILE).write_text(json.dumps(timings or {}, indent=2) + "\n")
        if video or filmstrip:
            from smoogpt.render import filmstrip_png, render_video
            if video:
                render_video(joints, staging / VIDEO_FILE, title=title)
            if filmstrip:
                filmstrip_png(joints, staging / FILMSTRIP_FILE)
        out_dir.mkdir(parents=True, exist_ok=True)
        for file in sorted(staging.iterdir()):
            os.replace(file, out_dir / file.name)
        return {"motion": out_dir / MOTION_FILE, "joints": out_dir / JOINTS_FILE, "bvh": out_dir / BVH_FILE,
                "texts": out_dir / TEXTS_FILE, "timings": out_dir / TIMINGS_FILE,
                **({"video": out_dir / VIDEO_FILE} if video else {}),
                **({"filmstrip": out_dir / FILMSTRIP_FILE} if filmstrip else {})}
    finally:
        shutil.rmtree(staging, ignore_errors=True)


__all__ = ["write_generation_files", "MOTION_FILE", "JOINTS_FILE", "BVH_FILE", "TEXTS_FILE",
           "TIMINGS_FILE", "VIDEO_FILE", "FILMSTRIP_FILE"]
