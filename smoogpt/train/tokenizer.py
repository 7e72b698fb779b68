"""Training loop of the six-part motion tokenizer (PartTokenizer), single process or DDP.

    model_cfg, train_cfg = load_recipe("configs/tokenizer.json")
    train_tokenizer(model_cfg, train_cfg, "runs/tokenizer", export_dir="assets/tokenizer")

    # the same, on N processes:
    torchrun --nproc_per_node=N -m smoogpt train tokenizer --config configs/tokenizer.json

Each step draws `batch_size` random windows of `window` frames (split evenly over the
ranks) from the train takes, a take chosen with probability proportional to its length.
A take shorter than the window is used whole, padded by repeating its last frame and
masked out of the losses and codebook statistics. Loss = smooth-L1 on normalised features
+ vel_weight · smooth-L1 on their frame differences + β·commitment, each averaged per part
and then over the six parts (`reconstruction_losses`); the codebooks
follow EMA updates (all-reduced over ranks) with dead-code reset. AdamW with linear warmup
and cosine decay. Every `val_every` steps rank 0 measures the validation reconstruction
loss, the root-aligned MPJPE and codebook usage on the val takes; every `checkpoint_every`
steps it writes `checkpoint.pt` (model with its EMA codebooks, optimiser, scheduler, step,
RNG state), `log.json` and `loss_curve.png` into the run folder. A rerun resumes from the
checkpoint. At the end of every run the model is exported in fp16 with
`PartTokenizer.save_pretrained`, plus `training.json` (steps done, whether the schedule
was complete, the last validation metrics), so a run stopped early with max_steps still
leaves a usable, clearly labelled tokenizer.

Batches are a function of (seed, rank, step) only, so a resumed run draws exactly the
batches the uninterrupted run would have drawn.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from smoogpt.checkpoint import config_from_dict, read_recipe
from smoogpt.errors import InputError
from smoogpt.motion.parts import split_parts
from smoogpt.motion.representation import Normalizer, joints_from_features
from smoogpt.skeleton import PART_NAMES, RIC_START, ROT_START
from smoogpt.tokenizer.model import PartTokenizer, TokenizerConfig
from smoogpt.eval.metrics import mpjpe_mm
from smoogpt.train import distributed as ddp
from smoogpt.train.data import WindowSampler, synthetic_features, validation_windows
from smoogpt.train import loop

log = logging.getLogger(__name__)

TRAINING_FILE = "training.json"   # written into the export folder


@dataclass(frozen=True)
class TokenizerTrainConfig:
    """Optimisation recipe of the tokenizer (the architecture is TokenizerConfig)."""

    steps: int = 2000
    batch_size: int = 64          # windows per step, over all ranks together
    window: int = 64              # frames per window (a multiple of the downsampling)
    lr: float = 1e-3
    min_lr_ratio: float = 0.05    # cosine decays to lr · min_lr_ratio
    warmup_steps: int = 100
    weight_decay: float = 0.0
    grad_clip: float = 1.0        # max global gradient norm (0: off)
    vel_weight: float = 0.5       # weight of the frame-difference (velocity) loss
    trajectory_weight: float = 0.0  # weight of the integrated root path error (metres)
    heading_weight: float = 0.0   # weight of the integrated heading error (radians)
    joint_weight: float = 0.0     # weight of the root-relative joint position error (metres)
    val_every: int = 250
    checkpoint_every: int = 250
    log_every: int = 10
    seed: int = 0
    threads: int = 0              # torch threads for the whole job, split over the
                                  # processes (at least 1 each); 0: leave torch's default
    device: str = "auto"          # "auto": cuda:<local rank> when available, else cpu
    # Fine-tuning: start from this exported tokenizer (its config, normaliser, codebooks and root
    # path decoder; the model section of the recipe is then ignored) — "" trains from scratch.
    init_from: str = ""
    # Also train on the open sources' train segments (CMU + DeepMimic, never HDM05: no shipped
    # checkpoint is trained on CC BY-SA data), each repeated this many times (0: Bandai only);
    # their test segments join the validation takes.
    open_repeat: int = 0
    # ...and the segments of these contents this many times more (a cartwheel is 2.4 s of some
    # 300,000 frames: sampled by length, the codebooks never learn a body upside down).
    content_repeat: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "window", "val_every", "checkpoint_every", "log_every"):
            if getattr(self, name) <= 0:
                raise InputError(f"train config {name} must be positive, got {getattr(self, name)}")
        if self.lr <= 0 or not 0 <= self.min_lr_ratio <= 1 or self.warmup_steps < 0:
            raise InputError("train config needs lr > 0, 0 <= min_lr_ratio <= 1, warmup_steps >= 0")

    @classmethod
    def from_dict(cls, data: dict) -> "TokenizerTrainConfig":
        return config_from_dict(cls, data, "tokenizer train")


def load_recipe(path: str | Path) -> tuple[TokenizerConfig, TokenizerTrainConfig]:
    """Read a recipe JSON {"model": {...TokenizerConfig}, "train": {...TrainConfig}}."""
    data = read_recipe(path, "tokenizer", ("model", "train"))
    return (TokenizerConfig.from_dict(data.get("model", {})),
            TokenizerTrainConfig.from_dict(data.get("train", {})))




# --- losses and schedule ----------------------------------------------------------------
def masked_smooth_l1(pred: torch.Tensor, target: torch.Tensor,
                     mask: torch.Tensor | None) -> torch.Tensor:
    """Smooth-L1 between (B, T, C) tensors, averaged over channels and the real frames of
    mask (B, T)."""
    loss = F.smooth_l1_loss(pred, target, reduction="none").mean(-1)   # (B, T)
    if mask is None:
        return loss.mean()
    w = mask.to(loss.dtype)
    return (loss * w).sum() / w.sum().clamp_min(1.0)


def reconstruction_losses(recon: torch.Tensor, target: torch.Tensor, mask: torch.Tensor
                          ) -> tuple[torch.Tensor, torch.Tensor]:
    """(feature loss, velocity loss) on normalised (B, T, 263) tensors, mask (B, T).

    Each is the mean over the six parts of that part's per-channel mean, so every part's
    VQ-VAE sees its own reconstruction at full weight next to its β·commitment term; a mean
    over all 263 channels would give the 7-channel root part 1/38 of the weight and let its
    commitment term dominate."""
    valid_pairs = mask[:, 1:] & mask[:, :-1]
    rec, tgt = split_parts(recon), split_parts(target)
    feature = torch.stack([masked_smooth_l1(rec[p], tgt[p], mask) for p in PART_NAMES]).mean()
    velocity = torch.stack([
        masked_smooth_l1(rec[p][:, 1:] - rec[p][:, :-1], tgt[p][:, 1:] - tgt[p][:, :-1], valid_pairs)
        for p in PART_NAMES]).mean()
    return feature, velocity


def integrated_root_path(features: torch.Tensor, mask: torch.Tensor
                         ) -> tuple[torch.Tensor, torch.Tensor]:
    """Heading (B, T) and horizontal root position (B, T, 2) integrated from denormalised
    features (B, T, 263) over each window, as `representation.root_trajectory` does.

    Written in torch so that the trajectory loss differentiates through the integration;
    frames outside `mask` add no rotation and no step."""
    valid = mask.to(features.dtype)
    rotation = features[..., 0] * valid
    half_angle = torch.cumsum(F.pad(rotation[:, :-1], (1, 0)), dim=1)
    heading = 2.0 * half_angle
    pair_valid = F.pad(valid[:, 1:] * valid[:, :-1], (1, 0))
    vx = F.pad(features[:, :-1, 1], (1, 0)) * pair_valid
    vz = F.pad(features[:, :-1, 2], (1, 0)) * pair_valid
    cos, sin = torch.cos(heading), torch.sin(heading)
    step = torch.stack([vx * cos - vz * sin, vx * sin + vz * cos], dim=-1)
    return heading, torch.cumsum(step, dim=1)


def trajectory_losses(recon: torch.Tensor, target: torch.Tensor, mask: torch.Tensor
                      ) -> tuple[torch.Tensor, torch.Tensor]:
    """(root path error in metres, heading error in radians), each averaged over the real
    frames of the windows; inputs are denormalised (B, T, 263) features.

    The per-frame feature loss leaves a small bias in the decoded root velocity that
    integrates into metres of drift over a take; these terms see the integral."""
    heading_r, path_r = integrated_root_path(recon, mask)
    heading_t, path_t = integrated_root_path(target, mask)
    w = mask.to(recon.dtype)
    denominator = w.sum().clamp_min(1.0)
    path_error = torch.sqrt(((path_r - path_t) ** 2).sum(-1) + 1e-8)
    difference = heading_r - heading_t
    heading_error = torch.atan2(torch.sin(difference), torch.cos(difference)).abs()
    return (path_error * w).sum() / denominator, (heading_error * w).sum() / denominator


def joint_position_loss(recon: torch.Tensor, target: torch.Tensor, mask: torch.Tensor
                        ) -> torch.Tensor:
    """Mean distance (metres) between the root-relative joint positions of denormalised
    (B, T, 263) features over the real frames: the quantity a root-aligned MPJPE
    measures, which the per-channel normalised loss weighs by each channel's spread."""
    positions_r = recon[..., RIC_START:ROT_START].reshape(*recon.shape[:2], -1, 3)
    positions_t = target[..., RIC_START:ROT_START].reshape(*target.shape[:2], -1, 3)
    distance = torch.sqrt(((positions_r - positions_t) ** 2).sum(-1) + 1e-8).mean(-1)
    w = mask.to(recon.dtype)
    return (distance * w).sum() / w.sum().clamp_min(1.0)


def training_loss(model: PartTokenizer, out, x: torch.Tensor, mask: torch.Tensor,
                  cfg: TokenizerTrainConfig) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Total loss of one batch and its terms (detached by the caller for logging)."""
    feat_loss, vel_loss = reconstruction_losses(out.recon, x, mask)
    terms = {"recon": feat_loss, "vel": vel_loss, "commit": out.commit_loss}
    total = feat_loss + cfg.vel_weight * vel_loss + out.commit_loss
    if cfg.trajectory_weight or cfg.heading_weight or cfg.joint_weight:
        recon_raw, target_raw = model.denormalize(out.recon), model.denormalize(x)
        path, heading = trajectory_losses(recon_raw, target_raw, mask)
        joints = joint_position_loss(recon_raw, target_raw, mask)
        terms.update(path_m=path, heading_rad=heading, joints_m=joints)
        total = (total + cfg.trajectory_weight * path + cfg.heading_weight * heading
                 + cfg.joint_weight * joints)
    return total, terms


# --- validation -------------------------------------------------------------------------
@torch.no_grad()
def evaluate(model: PartTokenizer, val_x: np.ndarray, val_mask: np.ndarray,
             raw_takes: list[np.ndarray], batch_size: int, with_joints: bool) -> dict:
    """Validation metrics of `model` (put in eval mode for the call, restored after)."""
    was_training = model.training
    model.eval()
    device = model.device
    feat_sum = vel_sum = 0.0
    n = 0
    used = {part: torch.zeros(model.config.codebook_sizes[part], dtype=torch.bool)
            for part in PART_NAMES}
    for i in range(0, len(val_x), batch_size):
        x = torch.from_numpy(val_x[i:i + batch_size]).to(device)
        m = torch.from_numpy(val_mask[i:i + batch_size]).to(device)
        out = model(x, m)
        feat, vel = reconstruction_losses(out.recon, x, m)
        feat_sum += float(feat) * len(x)
        vel_sum += float(vel) * len(x)
        n += len(x)
        lm = m[:, ::model.downsample].cpu()
        for part in PART_NAMES:
            used[part][out.indices[part].cpu()[lm]] = True
    metrics = {"val_loss": feat_sum / n, "val_vel_loss": vel_sum / n,
               "val_usage": {p: float(u.float().mean()) for p, u in used.items()}}
    if with_joints:
        aligned, global_ = [], []
        for take in raw_takes:
            recon = model.reconstruct(take).cpu().numpy()
            reference, estimate = joints_from_features(take), joints_from_features(recon)
            aligned.append(mpjpe_mm(reference, estimate, root_aligned=True).reshape(-1))
            global_.append(mpjpe_mm(reference, estimate, root_aligned=False).reshape(-1))
        metrics["val_mpjpe_mm"] = float(np.concatenate(aligned).mean())
        metrics["val_mpjpe_global_mm"] = float(np.concatenate(global_).mean())
    model.train(was_training)
    return metrics


# --- run bookkeeping --------------------------------------------------------------------
def _write_curve(history: list[dict], val: list[dict], path: Path) -> None:
    loop.plot_curve(history, val, path, "tokenizer", train_keys=("loss", "recon"),
                    val_keys=("val_mpjpe_mm",), log_scale=True, val_title="val MPJPE, root-aligned (mm)")


def _open_segments(split: str, repeat: int = 1, content_repeat: dict | None = None) -> list[np.ndarray]:
    from smoogpt.data.open_contents import open_content_segments
    extra = content_repeat or {}
    return [s.features for s in open_content_segments(split, "open") for _ in range(repeat + extra.get(s.content, 0))]


def _load_data(cache_dir, synthetic: int, seed: int, open_repeat: int = 0, content_repeat: dict | None = None):
    """→ (normalizer, train takes, val takes), features unnormalised (T, 263) float32."""
    if synthetic:
        takes = synthetic_features(synthetic, seed=seed)
        n_val = max(1, synthetic // 5)
        train, val = takes[n_val:] or takes, takes[:n_val]
        return Normalizer.fit(np.concatenate(train)), train, val
    from smoogpt.data import load_normalizer, load_takes
    train = [t.features for t in load_takes("train", cache_dir=cache_dir)]
    val = [t.features for t in load_takes("val", cache_dir=cache_dir)]
    if open_repeat:
        train += _open_segments("train", open_repeat, content_repeat)
        val += _open_segments("test")
    return load_normalizer(cache_dir), train, val


# --- the loop ---------------------------------------------------------------------------
def train_tokenizer(config: TokenizerConfig, train_cfg: TokenizerTrainConfig,
                    out_dir: str | Path, resume: bool = True,
                    export_dir: str | Path | None = None, cache_dir: str | Path | None = None,
                    max_steps: int | None = None, synthetic_takes: int = 0) -> loop.TrainResult:
    """Train (or resume) the tokenizer into `out_dir`; export to `export_dir` at the end.

    max_steps: stop after this global step without changing the LR schedule (a later call
        resumes); the export's training.json then says "complete": false.
    synthetic_takes: train on that many `synthetic_features` takes instead of the dataset
        (tests, smoke runs).
    Runs unchanged under torchrun; rank 0 writes every file."""
    if train_cfg.window % config.downsample:
        raise InputError(f"window {train_cfg.window} must be a multiple of the downsampling "
                         f"{config.downsample}")
    ctx = ddp.init_distributed(train_cfg.device)
    try:
        return _train(ctx, config, train_cfg, Path(out_dir), resume,
                      None if export_dir is None else Path(export_dir), cache_dir,
                      max_steps, synthetic_takes)
    finally:
        ddp.shutdown(ctx)


def _train(ctx, config, train_cfg, out_dir, resume, export_dir, cache_dir, max_steps,
           synthetic_takes) -> loop.TrainResult:
    if train_cfg.batch_size % ctx.world_size:
        raise InputError(f"batch_size {train_cfg.batch_size} is not divisible by the "
                         f"{ctx.world_size} processes")
    if train_cfg.threads:
        # Oversubscribed cores make OpenMP threads spin against each other, so N
        # processes share the thread budget instead of each taking all of it.
        torch.set_num_threads(max(1, train_cfg.threads // ctx.world_size))
    ddp.quiet_non_main_ranks(ctx)
    ddp.seed_everything(train_cfg.seed, ctx.rank)
    local_batch = train_cfg.batch_size // ctx.world_size

    normalizer, train_raw, val_raw = _load_data(cache_dir, synthetic_takes, train_cfg.seed, train_cfg.open_repeat,
                                                  train_cfg.content_repeat)
    init = None
    if train_cfg.init_from:
        init = PartTokenizer.from_pretrained(train_cfg.init_from)
        config = init.config
        normalizer = Normalizer(init.mean.cpu().numpy(), init.std.cpu().numpy())
    sampler = WindowSampler([normalizer.normalize(t) for t in train_raw], train_cfg.window,
                            train_cfg.seed)
    val_x, val_mask = validation_windows([normalizer.normalize(t) for t in val_raw],
                                         train_cfg.window)
    log.info("tokenizer: %d train takes (%d frames), %d val takes; %d process(es) on %s, "
             "%d windows of %d frames per step", len(train_raw), int(sampler.lengths.sum()),
             len(val_raw), ctx.world_size, ctx.device, train_cfg.batch_size, train_cfg.window)

    model = (init if init is not None else PartTokenizer(config, normalizer.mean, normalizer.std)).to(ctx.device)
    model.train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=train_cfg.lr,
                                  weight_decay=train_cfg.weight_decay)
    schedule = loop.Schedule.of(train_cfg)
    run = loop.TrainingRun("tokenizer", out_dir, ctx, model, [loop.Phase("train", optimizer, schedule)],
                           identity={"config": config.to_dict()}, train_config=asdict(train_cfg),
                           curve=_write_curve)
    run.resume_from(run.read_checkpoint(ctx.device) if resume else None)
    net = ddp.wrap_ddp(model, ctx)
    stop = min(train_cfg.steps, max_steps if max_steps is not None else train_cfg.steps)

    def step_fn(step: int):
        xb, mb = sampler.batch(step, ctx.rank, local_batch)
        x = torch.from_numpy(xb).to(ctx.device)
        mask = torch.from_numpy(mb).to(ctx.device)
        out = net(x, mask)
        loss, terms = training_loss(model, out, x, mask, train_cfg)

        def log_fn() -> dict:   # on every rank at the log steps: the terms all-reduced
            names = list(terms)
            stats = torch.stack([*(terms[k].detach() for k in names),
                                 torch.stack(list(out.perplexity.values())).mean(),
                                 torch.stack(list(out.usage.values())).min()])
            stats = ddp.all_reduce_mean(stats, ctx).tolist()
            return {**{k: stats[i] for i, k in enumerate(names)},
                    "perplexity_mean": stats[-2], "batch_usage_min": stats[-1]}
        return loss, log_fn

    def validate(step: int) -> dict | None:
        metrics = None
        if ctx.is_main:
            metrics = evaluate(model, val_x, val_mask, val_raw, local_batch, with_joints=not synthetic_takes)
            log.info("step %d: val loss %.4f%s, usage min %.2f", step, metrics["val_loss"],
                     f", val MPJPE {metrics['val_mpjpe_mm']:.1f} mm aligned, "
                     f"{metrics['val_mpjpe_global_mm']:.1f} mm global"
                     if "val_mpjpe_mm" in metrics else "", min(metrics["val_usage"].values()))
        ddp.barrier(ctx)
        return metrics

    run.run("train", stop, step_fn, validate)
    run.finish({"train": validate} if run.step_times else {})
    step, val_history = run.steps["train"], run.val_history
    final_export = None
    if ctx.is_main and export_dir is not None:
        model.eval()
        final_export = model.save_pretrained(export_dir, dtype=torch.float16)
        last_val = val_history[-1] if val_history else {}
        (final_export / TRAINING_FILE).write_text(json.dumps({
            "step": step, "steps": train_cfg.steps, "complete": step >= train_cfg.steps,
            "world_size": ctx.world_size, "train_config": asdict(train_cfg),
            "synthetic_data": bool(synthetic_takes), "validation": last_val,
        }, indent=1) + "\n")
        log.info("exported the tokenizer (step %d of %d) to %s", step, train_cfg.steps, final_export)
    step_time = run.mean_step_time
    return loop.TrainResult(out_dir, final_export, step, step_time, val_history[-1] if val_history else {})
