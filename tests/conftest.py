"""Shared fixtures: paths to the read-only shared data, and Bandai takes unpacked once per session."""

from __future__ import annotations

import os
import random
import subprocess
import tarfile
from pathlib import Path

import numpy as np
import pytest
import torch

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("SMOOGPT_SHARED_DATA", REPO.parent / "shared" / "data"))
HUMANML3D_REFERENCE = SHARED_DATA / "humanml3d-reference"
BANDAI = SHARED_DATA / "bandai-namco"
RAW_CACHE = REPO / ".cache" / "smoogpt-data" / "raw"   # unpacked by `data build`, when it ran

# Tests that train a tiny model and compare results (two runs of a resume, ranks of a DDP run)
# must not depend on how many cores this machine has or on OMP_NUM_THREADS: torch's CPU
# kernels split their sums by thread count, and a different split is a different float
# result. So every test runs its torch ops on one thread (as the CI machine would with one
# core), and every test starts from the same seeds whatever ran before it.
torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def _same_seeds_for_every_test():
    random.seed(0)
    np.random.seed(0)
    torch.manual_seed(0)
    yield


# A few takes the tests use; unpacked from the archives into a session temp folder.
BANDAI_TEST_TAKES = {
    1: ["dataset-1_walk_normal_001", "dataset-1_walk_old_001", "dataset-1_walk-back_normal_001"],
    2: ["dataset-2_walk_normal_001", "dataset-2_walk-turn-left_normal_001",
        "dataset-2_raise-up-right-hand_normal_001", "dataset-2_wave-left-hand_normal_001",
        "dataset-2_walk-turn-right_normal_001"],
}


def convert_bandai1_takes(names: dict[str, str], folder: Path) -> list:
    """Bandai-1 takes named like "walk_sad_001" (→ split) unpacked into `folder` and converted
    as the dataset build does (BVH → 20 fps features, joints) → `smoogpt.data.Take`s."""
    return convert_bandai_takes(1, names, folder)


def convert_bandai_takes(dataset: int, names: dict[str, str], folder: Path) -> list:
    """Takes of Bandai dataset 1 or 2 named like "walk_active_001" (→ split), unpacked into `folder`
    and converted as the dataset build does → `smoogpt.data.Take`s (for tests that need a few real
    takes of a style on a machine without the built dataset cache)."""
    from smoogpt.data import Take
    from smoogpt.motion.representation import features_from_joints, joints_from_features
    from smoogpt.motion.retarget import load_motion_joints

    unpack_bandai(dataset, {f"dataset-{dataset}_{name}.bvh" for name in names}, folder)
    takes = []
    for name, split in names.items():
        content, style, _ = name.split("_")
        features = features_from_joints(load_motion_joints(folder / f"dataset-{dataset}_{name}.bvh"))
        takes.append(Take(f"dataset-{dataset}_{name}", dataset, content, style, split, features,
                          joints_from_features(features)))
    return takes


def unpack_bandai1(wanted: set[str], folder: Path) -> dict[str, Path]:
    """The Bandai-1 files named in `wanted` ("dataset-1_walk_normal_001.bvh") unpacked flat
    into `folder` → {file name: path} (the 7 MB archive unpacks in about a second)."""
    return unpack_bandai(1, wanted, folder)


def unpack_bandai(dataset: int, wanted: set[str], folder: Path) -> dict[str, Path]:
    """The files of Bandai dataset 1 or 2 named in `wanted` unpacked flat into `folder` →
    {file name: path}; the archive is read only until the last one is found."""
    archive = _require(BANDAI / f"dataset-{dataset}.tar.xz")
    found = {}
    with tarfile.open(archive) as tar:
        for member in tar:
            base = member.name.rsplit("/", 1)[-1]
            if base in wanted:
                member.name = base
                tar.extract(member, folder, filter="data")
                found[base] = folder / base
                if len(found) == len(wanted):
                    break
    return found


def _require(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared data not found at {path} (set SMOOGPT_SHARED_DATA)")
    return path


@pytest.fixture(scope="session")
def humanml3d_reference() -> dict[str, np.ndarray]:
    root = _require(HUMANML3D_REFERENCE)
    return {
        "features": np.load(root / "new_joint_vecs" / "012314.npy", allow_pickle=False),
        "joints": np.load(root / "new_joints" / "012314.npy", allow_pickle=False),
        "mean": np.load(root / "Mean.npy", allow_pickle=False),
        "std": np.load(root / "Std.npy", allow_pickle=False),
    }


@pytest.fixture(scope="session")
def bandai_files(tmp_path_factory) -> dict[str, Path]:
    """take id → path of its BVH (with its JSON beside it), for BANDAI_TEST_TAKES."""
    wanted = [n for names in BANDAI_TEST_TAKES.values() for n in names]
    cached = {n: p for n in wanted for p in RAW_CACHE.glob(f"dataset-{n[8]}/*/data/{n}.bvh")}
    if len(cached) == len(wanted):  # the dataset build already unpacked them
        return cached
    _require(BANDAI)
    out = tmp_path_factory.mktemp("bandai")
    found: dict[str, Path] = {}
    for dataset, names in BANDAI_TEST_TAKES.items():
        wanted = {f"{n}.{ext}" for n in names for ext in ("bvh", "json")}
        with tarfile.open(BANDAI / f"dataset-{dataset}.tar.xz") as tar:
            for member in tar:
                base = member.name.rsplit("/", 1)[-1]
                if base in wanted:
                    member.name = base
                    tar.extract(member, out, filter="data")
        for n in names:
            if (out / f"{n}.bvh").exists():
                found[n] = out / f"{n}.bvh"
    return found


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    """The tiny untrained pipeline (tests/tiny.py), once per test module that asks for it."""
    from tests.tiny import tiny_pipeline

    return tiny_pipeline(tmp_path_factory.mktemp("tiny_text_tokenizer"))


# --- the study tests' fixtures (helpers in tests/study_helpers.py) ----------------------
@pytest.fixture(scope="session")
def postgres_server():
    """An admin URL of a PostgreSQL server (see tests/study_helpers.py)."""
    from tests.study_helpers import POSTGRES_ENV, PrivatePostgres

    url = os.environ.get(POSTGRES_ENV)
    if url:
        yield url
        return
    try:
        server = PrivatePostgres()
    except (RuntimeError, OSError, subprocess.TimeoutExpired) as error:
        reason = f"no PostgreSQL server: {POSTGRES_ENV} is not set and a private one could not start ({error})"
        if os.environ.get("CI"):
            pytest.fail(reason + " — under CI the PostgreSQL tests must run")
        pytest.skip(reason)
    yield server.url
    server.stop()


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def db_url(request, tmp_path):
    from tests.study_helpers import fresh_database

    return fresh_database(request.param, tmp_path, request)


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    """(study, manifest, cache dir) of the synthetic files study, clips rendered once."""
    from smoogpt.study.clips import prepare_clips
    from smoogpt.study.definition import load_study
    from tests.study_helpers import make_files_study

    folder = tmp_path_factory.mktemp("study")
    study = load_study(make_files_study(folder / "def"))
    manifest, _ = prepare_clips(study, folder / "cache", progress=False)
    return study, manifest, folder / "cache"
