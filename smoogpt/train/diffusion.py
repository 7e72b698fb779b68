"""Training of the diffusion head and its style adapter (one process or DDP, on smoogpt.train.loop).

    model_cfg, train_cfg, corruption = load_recipe("configs/diffusion.json")
    train_diffusion(model_cfg, train_cfg, corruption, tokenizer, "runs/diffusion",
                    export_dir="assets/diffusion")

Two stages, run one after the other by the same call, each resumable:

1. head (`head_steps`): pairs from the `train` takes encoded by the shipped part
   tokenizer — the tokens of a real motion, corrupted by `TokenCorruptor` (stand-ins for
   language-model errors: the trained language model did not exist when this head was
   trained), condition the head; the target is the clean unified latent of the same
   motion, the pre-quantisation encoder output (see `smoogpt.refine.latents`). Windows of
   `window` tokens, drawn with the tokenizer trainer's `WindowSampler` (short takes padded
   and masked). Loss: the standard DDPM loss of `prediction_type` (||ε_θ − ε||² for noise
   prediction; ||ẑ_0 − z_0||² for the shipped z_0 prediction, see `smoogpt.refine.head`),
   noise process from diffusers' DDPMScheduler.
2. adapter (`adapter_steps`): the base head is frozen; the style encoder and the adapter
   branches learn from Bandai triples (`StylePairSampler`): a target take of content c in
   style s; content tokens from another take of content c in a different style s' (same
   dataset), resampled to the target's length and lightly corrupted; a reference crop of a
   take in style s with a different content c'. Only `train` takes are used, so no style
   of `smoogpt.data.HELDOUT_STYLES` is ever seen (checked) — those stay for zero-shot
   evaluation.

Every `val_every` steps the run measures, on val takes: for the head, the normalised latent
error and root-aligned MPJPE of refined corrupted tokens against the no-head baseline; for
the adapter, the denoising loss on val triples with and without the style (the adapter
helps when the first is lower). `checkpoint.pt`, `log.json` and `loss_curve.png` are written
every `checkpoint_every` steps; a rerun resumes. The export (fp16 safetensors,
`DiffusionHead.save_pretrained`) gets a `training.json` with the steps done.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from smoogpt.data import HELDOUT_STYLES
from smoogpt.checkpoint import config_from_dict, read_recipe
from smoogpt.errors import InputError
from smoogpt.motion.representation import joints_from_features
from smoogpt.refine.corruption import CorruptionConfig, TokenCorruptor
from smoogpt.refine.head import DiffusionConfig, DiffusionHead
from smoogpt.refine.latents import encoder_latents, unify
from smoogpt.skeleton import FEATURE_DIM, PART_NAMES
from smoogpt.train import distributed as ddp
from smoogpt.eval.metrics import mpjpe_mm
from smoogpt.train import loop
from smoogpt.train.data import WindowSampler, synthetic_features

log = logging.getLogger(__name__)

LATENT_CACHE = "latents.pt"
TRAINING_FILE = "training.json"
STAGES = ("head", "adapter")


@dataclass(frozen=True)
class DiffusionTrainConfig:
    """Optimisation recipe of both stages (the architecture is DiffusionConfig)."""

    head_steps: int = 4000
    adapter_steps: int = 2000
    batch_size: int = 96
    window: int = 16              # tokens per window (4 frames each)
    lr: float = 1e-3
    adapter_lr: float = 5e-4
    min_lr_ratio: float = 0.05
    warmup_steps: int = 100
    weight_decay: float = 0.0
    grad_clip: float = 1.0
    adapter_max_rate: float = 0.2  # token corruption of the content tokens in stage 2
    reference_frames: tuple[int, int] = (40, 120)   # crop lengths of the style reference
    val_takes: int = 48
    val_every: int = 500
    checkpoint_every: int = 250
    log_every: int = 10
    seed: int = 0
    threads: int = 1
    device: str = "cpu"

    def __post_init__(self) -> None:
        object.__setattr__(self, "reference_frames", tuple(self.reference_frames))
        for name in ("batch_size", "window", "val_takes", "val_every", "checkpoint_every", "log_every"):
            if getattr(self, name) <= 0:
                raise InputError(f"diffusion train config {name} must be positive")
        if self.head_steps < 0 or self.adapter_steps < 0 or self.lr <= 0 or self.adapter_lr <= 0:
            raise InputError("diffusion train config needs steps >= 0 and positive learning rates")
        lo, hi = self.reference_frames
        if not 8 <= lo <= hi:
            raise InputError(f"reference_frames must be (lo, hi) with 8 <= lo <= hi, got {self.reference_frames}")

    @classmethod
    def from_dict(cls, data: dict) -> "DiffusionTrainConfig":
        return config_from_dict(cls, data, "diffusion train")


def load_recipe(path: str | Path) -> tuple[dict, DiffusionTrainConfig, CorruptionConfig]:
    """Read {"model": {...DiffusionConfig without code_dims}, "train": {...}, "corruption": {...}}.
    The model section stays a dict: code_dims come from the tokenizer (`model_config`)."""
    data = read_recipe(path, "diffusion", ("model", "train", "corruption"))
    model = dict(data.get("model", {}))
    DiffusionConfig.from_dict(model)   # validate early
    return (model, DiffusionTrainConfig.from_dict(data.get("train", {})),
            CorruptionConfig.from_dict(data.get("corruption", {})))


def model_config(model_section: dict, tokenizer) -> DiffusionConfig:
    """The recipe's model section with the tokenizer's code sizes."""
    return DiffusionConfig.from_dict({**model_section,
                                      "code_dims": {p: int(d) for p, d in tokenizer.config.code_dims.items()}})


# --- data -------------------------------------------------------------------------------
@dataclass
class EncodedTake:
    """A take with its tokens (N, 6) int64 (PART_NAMES order), clean target latent (N, D)
    float32 and normalised features (T, 263) float32."""

    take_id: str
    dataset: int
    content: str
    style: str
    tokens: np.ndarray
    target: np.ndarray
    features: np.ndarray = field(repr=False)


def encode_takes(tokenizer, takes, head: DiffusionHead | None = None, desc: str = "encode") -> list[EncodedTake]:
    """Tokens and pre-quantisation latents of each take (objects with .features, .take_id,
    .dataset, .content, .style), with a progress bar."""
    out = []
    for take in tqdm(takes, desc=desc, dynamic_ncols=True, leave=False):
        feats = np.asarray(take.features, dtype=np.float32)
        tokens = tokenizer.encode(feats)
        target = unify(encoder_latents(tokenizer, feats), tokenizer.config.code_dims)
        norm = tokenizer.normalize(torch.from_numpy(feats).to(tokenizer.device)).cpu().numpy()
        out.append(EncodedTake(take.take_id, int(take.dataset), take.content, take.style,
                               torch.stack([tokens[p] for p in PART_NAMES], -1).cpu().numpy().astype(np.int64),
                               target.cpu().numpy().astype(np.float32), norm.astype(np.float32)))
    return out


class _SyntheticTake:
    def __init__(self, i: int, features: np.ndarray):
        self.take_id, self.dataset = f"synthetic_{i:03d}", 1 + i % 2
        self.content, self.style = f"content{i % 3}", f"style{(i // 3) % 3}"
        self.features = features


def _load_takes(tokenizer, cache_dir, synthetic: int, seed: int, out_dir: Path):
    """→ (train EncodedTakes, val EncodedTakes); real takes are cached in the run folder."""
    if synthetic:
        feats = synthetic_features(synthetic, seed=seed, min_frames=24, max_frames=80)
        takes = [_SyntheticTake(i, f) for i, f in enumerate(feats)]
        n_val = max(2, synthetic // 5)
        return encode_takes(tokenizer, takes[n_val:]), encode_takes(tokenizer, takes[:n_val])
    digest = ddp.state_digest(tokenizer)
    cache = out_dir / LATENT_CACHE
    if cache.is_file():
        state = torch.load(cache, map_location="cpu", weights_only=False)
        if state.get("tokenizer_digest") == digest:
            return state["train"], state["val"]
        log.info("the latent cache was made with another tokenizer; encoding again")
    from smoogpt.data import load_takes
    train = encode_takes(tokenizer, load_takes("train", cache_dir=cache_dir), desc="encode train")
    val = encode_takes(tokenizer, load_takes("val", cache_dir=cache_dir), desc="encode val")
    out_dir.mkdir(parents=True, exist_ok=True)
    ddp.save_atomic({"tokenizer_digest": digest, "train": train, "val": val}, cache)
    return train, val


def check_no_heldout(takes: list[EncodedTake]) -> None:
    """The held-out-styles protocol: no take of a held-out style may train the generator."""
    bad = sorted({t.style for t in takes if t.style in HELDOUT_STYLES})
    if bad:
        raise ValueError(f"held-out styles {bad} reached the diffusion training data")


def resample_tokens(tokens: np.ndarray, length: int) -> np.ndarray:
    """(N, 6) tokens → (length, 6) by nearest-index time resampling (repeats or skips tokens)."""
    idx = np.rint(np.linspace(0, len(tokens) - 1, length)).astype(np.int64)
    return tokens[idx]


class StylePairSampler:
    """Stage-2 triples from encoded takes; `batch(step, size)` is a pure function of (seed, step):
    → content tokens (B, W, 6), target (B, W, D), mask (B, W), reference (B, L, 263), ref mask (B, L)."""

    def __init__(self, takes: list[EncodedTake], window: int, reference_frames: tuple[int, int], seed: int):
        self.takes, self.window, self.reference_frames, self.seed = takes, window, reference_frames, seed
        by_content: dict[tuple, list[int]] = {}
        by_style: dict[tuple, list[int]] = {}
        for i, t in enumerate(takes):
            by_content.setdefault((t.dataset, t.content), []).append(i)
            by_style.setdefault((t.dataset, t.style), []).append(i)
        self.sources, self.references, targets = {}, {}, []
        for i, t in enumerate(takes):
            sources = [j for j in by_content[(t.dataset, t.content)] if takes[j].style != t.style]
            references = [j for j in by_style[(t.dataset, t.style)] if takes[j].content != t.content]
            if sources and references:
                self.sources[i], self.references[i] = sources, references
                targets.append(i)
        if not targets:
            raise InputError("no (content, style) triples: every target needs a take of its content in another "
                             "style and a take of its style with another content")
        self.targets = np.asarray(targets)
        lengths = np.array([len(takes[i].tokens) for i in targets], dtype=np.float64)
        self.prob = lengths / lengths.sum()

    def batch(self, step: int, size: int, rng: np.random.Generator | None = None):
        rng = rng or np.random.default_rng([self.seed, step, 2])
        w = self.window
        lo, hi = self.reference_frames
        ref_len = int(rng.integers(lo, hi + 1))
        d = self.takes[0].target.shape[1]
        tokens = np.zeros((size, w, len(PART_NAMES)), dtype=np.int64)
        target = np.zeros((size, w, d), dtype=np.float32)
        mask = np.zeros((size, w), dtype=bool)
        ref = np.zeros((size, ref_len, FEATURE_DIM), dtype=np.float32)
        ref_mask = np.zeros((size, ref_len), dtype=bool)
        for b, i in enumerate(rng.choice(self.targets, size=size, p=self.prob)):
            tgt = self.takes[i]
            src = self.takes[self.sources[i][rng.integers(len(self.sources[i]))]]
            rfr = self.takes[self.references[i][rng.integers(len(self.references[i]))]]
            n = len(tgt.tokens)
            content = resample_tokens(src.tokens, n)
            start = int(rng.integers(max(n - w, 0) + 1))
            local = np.minimum(np.arange(start, start + w), n - 1)
            tokens[b], target[b] = content[local], tgt.target[local]
            mask[b, :min(w, n - start)] = True
            m = len(rfr.features)
            r0 = int(rng.integers(max(m - ref_len, 0) + 1))
            crop = rfr.features[r0:r0 + ref_len]
            ref[b, :len(crop)], ref_mask[b, :len(crop)] = crop, True
        return tokens, target, mask, ref, ref_mask


# --- losses -----------------------------------------------------------------------------
def denoising_loss(head: DiffusionHead, scheduler, clean: torch.Tensor, cond: torch.Tensor,
                   mask: torch.Tensor, generator: torch.Generator, style: torch.Tensor | None = None,
                   t: torch.Tensor | None = None) -> torch.Tensor:
    """DDPM loss on normalised clean (B, N, D) given normalised conditioning code vectors
    (B, N, D); mean over channels and the real steps of mask (B, N)."""
    b = clean.shape[0]
    noise = torch.randn(clean.shape, generator=generator).to(clean.device)
    if t is None:
        t = torch.randint(0, scheduler.config.num_train_timesteps, (b,), generator=generator)
    t = t.to(clean.device)
    z_t = scheduler.add_noise(clean, noise, t)
    pred = head.predict(z_t, t, cond, style)
    kind = head.config.prediction_type
    goal = noise if kind == "epsilon" else clean if kind == "sample" else scheduler.get_velocity(clean, noise, t)
    per_step = (pred - goal).pow(2).mean(-1)
    w = mask.to(per_step.dtype)
    return (per_step * w).sum() / w.sum().clamp_min(1.0)


def _cond_latents(tokenizer, tokens: torch.Tensor) -> torch.Tensor:
    """(B, N, 6) tokens → unified code vectors (B, N, D)."""
    return unify(tokenizer.latents({p: tokens[..., k] for k, p in enumerate(PART_NAMES)}),
                 tokenizer.config.code_dims)


# Settings that only change sampling: a run may resume (or re-export) with new values.
SAMPLING_FIELDS = ("sampler", "sampling_steps", "noise_scale")


def _trained_fields(config: dict) -> dict:
    return {k: v for k, v in config.items() if k not in SAMPLING_FIELDS}


# --- validation -------------------------------------------------------------------------
@torch.no_grad()
def validate_head(head: DiffusionHead, tokenizer, val: list[EncodedTake], corruptor: TokenCorruptor,
                  with_joints: bool, rate: float = 0.2, seed: int = 0) -> dict:
    """Refine corrupted val tokens; latent error (normalised) and root-aligned MPJPE with and
    without the head."""
    was_training = head.training
    head.eval()
    err_head, err_base, mp_head, mp_base = [], [], [], []
    for k, take in enumerate(val):
        tokens = torch.from_numpy(take.tokens)
        noisy = corruptor({p: tokens[:, i] for i, p in enumerate(PART_NAMES)},
                          np.random.default_rng([seed, k]), rate=rate)
        cond = tokenizer.latents(noisy)
        refined = head.refine(cond, seed=seed + k)
        target = head.normalize_latent(torch.from_numpy(take.target).to(head.device))
        err_head.append(float((head.normalize_latent(unify(refined, head.config.code_dims)) - target).pow(2).mean()))
        err_base.append(float((head.normalize_latent(unify(cond, head.config.code_dims)) - target).pow(2).mean()))
        if with_joints:
            length = len(take.features)
            real = joints_from_features(tokenizer.denormalize(torch.from_numpy(take.features)).numpy())
            for latents, sink in ((refined, mp_head), (cond, mp_base)):
                feats = tokenizer.decode_latents(latents, length=length).cpu().numpy()
                sink.append(float(mpjpe_mm(real, joints_from_features(feats), root_aligned=True).mean()))
    head.train(was_training)
    out = {"val_latent_mse": float(np.mean(err_head)), "val_latent_mse_no_head": float(np.mean(err_base))}
    if with_joints:
        out.update(val_mpjpe_mm=float(np.mean(mp_head)), val_mpjpe_mm_no_head=float(np.mean(mp_base)))
    return out


@torch.no_grad()
def validate_adapter(head: DiffusionHead, tokenizer, scheduler, batches: list) -> dict:
    """Denoising loss on fixed val triples with and without the style vector (same noise)."""
    was_training = head.training
    head.eval()
    with_style, without = [], []
    for k, (tokens, target, mask, ref, ref_mask) in enumerate(batches):
        cond = head.normalize_latent(_cond_latents(tokenizer, torch.from_numpy(tokens)))
        clean = head.normalize_latent(torch.from_numpy(target))
        m = torch.from_numpy(mask)
        style = head.encode_style(torch.from_numpy(ref), torch.from_numpy(ref_mask))
        for s, sink in ((style, with_style), (None, without)):
            g = torch.Generator().manual_seed(1000 + k)
            sink.append(float(denoising_loss(head, scheduler, clean, cond, m, g, s)))
    head.train(was_training)
    return {"val_loss_style": float(np.mean(with_style)), "val_loss_no_style": float(np.mean(without))}


def _write_curve(history: list[dict], val: list[dict], path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 4))
    FigureCanvasAgg(fig)
    ax_head, ax_mpjpe, ax_style = fig.subplots(1, 3)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.13, top=0.9, wspace=0.28)
    for stage, ax in (("head", ax_head), ("adapter", ax_style)):
        rows = [h for h in history if h["stage"] == stage]
        if rows:
            ax.plot([h["step"] for h in rows], [h["loss"] for h in rows], lw=1, label="train")
    head_val = [v for v in val if v["stage"] == "head"]
    if head_val:
        steps = [v["step"] for v in head_val]
        ax_head.plot(steps, [v["val_latent_mse"] for v in head_val], "o-", label="val latent MSE (head)")
        ax_head.plot(steps, [v["val_latent_mse_no_head"] for v in head_val], "kx--", label="val latent MSE (no head)")
        if "val_mpjpe_mm" in head_val[0]:
            ax_mpjpe.plot(steps, [v["val_mpjpe_mm"] for v in head_val], "o-", label="with head")
            ax_mpjpe.plot(steps, [v["val_mpjpe_mm_no_head"] for v in head_val], "kx--", label="without head")
            ax_mpjpe.legend()
    style_val = [v for v in val if v["stage"] == "adapter"]
    if style_val:
        steps = [v["step"] for v in style_val]
        ax_style.plot(steps, [v["val_loss_style"] for v in style_val], "o-", label="val, with style")
        ax_style.plot(steps, [v["val_loss_no_style"] for v in style_val], "kx--", label="val, base head")
    ax_head.set_yscale("log")
    ax_head.set_title("head: denoising loss / latent MSE")
    ax_mpjpe.set_title("val MPJPE root-aligned (mm), corrupted tokens")
    ax_style.set_title("style adapter: denoising loss")
    for ax in (ax_head, ax_mpjpe, ax_style):
        ax.set_xlabel("step")
    for ax in (ax_head, ax_style):
        if ax.get_lines():
            ax.legend(fontsize=7)
    fig.savefig(path, dpi=80)


# --- the loop ---------------------------------------------------------------------------
@dataclass(frozen=True)
class DiffusionTrainResult:
    out_dir: Path
    export_dir: Path | None
    head_step: int
    adapter_step: int
    last_validation: dict


def train_diffusion(model_section: dict, train_cfg: DiffusionTrainConfig, corruption: CorruptionConfig,
                    tokenizer, out_dir: str | Path, resume: bool = True, export_dir: str | Path | None = None,
                    cache_dir: str | Path | None = None, max_steps: int | None = None,
                    synthetic_takes: int = 0) -> DiffusionTrainResult:
    """Train (or resume) both stages into `out_dir`; export to `export_dir` at the end.

    max_steps: stop each stage after this many of its steps (a later call resumes); the
        export's training.json then says "complete": false.
    synthetic_takes: train on that many `synthetic_features` takes (tests, smoke runs).
    Runs unchanged under torchrun: each process draws its own windows (or its share of the
    adapter's triples) of every step; rank 0 writes every file."""
    ctx = ddp.init_distributed(train_cfg.device)
    try:
        return _train(ctx, model_section, train_cfg, corruption, tokenizer, Path(out_dir), resume,
                      None if export_dir is None else Path(export_dir), cache_dir, max_steps, synthetic_takes)
    finally:
        ddp.shutdown(ctx)


def _train(ctx, model_section, train_cfg, corruption, tokenizer, out_dir, resume, export_dir, cache_dir,
           max_steps, synthetic_takes) -> DiffusionTrainResult:
    if train_cfg.batch_size % ctx.world_size:
        raise InputError(f"batch_size {train_cfg.batch_size} is not divisible by the {ctx.world_size} processes")
    device = ctx.device
    if train_cfg.threads:
        torch.set_num_threads(max(1, train_cfg.threads // ctx.world_size))
    ddp.quiet_non_main_ranks(ctx)
    ddp.seed_everything(train_cfg.seed, ctx.rank)
    local_batch = train_cfg.batch_size // ctx.world_size
    tokenizer = tokenizer.to(device).eval()
    for p in tokenizer.parameters():
        p.requires_grad_(False)
    config = model_config(model_section, tokenizer)

    train, val = _load_takes(tokenizer, cache_dir, synthetic_takes, train_cfg.seed, out_dir)
    check_no_heldout(train)
    val = val[:train_cfg.val_takes]
    targets = np.concatenate([t.target for t in train])
    head = DiffusionHead(config, targets.mean(0), targets.std(0) + 1e-4,
                         tokenizer.mean.cpu().numpy(), tokenizer.std.cpu().numpy()).to(device)
    corruptor = TokenCorruptor(tokenizer, corruption)
    scheduler = head.noise_scheduler()
    sampler = WindowSampler([np.concatenate([t.tokens.astype(np.float32), t.target], 1) for t in train],
                            train_cfg.window, train_cfg.seed)
    log.info("diffusion head: %d train takes (%d token steps), %d val takes; %.2fM base + %.2fM adapter "
             "parameters; %d process(es) on %s", len(train), int(sampler.lengths.sum()), len(val),
             sum(p.numel() for p in head.base_parameters()) / 1e6,
             sum(p.numel() for p in head.adapter.parameters()) / 1e6, ctx.world_size, device)

    totals = {"head": train_cfg.head_steps, "adapter": train_cfg.adapter_steps}
    parameters = {"head": list(head.base_parameters()), "adapter": list(head.adapter.parameters())}
    lrs = {"head": train_cfg.lr, "adapter": train_cfg.adapter_lr}
    phases = [loop.Phase(stage, torch.optim.AdamW(parameters[stage], lr=lrs[stage], weight_decay=train_cfg.weight_decay),
                         loop.Schedule.of(train_cfg, totals[stage]),
                         parameters[stage]) for stage in STAGES]
    run = loop.TrainingRun("diffusion", out_dir, ctx, head, phases,
                           identity={"config": config.to_dict(), "corruption": corruption.to_dict()},
                           train_config=asdict(train_cfg), curve=_write_curve)
    run.resume_from(run.read_checkpoint(device) if resume else None,
                    compare=lambda saved: _trained_fields(saved["config"]) == _trained_fields(config.to_dict()))

    with_joints = not synthetic_takes
    style_val_batches = None
    pair_sampler = None
    if train_cfg.adapter_steps:
        pair_sampler = StylePairSampler(train, train_cfg.window, train_cfg.reference_frames, train_cfg.seed)
        try:
            val_pairs = StylePairSampler(val + train, train_cfg.window, train_cfg.reference_frames,
                                         train_cfg.seed + 1)
            # Targets from the val takes only; their sources and references may come from train.
            val_targets = [i for i in val_pairs.targets if i < len(val)]
            if val_targets:
                val_pairs.targets = np.asarray(val_targets)
                val_pairs.prob = np.full(len(val_targets), 1.0 / len(val_targets))
            style_val_batches = [val_pairs.batch(k, min(32, train_cfg.batch_size)) for k in range(2)]
        except InputError:
            style_val_batches = None

    def validator(stage: str):
        def validate(step: int) -> dict | None:
            metrics = None
            if ctx.is_main and (stage == "head" or style_val_batches):
                metrics = (validate_head(head, tokenizer, val, corruptor, with_joints) if stage == "head"
                           else validate_adapter(head, tokenizer, scheduler, style_val_batches))
                log.info("%s step %d: %s", stage, step, ", ".join(f"{k} {v:.4f}" for k, v in metrics.items()))
            ddp.barrier(ctx)
            return metrics
        return validate

    def denoising(m, clean, cond, mask, generator, ref=None, ref_mask=None) -> torch.Tensor:
        style = m.encode_style(ref, ref_mask) if ref is not None else None
        return denoising_loss(m, scheduler, m.normalize_latent(clean), m.normalize_latent(cond), mask,
                              generator, style)

    for stage in STAGES:
        total = totals[stage]
        done = run.steps[stage]
        stop = min(total, done + max_steps if max_steps is not None else total)
        if done >= stop:
            continue
        if stage == "adapter":
            head.adapter_steps.fill_(done)
        for p in head.base_parameters():
            p.requires_grad_(stage == "head")
        for p in head.adapter.parameters():
            p.requires_grad_(stage == "adapter")
        # wrapped per stage: DDP syncs the gradients of the parameters that train in it
        net = ddp.wrap_ddp(loop.LossModule(head, denoising), ctx)

        def step_fn(step: int, stage=stage, net=net):
            # one draw per (seed, step, stage); another process adds its rank
            rng = np.random.default_rng([train_cfg.seed, step, STAGES.index(stage)] + ([ctx.rank] if ctx.rank else []))
            generator = torch.Generator().manual_seed(int(rng.integers(2**62)))
            if stage == "head":
                xb, mb = sampler.batch(step, ctx.rank, local_batch)
                tokens = torch.from_numpy(xb[..., :len(PART_NAMES)]).long()
                noisy = corruptor({p: tokens[..., k] for k, p in enumerate(PART_NAMES)}, rng)
                cond = unify(tokenizer.latents(noisy), config.code_dims).to(device)
                clean = torch.from_numpy(xb[..., len(PART_NAMES):]).to(device)
                return net(clean, cond, torch.from_numpy(mb).to(device), generator), None
            tokens, target, mb, ref, ref_mask = loop.rank_slice(
                pair_sampler.batch(step, train_cfg.batch_size, rng), ctx)
            tokens = torch.from_numpy(tokens)
            noisy = corruptor({p: tokens[..., k] for k, p in enumerate(PART_NAMES)}, rng,
                              rate=float(rng.uniform(0, train_cfg.adapter_max_rate)))
            cond = unify(tokenizer.latents(noisy), config.code_dims).to(device)
            return net(torch.from_numpy(target).to(device), cond, torch.from_numpy(mb).to(device), generator,
                       torch.from_numpy(ref).to(device), torch.from_numpy(ref_mask).to(device)), None

        on_step = (lambda k: head.adapter_steps.fill_(k)) if stage == "adapter" else None
        run.run(stage, stop, step_fn, validator(stage), on_step=on_step)
        if not run.validated(stage):
            run.validate(stage, validator(stage))
        run.save()
    run.finish({s: validator(s) for s in STAGES})
    steps, val_history = run.steps, run.val_history
    final_export = None
    if export_dir is not None and ctx.is_main:
        head.eval()
        last = {s: next((v for v in reversed(val_history) if v["stage"] == s), {}) for s in STAGES}
        final_export = head.save_pretrained(export_dir, dtype=torch.float16,
                                            extra={"tokenizer_fingerprint": tokenizer.code_fingerprint()})
        (final_export / TRAINING_FILE).write_text(json.dumps({
            "head_steps": steps["head"], "adapter_steps": steps["adapter"],
            "complete": steps["head"] >= totals["head"] and steps["adapter"] >= totals["adapter"],
            "train_config": asdict(train_cfg), "corruption": corruption.to_dict(),
            "synthetic_data": bool(synthetic_takes), "train_takes": len(train),
            "heldout_styles_excluded": list(HELDOUT_STYLES),
            "step_time_s": run.mean_step_time, "world_size": ctx.world_size,
            "validation": last}, indent=1) + "\n")
        log.info("exported the diffusion head (head %d/%d, adapter %d/%d steps) to %s", steps["head"],
                 totals["head"], steps["adapter"], totals["adapter"], final_export)
    last_val = val_history[-1] if val_history else {}
    return DiffusionTrainResult(out_dir, final_export, steps["head"], steps["adapter"], last_val)
