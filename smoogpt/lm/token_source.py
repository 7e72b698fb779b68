"""The language model's token streams: every take of the built dataset (and the walks' gait
variants) encoded by a saved part tokenizer, cached under a digest of its weights.

    source = token_source_from_tokenizer("assets/tokenizer")        # take id → part codes
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

import numpy as np
from tqdm import tqdm

from smoogpt.errors import InputError
from smoogpt.lm.prompts import InMemoryTokenSource
from smoogpt.skeleton import PART_NAMES

log = logging.getLogger(__name__)


def token_source_from_tokenizer(checkpoint_dir: str | Path, cache_dir: str | Path | None = None,
                                token_cache: str | Path | None = None,
                                device: str = "cpu") -> InMemoryTokenSource:
    """Token streams of every take of the built dataset, encoded by a saved PartTokenizer.

    cache_dir: the built dataset (default: smoogpt.data's default). The gait variants of
    the walks (smoogpt.data.gait_variant_takes) are encoded with them. The encodings are
    cached in token_cache (default .cache/smoogpt-lm-tokens) under a digest of the
    tokenizer weights and the variant settings, so a retrained tokenizer never reuses
    stale codes."""
    from smoogpt.paths import REPO_ROOT
    from smoogpt.data import GAIT_CONTENTS, GAIT_VARIANTS, SPLITS, gait_variant_takes, load_takes
    from smoogpt.tokenizer import PartTokenizer
    from smoogpt.checkpoint import WEIGHTS_FILE

    checkpoint_dir = Path(checkpoint_dir)
    weights = checkpoint_dir / WEIGHTS_FILE
    if not weights.is_file():
        raise InputError(f"{checkpoint_dir} is not a saved part tokenizer (no {WEIGHTS_FILE})")
    digest = hashlib.sha256(weights.read_bytes() + repr((GAIT_VARIANTS, GAIT_CONTENTS)).encode()).hexdigest()[:16]
    token_cache = Path(token_cache or REPO_ROOT / ".cache" / "smoogpt-lm-tokens")
    path = token_cache / f"tokens-{digest}.npz"
    tokenizer = PartTokenizer.from_pretrained(checkpoint_dir, device=device)
    if path.is_file():
        with np.load(path, allow_pickle=False) as arrays:
            flat = {key: arrays[key] for key in arrays.files}
    else:
        # int16 halves the cache for the usual 512-code books
        dtype = np.int16 if max(tokenizer.config.codebook_sizes.values()) <= 2**15 else np.int32
        flat = {}
        for split in SPLITS:
            takes = load_takes(split, cache_dir=cache_dir)
            for take in tqdm(takes + gait_variant_takes(takes), desc=f"encode {split}", dynamic_ncols=True):
                codes = tokenizer.encode(take.features)
                for part in PART_NAMES:
                    flat[f"{take.take_id}/{part}"] = codes[part].cpu().numpy().astype(dtype)
        token_cache.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.stem + ".tmp.npz")
        np.savez(tmp, **flat)
        tmp.replace(path)
        log.info("encoded %d takes with %s into %s", len(flat) // len(PART_NAMES),
                 checkpoint_dir, path)
    streams: dict[str, dict] = {}
    for key, codes in flat.items():
        take_id, part = key.rsplit("/", 1)
        streams.setdefault(take_id, {})[part] = codes.astype(np.int64)
    return InMemoryTokenSource(streams, tokenizer_fingerprint=tokenizer.code_fingerprint())
