"""The open motion sources (CMU in four conversions, DeepMimic, HDM05): build their caches, split, load.

    build_open_sources()                                   # unpack + convert every source (a few minutes)
    clips = load_open_clips(source=None, split="train", include_hdm05=True)   # list[OpenClip]

One module per source (`cmu_iclone`, `cmu_acrnn`, `cmu_m21`, `cmu_expmap`, `deepmimic`,
`hdm05`) lists its clips (`ClipSpec`) and reads one into canonical joints at 20 fps. The
build writes, per source, `.cache/smoogpt-open/<source>/<clip>.npz` (features (T, 263)
float32 and the joints (T, 22, 3) recovered from them, like a Bandai `Take`) and a
`manifest.json` listing every clip with source, licence, true fps, frames, seconds,
label, split and caveats. Every source has its own folder and manifest, so HDM05 (CC BY-SA
3.0, ShareAlike) is never mixed into a file with the others. A second build reuses every
converted clip.

Splits (`train` / `test`, frozen): per source and label, the split groups (a clip, or
the clips of one take) in a seeded hash order; about 20 % to test, at least one test
group for every label with two or more groups, none for a label with one.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np
from tqdm import tqdm

from smoogpt import skeleton as sk
from smoogpt.data import cmu_acrnn, cmu_expmap, cmu_iclone, cmu_m21, deepmimic, hdm05
from smoogpt.data.clips import ClipSpec, SourceMissingError, unpack_source
from smoogpt.errors import InputError
from smoogpt.paths import REPO_ROOT

log = logging.getLogger(__name__)

OPEN_SOURCES: dict[str, ModuleType] = {module.SOURCE: module for module in
                                       (cmu_iclone, cmu_acrnn, cmu_m21, cmu_expmap, deepmimic, hdm05)}
SHARE_ALIKE_SOURCES = ("hdm05",)
OPEN_SPLITS = ("train", "test")
OPEN_MANIFEST_VERSION = 1
TEST_SHARE = 0.2
_SPLIT_SEED = "smoogpt-open-splits-v1"


def default_open_cache_dir() -> Path:
    """$SMOOGPT_OPEN_CACHE, else .cache/smoogpt-open in the project."""
    return Path(os.environ.get("SMOOGPT_OPEN_CACHE", REPO_ROOT / ".cache" / "smoogpt-open"))


@dataclass(frozen=True)
class OpenClip:
    """A converted open-source clip at 20 fps, shaped like `smoogpt.data.Take`.

    features: (T, 263) float32; joints: (T, 22, 3) float32 canonical joints recovered from
    them. content: the provisional label; style: always "normal"; fps: the source's true
    frame rate; take_id: "<source>/<clip id>".
    """

    take_id: str
    source: str
    content: str
    style: str
    split: str
    features: np.ndarray
    joints: np.ndarray
    licence: str
    fps: float
    description: str = ""
    caveat: str = ""
    dataset: int = 0           # Bandai's dataset number; 0 for every open source

    @property
    def seconds(self) -> float:
        return len(self.features) / sk.FPS


def assign_open_splits(specs: list[ClipSpec]) -> dict[str, str]:
    """clip_id → "train"/"test", deterministic (seeded hash of source and split group)."""
    groups_of_label: dict[str, set[str]] = {}
    for spec in specs:
        groups_of_label.setdefault(spec.label, set()).add(spec.split_group)
    test_groups: set[str] = set()
    for label, groups in sorted(groups_of_label.items()):
        if len(groups) < 2:
            continue
        ordered = sorted(groups, key=lambda g: hashlib.sha256(f"{_SPLIT_SEED}:{specs[0].source}:{g}".encode())
                         .hexdigest())
        test_groups.update(ordered[:max(1, round(TEST_SHARE * len(groups)))])
    return {spec.clip_id: "test" if spec.split_group in test_groups else "train" for spec in specs}


def _check_sources(sources) -> list[str]:
    names = list(OPEN_SOURCES) if sources is None else list(sources)
    unknown = [name for name in names if name not in OPEN_SOURCES]
    if unknown:
        raise InputError(f"unknown open source(s) {', '.join(unknown)}; choose from {', '.join(OPEN_SOURCES)}")
    return names


def _convert(module: ModuleType, spec: ClipSpec, root: Path, out: Path) -> dict:
    """Read, convert and save one clip; returns how it was read (RetargetReport.to_json)."""
    from smoogpt.motion.representation import features_from_joints, joints_from_features

    joints, report = module.read_clip(spec, root)
    features = features_from_joints(joints).astype(np.float32)
    canonical = joints_from_features(features).astype(np.float32)
    tmp = out.with_name(out.stem + ".tmp.npz")
    np.savez(tmp, features=features, joints=canonical)
    os.replace(tmp, out)
    return report.to_json()


def build_source(source: str, cache_dir: Path | None = None, progress: bool = True) -> dict:
    """Unpack, convert (only what is missing), split and write the manifest of one source."""
    module = OPEN_SOURCES[_check_sources([source])[0]]
    start = time.perf_counter()
    root = unpack_source(module.FOLDER)
    out_dir = Path(cache_dir or default_open_cache_dir()) / source
    out_dir.mkdir(parents=True, exist_ok=True)
    specs = module.list_clips(root)
    split_of = assign_open_splits(specs)
    previous = {}
    if (out_dir / "manifest.json").exists():
        previous = {c["clip_id"]: c.get("read", {}) for c in json.loads((out_dir / "manifest.json").read_text())["clips"]}
    clips, failed = [], []
    converted = 0
    for spec in tqdm(specs, desc=source, unit="clip", disable=not progress):
        path = out_dir / f"{spec.clip_id}.npz"
        try:
            read = previous.get(spec.clip_id, {})
            if not path.exists() or not read:
                read = _convert(module, spec, root, path)
                converted += 1
            with np.load(path, allow_pickle=False) as arrays:
                frames = int(arrays["features"].shape[0])
        except Exception as error:  # one bad clip must not stop the build; it is reported
            failed.append({"clip_id": spec.clip_id, "error": f"{type(error).__name__}: {error}"})
            continue
        clips.append({**spec.to_json(), "take_id": f"{source}/{spec.clip_id}", "source_fps": spec.fps,
                      "frames": frames, "seconds": round(frames / sk.FPS, 2), "split": split_of[spec.clip_id],
                      "read": read})
    manifest = {
        "version": OPEN_MANIFEST_VERSION, "source": source, "licence": module.LICENCE, "credit": module.CREDIT,
        "share_alike": source in SHARE_ALIKE_SOURCES, "fps": sk.FPS, "unpacked": str(root),
        "clips": clips, "failed": failed, "converted_this_run": converted,
        "build_seconds": round(time.perf_counter() - start, 1),
    }
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=1, ensure_ascii=False))
    for failure in failed:
        log.warning("%s: skipped %s: %s", source, failure["clip_id"], failure["error"])
    return manifest


def build_open_sources(sources=None, include_hdm05: bool = True, cache_dir: Path | None = None,
                       progress: bool = True) -> dict[str, dict]:
    """Build every named source (default all; HDM05 only with include_hdm05); returns
    source → manifest. A source whose tarball is missing is reported and skipped."""
    names = [n for n in _check_sources(sources) if include_hdm05 or n not in SHARE_ALIKE_SOURCES]
    manifests = {}
    for name in names:
        try:
            manifests[name] = build_source(name, cache_dir, progress)
        except SourceMissingError as error:
            log.warning("%s", error)
    return manifests


def open_manifest(source: str, cache_dir: Path | None = None) -> dict:
    path = Path(cache_dir or default_open_cache_dir()) / _check_sources([source])[0] / "manifest.json"
    if not path.exists():
        raise SourceMissingError(f"no {source} cache at {path.parent}: run `python -m smoogpt data build-open` first")
    return json.loads(path.read_text())


def load_open_clips(source: str | None = None, split: str | None = None, include_hdm05: bool = True,
                    cache_dir: Path | None = None, contents: tuple[str, ...] | None = None) -> list[OpenClip]:
    """Converted clips of one source (default every built one), optionally one split and
    only some labels. HDM05 clips (CC BY-SA 3.0) come only with include_hdm05."""
    if split is not None and split not in OPEN_SPLITS:
        raise InputError(f"unknown split {split!r}; choose one of {OPEN_SPLITS}")
    cache_dir = Path(cache_dir or default_open_cache_dir())
    if source is None:
        names = [n for n in OPEN_SOURCES if (cache_dir / n / "manifest.json").exists()]
        if not names:
            raise SourceMissingError(f"no open source is built in {cache_dir}: run `python -m smoogpt data build-open`")
    else:
        names = _check_sources([source])
    clips = []
    for name in names:
        if name in SHARE_ALIKE_SOURCES and not include_hdm05:
            continue
        manifest = open_manifest(name, cache_dir)
        for info in manifest["clips"]:
            if (split and info["split"] != split) or (contents and info["label"] not in contents):
                continue
            with np.load(cache_dir / name / f"{info['clip_id']}.npz", allow_pickle=False) as arrays:
                clips.append(OpenClip(info["take_id"], name, info["label"], "normal", info["split"],
                                      arrays["features"], arrays["joints"], info["licence"], info["source_fps"],
                                      info["description"], info["caveat"]))
    return clips
