"""The six-part motion tokenizer: six independent VQ-VAEs behind one encode/decode API.

    tok = PartTokenizer.from_pretrained("assets/tokenizer")
    tokens = tok.encode(features)          # features (T, 263) unnormalised → {part: (ceil(T/4),)}
    recon = tok.decode(tokens, length=T)   # (T, 263) unnormalised features
    z = tok.latents(tokens)                # {part: (T/4, code_dim)} code vectors
    recon = tok.decode_latents(z)          # decoder on continuous vectors, no quantisation

Features are split into the six parts of `smoogpt.skeleton.PART_NAMES` with
`smoogpt.motion.parts.split_parts`, normalised with the training mean/std (held as buffers,
so a checkpoint carries them), and each part is tokenised by its own VQ-VAE with temporal
downsampling r = 2**num_down = 4: one token per part per 4 frames, all six streams of equal
length. A length that is not a multiple of r is padded by repeating the last frame up to the
next multiple (repeating keeps velocities near zero instead of inventing a jump to zeros);
`decode(..., length=T)` crops the decoded frames back to T. Without `length` the decoder
returns r · N frames for N tokens.

A tokenizer trained in two stages also has a root path decoder (`root_path.py`,
`TokenizerConfig.root_path_width` > 0): after the six part decoders it corrects the root's
velocity channels from the codes of the root and both legs. Stage 2 trains only decoders,
so `code_fingerprint()` (config of the codes, normaliser, encoders, codebooks) is what the
checkpoints trained on the codes record and check; `fingerprint()` covers every weight.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from smoogpt.checkpoint import config_from_dict, load_state, read_pretrained, write_pretrained
from smoogpt.errors import InputError
from smoogpt.motion.parts import merge_parts, split_parts
from smoogpt.motion.representation import Normalizer
from smoogpt.skeleton import FEATURE_DIM, PART_DIMS, PART_NAMES
from smoogpt.tokenizer.root_path import ROOT_PATH_PARTS, RootPathDecoder
from smoogpt.tokenizer.vqvae import PartVQVAEs

FORMAT_NAME = "smoogpt-part-tokenizer"
FORMAT_VERSION = 1


def _per_part(value: int) -> dict[str, int]:
    return {part: value for part in PART_NAMES}



class TokenizerMismatch(InputError):
    """A checkpoint meets a part tokenizer it was not trained with."""

@dataclass(frozen=True)
class TokenizerConfig:
    """Architecture of the six part VQ-VAEs (per-part maps are keyed by PART_NAMES)."""

    codebook_sizes: dict[str, int] = field(default_factory=lambda: _per_part(512))
    code_dims: dict[str, int] = field(
        default_factory=lambda: {**_per_part(128), "root": 64})
    width: int = 128               # channels of every part's hidden layers
    depth: int = 3                 # residual blocks per resolution stage
    dilation_growth: int = 3       # dilation of block i is growth**i
    num_down: int = 2              # stride-2 stages: temporal downsampling 2**num_down
    beta: float = 0.02             # commitment weight
    ema_decay: float = 0.99        # codebook EMA decay
    dead_code_patience: int = 20   # a code unpicked for this many steps is re-initialised
    root_path_width: int = 0       # the root path decoder's channels (0: none; see root_path.py)
    root_path_blocks: int = 7      # its residual blocks
    root_path_channels: int = 3    # the root channels it corrects: 3 velocities, 4 with the height

    def __post_init__(self) -> None:
        for name in ("codebook_sizes", "code_dims"):
            value = getattr(self, name)
            if set(value) != set(PART_NAMES):
                raise InputError(f"TokenizerConfig.{name} must have exactly the parts "
                                 f"{list(PART_NAMES)}, got {sorted(value)}")
            if any(int(v) <= 0 for v in value.values()):
                raise InputError(f"TokenizerConfig.{name} values must be positive: {value}")
        if (self.num_down < 0 or self.depth < 1 or self.dilation_growth < 1
                or self.dead_code_patience < 1 or self.width < 1 or self.root_path_width < 0
                or self.root_path_blocks < 1 or self.root_path_channels not in (3, 4)):
            raise InputError("TokenizerConfig needs width >= 1, num_down >= 0, depth >= 1, "
                             "dilation_growth >= 1, dead_code_patience >= 1, root_path_width >= 0, "
                             "root_path_blocks >= 1, root_path_channels 3 or 4")

    @property
    def downsample(self) -> int:
        """Frames per token (r)."""
        return 2 ** self.num_down

    def to_dict(self) -> dict:
        return asdict(self)

    def code_dict(self) -> dict:
        """The fields that set what the codes are (the root path decoder only decodes them)."""
        return {k: v for k, v in self.to_dict().items() if not k.startswith("root_path_")}

    @classmethod
    def from_dict(cls, data: dict) -> "TokenizerConfig":
        return config_from_dict(cls, data, "tokenizer")


@dataclass
class TokenizerOutput:
    """Training forward of PartTokenizer on normalised features (B, T, 263)."""

    recon: torch.Tensor                 # (B, T, 263) normalised reconstruction
    commit_loss: torch.Tensor           # scalar: β · mean over parts of commitment_p
    indices: dict[str, torch.Tensor]    # part → (B, T / r) long
    perplexity: dict[str, torch.Tensor]  # part → scalar (this batch)
    usage: dict[str, torch.Tensor]      # part → scalar share of codes used (this batch)


class PartTokenizer(nn.Module):
    """The six part VQ-VAEs plus the feature normaliser (mean/std buffers of shape (263,))."""

    def __init__(self, config: TokenizerConfig, mean: np.ndarray | torch.Tensor | None = None,
                 std: np.ndarray | torch.Tensor | None = None):
        super().__init__()
        self.config = config
        self.vqvae = PartVQVAEs(
            in_dims={p: PART_DIMS[p] for p in PART_NAMES},
            code_dims={p: config.code_dims[p] for p in PART_NAMES},
            codebook_sizes={p: config.codebook_sizes[p] for p in PART_NAMES},
            width=config.width, depth=config.depth, dilation_growth=config.dilation_growth,
            num_down=config.num_down, ema_decay=config.ema_decay,
            dead_code_patience=config.dead_code_patience)
        self.root_path = (RootPathDecoder(config.code_dims, config.root_path_width, config.root_path_blocks,
                                          config.downsample, config.root_path_channels)
                          if config.root_path_width else None)
        mean_t = torch.zeros(FEATURE_DIM) if mean is None else torch.as_tensor(
            np.asarray(mean, dtype=np.float32))
        std_t = torch.ones(FEATURE_DIM) if std is None else torch.as_tensor(
            np.asarray(std, dtype=np.float32))
        if mean_t.shape != (FEATURE_DIM,) or std_t.shape != (FEATURE_DIM,):
            raise InputError(f"normaliser mean/std must have shape ({FEATURE_DIM},), got "
                             f"{tuple(mean_t.shape)} and {tuple(std_t.shape)}")
        self.register_buffer("mean", mean_t.float().clone())
        self.register_buffer("std", std_t.float().clone())

    # --- helpers ------------------------------------------------------------------------
    @property
    def device(self) -> torch.device:
        return self.mean.device

    @property
    def downsample(self) -> int:
        return self.config.downsample

    def normalize(self, features: torch.Tensor) -> torch.Tensor:
        return (features - self.mean) / self.std

    def denormalize(self, features: torch.Tensor) -> torch.Tensor:
        return features * self.std + self.mean

    def _as_features(self, features) -> tuple[torch.Tensor, bool]:
        """numpy/torch (T, 263) or (B, T, 263) → float tensor (B, T, 263) on our device."""
        x = torch.as_tensor(np.asarray(features) if not torch.is_tensor(features) else features)
        if x.ndim not in (2, 3) or x.shape[-1] != FEATURE_DIM:
            raise InputError(f"features must have shape (T, {FEATURE_DIM}) or "
                             f"(B, T, {FEATURE_DIM}), got {tuple(x.shape)}")
        if x.shape[-2] == 0:
            raise InputError("features have no frames")
        if not torch.is_floating_point(x):
            raise InputError(f"features must be floating point, got {x.dtype}")
        batched = x.ndim == 3
        x = x.to(device=self.device, dtype=torch.float32)
        return (x if batched else x[None]), batched

    def pad_to_multiple(self, x: torch.Tensor) -> torch.Tensor:
        """(B, T, C) → (B, ceil(T/r)·r, C), repeating the last frame."""
        pad = (-x.shape[1]) % self.downsample
        if pad == 0:
            return x
        return torch.cat([x, x[:, -1:].expand(-1, pad, -1)], dim=1)

    def _check_streams(self, streams: dict, what: str, vector_dim: bool) -> int:
        """Validate a per-part dict; returns the common stream length N."""
        if not isinstance(streams, dict) or set(streams) != set(PART_NAMES):
            got = sorted(streams) if isinstance(streams, dict) else type(streams).__name__
            raise InputError(f"{what} must be a dict with the six parts {list(PART_NAMES)}, "
                             f"got {got}")
        axis = -2 if vector_dim else -1
        lengths = {part: tuple(torch.as_tensor(v).shape) for part, v in streams.items()}
        for part, shape in lengths.items():
            if len(shape) < (2 if vector_dim else 1):
                raise InputError(f"{what}[{part!r}] has shape {shape}; expected a stream axis")
        if len({shape[axis] for shape in lengths.values()}) != 1:
            raise InputError(f"all six {what} streams must have the same length, got "
                             + ", ".join(f"{p}={s[axis]}" for p, s in lengths.items()))
        if len({shape[:axis] for shape in lengths.values()}) != 1:
            raise InputError(f"all six {what} streams must have the same batch shape, got "
                             f"{lengths}")
        n = next(iter(lengths.values()))[axis]
        if n == 0:
            raise InputError(f"{what} streams are empty")
        return n

    # --- training forward ---------------------------------------------------------------
    def forward(self, x_norm: torch.Tensor, mask: torch.Tensor | None = None) -> TokenizerOutput:
        """x_norm (B, T, 263) normalised, T a multiple of r; mask (B, T) bool of real frames.

        A latent position counts as real (for the codebook statistics) when the first frame
        of its r-frame block is real."""
        if x_norm.shape[1] % self.downsample:
            raise InputError(f"training windows must be a multiple of {self.downsample} frames")
        latent_mask = None if mask is None else mask[:, ::self.downsample]
        parts = split_parts(x_norm)
        recon, quant = self.vqvae({p: parts[p].transpose(1, 2) for p in PART_NAMES}, latent_mask)
        commit = self.config.beta * torch.stack([q.commit_loss for q in quant.values()]).mean()
        return TokenizerOutput(
            merge_parts({p: r.transpose(1, 2) for p, r in recon.items()}), commit,
            {p: q.indices for p, q in quant.items()}, {p: q.perplexity for p, q in quant.items()},
            {p: q.usage for p, q in quant.items()})

    # --- inference API ------------------------------------------------------------------
    @torch.no_grad()
    def encode(self, features) -> dict[str, torch.Tensor]:
        """Unnormalised features (T, 263) or (B, T, 263), numpy or torch →
        {part: LongTensor (ceil(T/r),) or (B, ceil(T/r))}."""
        x, batched = self._as_features(features)
        parts = split_parts(self.pad_to_multiple(self.normalize(x)))
        tokens = self.vqvae.encode({p: parts[p].transpose(1, 2) for p in PART_NAMES})
        return tokens if batched else {part: t[0] for part, t in tokens.items()}

    def latents(self, tokens: dict) -> dict[str, torch.Tensor]:
        """{part: LongTensor (..., N)} → {part: FloatTensor (..., N, code_dim_part)}."""
        self._check_streams(tokens, "tokens", vector_dim=False)
        out = {}
        for part in PART_NAMES:
            t = torch.as_tensor(tokens[part], device=self.device)
            if t.dtype not in (torch.int64, torch.int32, torch.int16, torch.uint8):
                raise InputError(f"tokens[{part!r}] must be integers, got {t.dtype}")
            k = self.config.codebook_sizes[part]
            if t.numel() and (int(t.min()) < 0 or int(t.max()) >= k):
                raise InputError(f"tokens[{part!r}] must lie in [0, {k}), got "
                                 f"[{int(t.min())}, {int(t.max())}]")
            out[part] = self.vqvae.quantizers[part].lookup(t.long())
        return out

    def decode_latents(self, latents: dict, length: int | None = None, hold_end: int = 0) -> torch.Tensor:
        """{part: (N, d_p) or (B, N, d_p)} continuous code vectors → unnormalised features
        (r·N, 263) or (B, r·N, 263), cropped to `length` frames when given.

        hold_end: the last code vectors are repeated this many times past the end before decoding,
        and the frames they make are cut off again, for a clip that ends holding a pose. Why: the
        convolutions see zero padding past the end, and a held last code decoded into another
        pose there (a body lying still for three seconds sat up in its last 0.5 s)."""
        n = self._check_streams(latents, "latents", vector_dim=True)
        if isinstance(hold_end, bool) or not isinstance(hold_end, int) or hold_end < 0:
            raise InputError(f"hold_end must be an integer >= 0, got {hold_end!r}")
        batched = torch.as_tensor(latents[PART_NAMES[0]]).ndim == 3
        codes = {}
        for part in PART_NAMES:
            z = torch.as_tensor(latents[part]).to(self.device, torch.float32)
            if z.ndim != (3 if batched else 2):
                raise InputError(f"latents[{part!r}] must have shape (N, d) or (B, N, d), got "
                                 f"{tuple(z.shape)}")
            if z.shape[-1] != self.config.code_dims[part]:
                raise InputError(f"latents[{part!r}] must have last dimension "
                                 f"{self.config.code_dims[part]}, got {z.shape[-1]}")
            z = z if batched else z[None]
            if hold_end and z.shape[1]:
                z = torch.cat([z, z[:, -1:].expand(-1, hold_end, -1)], dim=1)
            codes[part] = z.transpose(1, 2)
        recon = self.vqvae.decode_latents(codes)
        if self.root_path is not None:
            recon["root"] = self.root_path.correct(self._nearest_codes(codes), recon)
        recon_parts = {p: r.transpose(1, 2) for p, r in recon.items()}
        out = self.denormalize(merge_parts(recon_parts))
        if hold_end and n:
            out = out[:, :n * self.downsample]
        if length is not None:
            if not 0 < length <= n * self.downsample:
                raise InputError(f"length {length} must be in [1, {n * self.downsample}] for "
                                 f"{n} tokens per stream")
            out = out[:, :length]
        return out if batched else out[0]

    def _nearest_codes(self, codes: dict) -> dict:
        """{part: (B, d, N)} → the nearest codebook vectors of the root path decoder's parts.
        It learnt on code vectors only; the diffusion head's refined latents lie between codes,
        and read raw they turned the decoded body (1.65× the error of the codes on the
        HumanML3D clip's encoder output, against 1.48× snapped and 1.46× without the decoder)."""
        out = {}
        for part in ROOT_PATH_PARTS:
            z = codes[part]
            b, d, n = z.shape
            quantizer = self.vqvae.quantizers[part]
            index = quantizer.nearest(z.permute(0, 2, 1).reshape(-1, d)).reshape(b, n)
            out[part] = quantizer.lookup(index).permute(0, 2, 1)
        return out

    @torch.no_grad()
    def decode(self, tokens: dict, length: int | None = None) -> torch.Tensor:
        """{part: LongTensor (N,) or (B, N)} → unnormalised features (r·N, 263) or
        (B, r·N, 263), cropped to `length` frames when given. Raises InputError when the
        six streams differ in length or a token is out of range."""
        return self.decode_latents(self.latents(tokens), length=length)

    def _digest(self, config: dict, keep) -> str:
        import hashlib
        import json

        digest = hashlib.sha256(json.dumps(config, sort_keys=True).encode())
        for name, value in sorted(self.state_dict().items()):
            if not keep(name):
                continue
            digest.update(name.encode())
            digest.update(value.detach().cpu().to(torch.float16 if value.is_floating_point() else value.dtype)
                          .contiguous().numpy().tobytes())
        return digest.hexdigest()

    def fingerprint(self) -> str:
        """sha256 of the configuration and every weight as stored (fp16): this exact
        tokenizer, decoders included (what a bench of decoded motion records)."""
        return self._digest(self.config.to_dict(), lambda name: True)

    def code_fingerprint(self) -> str:
        """sha256 of what sets the codes: their configuration, the normaliser, the encoders
        and the codebooks, as stored (fp16). What a checkpoint trained on this tokenizer's
        codes records (the language model, the diffusion head, the memory), to refuse another
        tokenizer; a retrained decoder, such as the root path decoder, keeps it."""
        return self._digest(self.config.code_dict(),
                            lambda name: name in ("mean", "std") or name.startswith(("vqvae.encoder.",
                                                                                        "vqvae.quantizers.")))

    def check_trained_with(self, what: str, recorded: str | None) -> None:
        """Raise TokenizerMismatch unless `recorded` (the code fingerprint a checkpoint saved
        when it was trained) is this tokenizer's: codes of another tokenizer mean other
        motions, so its language model, diffusion head or memory would be wrong silently."""
        if not recorded:
            raise TokenizerMismatch(f"the {what} records no part-tokenizer fingerprint: it was trained before "
                                    "fingerprints were kept, retrain it with this tokenizer")
        mine = self.code_fingerprint()
        if recorded != mine:
            raise TokenizerMismatch(f"the {what} was trained with another part tokenizer (fingerprint "
                                    f"{recorded[:12]}, this one {mine[:12]}): retrain it, or load the "
                                    "tokenizer it was trained with")

    @torch.no_grad()
    def reconstruct(self, features) -> torch.Tensor:
        """encode → decode, cropped to the input length: same shape as `features`."""
        x, batched = self._as_features(features)
        out = self.decode(self.encode(x), length=x.shape[1])
        return out if batched else out[0]

    def reconstruct_as_generated(self, features) -> np.ndarray:
        """A real motion (T, 263) as a generator built on this tokenizer would ship it: encode →
        decode → one rigid skeleton (`smoogpt.motion.bvh.rigid_motion`) → features (T, 263).
        The evaluators are trained and checked on these too: the features a generator ships
        are recomputed from fitted joints, and their rotation channels then differ from the
        decoder's enough that a classifier trained only on recordings misread the style."""
        from smoogpt.motion.bvh import rigid_motion
        from smoogpt.motion.representation import joints_from_features

        with torch.no_grad():
            decoded = self.reconstruct(features).cpu().numpy().astype(np.float32)
        return rigid_motion(joints_from_features(decoded))[0]

    # --- persistence --------------------------------------------------------------------
    def save_pretrained(self, directory: str | Path, dtype: torch.dtype = torch.float16) -> Path:
        """Write config.json, model.safetensors and the normaliser into `directory`.

        Network weights and codebooks are stored in `dtype` (fp16 by default, to ship
        small); the normaliser and the EMA statistics stay float32."""
        low_precision = {name for name, _ in self.named_parameters()}
        low_precision |= {f"vqvae.quantizers.{p}.codebook" for p in PART_NAMES}
        directory = write_pretrained(directory, self.state_dict(), FORMAT_NAME, FORMAT_VERSION, self.config.to_dict(),
                                     dtype, low_precision)
        Normalizer(self.mean.cpu().numpy(), self.std.cpu().numpy()).save(directory)
        return directory

    @classmethod
    def from_pretrained(cls, directory: str | Path, device: str | torch.device = "cpu"
                        ) -> "PartTokenizer":
        """Rebuild a tokenizer saved by save_pretrained (weights cast to float32), in eval mode."""
        meta, state = read_pretrained(directory, FORMAT_NAME, FORMAT_VERSION, "tokenizer")
        model = cls(TokenizerConfig.from_dict(meta["config"]))
        load_state(model, state)
        return model.to(device).eval()

