"""Pieces both evaluators share: batching of variable-length motions, windows over long
clips, the motion encoder (normalised 263-d features → strided convolutions → a small
transformer → mean pooling) and the evaluators' save format (smoogpt.checkpoint's, with
their licence note and normaliser)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from smoogpt import checkpoint
from smoogpt.errors import InputError
from smoogpt.motion.representation import Normalizer


# --- batching ---------------------------------------------------------------------------
def pad_batch(motions: Sequence[np.ndarray], multiple: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Stack variable-length (T_i, C) arrays: → (x (B, T, C) float32, mask (B, T) bool), T the
    longest length rounded up to `multiple`. Padding repeats each motion's last frame (so a
    convolution over the boundary sees no jump) and is False in the mask."""
    if not motions:
        raise InputError("no motions to batch")
    length = max(len(m) for m in motions)
    length = int(math.ceil(length / multiple) * multiple)
    x = np.empty((len(motions), length, motions[0].shape[1]), dtype=np.float32)
    mask = np.zeros((len(motions), length), dtype=bool)
    for i, m in enumerate(motions):
        x[i, :len(m)] = m
        x[i, len(m):] = m[-1]
        mask[i, :len(m)] = True
    return x, mask


def window_starts(length: int, size: int) -> list[int]:
    """Start frames of windows of `size` covering `length` frames with half-window overlap
    (the last window ends at the last frame); one window [0] when length <= size."""
    if length <= size:
        return [0]
    stride = max(1, size // 2)
    starts = list(range(0, length - size + 1, stride))
    if starts[-1] != length - size:
        starts.append(length - size)
    return starts


def register_normaliser(module: nn.Module, mean: np.ndarray | None, std: np.ndarray | None, dim: int) -> None:
    """The dataset normaliser as float32 buffers `mean` and `std` of (dim,) (0 and 1 when not
    given), so a saved evaluator carries it."""
    module.register_buffer("mean", torch.as_tensor(np.zeros(dim) if mean is None else mean, dtype=torch.float32).clone())
    module.register_buffer("std", torch.as_tensor(np.ones(dim) if std is None else std, dtype=torch.float32).clone())


@torch.no_grad()
def windowed_outputs(model: nn.Module, motions: Sequence[np.ndarray], size: int, batch_size: int, head,
                     width: int) -> tuple[np.ndarray, np.ndarray]:
    """An evaluator's outputs over windows of `size` frames (every half window, `window_starts`)
    of unnormalised (T_i, 263) motions: head(x, mask) → (B, width) per batch of windows.
    → (outputs (M, width) float32, owner (M,): the motion each window came from). The model
    is put in eval mode for the call and restored after."""
    from smoogpt.motion.representation import validate_features

    was_training = model.training
    model.eval()
    pieces, owner = [], []
    for i, motion in enumerate(motions):
        motion = model.normalize(validate_features(motion)).astype(np.float32)
        for start in window_starts(len(motion), size):
            pieces.append(motion[start:start + size])
            owner.append(i)
    out = []
    for start in range(0, len(pieces), batch_size):
        x, mask = pad_batch(pieces[start:start + batch_size], model.frame_multiple)
        out.append(head(torch.from_numpy(x).to(model.device), torch.from_numpy(mask).to(model.device)).float().cpu())
    model.train(was_training)
    if not pieces:
        return np.zeros((0, width), dtype=np.float32), np.zeros(0, dtype=np.int64)
    return torch.cat(out).numpy().astype(np.float32), np.asarray(owner)


def sinusoidal_positions(length: int, dim: int, device=None) -> torch.Tensor:
    """Transformer sinusoidal position codes (length, dim): sin on even, cos on odd channels."""
    position = torch.arange(length, device=device, dtype=torch.float32)[:, None]
    rate = torch.exp(torch.arange(0, dim, 2, device=device, dtype=torch.float32)
                     * (-math.log(10000.0) / dim))
    codes = torch.zeros(length, dim, device=device)
    codes[:, 0::2] = torch.sin(position * rate)
    codes[:, 1::2] = torch.cos(position * rate[: dim // 2])
    return codes


# --- networks ---------------------------------------------------------------------------
class MotionEncoder(nn.Module):
    """Normalised features (B, T, C) + mask (B, T) → pooled vector (B, out_dim).

    T must be a multiple of 2**num_down (`pad_batch(..., multiple=model.frame_multiple)`).
    Shared by the retrieval model and the style classifier."""

    def __init__(self, input_dim: int, d_model: int, layers: int, heads: int, ff_dim: int,
                 dropout: float, num_down: int, out_dim: int):
        super().__init__()
        self.num_down = num_down
        self.input = nn.Linear(input_dim, d_model)
        # kernel 4, stride 2, padding 1 halves an even length exactly.
        self.down = nn.ModuleList(nn.Conv1d(d_model, d_model, 4, stride=2, padding=1)
                                  for _ in range(num_down))
        layer = nn.TransformerEncoderLayer(d_model, heads, ff_dim, dropout, activation="gelu",
                                           batch_first=True, norm_first=True)
        self.transformer = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(d_model)
        self.dropout = nn.Dropout(dropout)
        self.output = nn.Linear(d_model, out_dim)

    @property
    def frame_multiple(self) -> int:
        return 2 ** self.num_down

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        if x.shape[1] % self.frame_multiple:
            raise ValueError(f"length {x.shape[1]} is not a multiple of {self.frame_multiple}")
        h = self.input(x)                                                  # (B, T, d)
        h = h.transpose(1, 2)                                              # (B, d, T)
        for conv in self.down:
            h = F.gelu(conv(h))
        h = h.transpose(1, 2)                                              # (B, T', d)
        token_mask = mask[:, ::self.frame_multiple]                        # (B, T')
        h = self.dropout(h + sinusoidal_positions(h.shape[1], h.shape[2], h.device))
        h = self.transformer(h, src_key_padding_mask=~token_mask)
        w = token_mask.unsqueeze(-1).to(h.dtype)
        pooled = (h * w).sum(1) / w.sum(1).clamp_min(1.0)                  # (B, d)
        return self.output(self.norm(pooled))                              # (B, out_dim)


EVALUATOR_LICENSE = ("CC BY-NC 4.0 (trained on the Bandai Namco Research Motion Dataset, "
                     "Bandai Namco Research Inc.); non-commercial use only")


def write_pretrained(directory: str | Path, model: nn.Module, format_name: str, version: int,
                     config: dict, dtype: torch.dtype, keep_float32: tuple[str, ...] = ("mean", "std"),
                     extra_meta: dict | None = None) -> Path:
    """Save an evaluator (smoogpt.checkpoint's format, with the evaluators' licence note, which
    extra_meta["license"] replaces for one trained on other data) and its normaliser (mean.npy,
    std.npy); floating weights in `dtype`, `keep_float32` as they are."""
    state = model.state_dict()
    low = {name for name, t in state.items() if t.is_floating_point() and name not in keep_float32}
    directory = checkpoint.write_pretrained(directory, state, format_name, version, config, dtype, low,
                                            {"license": EVALUATOR_LICENSE, **(extra_meta or {})})
    Normalizer(model.mean.cpu().numpy(), model.std.cpu().numpy()).save(directory)
    return directory
