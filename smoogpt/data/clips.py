"""The record every open motion source produces, and the unpacking they share.

    spec = ClipSpec("hdm05", "HDM_bd_squat1Reps_001", "amc/.../x.amc", ...)   # one clip of a source
    root = unpack_source("hdm05")        # .cache/sources/hdm05/ (unpacked once from the shared tarball)

A source module (`smoogpt.data.cmu_iclone`, ...) lists its clips as `ClipSpec`s (file,
licence, true frame rate, provisional content label, frames to skip, split group) and
reads one into canonical joints (T, 22, 3) at 20 fps with a reader of `smoogpt.motion`.
The tarballs of ../shared/data are unpacked by code into the git-ignored
`.cache/sources/<folder>/`, never into the repository.
"""

from __future__ import annotations

import os
import tarfile
from dataclasses import asdict, dataclass
from pathlib import Path

from smoogpt.errors import InputError
from smoogpt.paths import REPO_ROOT

CMU_CREDIT = ("The data used in this project was obtained from mocap.cs.cmu.edu. "
              "The database was created with funding from NSF EIA-0196217.")


class SourceMissingError(InputError, FileNotFoundError):
    """A source's tarball is not where it was looked for."""


@dataclass(frozen=True)
class ClipSpec:
    """One clip of an open source, before conversion.

    file: path inside the unpacked folder; fps: the true frame rate (which may differ from
    a file's header); skip_frames: leading frames that are no motion (T-poses, reference
    rows); group: the split unit (clips of one take — a dance pair — share a group).
    """

    source: str
    clip_id: str
    file: str
    licence: str
    fps: float
    label: str
    description: str
    skip_frames: int = 0
    group: str = ""
    caveat: str = ""

    @property
    def split_group(self) -> str:
        return self.group or self.clip_id

    def to_json(self) -> dict:
        return asdict(self)


def shared_data_dir() -> Path:
    """Where the shared tarballs are: $SMOOGPT_SHARED_DATA, else ../shared/data."""
    return Path(os.environ.get("SMOOGPT_SHARED_DATA", REPO_ROOT.parent / "shared" / "data"))


def sources_dir() -> Path:
    """Where the tarballs are unpacked: $SMOOGPT_SOURCES_DIR, else .cache/sources."""
    return Path(os.environ.get("SMOOGPT_SOURCES_DIR", REPO_ROOT / ".cache" / "sources"))


def unpack_source(folder: str, archive: str | None = None, shared: Path | None = None,
                  target_root: Path | None = None) -> Path:
    """Unpack ../shared/data/<folder>/<folder>.tar.xz into .cache/sources/<folder>/ once
    (a marker file records a finished unpack); returns that folder."""
    archive_path = Path(shared or shared_data_dir()) / folder / (archive or f"{folder}.tar.xz")
    target = Path(target_root or sources_dir()) / folder
    marker = target / ".unpacked"
    if marker.exists():
        return target / marker.read_text().strip()
    if not archive_path.exists():
        raise SourceMissingError(f"{archive_path} not found: the open motion sources come from the shared data "
                                 f"folder (see its README.md); set SMOOGPT_SHARED_DATA to where it is")
    target.mkdir(parents=True, exist_ok=True)   # an interrupted unpack is completed, not removed
    with tarfile.open(archive_path) as tar:
        tops = {Path(name).parts[0] for name in tar.getnames() if Path(name).parts}
        tar.extractall(target, filter="data")
    # every tarball holds one top folder (hdm05.tar.xz: hdm05-everyday/); return it
    inner = next(iter(tops)) if len(tops) == 1 and (target / next(iter(tops))).is_dir() else "."
    marker.write_text(inner)
    return target / inner
