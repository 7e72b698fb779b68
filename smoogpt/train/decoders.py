"""Stage 2 of the tokenizer recipe: its decoders trained again on frozen codes.

    model_cfg, train_cfg = load_recipe("configs/tokenizer_decoders.json")
    train_decoders("assets/tokenizer", model_cfg, train_cfg, "runs/tokenizer_decoders",
                   export_dir="assets/tokenizer")

    # the same, on N processes:
    torchrun --nproc_per_node=N -m smoogpt train tokenizer-decoders ...

The stage-1 tokenizer's encoders and codebooks are frozen, so the codes and everything
trained on them keep their meaning (the code fingerprint is checked unchanged before the
export). Every train take is encoded once; two phases follow, each resumable:

1. part_decoders (`part_decoder_steps`): the part decoders (`part_decoder_parts`; in the
   shipped recipe the arms) learn again from the frozen codes, with the stage-1 loss less
   its commitment (`smoogpt.train.tokenizer.training_loss`: normalised features and their
   frame differences, the integrated root path and heading, the root-relative joint
   positions), on token-aligned windows of `part_decoder_window` frames. With the codes
   fixed, the decoders no longer chase a moving codebook. Trained on code vectors only they
   decoded off-codebook latents (the diffusion head's) twice as badly (docs/tokenizer.md),
   so `latent_mix` decodes a share of the windows from points between the code vectors and
   the encoder outputs they were quantised from.
2. root_path (`root_path_steps`): the root path decoder (`smoogpt.tokenizer.root_path`)
   learns to correct the part decoders' root velocity channels from the codes and decodes
   of the root and both legs, on crops of `root_path_window` frames of the train takes and
   of the gait variants of the train walks (`smoogpt.data.gait_variant_takes`: slower,
   shorter-stepped walks, as the held-out old and elderly styles walk). Loss: the integrated
   root path error over the crop (metres), the integrated heading error (radians), and
   smooth-L1 on the corrected normalised channels (the three velocities; with
   `RootPathModelConfig.channels` 4, as shipped, the root height too). With `root_path_decode_once` the frozen part
   decoders decode every whole take once when the phase starts, and the crops are slices of
   that decode (a step then runs the root path decoder alone; off in the shipped recipe).

Validation: root-aligned and global MPJPE (mm) of the val takes. Checkpoint, resume,
log.json and the curve as every trainer (`smoogpt.train.loop`); the export is the whole
tokenizer, its `training.json` extended by a "decoders" entry.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
from torch.nn import functional as F

from smoogpt.checkpoint import config_from_dict, read_recipe
from smoogpt.errors import InputError
from smoogpt.eval.metrics import mpjpe_mm
from smoogpt.motion.parts import merge_parts, split_parts
from smoogpt.motion.representation import joints_from_features
from smoogpt.skeleton import PART_NAMES
from smoogpt.tokenizer.model import PartTokenizer
from smoogpt.tokenizer.root_path import CORRECTED_CHANNELS, ROOT_PATH_PARTS
from smoogpt.train import distributed as ddp
from smoogpt.train import loop
from smoogpt.train.data import synthetic_features
from smoogpt.train.tokenizer import TRAINING_FILE, TokenizerTrainConfig, integrated_root_path, training_loss

log = logging.getLogger(__name__)

PHASES = ("part_decoders", "root_path")


@dataclass(frozen=True)
class RootPathModelConfig:
    """Size of the root path decoder (TokenizerConfig.root_path_width / _blocks / _channels)."""

    width: int = 128
    blocks: int = 7
    channels: int = 3       # 4: the root height corrected as well (smoogpt.tokenizer.root_path)

    @classmethod
    def from_dict(cls, data: dict) -> "RootPathModelConfig":
        return config_from_dict(cls, data, "root path model")


@dataclass(frozen=True)
class DecoderTrainConfig:
    """Optimisation recipe of both phases."""

    part_decoder_steps: int = 0         # off in the shipped recipe (docs/tokenizer.md: off-codebook latents)
    part_decoder_batch_size: int = 64   # windows per step, over all ranks together
    part_decoder_window: int = 64       # frames per window (a multiple of the downsampling)
    part_decoder_lr: float = 5e-4
    # Which part decoders learn (the others' weights stay bit-identical: the shared layers are
    # grouped per part, and an untrained part's outputs pass no gradient back).
    part_decoder_parts: tuple[str, ...] = PART_NAMES
    # Share of the windows decoded from a point between each token's code vector and the
    # encoder output it was quantised from (uniform along the segment): the diffusion head's
    # refined latents lie there, and decoders trained on code vectors alone decode them badly.
    latent_mix: float = 0.0
    vel_weight: float = 0.5             # the stage-1 loss terms (TokenizerTrainConfig)
    trajectory_weight: float = 1.0
    joint_weight: float = 4.0
    root_path_steps: int = 1500
    root_path_batch_size: int = 16      # crops per step, over all ranks together
    root_path_window: int = 300         # frames per crop: 15 s
    root_path_lr: float = 1e-3
    path_weight: float = 1.0            # integrated root path error (metres)
    heading_weight: float = 1.0         # integrated heading error (radians), both phases
    frame_weight: float = 1.0           # smooth-L1 of the three normalised root channels
    gait_variants: bool = True          # root path: add the slower / shorter-stepped train walks
    # Root path: decode every whole take once and slice the crops from that decode, instead of
    # decoding each crop again (several times faster a step; at a crop's edges the decode is
    # the whole take's, as at inference). Off in the shipped recipe, which was trained without.
    root_path_decode_once: bool = False
    min_lr_ratio: float = 0.05
    warmup_steps: int = 50
    weight_decay: float = 0.0
    grad_clip: float = 1.0
    val_every: int = 500
    checkpoint_every: int = 250
    log_every: int = 10
    seed: int = 0
    threads: int = 0
    device: str = "auto"

    def __post_init__(self) -> None:
        for name in ("part_decoder_batch_size", "part_decoder_window", "root_path_batch_size", "root_path_window",
                     "val_every", "checkpoint_every", "log_every"):
            if getattr(self, name) <= 0:
                raise InputError(f"decoder train config {name} must be positive, got {getattr(self, name)}")
        object.__setattr__(self, "part_decoder_parts", tuple(self.part_decoder_parts))
        unknown = [p for p in self.part_decoder_parts if p not in PART_NAMES]
        if unknown or not self.part_decoder_parts:
            raise InputError(f"decoder train config part_decoder_parts must name some of {list(PART_NAMES)}, "
                             f"got {list(self.part_decoder_parts)}")
        if not 0.0 <= self.latent_mix <= 1.0:
            raise InputError(f"decoder train config latent_mix must be in [0, 1], got {self.latent_mix}")
        if self.part_decoder_steps < 0 or self.root_path_steps < 0:
            raise InputError("decoder train config steps must not be negative")
        if (self.part_decoder_lr <= 0 or self.root_path_lr <= 0 or not 0 <= self.min_lr_ratio <= 1
                or self.warmup_steps < 0):
            raise InputError("decoder train config needs lr > 0, 0 <= min_lr_ratio <= 1, warmup_steps >= 0")

    @classmethod
    def from_dict(cls, data: dict) -> "DecoderTrainConfig":
        return config_from_dict(cls, data, "decoder train")

    def stage_one_loss(self) -> TokenizerTrainConfig:
        """The stage-1 loss weights of the part decoders' phase."""
        return TokenizerTrainConfig(vel_weight=self.vel_weight, trajectory_weight=self.trajectory_weight,
                                    heading_weight=self.heading_weight, joint_weight=self.joint_weight)


def load_recipe(path: str | Path) -> tuple[RootPathModelConfig, DecoderTrainConfig]:
    """Read a recipe JSON {"model": {...RootPathModelConfig}, "train": {...DecoderTrainConfig}}."""
    data = read_recipe(path, "tokenizer decoders", ("model", "train"))
    return (RootPathModelConfig.from_dict(data.get("model", {})),
            DecoderTrainConfig.from_dict(data.get("train", {})))


# --- data -------------------------------------------------------------------------------
class EncodedTakes:
    """Takes encoded once by the frozen tokenizer: per take its codes (N, 6), normalised
    features padded to N·r frames and, with `keep_latents`, the encoder outputs (N, Σ d_p,
    fp16) the codes were quantised from; `windows` draws token-aligned windows of them."""

    def __init__(self, tokenizer: PartTokenizer, takes: list[np.ndarray], seed: int, keep_latents: bool = False):
        if not takes:
            raise InputError("no training takes")
        self.r = tokenizer.downsample
        self.codes, self.features, self.lengths = [], [], []
        self.latents: list[torch.Tensor] | None = [] if keep_latents else None
        with torch.no_grad():
            for features in takes:
                x = tokenizer.pad_to_multiple(tokenizer.normalize(
                    torch.as_tensor(np.asarray(features, dtype=np.float32), device=tokenizer.device)[None]))
                parts = {p: v.transpose(1, 2) for p, v in split_parts(x).items()}
                encoded = tokenizer.vqvae.encoder(parts)
                codes = {}
                for p, z in encoded.items():
                    b, d, n = z.shape
                    codes[p] = tokenizer.vqvae.quantizers[p].nearest(z.permute(0, 2, 1).reshape(-1, d)).reshape(b, n)
                self.codes.append(torch.stack([codes[p][0] for p in PART_NAMES], dim=-1).cpu())
                if self.latents is not None:
                    self.latents.append(torch.cat([encoded[p][0].T for p in PART_NAMES], dim=-1).half().cpu())
                self.features.append(x[0].cpu())
                self.lengths.append(len(features))
        self.tokens = np.array([len(c) for c in self.codes])
        self.prob = self.tokens / self.tokens.sum()
        self.seed = seed

    def windows(self, step: int, rank: int, size: int, window: int, salt: int = 0, with_latents: bool = False):
        """→ (codes (B, W/r, 6) long, normalised features (B, W, 263), mask (B, W)), and with
        `with_latents` also the encoder outputs (B, W/r, Σ d_p) float; a pure function of
        (seed, salt, step, rank). A take shorter than the window repeats its last token and
        frame, masked."""
        if with_latents and self.latents is None:
            raise RuntimeError("these takes were encoded without keep_latents")
        codes, features, mask, latents = [], [], [], []
        for take, token, frames in self._draw(step, rank, size, window, salt):
            codes.append(self.codes[take][token])
            features.append(self.features[take][np.minimum(frames, len(self.features[take]) - 1)])
            mask.append(torch.from_numpy(frames < self.lengths[take]))
            if with_latents:
                latents.append(self.latents[take][token].float())
        out = (torch.stack(codes), torch.stack(features), torch.stack(mask))
        return out + (torch.stack(latents),) if with_latents else out

    def _draw(self, step: int, rank: int, size: int, window: int, salt: int):
        """(take, token indices, frame indices) of `size` windows; a pure function of the seed."""
        rng = np.random.default_rng([self.seed, salt, step, rank])
        width = window // self.r
        for take in rng.choice(len(self.tokens), size=size, p=self.prob):
            n = int(self.tokens[take])
            start = int(rng.integers(0, max(n - width, 0) + 1))
            yield (int(take), np.minimum(np.arange(start, start + width), n - 1),
                   np.arange(start * self.r, (start + width) * self.r))

    @torch.no_grad()
    def decode_once(self, tokenizer: PartTokenizer, parts: tuple[str, ...]) -> None:
        """Decode every whole take once with the frozen part decoders, keeping `parts`' code
        vectors and decoded output, for `decoded_windows`."""
        self.vectors, self.decoded = [], []
        for codes in self.codes:
            vectors, decoded = part_decode(tokenizer, codes[None].to(tokenizer.device))
            self.vectors.append({p: vectors[p][0].cpu() for p in parts})
            self.decoded.append({p: decoded[p][0].cpu() for p in parts})

    def decoded_windows(self, step: int, rank: int, size: int, window: int, salt: int = 0):
        """The windows `windows` draws for the same arguments, as (code vectors {part: (B, d,
        W/r)}, decoded {part: (B, dim, W)}, normalised features (B, W, 263), mask (B, W)),
        sliced from `decode_once`."""
        vectors, decoded, features, mask = {p: [] for p in self.vectors[0]}, {p: [] for p in self.decoded[0]}, [], []
        for take, token, frames in self._draw(step, rank, size, window, salt):
            clipped = np.minimum(frames, len(self.features[take]) - 1)
            for part in vectors:
                vectors[part].append(self.vectors[take][part][:, token])
                decoded[part].append(self.decoded[take][part][:, clipped])
            features.append(self.features[take][clipped])
            mask.append(torch.from_numpy(frames < self.lengths[take]))
        return ({p: torch.stack(v) for p, v in vectors.items()}, {p: torch.stack(v) for p, v in decoded.items()},
                torch.stack(features), torch.stack(mask))


def part_decode(tokenizer: PartTokenizer, codes: torch.Tensor, decode: bool = True) -> tuple[dict, dict | None]:
    """codes (B, N, 6) → (code vectors {part: (B, d, N)}, part decoders' output {part: (B, dim, N·r)}
    or None without `decode`), normalised, without the root path decoder."""
    latents = tokenizer.latents({p: codes[..., k] for k, p in enumerate(PART_NAMES)})
    vectors = {p: z.transpose(1, 2) for p, z in latents.items()}
    return vectors, tokenizer.vqvae.decode_latents(vectors) if decode else None


def mixed_latents(tokenizer: PartTokenizer, vectors: dict, encoded: torch.Tensor, share: float,
                  generator: torch.Generator) -> dict:
    """vectors {part: (B, d_p, N)} code vectors, encoded (B, N, Σ d_p) the encoder outputs they
    were quantised from → the same with a `share` of the windows moved to q + u·(e − q),
    u ~ U(0, 1) per window and token (the segment the diffusion head's refined latents lie on)."""
    if share <= 0:
        return vectors
    b, n = encoded.shape[:2]
    chosen = (torch.rand(b, 1, 1, generator=generator) < share).to(encoded.dtype)
    u = torch.rand(b, 1, n, generator=generator) * chosen
    out, offset = {}, 0
    for part in PART_NAMES:
        d = tokenizer.config.code_dims[part]
        e = encoded[..., offset:offset + d].transpose(1, 2).to(vectors[part].device)
        offset += d
        out[part] = vectors[part] + u.to(e.device) * (e - vectors[part])
    return out


# --- losses and validation --------------------------------------------------------------
def root_path_loss(tokenizer: PartTokenizer, delta: torch.Tensor, decoded_root: torch.Tensor,
                   target: torch.Tensor, mask: torch.Tensor, cfg: DecoderTrainConfig
                   ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """delta (B, C, W) the root path decoder's correction of the root's first C channels;
    decoded_root (B, 7, W) the root decoder's normalised output; target (B, W, ≥ C)
    normalised; mask (B, W) → (loss, terms). The path and heading come from the three
    velocities; the smooth-L1 frame term covers all C channels (the height too when C = 4)."""
    channels = delta.shape[1]
    predicted = (decoded_root[:, :channels] + delta).transpose(1, 2)                  # (B, W, C)
    target = target[..., :channels]
    mean, std = tokenizer.mean[:CORRECTED_CHANNELS], tokenizer.std[:CORRECTED_CHANNELS]
    heading_p, path_p = integrated_root_path(predicted[..., :CORRECTED_CHANNELS] * std + mean, mask)
    heading_t, path_t = integrated_root_path(target[..., :CORRECTED_CHANNELS] * std + mean, mask)
    w = mask.to(predicted.dtype)
    denominator = w.sum().clamp_min(1.0)
    path = (torch.sqrt(((path_p - path_t) ** 2).sum(-1) + 1e-8) * w).sum() / denominator
    difference = heading_p - heading_t
    heading = (torch.atan2(torch.sin(difference), torch.cos(difference)).abs() * w).sum() / denominator
    frame = (F.smooth_l1_loss(predicted, target, reduction="none").mean(-1) * w).sum() / denominator
    total = cfg.path_weight * path + cfg.heading_weight * heading + cfg.frame_weight * frame
    return total, {"path_m": path, "heading_rad": heading, "frame": frame}


@torch.no_grad()
def mpjpe_of(tokenizer: PartTokenizer, takes: list[np.ndarray], with_root_path: bool = True) -> dict[str, float]:
    """Root-aligned and global MPJPE (mm) of `takes` encoded → decoded, with or without the
    root path decoder."""
    keep = tokenizer.root_path
    was_training = tokenizer.training
    tokenizer.eval()
    if not with_root_path:
        tokenizer.root_path = None
    try:
        aligned, global_ = [], []
        for take in takes:
            reference = joints_from_features(take)
            estimate = joints_from_features(tokenizer.reconstruct(take).cpu().numpy())
            aligned.append(mpjpe_mm(reference, estimate, root_aligned=True).reshape(-1))
            global_.append(mpjpe_mm(reference, estimate, root_aligned=False).reshape(-1))
    finally:
        tokenizer.root_path = keep
        tokenizer.train(was_training)
    return {"aligned": float(np.concatenate(aligned).mean()), "global": float(np.concatenate(global_).mean())}


# --- the loop ---------------------------------------------------------------------------
def _load_takes(cache_dir, synthetic: int, seed: int, gait_variants: bool):
    """→ (train takes, their gait variants, val takes) as feature arrays."""
    if synthetic:
        takes = synthetic_features(synthetic, seed=seed)
        n_val = max(1, synthetic // 5)
        return takes[n_val:] or takes, [], takes[:n_val]
    from smoogpt.data import gait_variant_takes, load_takes
    train = load_takes("train", cache_dir=cache_dir)
    # The slower, shorter-stepped walks the memory and the language model also learn from:
    # the held-out styles (old, elderly) walk slower than any recorded train style.
    variants = gait_variant_takes(train) if gait_variants else []
    return ([t.features for t in train], [t.features for t in variants],
            [t.features for t in load_takes("val", cache_dir=cache_dir)])


def train_decoders(tokenizer_dir: str | Path, model_cfg: RootPathModelConfig, train_cfg: DecoderTrainConfig,
                   out_dir: str | Path, resume: bool = True, export_dir: str | Path | None = None,
                   cache_dir: str | Path | None = None, max_steps: int | None = None,
                   synthetic_takes: int = 0,
                   takes: tuple[list[np.ndarray], list[np.ndarray]] | None = None) -> loop.TrainResult:
    """Train (or resume) the decoders of the tokenizer at `tokenizer_dir` into `out_dir`;
    export the whole tokenizer to `export_dir` (may be `tokenizer_dir`) at the end. A root
    path decoder the loaded tokenizer already has is replaced by a fresh one.

    max_steps: stop each phase after this many of its steps (a later call resumes).
    synthetic_takes: train on that many `synthetic_features` takes (smoke runs); takes:
        (train, val) feature arrays to use instead of the dataset (tests)."""
    base = PartTokenizer.from_pretrained(tokenizer_dir)
    for name in ("part_decoder_window", "root_path_window"):
        if getattr(train_cfg, name) % base.downsample:
            raise InputError(f"{name} {getattr(train_cfg, name)} must be a multiple of the downsampling "
                             f"{base.downsample}")
    base_training = Path(tokenizer_dir) / TRAINING_FILE
    stage_one = json.loads(base_training.read_text()) if base_training.is_file() else {}
    stage_one.pop("decoders", None)
    ctx = ddp.init_distributed(train_cfg.device)
    try:
        return _train(ctx, base, stage_one, model_cfg, train_cfg, Path(out_dir), resume,
                      None if export_dir is None else Path(export_dir), cache_dir, max_steps, synthetic_takes,
                      takes)
    finally:
        ddp.shutdown(ctx)


def _train(ctx, base, stage_one, model_cfg, train_cfg, out_dir, resume, export_dir, cache_dir, max_steps,
           synthetic_takes, takes) -> loop.TrainResult:
    for name in ("part_decoder_batch_size", "root_path_batch_size"):
        if getattr(train_cfg, name) % ctx.world_size:
            raise InputError(f"{name} {getattr(train_cfg, name)} is not divisible by the {ctx.world_size} processes")
    if train_cfg.threads:
        torch.set_num_threads(max(1, train_cfg.threads // ctx.world_size))
    ddp.quiet_non_main_ranks(ctx)
    ddp.seed_everything(train_cfg.seed, ctx.rank)

    config = replace(base.config, root_path_width=model_cfg.width, root_path_blocks=model_cfg.blocks,
                     root_path_channels=model_cfg.channels)
    model = PartTokenizer(config, base.mean, base.std)
    stage_one_state = {k: v for k, v in base.state_dict().items() if not k.startswith("root_path.")}
    missing, unexpected = model.load_state_dict(stage_one_state, strict=False)
    if unexpected or any(not k.startswith("root_path.") for k in missing):
        raise InputError(f"the tokenizer does not match its config: missing {missing}, unexpected {unexpected}")
    codes_before = base.code_fingerprint()
    # Only lookups and nearest-code searches touch the quantisers here, so their EMA codebooks
    # stay as they are (checked by the code fingerprint before the export).
    model = model.to(ctx.device).eval()
    for parameter in model.parameters():
        parameter.requires_grad_(False)
    decoder = model.vqvae.decoder
    trained_parts = train_cfg.part_decoder_parts
    # The middle layers are grouped convolutions, one group per part: an untrained part's
    # slice gets zero gradient (its outputs are detached below), so Adam leaves it unchanged.
    trainable = {"part_decoders": list(decoder.middle.parameters())
                 + [q for p in trained_parts for q in (*decoder.inputs[p].parameters(), *decoder.outputs[p].parameters())],
                 "root_path": list(model.root_path.parameters())}

    if takes is not None:
        train_raw, variants_raw, val_raw = takes[0], [], takes[1]
    else:
        train_raw, variants_raw, val_raw = _load_takes(cache_dir, synthetic_takes, train_cfg.seed,
                                                       train_cfg.gait_variants)
    data = EncodedTakes(model, train_raw, train_cfg.seed,
                        keep_latents=train_cfg.latent_mix > 0 and train_cfg.part_decoder_steps > 0)
    log.info("tokenizer decoders: %d train takes (%d frames) and %d gait variants, %d val takes; %d process(es) "
             "on %s", len(train_raw), int(sum(data.lengths)), len(variants_raw), len(val_raw), ctx.world_size,
             ctx.device)
    totals = {"part_decoders": train_cfg.part_decoder_steps, "root_path": train_cfg.root_path_steps}
    lrs = {"part_decoders": train_cfg.part_decoder_lr, "root_path": train_cfg.root_path_lr}
    phases = [loop.Phase(phase, torch.optim.AdamW(trainable[phase], lr=lrs[phase],
                                                  weight_decay=train_cfg.weight_decay),
                         loop.Schedule.of(train_cfg, max(totals[phase], 1)), trainable[phase]) for phase in PHASES]
    run = loop.TrainingRun("tokenizer decoders", out_dir, ctx, model, phases,
                           identity={"config": config.to_dict(), "codes": codes_before},
                           train_config=asdict(train_cfg),
                           curve=lambda history, val, path: loop.plot_curve(
                               history, val, path, "tokenizer decoders", train_keys=("loss",),
                               val_keys=("val_mpjpe_mm", "val_mpjpe_global_mm"), log_scale=True,
                               val_title="val MPJPE (mm)"))
    run.resume_from(run.read_checkpoint(ctx.device) if resume else None)
    stage_one_loss = train_cfg.stage_one_loss()
    root_data: list[EncodedTakes] = []    # built when the root path phase starts

    def validate(step: int) -> dict | None:
        metrics = None
        if ctx.is_main:
            found = mpjpe_of(model, val_raw)
            metrics = {"val_mpjpe_mm": found["aligned"], "val_mpjpe_global_mm": found["global"]}
            log.info("step %d: val MPJPE %.1f mm root-aligned, %.1f mm global", step, found["aligned"], found["global"])
        ddp.barrier(ctx)
        return metrics

    def part_decoder_step(step: int):
        mixing = train_cfg.latent_mix > 0
        batch = data.windows(step, ctx.rank, train_cfg.part_decoder_batch_size // ctx.world_size,
                             train_cfg.part_decoder_window, salt=0, with_latents=mixing)
        codes, x, mask = batch[:3]
        vectors, _ = part_decode(model, codes.to(ctx.device), decode=False)
        if mixing:
            generator = torch.Generator().manual_seed(int(np.random.default_rng(
                [train_cfg.seed, 2, step, ctx.rank]).integers(2 ** 62)))
            vectors = mixed_latents(model, vectors, batch[3], train_cfg.latent_mix, generator)
        decoded = nets["part_decoders"](vectors)          # through DDP, so the gradients are all-reduced
        decoded = {p: r if p in trained_parts else r.detach() for p, r in decoded.items()}
        recon = merge_parts({p: r.transpose(1, 2) for p, r in decoded.items()})
        out = SimpleNamespace(recon=recon, commit_loss=torch.zeros((), device=ctx.device))
        loss, terms = training_loss(model, out, x.to(ctx.device), mask.to(ctx.device), stage_one_loss)
        return loss, _log(terms)

    def root_path_step(step: int):
        size = train_cfg.root_path_batch_size // ctx.world_size
        if train_cfg.root_path_decode_once:
            vectors, decoded, x, mask = root_data[0].decoded_windows(step, ctx.rank, size, train_cfg.root_path_window,
                                                                     salt=1)
            vectors = {p: v.to(ctx.device) for p, v in vectors.items()}
            decoded = {p: v.to(ctx.device) for p, v in decoded.items()}
        else:
            codes, x, mask = root_data[0].windows(step, ctx.rank, size, train_cfg.root_path_window, salt=1)
            with torch.no_grad():
                vectors, decoded = part_decode(model, codes.to(ctx.device))
        delta = nets["root_path"](vectors, decoded)
        loss, terms = root_path_loss(model, delta, decoded["root"], x[..., :model_cfg.channels].to(ctx.device),
                                     mask.to(ctx.device), train_cfg)
        return loss, _log(terms)

    def _log(terms: dict):
        def log_fn() -> dict:
            names = list(terms)
            stats = ddp.all_reduce_mean(torch.stack([terms[k].detach() for k in names]), ctx).tolist()
            return dict(zip(names, stats))
        return log_fn

    # Each phase's module is wrapped on its own: DDP syncs the gradients of what trains in it.
    nets = {}
    steps = {"part_decoders": part_decoder_step, "root_path": root_path_step}
    for phase in PHASES:
        total, done = totals[phase], run.steps[phase]
        stop = min(total, done + max_steps if max_steps is not None else total)
        if done >= stop:
            continue
        if phase == "root_path":
            root_data.append(EncodedTakes(model, train_raw + variants_raw, train_cfg.seed))
            if train_cfg.root_path_decode_once:
                root_data[0].decode_once(model, ROOT_PATH_PARTS)
        for p in trainable[phase]:
            p.requires_grad_(True)
        nets[phase] = ddp.wrap_ddp(model.vqvae.decoder if phase == "part_decoders" else model.root_path, ctx)
        run.run(phase, stop, steps[phase], validate)
        for p in trainable[phase]:
            p.requires_grad_(False)
        if not run.validated(phase):
            run.validate(phase, validate)
        run.save()
    model.eval()
    run.finish({phase: validate for phase in PHASES if totals[phase]})
    val_history = run.val_history
    final_export = None
    complete = all(run.steps[phase] >= totals[phase] for phase in PHASES)
    if ctx.is_main and export_dir is not None:
        model.eval()
        if model.code_fingerprint() != codes_before:
            raise RuntimeError("the codes changed while only the decoders were trained")
        final_export = model.save_pretrained(export_dir, dtype=torch.float16)
        (final_export / TRAINING_FILE).write_text(json.dumps({
            **stage_one, "decoders": {
                "steps": dict(run.steps), "totals": totals, "complete": complete, "world_size": ctx.world_size,
                "model_config": asdict(model_cfg), "train_config": asdict(train_cfg),
                "synthetic_data": bool(synthetic_takes or takes is not None),
                "validation": val_history[-1] if val_history else {}},
        }, indent=1) + "\n")
        log.info("exported the tokenizer with its retrained decoders (%s) to %s",
                 ", ".join(f"{p} step {run.steps[p]} of {totals[p]}" for p in PHASES), final_export)
    return loop.TrainResult(out_dir, final_export, min(run.steps[p] for p in PHASES), run.mean_step_time,
                            val_history[-1] if val_history else {})
