"""Rendering a study's clips once, into a content-addressed cache, before anyone takes part.

    manifest = prepare_clips(study, ".cache/smoogpt-study", pipeline=SMooGPT.from_pretrained(),
                             model_digest=checkpoint_digest())
    manifest.clip("smoogpt", "walk-old")        # cache key (sha256 hex) of that clip
    clip_path(".cache/smoogpt-study", key)      # <cache>/clips/<key>.mp4

A clip's key is the sha256 of everything that decides its pixels: the method (its run name
or the motion file's bytes), the prompt (content, style text or style-motion bytes), the
seed and length, the model checkpoints' digest, the video size and `RENDER_VERSION`. A
second `prepare` reuses every clip whose key exists; changing a checkpoint, a prompt or a
file renders only what changed. Files are written under a temporary name and moved into
place, so an interrupted prepare leaves no half-written clip. Each clip's joints are kept
beside it (`<key>.npy`) so an attention-check copy can be made without generating again.

The manifest (`<cache>/manifests/<study id>-<study digest>.json`) maps (method, prompt) to
keys; the study server reads it and needs no model.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smoogpt.errors import InputError
from smoogpt.study.definition import MethodSpec, Prompt, Study

logger = logging.getLogger(__name__)

RENDER_VERSION = 1           # bump when clip rendering changes, so old cached clips are not reused
BROKEN_NOISE_M = 0.09        # joint jitter of attention-check clips: unmistakable, not subtle
DEFAULT_CACHE = Path(".cache/smoogpt-study")
CHECKPOINT_FOLDERS = ("lm", "tokenizer", "diffusion")


class ClipsNotPreparedError(InputError):
    """The study's clips have not been rendered (or were deleted) — run `study prepare`."""


def checkpoint_digest(root: str | Path | None = None) -> str:
    """sha256 over the files of the shipped checkpoints (lm/, tokenizer/, diffusion/ under
    root, default the project's assets/): names and bytes, in sorted order."""
    from smoogpt.pipeline import DEFAULT_ASSETS

    root = Path(root) if root is not None else DEFAULT_ASSETS
    digest = hashlib.sha256()
    for folder in CHECKPOINT_FOLDERS:
        base = root / folder
        if not base.is_dir():
            continue
        for path in sorted(p for p in base.rglob("*") if p.is_file()):
            digest.update(str(path.relative_to(root)).encode() + b"\0")
            with path.open("rb") as handle:
                for chunk in iter(lambda: handle.read(1 << 20), b""):
                    digest.update(chunk)
    return digest.hexdigest()


def _sha_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _key(payload: dict) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def clip_key(study: Study, method: MethodSpec, prompt: Prompt, model_digest: str | None) -> str:
    render = {"size": list(study.video_size), "render_version": RENDER_VERSION}
    if method.kind == "files":
        return _key({"kind": "file", "file": _sha_file(method.files[prompt.id]), **render})
    return _key({"kind": "run", "run": method.run, "content": prompt.content, "style": prompt.style,
                 "style_motion": _sha_file(prompt.style_motion) if prompt.style_motion else None,
                 "seed": prompt.seed, "seconds": study.seconds, "model": model_digest, **render})


def broken_key(source_key: str, seed: int) -> str:
    return _key({"kind": "broken", "source": source_key, "seed": seed, "noise_m": BROKEN_NOISE_M,
                 "render_version": RENDER_VERSION})


def clip_path(cache_dir: str | Path, key: str) -> Path:
    return Path(cache_dir) / "clips" / f"{key}.mp4"


def broken_motion(joints: np.ndarray, seed: int) -> np.ndarray:
    """An obviously broken copy of a motion: every joint jitters by ~BROKEN_NOISE_M metres
    each frame and the second half plays backwards, so limbs stretch and snap."""
    rng = np.random.default_rng(seed)
    broken = joints + rng.normal(0.0, BROKEN_NOISE_M, size=joints.shape)
    half = len(broken) // 2
    broken[half:] = broken[half:][::-1]
    return broken


@dataclass
class ClipManifest:
    study_id: str
    study_digest: str
    model_digest: str | None
    clips: dict[str, dict[str, str]] = field(default_factory=dict)    # method → prompt → key
    broken: dict[str, dict[str, str]] = field(default_factory=dict)   # method → prompt → key
    references: dict[str, str] = field(default_factory=dict)          # prompt → key of its style motion

    def clip(self, method_id: str, prompt_id: str) -> str:
        return self.clips[method_id][prompt_id]

    def broken_clip(self, method_id: str, prompt_id: str) -> str:
        return self.broken[method_id][prompt_id]

    def keys(self) -> set[str]:
        keys = {k for table in (self.clips, self.broken) for row in table.values() for k in row.values()}
        return keys | set(self.references.values())

    def to_json(self) -> dict:
        return {"study_id": self.study_id, "study_digest": self.study_digest, "model_digest": self.model_digest,
                "clips": self.clips, "broken": self.broken, "references": self.references}


def manifest_path(cache_dir: str | Path, study: Study) -> Path:
    return Path(cache_dir) / "manifests" / f"{study.id}-{study.digest[:16]}.json"


def load_manifest(cache_dir: str | Path, study: Study) -> ClipManifest:
    """The manifest of a prepared study, with every clip checked to exist on disk."""
    path = manifest_path(cache_dir, study)
    source = study.source or "STUDY_FILE"
    if not path.is_file():
        raise ClipsNotPreparedError(f"the clips of study {study.id!r} are not prepared in {cache_dir} (or the study "
                                    f"file changed since): run `python -m smoogpt study prepare {source}` first")
    raw = json.loads(path.read_text())
    manifest = ClipManifest(raw["study_id"], raw["study_digest"], raw["model_digest"], raw["clips"], raw["broken"],
                            raw.get("references", {}))
    missing = [k for k in manifest.keys() if not clip_path(cache_dir, k).is_file()]
    if missing:
        raise ClipsNotPreparedError(f"{len(missing)} clip file(s) of study {study.id!r} are missing from "
                                    f"{cache_dir}/clips: run `python -m smoogpt study prepare {source}` again")
    return manifest


def _atomic_save_npy(path: Path, array: np.ndarray) -> None:
    tmp = path.with_name(f"{path.stem}.tmp-{os.getpid()}.npy")
    np.save(tmp, array.astype(np.float32), allow_pickle=False)
    os.replace(tmp, path)


def _atomic_render(joints: np.ndarray, path: Path, size: tuple[int, int]) -> None:
    from smoogpt.render import render_video

    tmp = path.with_name(f"{path.stem}.tmp-{os.getpid()}.mp4")
    render_video(joints, tmp, size=size, title=None)  # no labels: the method stays hidden
    os.replace(tmp, path)


def _motion_joints(study: Study, method: MethodSpec, prompt: Prompt, pipeline) -> np.ndarray:
    from smoogpt.motion.io import load_motion_file

    if method.kind == "files":
        return load_motion_file(method.files[prompt.id]).joints
    from smoogpt.eval.methods import run_method

    if pipeline is None:
        raise InputError(f"method {method.id!r} runs {method.run!r}, which needs the SMooGPT models; "
                         f"none were loaded")
    style_motion = load_motion_file(prompt.style_motion) if prompt.style_motion is not None else None
    result = run_method(method.run, pipeline, prompt.content, style=prompt.style, style_motion=style_motion,
                        seconds=study.seconds, seed=prompt.seed)
    return result.joints


def needs_pipeline(study: Study) -> bool:
    return any(m.kind == "run" for m in study.methods.values())


def attention_sources(study: Study) -> set[str]:
    """Methods whose clips attention checks copy and break: each group's first method."""
    return {group[0][0] for group in study.groups}


def prepare_clips(study: Study, cache_dir: str | Path = DEFAULT_CACHE, pipeline=None, model_digest: str | None = None,
                  progress: bool = True) -> tuple[ClipManifest, dict]:
    """Render every clip the study can show (each method × prompt, and a broken copy for
    attention checks) unless the cache has it; write the manifest.

    Returns:
        (manifest, {"rendered": n, "reused": n}).
    """
    from tqdm import tqdm

    cache_dir = Path(cache_dir)
    (cache_dir / "clips").mkdir(parents=True, exist_ok=True)
    (cache_dir / "manifests").mkdir(parents=True, exist_ok=True)
    used = sorted({m for comparison in study.comparisons for m in comparison})
    sources = attention_sources(study) if study.attention_checks else set()
    manifest = ClipManifest(study.id, study.digest, model_digest)
    counts = {"rendered": 0, "reused": 0}
    jobs = [(study.methods[m], p) for m in used for p in study.prompts]
    for method, prompt in tqdm(jobs, desc=f"clips of {study.id}", unit="clip", disable=not progress):
        key = clip_key(study, method, prompt, model_digest)
        video, joints_file = clip_path(cache_dir, key), clip_path(cache_dir, key).with_suffix(".npy")
        joints = None
        if video.is_file() and joints_file.is_file():
            counts["reused"] += 1
        else:
            joints = _motion_joints(study, method, prompt, pipeline)
            _atomic_save_npy(joints_file, joints)
            _atomic_render(joints, video, study.video_size)
            counts["rendered"] += 1
        manifest.clips.setdefault(method.id, {})[prompt.id] = key
        if method.id in sources:
            bkey = broken_key(key, prompt.seed)
            if clip_path(cache_dir, bkey).is_file():
                counts["reused"] += 1
            else:
                if joints is None:
                    joints = np.load(joints_file, allow_pickle=False)
                _atomic_render(broken_motion(joints, prompt.seed), clip_path(cache_dir, bkey), study.video_size)
                counts["rendered"] += 1
            manifest.broken.setdefault(method.id, {})[prompt.id] = bkey
    for prompt in study.prompts:
        if prompt.style_motion is None:
            continue
        key = _key({"kind": "style-reference", "file": _sha_file(prompt.style_motion), "size": list(study.video_size),
                    "render_version": RENDER_VERSION})
        if clip_path(cache_dir, key).is_file():
            counts["reused"] += 1
        else:
            from smoogpt.motion.io import load_motion_file

            _atomic_render(load_motion_file(prompt.style_motion).joints, clip_path(cache_dir, key), study.video_size)
            counts["rendered"] += 1
        manifest.references[prompt.id] = key
    path = manifest_path(cache_dir, study)
    tmp = path.with_name(path.name + f".tmp-{os.getpid()}")
    tmp.write_text(json.dumps(manifest.to_json(), indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)
    logger.info("study %s: %d clips rendered, %d reused; manifest %s", study.id, counts["rendered"],
                counts["reused"], path)
    return manifest, counts
