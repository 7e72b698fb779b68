"""The Bandai Namco motion dataset as SMooGPT uses it: build, splits, loading.

(`smoogpt.data` re-exports every public name of this module.)

    build_dataset(source_dir, cache_dir)     # unpack, convert 3,076 BVH takes, splits, mean/std
    takes = load_takes("train")              # list[Take], features (T, 263) + joints (T, 22, 3)
    normalizer = load_normalizer()
    variants = gait_variant_takes(takes)     # slower / shorter-stepped copies of the walks

The source is the Bandai Namco Research Motion Dataset 1 and 2 (CC BY-NC 4.0, Bandai
Namco Research Inc.): two .tar.xz archives of 30 fps BVH takes with JSON labels. The cache
(git-ignored) holds the unpacked archives, one .npz per take and a manifest.json; a second
build reuses every converted take.

Splits: `train` / `val` / `test` by take, about 80/10/10 inside each content × style group
(deterministic: a seeded hash order of take ids). A group with one take goes to train; a
group with two puts one in test. Held-out-styles protocol: every take of a style in
`HELDOUT_STYLES` goes to `heldout_test` and to no training split.

Gait variants (`gait_variant_takes`): the walks of the non-held-out styles replayed with
shorter strides and/or a slower tempo (`smoogpt.motion.gait`), training split only,
computed on the fly (about 20 ms a take) and never cached: they keep their source take's
labels and get the id `<take id>~stride0.50-tempo1.00`.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import shutil
import tarfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from smoogpt.paths import REPO_ROOT
from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.motion.representation import Normalizer, features_from_joints, joints_from_features

log = logging.getLogger(__name__)

HELDOUT_STYLES = ("old", "elderly", "giant", "musical")
SPLITS = ("train", "val", "test", "heldout_test")
LOCOMOTION_CONTENTS = ("walk", "walk-back", "walk-left", "walk-right", "walk-turn-left",
                       "walk-turn-right", "run", "dash")
# Gait variants: (stride factor, tempo rate) pairs and the contents they are made of
# (forward and backward walks; a sidestep's stride is lateral, a slowed run is no walk).
GAIT_VARIANTS = ((0.5, 1.0), (0.7, 1.0), (1.0, 0.65), (0.7, 0.8))
GAIT_CONTENTS = ("walk", "walk-back", "walk-turn-left", "walk-turn-right")
GAIT_SPLITS = ("train",)        # only training uses them; evaluation stays on recordings
GAIT_ID_SEPARATOR = "~"
_GAIT_ID = re.compile(r"^(?P<source>.+)~stride(?P<stride>[0-9.]+)-tempo(?P<tempo>[0-9.]+)$")
ARCHIVES = {1: "dataset-1.tar.xz", 2: "dataset-2.tar.xz"}
MANIFEST_VERSION = 1
_TAKE_NAME = re.compile(r"^dataset-(?P<dataset>[12])_(?P<rest>.+)_(?P<take>\d{3})$")
_SPLIT_SEED = "smoogpt-splits-v1"


def default_source_dir() -> Path:
    """Where the Bandai archives are: $SMOOGPT_DATA_SOURCE, else ../shared/data/bandai-namco."""
    return Path(os.environ.get("SMOOGPT_DATA_SOURCE", REPO_ROOT.parent / "shared" / "data" / "bandai-namco"))


def default_cache_dir() -> Path:
    """Where the built dataset lives: $SMOOGPT_DATA_CACHE, else .cache/smoogpt-data in the project."""
    return Path(os.environ.get("SMOOGPT_DATA_CACHE", REPO_ROOT / ".cache" / "smoogpt-data"))


@dataclass(frozen=True)
class TakeInfo:
    """One take's labels and where its converted arrays are."""

    take_id: str
    dataset: int
    content: str
    style: str
    split: str
    frames: int


@dataclass(frozen=True)
class Take:
    """A converted take at 20 fps.

    features: (T, 263) float32 HumanML3D features.
    joints: (T, 22, 3) float32 canonical joints (floor, origin, facing +Z at frame 0),
        recovered from the features.
    """

    take_id: str
    dataset: int
    content: str
    style: str
    split: str
    features: np.ndarray
    joints: np.ndarray

    @property
    def seconds(self) -> float:
        return len(self.features) / sk.FPS


class DatasetMissingError(InputError, FileNotFoundError):
    """The dataset (source archives or built cache) is not where it was looked for."""


# --- build ------------------------------------------------------------------------------
def _read_labels(cfg_dir: Path, dataset: int, kind: str) -> list[str]:
    path = cfg_dir / f"dataset-{dataset}_{kind}_label.txt"
    names = [line.strip() for line in path.read_text().splitlines() if line.strip()]
    return [name.split("_", 1)[1] for name in names]


def _unpack(source_dir: Path, raw_dir: Path) -> dict[int, Path]:
    """Unpack both archives into raw_dir once; return dataset → folder of BVH files."""
    folders = {}
    for dataset, archive in ARCHIVES.items():
        target = raw_dir / f"dataset-{dataset}"
        done = target / ".unpacked"
        data_dirs = list(target.glob("*/data"))
        if not done.exists() or not data_dirs:
            archive_path = source_dir / archive
            if not archive_path.exists():
                raise DatasetMissingError(
                    f"{archive_path} not found: download the Bandai Namco Research Motion Dataset "
                    "(github.com/BandaiNamcoResearchInc/Bandai-Namco-Research-Motiondataset) and pass --source")
            shutil.rmtree(target, ignore_errors=True)
            target.mkdir(parents=True)
            log.info("unpacking %s", archive_path)
            with tarfile.open(archive_path) as tar:
                tar.extractall(target, filter="data")
            done.touch()
            data_dirs = list(target.glob("*/data"))
        folders[dataset] = data_dirs[0]
    return folders


def _take_label(bvh_path: Path, labels: dict) -> tuple[int, str, str]:
    match = _TAKE_NAME.match(bvh_path.stem)
    if not match:
        raise ValueError(f"unexpected take name {bvh_path.name}")
    dataset = int(match["dataset"])
    ids = json.loads(bvh_path.with_suffix(".json").read_text())
    content = labels[dataset]["content"][int(ids["content"])]
    style = labels[dataset]["style"][int(ids["style"])]
    if match["rest"] != f"{content}_{style}":
        raise ValueError(f"{bvh_path.name}: JSON labels say {content}/{style}")
    return dataset, content, style


def _convert_one(job: tuple[str, str]) -> tuple[str, int | None, str | None]:
    """Worker: BVH → features + joints .npz. Returns (take_id, frames or None, error or None)."""
    bvh_path, out_path = job
    from smoogpt.motion.retarget import load_motion_joints  # heavy import kept in the worker
    try:
        joints = load_motion_joints(bvh_path)
        features = features_from_joints(joints)
        canonical = joints_from_features(features)
        tmp = out_path + ".tmp.npz"
        np.savez(tmp, features=features, joints=canonical)
        os.replace(tmp, out_path)
        return Path(bvh_path).stem, len(features), None
    except Exception as error:  # one bad take must not stop the build; it is reported
        return Path(bvh_path).stem, None, f"{type(error).__name__}: {error}"


def assign_splits(groups: dict[tuple[str, str], list[str]]) -> tuple[dict[str, str], list[str]]:
    """Deterministic split per take id; also returns the groups that had a single take."""
    split_of: dict[str, str] = {}
    singles = []
    for (content, style), take_ids in sorted(groups.items()):
        if style in HELDOUT_STYLES:
            split_of.update({t: "heldout_test" for t in take_ids})
            continue
        ordered = sorted(take_ids, key=lambda t: hashlib.sha256(f"{_SPLIT_SEED}:{t}".encode()).hexdigest())
        n = len(ordered)
        if n == 1:
            singles.append(f"{content}/{style}")
            n_val = n_test = 0
        elif n == 2:
            n_val, n_test = 0, 1
        else:
            n_val = n_test = max(1, round(0.1 * n))
        for i, take_id in enumerate(ordered):
            split_of[take_id] = "test" if i < n_test else "val" if i < n_test + n_val else "train"
    return split_of, singles


def build_dataset(source_dir: Path | None = None, cache_dir: Path | None = None, workers: int = 2) -> dict:
    """Build (or update) the dataset cache; returns the manifest. Bad takes are reported and skipped."""
    source_dir = Path(source_dir or default_source_dir())
    cache_dir = Path(cache_dir or default_cache_dir())
    start = time.perf_counter()
    folders = _unpack(source_dir, cache_dir / "raw")
    labels = {d: {"content": _read_labels(source_dir / "cfg", d, "content"),
                  "style": _read_labels(source_dir / "cfg", d, "style")} for d in ARCHIVES}
    takes_dir = cache_dir / "takes"
    takes_dir.mkdir(parents=True, exist_ok=True)

    infos: dict[str, dict] = {}
    failed: list[dict] = []
    jobs = []
    for dataset, folder in folders.items():
        for bvh_path in sorted(folder.glob("*.bvh")):
            try:
                d, content, style = _take_label(bvh_path, labels)
            except (ValueError, KeyError, IndexError, OSError, json.JSONDecodeError) as error:
                failed.append({"take_id": bvh_path.stem, "error": f"labels: {error}"})
                continue
            infos[bvh_path.stem] = {"take_id": bvh_path.stem, "dataset": d, "content": content, "style": style}
            out = takes_dir / f"{bvh_path.stem}.npz"
            if not out.exists():
                jobs.append((str(bvh_path), str(out)))

    if jobs:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for take_id, frames, error in tqdm(pool.map(_convert_one, jobs, chunksize=8), total=len(jobs),
                                               desc="converting takes", unit="take"):
                if error:
                    failed.append({"take_id": take_id, "error": error})
                    infos.pop(take_id, None)
    for take_id in list(infos):
        path = takes_dir / f"{take_id}.npz"
        if not path.exists():
            infos.pop(take_id)
            continue
        with np.load(path, allow_pickle=False) as arrays:
            infos[take_id]["frames"] = int(arrays["features"].shape[0])

    groups: dict[tuple[str, str], list[str]] = {}
    for take_id, info in infos.items():
        groups.setdefault((info["content"], info["style"]), []).append(take_id)
    split_of, singles = assign_splits(groups)
    for take_id, info in infos.items():
        info["split"] = split_of[take_id]

    train_features = [np.load(takes_dir / f"{t}.npz", allow_pickle=False)["features"]
                      for t, info in infos.items() if info["split"] == "train"]
    Normalizer.fit(np.concatenate(train_features)).save(cache_dir / "normalizer")

    manifest = {
        "version": MANIFEST_VERSION,
        "source": str(source_dir),
        "fps": sk.FPS,
        "heldout_styles": list(HELDOUT_STYLES),
        "takes": sorted(infos.values(), key=lambda i: i["take_id"]),
        "failed": failed,
        "single_take_groups": singles,
        "build_seconds": round(time.perf_counter() - start, 1),
        "converted_this_run": len(jobs),
    }
    (cache_dir / "manifest.json").write_text(json.dumps(manifest, indent=1))
    for failure in failed:
        log.warning("skipped %s: %s", failure["take_id"], failure["error"])
    log.info("dataset: %d takes, %d failed, %.0f s", len(infos), len(failed), manifest["build_seconds"])
    return manifest


# --- load -------------------------------------------------------------------------------
def load_manifest(cache_dir: Path | None = None) -> dict:
    cache_dir = Path(cache_dir or default_cache_dir())
    path = cache_dir / "manifest.json"
    if not path.exists():
        raise DatasetMissingError(f"no dataset at {cache_dir}: run `python -m smoogpt data build` first")
    return json.loads(path.read_text())


def take_infos(split: str | None = None, cache_dir: Path | None = None) -> list[TakeInfo]:
    """Labels of every take (of one split), without loading arrays."""
    if split is not None and split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; choose one of {SPLITS}")
    manifest = load_manifest(cache_dir)
    return [TakeInfo(**info) for info in manifest["takes"] if split is None or info["split"] == split]


def load_takes(split: str | None = None, cache_dir: Path | None = None,
               contents: tuple[str, ...] | None = None, styles: tuple[str, ...] | None = None) -> list[Take]:
    """Load converted takes, optionally one split and only some contents/styles."""
    cache_dir = Path(cache_dir or default_cache_dir())
    takes = []
    for info in take_infos(split, cache_dir):
        if (contents and info.content not in contents) or (styles and info.style not in styles):
            continue
        with np.load(cache_dir / "takes" / f"{info.take_id}.npz", allow_pickle=False) as arrays:
            takes.append(Take(info.take_id, info.dataset, info.content, info.style, info.split,
                              arrays["features"], arrays["joints"]))
    return takes


def gait_variant_id(take_id: str, stride: float, tempo: float) -> str:
    return f"{take_id}{GAIT_ID_SEPARATOR}stride{stride:.2f}-tempo{tempo:.2f}"


def parse_gait_variant_id(take_id: str) -> tuple[str, float, float] | None:
    """'<id>~stride0.50-tempo1.00' → (id, 0.5, 1.0); None for a recorded take's id."""
    match = _GAIT_ID.match(take_id)
    return None if match is None else (match["source"], float(match["stride"]), float(match["tempo"]))


def gait_variant_takes(takes: list[Take], variants=GAIT_VARIANTS, contents=GAIT_CONTENTS,
                       splits=GAIT_SPLITS) -> list[Take]:
    """Slower / shorter-stepped copies of the walks among `takes` (of `splits`, held-out
    styles never): features recomputed from the edited joints, joints recovered from them."""
    from smoogpt.motion.gait import gait_variant

    out = []
    for take in takes:
        if (take.content not in contents or take.split not in splits or take.style in HELDOUT_STYLES
                or GAIT_ID_SEPARATOR in take.take_id):
            continue
        for stride, tempo in variants:
            features = features_from_joints(gait_variant(take.joints, stride, tempo))
            out.append(Take(gait_variant_id(take.take_id, stride, tempo), take.dataset, take.content, take.style,
                            take.split, features, joints_from_features(features).astype(np.float32)))
    return out


def load_normalizer(cache_dir: Path | None = None) -> Normalizer:
    cache_dir = Path(cache_dir or default_cache_dir())
    if not (cache_dir / "normalizer" / "mean.npy").exists():
        raise DatasetMissingError(f"no normaliser at {cache_dir}: run `python -m smoogpt data build` first")
    return Normalizer.load(cache_dir / "normalizer")


def dataset_stats(cache_dir: Path | None = None) -> dict:
    """Summary of the built dataset (keys: clips, frames, fps, contents, styles, splits, ...)."""
    manifest = load_manifest(cache_dir)
    takes = manifest["takes"]
    splits = {name: sum(1 for t in takes if t["split"] == name) for name in SPLITS}
    return {
        "clips": len(takes),
        "frames": int(sum(t["frames"] for t in takes)),
        "fps": manifest["fps"],
        "hours": round(sum(t["frames"] for t in takes) / manifest["fps"] / 3600, 3),
        "contents": sorted({t["content"] for t in takes}),
        "styles": sorted({t["style"] for t in takes}),
        "splits": splits,
        "heldout_styles": manifest["heldout_styles"],
        "failed": len(manifest["failed"]),
        "single_take_groups": manifest["single_take_groups"],
        "build_seconds": manifest["build_seconds"],
    }
