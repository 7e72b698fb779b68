"""Data helpers the trainers share: random fixed-length windows of takes (the tokenizer's
and the diffusion head's batches), validation windows, and smooth synthetic feature
sequences for tests and smoke runs."""

from __future__ import annotations

import numpy as np

from smoogpt.errors import InputError
from smoogpt.skeleton import FEATURE_DIM, FPS


def synthetic_features(count: int, seed: int = 0, min_frames: int = 24,
                       max_frames: int = 120) -> list[np.ndarray]:
    """`count` smooth random feature sequences (T, 263) float32 for tests and smoke runs:
    every column is a sum of three sinusoids of random frequency (0.2–2 Hz), phase and
    amplitude around a random offset. Not motion, but as smooth as motion features."""
    rng = np.random.default_rng(seed)
    takes = []
    for _ in range(count):
        t = np.arange(rng.integers(min_frames, max_frames + 1)) / FPS
        freq = rng.uniform(0.2, 2.0, size=(3, FEATURE_DIM))
        phase = rng.uniform(0, 2 * np.pi, size=(3, FEATURE_DIM))
        amp = rng.uniform(0.1, 1.0, size=(3, FEATURE_DIM))
        x = (amp[:, None] * np.sin(2 * np.pi * freq[:, None] * t[None, :, None]
                                   + phase[:, None])).sum(0)
        takes.append((x + rng.normal(0, 0.5, FEATURE_DIM)).astype(np.float32))
    return takes


class WindowSampler:
    """Random fixed-length windows from a set of normalised takes.

    `batch(step, rank, size)` → (x (size, window, 263) float32, mask (size, window) bool),
    a pure function of (seed, step, rank)."""

    def __init__(self, takes: list[np.ndarray], window: int, seed: int):
        if not takes:
            raise InputError("no training takes")
        self.window = window
        self.seed = seed
        self.lengths = np.array([len(t) for t in takes])
        self.offsets = np.concatenate([[0], np.cumsum(self.lengths)[:-1]])
        self.frames = np.concatenate(takes).astype(np.float32)       # (ΣT, 263)
        self.prob = self.lengths / self.lengths.sum()

    def batch(self, step: int, rank: int, size: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng([self.seed, step, rank])
        take = rng.choice(len(self.lengths), size=size, p=self.prob)
        length = self.lengths[take]
        start = (rng.random(size) * np.maximum(length - self.window + 1, 1)).astype(np.int64)
        frame = np.arange(self.window)[None, :]
        mask = frame < length[:, None]
        # Frames past a short take's end repeat its last frame (the inference padding).
        local = np.minimum(start[:, None] + frame, length[:, None] - 1)
        return self.frames[self.offsets[take][:, None] + local], mask


def validation_windows(takes: list[np.ndarray], window: int) -> tuple[np.ndarray, np.ndarray]:
    """Cut normalised takes into consecutive windows (last one padded and masked):
    → (x (M, window, 263), mask (M, window))."""
    xs, masks = [], []
    for take in takes:
        for start in range(0, len(take), window):
            chunk = take[start:start + window]
            mask = np.zeros(window, dtype=bool)
            mask[:len(chunk)] = True
            if len(chunk) < window:
                chunk = np.concatenate([chunk, np.repeat(chunk[-1:], window - len(chunk), 0)])
            xs.append(chunk)
            masks.append(mask)
    return np.stack(xs).astype(np.float32), np.stack(masks)
