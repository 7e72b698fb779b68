"""The diffusion head: harmonises the six part latents before the part decoders.

    head = DiffusionHead.from_pretrained("assets/diffusion")
    latents = tokenizer.latents(tokens)              # {part: (N, d_p)} code vectors of the tokens
    refined = head.refine(latents, seed=0)           # {part: (N, d_p)}, for decode_latents
    styled = head.refine(latents, seed=0, style_features=ref, guidance=1.0)   # ref (T, 263)

As in the paper: each part's code vectors c_p are projected by a small MLP and the six
projections are concatenated into z_cond = Ψ({c_p}); a denoiser ε_θ(z_t, t, z_cond) works
on the unified latent z (the six part latents side by side, normalised per channel,
Σ d_p = 704 channels for the shipped tokenizer); sampling starts from Gaussian noise and
runs a few DDIM (or DPM-Solver++) steps from `diffusers`; z_0 is split back into
the six part latents (Ψ⁻¹ is the split of the concatenation) and decoded by the part
decoders through their continuous input — no re-quantisation. The clean target in
training is the pre-quantisation encoder output of the real motion (see
`smoogpt.refine.latents`).

What the denoiser outputs is `prediction_type`, one of the parametrisations diffusers
schedulers accept: "epsilon" (the paper's noise prediction), "sample" (z_0, as MDM does for
motion) or "v_prediction". The shipped head predicts z_0: trained with ε-prediction
(500 steps, configs/diffusion.json otherwise unchanged) its 10-step DDIM samples blew up
(val latent MSE 3·10⁸ against 0.20 for the unrefined codes), because the first trailing
DDIM step sits at ᾱ ≈ 0 of the cosine schedule, where turning a predicted noise into z_0
divides by √ᾱ; a z_0 prediction has no such division. It is also residual (`residual`):
ẑ_0 = c + Δ_θ, with the output layer zero-initialised, so the head starts as the identity
on the code vectors. Without it the 192-wide denoiser had to carry all 704 latent channels
through its hidden layers, and after 1,000 steps its decoded val MPJPE was still worse
than no head at all (31.6 against 29.4 mm on corrupted tokens) although its latent error
was lower (0.124 against 0.204).

Denoiser: an input projection of [z_t, z_cond] per time step, `blocks` residual blocks, an
output projection. Each block is a per-step MLP plus one 1-D convolution (kernel 3,
dilations 1, 2, 4, ... with replicate padding) over the token sequence, both modulated by
the diffusion-time embedding. Why convolutions and not attention: what the head has to
repair is local — a wrong token, or one part a token ahead of the others, shows up as a
jump between neighbouring tokens and between parts at the same instant — and four dilated
kernels see ±8 tokens (±1.6 s), enough to bridge such an error with context on both
sides; they cost O(N), need no position encoding, and treat every length the same (odd
lengths, one token). The per-step MLP mixes all six parts at each instant, which is
where the part-to-part coordination is learned.

Style: an optional `StyleAdapter` (`smoogpt.refine.style`) adds a zero-initialised side
branch after each block from the style vector of a reference motion; classifier-free
guidance mixes the base and styled predictions with weight `guidance` (1 = styled only,
0 = base only, > 1 pushes further). `adapter_steps` counts the adapter's training steps; a
head whose adapter never trained refuses style input.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from smoogpt.checkpoint import config_from_dict, load_state, read_pretrained, write_pretrained
from smoogpt.errors import InputError
from smoogpt.motion.io import MIN_FRAMES as MIN_STYLE_FRAMES
from smoogpt.refine.latents import split, unify
from smoogpt.refine.style import StyleAdapter
from smoogpt.skeleton import FEATURE_DIM, PART_NAMES

FORMAT_NAME = "smoogpt-diffusion-head"
FORMAT_VERSION = 1
SAMPLERS = ("ddim", "dpm")
PREDICTION_TYPES = ("epsilon", "sample", "v_prediction")
MAX_GUIDANCE = 10.0


def _default_code_dims() -> dict[str, int]:
    from smoogpt.tokenizer.model import TokenizerConfig
    return dict(TokenizerConfig().code_dims)


@dataclass(frozen=True)
class DiffusionConfig:
    """Architecture and noise process of the head; code_dims must match the tokenizer's."""

    code_dims: dict[str, int] = field(default_factory=_default_code_dims)
    part_dim: int = 48             # width of each part's projection inside z_cond
    width: int = 192               # hidden channels of the denoiser
    blocks: int = 4
    kernel: int = 3                # temporal kernel of each block (odd)
    time_dim: int = 128            # diffusion-time embedding
    style_dim: int = 128           # style vector s
    style_width: int = 128         # channels of the style encoder
    adapter_hidden: int = 96       # hidden width of each adapter branch
    train_timesteps: int = 1000
    beta_schedule: str = "squaredcos_cap_v2"
    prediction_type: str = "sample"
    sampler: str = "ddim"
    sampling_steps: int = 10
    residual: bool = True          # "sample" only: ẑ_0 = conditioning code vectors + output
    noise_scale: float = 1.0       # sampling temperature: the initial noise is scaled by it

    def __post_init__(self) -> None:
        if set(self.code_dims) != set(PART_NAMES) or any(int(v) <= 0 for v in self.code_dims.values()):
            raise InputError(f"DiffusionConfig.code_dims needs positive sizes for {list(PART_NAMES)}")
        for name in ("part_dim", "width", "blocks", "time_dim", "style_dim", "style_width",
                     "adapter_hidden", "train_timesteps", "sampling_steps"):
            if int(getattr(self, name)) <= 0:
                raise InputError(f"DiffusionConfig.{name} must be positive")
        if self.kernel < 1 or self.kernel % 2 == 0:
            raise InputError(f"DiffusionConfig.kernel must be odd, got {self.kernel}")
        if self.sampler not in SAMPLERS:
            raise InputError(f"DiffusionConfig.sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        if self.prediction_type not in PREDICTION_TYPES:
            raise InputError(f"DiffusionConfig.prediction_type must be one of {PREDICTION_TYPES}")
        if self.sampling_steps > self.train_timesteps:
            raise InputError("sampling_steps cannot exceed train_timesteps")
        if not 0 <= self.noise_scale <= 1:
            raise InputError(f"DiffusionConfig.noise_scale must lie in [0, 1], got {self.noise_scale}")
        if self.residual and self.prediction_type != "sample":
            raise InputError("DiffusionConfig.residual needs prediction_type 'sample'")

    @property
    def latent_dim(self) -> int:
        return sum(self.code_dims.values())

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "DiffusionConfig":
        return config_from_dict(cls, data, "diffusion")


class DenoiserBlock(nn.Module):
    """h (B, N, W), time embedding (B, E) → h: a time-modulated temporal conv, then an MLP."""

    def __init__(self, width: int, kernel: int, dilation: int, time_dim: int):
        super().__init__()
        self.norm = nn.LayerNorm(width, elementwise_affine=False)
        self.film = nn.Linear(time_dim, 2 * width)
        self.conv = nn.Conv1d(width, width, kernel, dilation=dilation,
                              padding=dilation * (kernel - 1) // 2, padding_mode="replicate")
        self.mlp_norm = nn.LayerNorm(width)
        self.mlp = nn.Sequential(nn.Linear(width, 2 * width), nn.SiLU(), nn.Linear(2 * width, width))

    def forward(self, h: torch.Tensor, temb: torch.Tensor) -> torch.Tensor:
        scale, shift = self.film(temb)[:, None].chunk(2, dim=-1)
        x = F.silu(self.norm(h) * (1 + scale) + shift)
        h = h + self.conv(x.transpose(1, 2)).transpose(1, 2)
        return h + self.mlp(self.mlp_norm(h))


class Denoiser(nn.Module):
    """ε_θ(z_t, t, z_cond[, s]): (B, N, D), (B,), (B, N, 6·part_dim)[, (B, S)] → (B, N, D)."""

    def __init__(self, config: DiffusionConfig):
        super().__init__()
        from diffusers.models.embeddings import TimestepEmbedding, Timesteps

        cond_dim = len(PART_NAMES) * config.part_dim
        self.time_proj = Timesteps(config.time_dim, flip_sin_to_cos=True, downscale_freq_shift=0)
        self.time_embed = TimestepEmbedding(config.time_dim, config.time_dim)
        self.inp = nn.Linear(config.latent_dim + cond_dim, config.width)
        self.blocks = nn.ModuleList([
            DenoiserBlock(config.width, config.kernel, 2 ** i if i < config.blocks - 1 else 1, config.time_dim)
            for i in range(config.blocks)])
        self.out_norm = nn.LayerNorm(config.width)
        self.out = nn.Linear(config.width, config.latent_dim)

    def forward(self, z_t: torch.Tensor, t: torch.Tensor, z_cond: torch.Tensor,
                style: torch.Tensor | None = None, adapter: StyleAdapter | None = None) -> torch.Tensor:
        temb = self.time_embed(self.time_proj(t).to(z_t.dtype))
        h = self.inp(torch.cat([z_t, z_cond], dim=-1))
        for i, block in enumerate(self.blocks):
            h = block(h, temb)
            if style is not None:
                h = h + adapter.branch[i](h, style)
        return self.out(self.out_norm(h))


class DiffusionHead(nn.Module):
    """Ψ (per-part projections), the denoiser, the style adapter and the normalisers.

    Buffers: latent_mean/latent_std (D,) of the unified clean latent; feature_mean/
    feature_std (263,) for the reference style motion; adapter_steps (the adapter's
    training steps, 0 = untrained)."""

    def __init__(self, config: DiffusionConfig, latent_mean=None, latent_std=None,
                 feature_mean=None, feature_std=None):
        super().__init__()
        self.config = config
        self.project = nn.ModuleDict({
            p: nn.Sequential(nn.Linear(config.code_dims[p], config.part_dim), nn.SiLU(),
                             nn.Linear(config.part_dim, config.part_dim))
            for p in PART_NAMES})
        self.denoiser = Denoiser(config)
        if config.residual:
            # The head starts as the identity on the code vectors and learns corrections.
            nn.init.zeros_(self.denoiser.out.weight)
            nn.init.zeros_(self.denoiser.out.bias)
        self.adapter = StyleAdapter(FEATURE_DIM, config.style_width, config.style_dim, config.width,
                                    config.adapter_hidden, config.blocks)

        def buffer(value, size, fill):
            t = torch.full((size,), fill, dtype=torch.float32) if value is None else torch.as_tensor(
                np.asarray(value, dtype=np.float32))
            if t.shape != (size,):
                raise InputError(f"normaliser must have shape ({size},), got {tuple(t.shape)}")
            return t.clone()

        self.register_buffer("latent_mean", buffer(latent_mean, config.latent_dim, 0.0))
        self.register_buffer("latent_std", buffer(latent_std, config.latent_dim, 1.0))
        self.register_buffer("feature_mean", buffer(feature_mean, FEATURE_DIM, 0.0))
        self.register_buffer("feature_std", buffer(feature_std, FEATURE_DIM, 1.0))
        self.register_buffer("adapter_steps", torch.zeros((), dtype=torch.int64))

    # --- pieces ---------------------------------------------------------------------------
    @property
    def device(self) -> torch.device:
        return self.latent_mean.device

    @property
    def has_style_adapter(self) -> bool:
        return int(self.adapter_steps) > 0

    def base_parameters(self) -> list[nn.Parameter]:
        """Ψ and the denoiser (frozen while the adapter trains)."""
        return list(self.project.parameters()) + list(self.denoiser.parameters())

    def normalize_latent(self, z: torch.Tensor) -> torch.Tensor:
        return (z - self.latent_mean) / self.latent_std

    def denormalize_latent(self, z: torch.Tensor) -> torch.Tensor:
        return z * self.latent_std + self.latent_mean

    def condition(self, cond_norm: torch.Tensor) -> torch.Tensor:
        """Normalised unified code vectors (B, N, D) → z_cond (B, N, 6·part_dim)."""
        parts = split(cond_norm, self.config.code_dims)
        return torch.cat([self.project[p](parts[p]) for p in PART_NAMES], dim=-1)

    def predict(self, z_t, t, cond_norm, style=None) -> torch.Tensor:
        """The prediction of `prediction_type` from z_t (B, N, D), t (B,) and the normalised
        conditioning code vectors (B, N, D), with the adapter when style (B, S) is given."""
        out = self.denoiser(z_t, t, self.condition(cond_norm), style, self.adapter if style is not None else None)
        return cond_norm + out if self.config.residual else out

    def encode_style(self, features, mask: torch.Tensor | None = None) -> torch.Tensor:
        """Reference style motion: unnormalised features (T, 263) or (B, T, 263) [+ mask
        (B, T)] → style vectors (1, S) or (B, S). Raises InputError on bad input."""
        x = features if torch.is_tensor(features) else torch.as_tensor(np.asarray(features))
        if x.ndim == 2:
            x = x[None]
        if x.ndim != 3 or x.shape[-1] != FEATURE_DIM:
            raise InputError(f"the style motion must be features of shape (T, {FEATURE_DIM}), "
                             f"got {tuple(x.shape)}")
        if not torch.is_floating_point(x):
            raise InputError(f"style features must be floating point, got {x.dtype}")
        if x.shape[1] < MIN_STYLE_FRAMES:
            raise InputError(f"the style motion is too short: {x.shape[1]} frames "
                             f"(at least {MIN_STYLE_FRAMES} needed)")
        x = x.to(self.device, torch.float32)
        if not torch.isfinite(x).all():
            raise InputError("the style motion contains NaN or infinite values")
        return self.adapter.encoder((x - self.feature_mean) / self.feature_std, mask)

    def noise_scheduler(self):
        """The training noise process (diffusers DDPMScheduler)."""
        from diffusers import DDPMScheduler
        c = self.config
        return DDPMScheduler(num_train_timesteps=c.train_timesteps, beta_schedule=c.beta_schedule,
                             prediction_type=c.prediction_type, clip_sample=False)

    def sampling_scheduler(self):
        """A fresh sampler per call (schedulers hold per-run state, so sharing one between
        concurrent requests would not be safe)."""
        from diffusers import DDIMScheduler, DPMSolverMultistepScheduler
        base = self.noise_scheduler().config
        if self.config.sampler == "dpm":
            return DPMSolverMultistepScheduler.from_config(base, algorithm_type="dpmsolver++",
                                                           timestep_spacing="trailing")
        return DDIMScheduler.from_config(base, timestep_spacing="trailing", set_alpha_to_one=True)

    # --- inference ------------------------------------------------------------------------
    @torch.no_grad()
    def sample(self, cond_norm: torch.Tensor, seed: int = 0, style: torch.Tensor | None = None,
               guidance: float = 1.0, steps: int | None = None, noise_scale: float | None = None) -> torch.Tensor:
        """Normalised conditioning code vectors (B, N, D) → normalised z_0 (B, N, D)."""
        scale = self.config.noise_scale if noise_scale is None else float(noise_scale)
        scheduler = self.sampling_scheduler()
        scheduler.set_timesteps(steps or self.config.sampling_steps)
        generator = torch.Generator().manual_seed(int(seed))
        z = torch.randn(cond_norm.shape, generator=generator).to(self.device) * (scheduler.init_noise_sigma * scale)
        b = cond_norm.shape[0]
        if style is not None and style.shape[0] != b:
            style = style.expand(b, -1)
        for t in scheduler.timesteps:
            tt = torch.full((b,), int(t), device=self.device, dtype=torch.long)
            out = self.predict(z, tt, cond_norm)
            if style is not None and guidance != 0:
                out = out + guidance * (self.predict(z, tt, cond_norm, style) - out)
            z = scheduler.step(out, t, z).prev_sample
        return z

    @torch.no_grad()
    def refine(self, latents: dict, seed: int = 0, style_features=None, guidance: float = 1.0,
               steps: int | None = None) -> dict[str, torch.Tensor]:
        """Part latents {part: (N, d_p) or (B, N, d_p)} (the code vectors of the tokens, from
        `PartTokenizer.latents`) → refined part latents of the same shapes, for
        `PartTokenizer.decode_latents`. style_features: None or the reference style motion's
        unnormalised features (T, 263), any length >= MIN_STYLE_FRAMES. guidance: the
        classifier-free guidance weight of the style (ignored without a style)."""
        unified = unify(latents, self.config.code_dims)
        out_device = unified.device
        batched = unified.ndim == 3
        if unified.ndim not in (2, 3):
            raise InputError(f"latents must be (N, d) or (B, N, d) per part, got {tuple(unified.shape)}")
        cond = self.normalize_latent((unified if batched else unified[None]).to(self.device))
        style = None
        if style_features is not None:
            if not self.has_style_adapter:
                raise InputError("this diffusion head has no trained style adapter; "
                                 "train one with `python -m smoogpt train diffusion`")
            try:
                guidance = float(guidance)
            except (TypeError, ValueError):
                raise InputError(f"style guidance must be a number, got {guidance!r}") from None
            if not 0 <= guidance <= MAX_GUIDANCE or math.isnan(guidance):
                raise InputError(f"style guidance must lie in [0, {MAX_GUIDANCE:g}], got {guidance:g}")
            style = self.encode_style(style_features)
        z0 = self.denormalize_latent(self.sample(cond, seed, style, guidance, steps))
        parts = split(z0 if batched else z0[0], self.config.code_dims)
        return {p: v.to(out_device).contiguous() for p, v in parts.items()}

    # --- persistence ----------------------------------------------------------------------
    def save_pretrained(self, directory: str | Path, dtype: torch.dtype = torch.float16,
                        extra: dict | None = None) -> Path:
        """Write config.json and model.safetensors (parameters in `dtype`, normalisers and
        counters kept as they are) into `directory`."""
        return write_pretrained(directory, self.state_dict(), FORMAT_NAME, FORMAT_VERSION, self.config.to_dict(),
                                dtype, {name for name, _ in self.named_parameters()},
                                {"style_adapter": self.has_style_adapter, **(extra or {})})

    @classmethod
    def from_pretrained(cls, directory: str | Path, device: str | torch.device = "cpu") -> "DiffusionHead":
        """Rebuild a head saved by save_pretrained (weights as float32), in eval mode."""
        meta, state = read_pretrained(directory, FORMAT_NAME, FORMAT_VERSION, "diffusion head")
        model = cls(DiffusionConfig.from_dict(meta["config"]))
        load_state(model, state)
        model.tokenizer_fingerprint = meta.get("tokenizer_fingerprint")
        return model.to(device).eval()

    def check_tokenizer(self, tokenizer) -> None:
        """Raise ValueError when the head was not trained on this tokenizer's latent sizes."""
        dims = {p: int(d) for p, d in tokenizer.config.code_dims.items()}
        if dims != {p: int(d) for p, d in self.config.code_dims.items()}:
            raise ValueError(f"the diffusion head's latent sizes {dict(self.config.code_dims)} do not match "
                             f"the part tokenizer's {dims}: they were not trained together")
        tokenizer.check_trained_with("diffusion head", getattr(self, "tokenizer_fingerprint", None))
