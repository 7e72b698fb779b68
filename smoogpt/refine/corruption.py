"""Token noise that mimics what a language model gets wrong, for training and benchmarking
the diffusion head.

    corrupt = TokenCorruptor(tokenizer, CorruptionConfig())
    noisy = corrupt(tokens, np.random.default_rng(0))             # training: random rate
    noisy = corrupt(tokens, np.random.default_rng(0), rate=0.2)   # benchmark: fixed rate

The trained language model does not exist yet, so its real errors cannot be sampled; these
three kinds stand in for them:
  - substitution with one of the `neighbours` nearest codes of the same part (a plausible
    but wrong token, the typical error of a model that knows the codebook);
  - substitution with a uniformly random code (a gross error);
  - a whole part stream shifted in time by 1–`max_shift` tokens (the parts are generated
    with only implicit coordination, so one can run ahead of or behind the others).
A share `clean_share` of training samples stays clean, so the head also learns what to do
with correct tokens (undo the quantisation error, not invent changes).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch

from smoogpt.checkpoint import config_from_dict
from smoogpt.errors import InputError
from smoogpt.skeleton import PART_NAMES


@dataclass(frozen=True)
class CorruptionConfig:
    max_rate: float = 0.4        # per-sample substitution rate ~ U(0, max_rate) in training
    clean_share: float = 0.1     # training samples left clean
    neighbour_share: float = 0.6  # substitutions that pick a near code (else a random one)
    neighbours: int = 8
    shift_prob: float = 0.3      # probability that a sample has one part shifted in time
    max_shift: int = 2           # tokens (4 frames each)

    def __post_init__(self) -> None:
        if not (0 <= self.max_rate <= 1 and 0 <= self.clean_share <= 1 and 0 <= self.neighbour_share <= 1
                and 0 <= self.shift_prob <= 1):
            raise InputError("corruption rates and shares must lie in [0, 1]")
        if self.neighbours < 1 or self.max_shift < 1:
            raise InputError("corruption needs neighbours >= 1 and max_shift >= 1")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "CorruptionConfig":
        return config_from_dict(cls, data, "corruption")


class TokenCorruptor:
    """Applies `CorruptionConfig` noise to {part: (B, N) long} token streams (a pure function
    of the tokens and the numpy generator)."""

    def __init__(self, tokenizer, config: CorruptionConfig = CorruptionConfig()):
        self.config = config
        self.neighbour_table: dict[str, np.ndarray] = {}
        for part in PART_NAMES:
            codebook = tokenizer.vqvae.quantizers[part].codebook.detach().float().cpu()
            k = min(config.neighbours, len(codebook) - 1)
            distance = torch.cdist(codebook, codebook)
            distance.fill_diagonal_(float("inf"))
            self.neighbour_table[part] = distance.topk(k, largest=False).indices.numpy()  # (K, k)

    def __call__(self, tokens: dict, rng: np.random.Generator, rate: float | None = None
                 ) -> dict[str, torch.Tensor]:
        """tokens {part: (B, N) or (N,) integer} → corrupted copy (same shapes, int64).
        rate=None draws a training rate per sample (and leaves `clean_share` clean);
        a number fixes the substitution rate for every sample (benchmarks)."""
        cfg = self.config
        streams = {p: torch.as_tensor(tokens[p]).long().cpu() for p in PART_NAMES}
        single = streams[PART_NAMES[0]].ndim == 1
        arrays = {p: (s[None] if single else s).numpy().copy() for p, s in streams.items()}
        b, n = arrays[PART_NAMES[0]].shape
        if rate is None:
            rates = rng.uniform(0, cfg.max_rate, size=b) * (rng.random(b) >= cfg.clean_share)
        else:
            if not 0 <= rate <= 1:
                raise InputError(f"corruption rate must lie in [0, 1], got {rate}")
            rates = np.full(b, float(rate))
        for part in PART_NAMES:
            x = arrays[part]
            table = self.neighbour_table[part]
            hit = rng.random((b, n)) < rates[:, None]
            near = rng.random((b, n)) < cfg.neighbour_share
            choice = rng.integers(table.shape[1], size=(b, n))
            neighbour = table[x, choice]
            random_code = rng.integers(len(table), size=(b, n))
            x[:] = np.where(hit, np.where(near, neighbour, random_code), x)
        shifted = rng.random(b) < (cfg.shift_prob if rate is None or rate > 0 else 0.0)
        which = rng.integers(len(PART_NAMES), size=b)
        amount = rng.integers(1, cfg.max_shift + 1, size=b) * rng.choice([-1, 1], size=b)
        for i in np.flatnonzero(shifted):
            x = arrays[PART_NAMES[which[i]]]
            x[i] = x[i, np.clip(np.arange(n) - amount[i], 0, n - 1)]
        return {p: torch.from_numpy(a[0] if single else a) for p, a in arrays.items()}
