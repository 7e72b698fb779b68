"""Style classifier for Style Recognition Accuracy (SRA), the Bandai analogue of the
paper's 100STYLE classifier.

    clf = StyleClassifier.from_pretrained("assets/evaluators/style_classifier")
    labels, probs = clf.predict([features_a, features_b])   # list of (T, 263) → 2 labels, (2, 19)

One head over the union of the two datasets' style labels, merged only where the name is
the same ("normal", "active", "feminine" occur in both): 19 labels. Bandai-1's
"masculinity" and Bandai-2's "masculine", "old" and "elderly", "tired" and "exhausted" stay
apart, since they were performed and labelled separately.

Network: the retrieval model's `MotionEncoder` (normalised 263-d features → strided
convolutions → small transformer → mean pooling) with a linear head over the labels. It is
trained on random crops of `crop_frames` frames; `predict` averages the class
probabilities of crops of that length taken every half crop over the whole clip (a clip
shorter than one crop is classified whole).

Which takes it learns from (`classifier_split`). It is an evaluator, so unlike the
generator it sees every style, held-out ones included, but never the takes it is scored on:
  - styles in `HELDOUT_STYLES` (all of whose takes sit in the dataset's `heldout_test`):
    per (dataset, style), takes ordered by sha256("smoogpt-style-classifier-v1:" + take id);
    the first round(20 %) (at least one) are classifier-test, the rest classifier-train;
  - every other style: the dataset's `test` split is classifier-test; `train` is
    classifier-train; `val` is classifier-train for Bandai-1 (its styles have about eleven
    takes each, one per content, so every take counts) and classifier-val for Bandai-2
    (monitoring only).

Trained on real Bandai Namco motion only (Bandai Namco Research Inc., CC BY-NC 4.0); the
model is for non-commercial use.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from torch import nn

from smoogpt.data import HELDOUT_STYLES
from smoogpt.checkpoint import config_from_dict, load_state, read_pretrained
from smoogpt.errors import InputError
from smoogpt.evaluators.encoders import MotionEncoder, register_normaliser, windowed_outputs, write_pretrained
from smoogpt.skeleton import FEATURE_DIM, FPS

FORMAT_NAME = "smoogpt-style-classifier"
FORMAT_VERSION = 1
HELDOUT_TEST_SHARE = 0.2
_SPLIT_SEED = "smoogpt-style-classifier-v1"


@dataclass(frozen=True)
class StyleClassifierConfig:
    """Architecture of the style classifier; `labels` fixes the output order."""

    labels: tuple[str, ...]
    d_model: int = 96
    layers: int = 2
    heads: int = 4
    ff_dim: int = 192
    dropout: float = 0.2
    num_down: int = 2
    crop_frames: int = 3 * FPS   # training crop; prediction averages crops of this length

    def __post_init__(self) -> None:
        labels = tuple(self.labels)
        object.__setattr__(self, "labels", labels)
        if len(labels) < 2 or len(set(labels)) != len(labels):
            raise InputError(f"style classifier needs two or more distinct labels, got {labels}")
        for name in ("d_model", "layers", "heads", "ff_dim", "crop_frames"):
            if getattr(self, name) <= 0:
                raise InputError(f"style classifier config {name} must be positive")
        if self.d_model % self.heads:
            raise InputError(f"d_model {self.d_model} is not divisible by heads {self.heads}")
        if not 0 <= self.dropout < 1 or self.num_down < 0:
            raise InputError("style classifier config needs 0 <= dropout < 1, num_down >= 0")

    @classmethod
    def from_dict(cls, data: dict) -> "StyleClassifierConfig":
        return config_from_dict(cls, data, "style classifier")

    def to_dict(self) -> dict:
        data = asdict(self)
        data["labels"] = list(self.labels)
        return data


def style_labels(takes: Sequence) -> tuple[str, ...]:
    """The sorted union of the style labels of `takes` (objects with .style)."""
    return tuple(sorted({t.style for t in takes}))


def classifier_split(takes: Sequence) -> dict[str, list]:
    """Assign takes (with .take_id, .dataset, .style, .split) to "train", "val" and "test"
    of the classifier, by the rule in the module docstring. → {"train", "val", "test": [...]}"""
    out: dict[str, list] = {"train": [], "val": [], "test": []}
    heldout: dict[tuple[int, str], list] = {}
    for take in takes:
        if take.style in HELDOUT_STYLES:
            heldout.setdefault((take.dataset, take.style), []).append(take)
        elif take.split == "test":
            out["test"].append(take)
        elif take.split == "train" or (take.split == "val" and take.dataset == 1):
            out["train"].append(take)
        elif take.split == "val":
            out["val"].append(take)
        else:
            raise ValueError(f"take {take.take_id}: style {take.style!r} in split {take.split!r}")
    for _, group in sorted(heldout.items()):
        ordered = sorted(group, key=lambda t: hashlib.sha256(
            f"{_SPLIT_SEED}:{t.take_id}".encode()).hexdigest())
        n_test = max(1, round(HELDOUT_TEST_SHARE * len(ordered)))
        out["test"].extend(ordered[:n_test])
        out["train"].extend(ordered[n_test:])
    return out


class StyleClassifier(nn.Module):
    """Motion encoder + linear head; holds the normaliser as buffers."""

    def __init__(self, config: StyleClassifierConfig, mean: np.ndarray | None = None,
                 std: np.ndarray | None = None):
        super().__init__()
        self.config = config
        register_normaliser(self, mean, std, FEATURE_DIM)
        self.encoder = MotionEncoder(FEATURE_DIM, config.d_model, config.layers, config.heads,
                                     config.ff_dim, config.dropout, config.num_down,
                                     len(config.labels))

    @property
    def labels(self) -> tuple[str, ...]:
        return self.config.labels

    @property
    def device(self) -> torch.device:
        return self.mean.device

    @property
    def frame_multiple(self) -> int:
        return self.encoder.frame_multiple

    def normalize(self, features: np.ndarray) -> np.ndarray:
        return (features - self.mean.cpu().numpy()) / self.std.cpu().numpy()

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Normalised features (B, T, 263), mask (B, T) → logits (B, num_labels)."""
        return self.encoder(x, mask)

    @torch.no_grad()
    def predict_proba(self, motions: Sequence[np.ndarray], batch_size: int = 64) -> np.ndarray:
        """Unnormalised features, N arrays (T_i, 263) → class probabilities (N, num_labels),
        the mean over crops of `crop_frames` every half crop."""
        crop_probs, owner = windowed_outputs(
            self, motions, self.config.crop_frames, batch_size,
            lambda x, mask: torch.softmax(self(x, mask).float(), dim=-1), len(self.labels))
        if not len(owner):
            return crop_probs
        return np.stack([crop_probs[owner == i].mean(0) for i in range(len(motions))]
                        ).astype(np.float32)

    def predict(self, motions: Sequence[np.ndarray], batch_size: int = 64
                ) -> tuple[list[str], np.ndarray]:
        """N arrays (T_i, 263) → (N predicted labels, probabilities (N, num_labels))."""
        probs = self.predict_proba(motions, batch_size)
        return [self.labels[i] for i in probs.argmax(1)], probs

    # -- files --
    def save_pretrained(self, directory: str | Path, dtype: torch.dtype = torch.float16) -> Path:
        """Write config.json, model.safetensors (weights in `dtype`) and the normaliser."""
        return write_pretrained(directory, self, FORMAT_NAME, FORMAT_VERSION, self.config.to_dict(), dtype)

    @classmethod
    def from_pretrained(cls, directory: str | Path, device: str | torch.device = "cpu"
                        ) -> "StyleClassifier":
        """Rebuild a classifier saved by `save_pretrained` (weights as float32), in eval mode."""
        meta, state = read_pretrained(directory, FORMAT_NAME, FORMAT_VERSION)
        model = cls(StyleClassifierConfig.from_dict(meta["config"]))
        load_state(model, state)
        return model.to(device).eval()
