"""SMooGPT's language model: a T5 encoder-decoder over text and part motion tokens.

    tok = train_text_tokenizer(texts, out / "tokenizer")       # or load_text_tokenizer(dir)
    lm = SMooGPTLanguageModel.from_config(LMConfig(), tok)       # random init, our vocabulary
    lm = SMooGPTLanguageModel.from_init("models/flan-t5-base")   # a local pretrained T5
    loss = lm(**lm.encode_inputs(prompts), labels=lm.encode_targets(answers)).loss
    lm.save_pretrained("assets/lm")                              # fp16 weights + tokenizer
    lm = SMooGPTLanguageModel.from_pretrained("assets/lm", device="cpu")

The paper fine-tunes Flan-T5-Base (220M, 12+12 layers). `LMConfig`'s defaults are a small
T5 with the same block design (gated-GELU feed-forward, relative position buckets, untied
output head) sized to train on two CPU cores; `from_init` starts instead from any
pretrained T5 folder on disk (nothing is downloaded), with the tokenizer that came with it
extended by the motion tokens and the embeddings resized to match. Generation with
constrained answers lives in `smoogpt.lm.decoding`.

A saved model folder is a plain Hugging Face T5 folder (config.json, model.safetensors in
fp16, tokenizer files) plus `smoogpt_lm.json` with the LMConfig and the motion vocabulary.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from torch import nn

from smoogpt import checkpoint
from smoogpt.checkpoint import config_from_dict
from smoogpt.errors import InputError
from smoogpt.lm.motion_tokens import MotionVocab
from smoogpt.lm.text_tokenizer import (TokenIds, extend_pretrained_tokenizer, load_text_tokenizer,
                                       save_tokenizer)

log = logging.getLogger(__name__)

META_FILE = "smoogpt_lm.json"
FORMAT_NAME = "smoogpt-lm"
FORMAT_VERSION = 1
VOCAB_MULTIPLE = 8   # embedding rows rounded up to a multiple of this (faster matmuls)


@dataclass(frozen=True)
class LMConfig:
    """Architecture of the T5 (the vocabulary size comes from the tokenizer)."""

    d_model: int = 256
    d_kv: int = 64                  # per-head width; num_heads · d_kv is the attention width
    d_ff: int = 1024
    num_layers: int = 4             # encoder blocks
    num_decoder_layers: int = 4
    num_heads: int = 4
    dropout_rate: float = 0.1
    feed_forward_proj: str = "gated-gelu"
    relative_attention_num_buckets: int = 32
    relative_attention_max_distance: int = 128
    layer_norm_epsilon: float = 1e-6
    tie_word_embeddings: bool = False
    max_input_length: int = 512     # prompt tokens, </s> included
    max_target_length: int = 512    # answer tokens, </s> included

    def __post_init__(self) -> None:
        for name in ("d_model", "d_kv", "d_ff", "num_layers", "num_decoder_layers", "num_heads",
                     "max_input_length", "max_target_length"):
            if int(getattr(self, name)) <= 0:
                raise InputError(f"LMConfig.{name} must be positive, got {getattr(self, name)}")
        if not 0 <= self.dropout_rate < 1:
            raise InputError(f"LMConfig.dropout_rate must be in [0, 1), got {self.dropout_rate}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "LMConfig":
        return config_from_dict(cls, data, "LM")

    def to_t5_config(self, vocab_size: int, pad_id: int, eos_id: int):
        from transformers import T5Config

        return T5Config(
            vocab_size=vocab_size, d_model=self.d_model, d_kv=self.d_kv, d_ff=self.d_ff,
            num_layers=self.num_layers, num_decoder_layers=self.num_decoder_layers,
            num_heads=self.num_heads, dropout_rate=self.dropout_rate,
            feed_forward_proj=self.feed_forward_proj,
            relative_attention_num_buckets=self.relative_attention_num_buckets,
            relative_attention_max_distance=self.relative_attention_max_distance,
            layer_norm_epsilon=self.layer_norm_epsilon,
            tie_word_embeddings=self.tie_word_embeddings, is_encoder_decoder=True,
            pad_token_id=pad_id, eos_token_id=eos_id, decoder_start_token_id=pad_id,
            use_cache=True)

    @classmethod
    def from_t5_config(cls, config, max_input_length: int = 512,
                       max_target_length: int = 512) -> "LMConfig":
        return cls(d_model=config.d_model, d_kv=config.d_kv, d_ff=config.d_ff,
                   num_layers=config.num_layers, num_decoder_layers=config.num_decoder_layers,
                   num_heads=config.num_heads, dropout_rate=config.dropout_rate,
                   feed_forward_proj=config.feed_forward_proj,
                   relative_attention_num_buckets=config.relative_attention_num_buckets,
                   relative_attention_max_distance=config.relative_attention_max_distance,
                   layer_norm_epsilon=config.layer_norm_epsilon,
                   tie_word_embeddings=bool(getattr(config, "tie_word_embeddings", False)),
                   max_input_length=max_input_length, max_target_length=max_target_length)


def _rounded(n: int) -> int:
    return -(-n // VOCAB_MULTIPLE) * VOCAB_MULTIPLE


class SMooGPTLanguageModel(nn.Module):
    """A T5ForConditionalGeneration with its tokenizer, motion vocabulary and id tables.

    t5: the transformers model; tokenizer: a tokenizer with the motion tokens
    (`smoogpt.lm.text_tokenizer`); ids: `TokenIds` for the model's output vocabulary."""

    def __init__(self, t5, tokenizer, config: LMConfig, vocab: MotionVocab | None = None):
        super().__init__()
        self.t5 = t5
        self.tokenizer = tokenizer
        self.config = config
        self.vocab = vocab or tokenizer.motion_vocab
        if t5.config.vocab_size < len(tokenizer):
            raise InputError(f"the model has {t5.config.vocab_size} embeddings for a tokenizer of "
                             f"{len(tokenizer)} ids")
        self.ids = TokenIds.build(tokenizer, self.vocab, size=t5.config.vocab_size)
        # The part tokenizer whose codes the model learned (set by training and loading).
        self.tokenizer_fingerprint: str | None = None
        # The example tasks it was trained on (None: an export that did not record them).
        self.trained_tasks: tuple[str, ...] | None = None

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_config(cls, config: LMConfig, tokenizer, vocab_size: int | None = None
                    ) -> "SMooGPTLanguageModel":
        """A randomly initialised T5 of `config` for `tokenizer` (on the CPU); vocab_size
        defaults to the tokenizer's size rounded up to a multiple of 8."""
        from transformers import T5ForConditionalGeneration

        t5_config = config.to_t5_config(vocab_size or _rounded(len(tokenizer)),
                                         tokenizer.pad_token_id, tokenizer.eos_token_id)
        t5 = T5ForConditionalGeneration(t5_config)
        if not config.tie_word_embeddings:
            # transformers draws an untied T5 head with std 1, which starts the loss near 30
            # nats; std d_model^-0.5 gives unit-scale logits (initial loss ≈ ln V).
            with torch.no_grad():
                t5.lm_head.weight.normal_(0.0, config.d_model ** -0.5)
        return cls(t5, tokenizer, config)

    @classmethod
    def from_init(cls, directory: str | Path, tokenizer=None, max_input_length: int = 512,
                  max_target_length: int = 512, dropout_rate: float | None = None
                  ) -> "SMooGPTLanguageModel":
        """Start from a pretrained T5 folder on disk (e.g. Flan-T5-Base; local files only).

        tokenizer: defaults to the folder's own tokenizer extended with the motion tokens
        (the pretrained embeddings only mean something for their own vocabulary). The
        embeddings are resized to the tokenizer; new rows start at the mean old embedding."""
        from transformers import T5ForConditionalGeneration

        directory = Path(directory)
        if not (directory / "config.json").is_file():
            raise InputError(f"{directory} is not a pretrained T5 folder (no config.json)")
        tokenizer = tokenizer if tokenizer is not None else extend_pretrained_tokenizer(directory)
        kwargs = {} if dropout_rate is None else {"dropout_rate": dropout_rate}
        t5 = T5ForConditionalGeneration.from_pretrained(str(directory), local_files_only=True,
                                                        dtype=torch.float32, **kwargs)
        if t5.config.vocab_size < len(tokenizer):
            t5.resize_token_embeddings(len(tokenizer), pad_to_multiple_of=VOCAB_MULTIPLE)
        t5.config.pad_token_id = tokenizer.pad_token_id
        t5.config.eos_token_id = tokenizer.eos_token_id
        t5.config.decoder_start_token_id = tokenizer.pad_token_id
        config = LMConfig.from_t5_config(t5.config, max_input_length, max_target_length)
        log.info("initialised from %s: %d embeddings for %d tokenizer ids", directory,
                 t5.config.vocab_size, len(tokenizer))
        return cls(t5, tokenizer, config)

    def save_pretrained(self, directory: str | Path, dtype: torch.dtype = torch.float16,
                        tokenizer_fingerprint: str | None = None) -> Path:
        """Write the model (weights in `dtype`, fp16 by default), tokenizer and LMConfig, the
        fingerprint of the part tokenizer whose codes it was trained on (default: the one it
        was loaded with) and the example tasks it was trained on (`trained_tasks`, when known:
        the pipeline offers the rag generator only for a model trained on edit_part)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        state = {k: (v.detach().to("cpu", dtype) if v.is_floating_point() else v.detach().cpu())
                 for k, v in self.t5.state_dict().items()}
        self.t5.save_pretrained(str(directory), state_dict=state)
        save_tokenizer(self.tokenizer, directory)
        meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "config": self.config.to_dict(),
                "motion_vocab": self.vocab.to_dict(),
                "weights_dtype": str(dtype).replace("torch.", ""),
                "tokenizer_fingerprint": tokenizer_fingerprint or self.tokenizer_fingerprint}
        if getattr(self, "trained_tasks", None):
            meta["trained_tasks"] = sorted(self.trained_tasks)
        (directory / META_FILE).write_text(json.dumps(meta, indent=2) + "\n")
        return directory

    @classmethod
    def from_pretrained(cls, directory: str | Path, device: str | torch.device = "cpu"
                        ) -> "SMooGPTLanguageModel":
        """Rebuild a model saved by save_pretrained (float32 weights) in eval mode on `device`."""
        from transformers import T5ForConditionalGeneration

        directory = Path(directory)
        meta = read_meta(directory)
        tokenizer = load_text_tokenizer(directory)
        t5 = T5ForConditionalGeneration.from_pretrained(str(directory), local_files_only=True,
                                                        dtype=torch.float32)
        model = cls(t5, tokenizer, LMConfig.from_dict(meta["config"]),
                    MotionVocab.from_dict(meta["motion_vocab"]))
        model.tokenizer_fingerprint = meta.get("tokenizer_fingerprint")
        tasks = meta.get("trained_tasks")
        model.trained_tasks = tuple(tasks) if isinstance(tasks, list) else None   # None: not recorded
        return model.to(device).eval()

    # --- use ----------------------------------------------------------------------------
    @property
    def device(self) -> torch.device:
        return next(self.t5.parameters()).device

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.t5.parameters())

    def forward(self, input_ids: torch.Tensor, attention_mask: torch.Tensor,
                labels: torch.Tensor | None = None, **kwargs):
        """input_ids/attention_mask (B, S); labels (B, L) with -100 at padding →
        Seq2SeqLMOutput (loss: mean cross-entropy over the real answer tokens)."""
        return self.t5(input_ids=input_ids, attention_mask=attention_mask, labels=labels, **kwargs)

    def encode_inputs(self, prompts: list[str]) -> dict[str, torch.Tensor]:
        """Prompt strings → {input_ids, attention_mask} (B, S) padded to the longest, on the
        model's device. Raises InputError for a prompt over max_input_length tokens."""
        ids = self.tokenizer(list(prompts))["input_ids"]
        return self._pad(ids, self.config.max_input_length, "prompt", self.ids.pad_id)

    def encode_targets(self, answers: list[str]) -> torch.Tensor:
        """Answer strings → labels (B, L), -100 after each answer's </s>."""
        ids = self.tokenizer(list(answers))["input_ids"]
        return self._pad(ids, self.config.max_target_length, "answer", -100)["input_ids"]

    def _pad(self, ids: list[list[int]], limit: int, what: str, fill: int) -> dict:
        too_long = [len(i) for i in ids if len(i) > limit]
        if too_long:
            raise InputError(f"a {what} has {max(too_long)} tokens, over the limit of {limit}")
        width = max(len(i) for i in ids)
        out = torch.full((len(ids), width), fill, dtype=torch.long)
        mask = torch.zeros((len(ids), width), dtype=torch.long)
        for row, seq in enumerate(ids):
            out[row, :len(seq)] = torch.tensor(seq, dtype=torch.long)
            mask[row, :len(seq)] = 1
        return {"input_ids": out.to(self.device), "attention_mask": mask.to(self.device)}


def read_meta(directory: str | Path) -> dict:
    """The smoogpt_lm.json of a saved model folder (checked)."""
    return checkpoint.read_meta(Path(directory) / META_FILE, FORMAT_NAME, FORMAT_VERSION, "SMooGPT language model")


def is_saved_model(directory: str | Path) -> bool:
    """Whether `directory` holds a model written by SMooGPTLanguageModel.save_pretrained."""
    return (Path(directory) / META_FILE).is_file()
