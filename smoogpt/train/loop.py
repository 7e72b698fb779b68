"""One training loop for every component: the learning-rate schedule, resume and save,
tqdm, log.json, the loss curve, validation and the data-parallel bookkeeping. A trainer
supplies its model, its phases (an optimiser with a schedule each), what one step's loss is
and how it validates; the loop does the rest the same way for all of them.

    run = TrainingRun("tokenizer", out_dir, ctx, model, [Phase("train", optimizer, schedule)],
                      identity={"config": config.to_dict()}, train_config=asdict(train_cfg),
                      curve=plot_losses)
    run.resume_from(run.read_checkpoint(), compare=lambda saved: saved == run.identity)
    run.run("train", stop, step_fn, validate_fn)   # step_fn(step) → (loss, log_fn)
    run.finish({"train": validate_fn})             # final validation, replica digests, save

Written in-house, not with accelerate: a checkpoint stays one torch file whose history a
test can read, and smoogpt.train.distributed already makes the same loop run unchanged
under torchrun (gloo on CPU, nccl on GPU); every rank runs every step and validation
point, only rank 0 writes files.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import torch
from tqdm import tqdm

from smoogpt.errors import InputError
from smoogpt.train import distributed as ddp

log = logging.getLogger(__name__)

CHECKPOINT_FILE = "checkpoint.pt"
LOG_FILE = "log.json"
CURVE_FILE = "loss_curve.png"

StepFn = Callable[[int], "tuple[torch.Tensor, Callable[[], dict] | None]"]


def lr_factor(step: int, steps: int, warmup_steps: int, min_lr_ratio: float) -> float:
    """Linear warm-up over `warmup_steps`, then cosine from 1 to `min_lr_ratio` at `steps`.
    (transformers' cosine schedule starts its warm-up at 0 and decays to 0; the recipes in
    configs/ were tuned with this one.)"""
    if step < warmup_steps:
        return (step + 1) / warmup_steps
    progress = min(1.0, (step - warmup_steps) / max(1, steps - warmup_steps))
    return min_lr_ratio + (1 - min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * progress))


@dataclass(frozen=True)
class Schedule:
    """How one phase steps: its length, warm-up and decay, clipping and bookkeeping cadence."""

    steps: int
    warmup_steps: int
    min_lr_ratio: float
    grad_clip: float = 1.0         # max global gradient norm (0: off)
    log_every: int = 10
    val_every: int = 250
    checkpoint_every: int = 250

    @classmethod
    def of(cls, cfg, steps: int | None = None) -> "Schedule":
        """The schedule of a component's train config (any dataclass with these field names);
        `steps` when its length is not `cfg.steps` (the diffusion head's two stages)."""
        return cls(cfg.steps if steps is None else steps, cfg.warmup_steps, cfg.min_lr_ratio, cfg.grad_clip,
                   cfg.log_every, cfg.val_every, cfg.checkpoint_every)


@dataclass
class Phase:
    """One optimiser over one set of parameters with its schedule (most trainers have one
    phase; the diffusion head trains its base, then its style adapter)."""

    name: str
    optimizer: torch.optim.Optimizer
    schedule: Schedule
    parameters: Sequence[torch.nn.Parameter] | None = None   # clipped; None: the model's
    scheduler: torch.optim.lr_scheduler.LambdaLR = field(init=False)

    def __post_init__(self) -> None:
        s = self.schedule
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(
            self.optimizer, lambda k: lr_factor(k, max(s.steps, 1), s.warmup_steps, s.min_lr_ratio))


@dataclass(frozen=True)
class TrainResult:
    """What a training run ended with: its folder, the export (None when the schedule was
    not finished), the step reached, the mean step time of this call and the last validation."""

    out_dir: Path
    export_dir: Path | None
    step: int
    step_time_s: float | None
    validation: dict = field(default_factory=dict)

    @property
    def val_loss(self) -> float | None:
        return self.validation.get("val_loss")


def plot_curve(history: list[dict], val: list[dict], path: Path, title: str, train_keys: Sequence[str] = ("loss",),
               val_keys: Sequence[str] = ("val_loss",), log_scale: bool = False,
               val_title: str = "validation", val_ylim: tuple[float, float] | None = None) -> None:
    """Training curves (`train_keys` of the history, with a running mean of the loss) beside
    the validation numbers `val_keys`, one line per phase ("stage") where a run has several.
    The object-oriented API with fixed margins: pyplot's state and tight_layout cost
    seconds per call, which adds up over many checkpoints."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4))
    FigureCanvasAgg(fig)
    ax_loss, ax_val = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.13, top=0.9, wspace=0.25)
    for phase in dict.fromkeys(h.get("stage", "") for h in history):
        rows = [h for h in history if h.get("stage", "") == phase]
        steps = np.array([h["step"] for h in rows])
        prefix = f"{phase} " if phase else ""
        for key in train_keys:
            values = np.array([h[key] for h in rows if key in h])
            if len(values) == len(steps):
                ax_loss.plot(steps, values, lw=0.8, alpha=0.6, label=f"{prefix}train {key}")
        loss = np.array([h["loss"] for h in rows])
        if len(loss) >= 10:
            k = max(5, len(loss) // 20)
            ax_loss.plot(steps[k - 1:], np.convolve(loss, np.ones(k) / k, mode="valid"), lw=1.5,
                         label=f"{prefix}loss, mean of {k}")
    if history:
        ax_loss.legend(fontsize=8)
    if log_scale:
        ax_loss.set_yscale("log")
    ax_loss.set_xlabel("step")
    ax_loss.set_title(f"{title}: training")
    plotted = False
    for key in val_keys:
        for phase in dict.fromkeys(v.get("stage", "") for v in val):
            points = [(v["step"], v[key]) for v in val if v.get("stage", "") == phase
                      and isinstance(v.get(key), (int, float))]
            if points:
                ax_val.plot(*zip(*points), "o-", label=f"{phase} {key}".strip())
                plotted = True
    if plotted:
        ax_val.legend(fontsize=8)
    if val_ylim is not None:
        ax_val.set_ylim(*val_ylim)
    ax_val.set_xlabel("step")
    ax_val.set_title(f"{title}: {val_title}")
    fig.savefig(path, dpi=80)


class LossModule(torch.nn.Module):
    """`model` with a loss function as its forward, so that DistributedDataParallel sees the
    whole computation (its gradient hooks are prepared in forward) when a component's loss
    calls the model's methods rather than its forward."""

    def __init__(self, model: torch.nn.Module, loss: Callable[..., torch.Tensor]):
        super().__init__()
        self.model, self._loss = model, loss

    def forward(self, *batch) -> torch.Tensor:
        return self._loss(self.model, *batch)


def rank_slice(batch: Sequence, ctx: ddp.DistContext) -> list:
    """This rank's share of a global batch (arrays with the batch first): rows
    [rank·B/N, (rank+1)·B/N). A batch that is a function of (seed, step) alone is then
    split the same way on every process, and one process sees all of it."""
    size = len(batch[0])
    if size % ctx.world_size:
        raise InputError(f"batch_size {size} is not divisible by the {ctx.world_size} processes")
    local = size // ctx.world_size
    return [b[ctx.rank * local:(ctx.rank + 1) * local] for b in batch]


def write_json_atomic(path: Path, payload: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(payload, indent=1) + "\n")
    tmp.replace(path)


def read_checkpoint(out_dir: str | Path, map_location: str | torch.device = "cpu") -> dict | None:
    """The saved state of a run folder (`TrainingRun.save`), or None when there is none."""
    path = Path(out_dir) / CHECKPOINT_FILE
    if not path.is_file():
        return None
    return torch.load(path, map_location=map_location, weights_only=False)


class TrainingRun:
    """Checkpoint/resume, history, logging, validation and the curve of one training run.

    identity: what the checkpoint must match to be resumed (the model config, the LM's
    stage...); it is saved with the checkpoint and in log.json. log_fields: called at every
    save for more log.json entries (train example counts, the device...)."""

    def __init__(self, name: str, out_dir: Path, ctx: ddp.DistContext, model: torch.nn.Module,
                 phases: Sequence[Phase], identity: dict, train_config: dict,
                 curve: Callable[[list, list, Path], None] | None = None,
                 log_fields: Callable[[], dict] | None = None):
        self.name, self.out_dir, self.ctx, self.model = name, Path(out_dir), ctx, model
        self.phases = {p.name: p for p in phases}
        self.identity, self.train_config = identity, train_config
        self.curve, self.log_fields = curve, log_fields
        self.steps = {p.name: 0 for p in phases}
        self.history: list[dict] = []
        self.val_history: list[dict] = []
        self.extra: dict = {}                 # component state saved with the checkpoint
        self.step_times: list[float] = []
        self._validated: dict[str, int] = {}  # per phase, the last validated step (every rank)

    # --- checkpoint ----------------------------------------------------------------------
    @property
    def checkpoint_path(self) -> Path:
        return self.out_dir / CHECKPOINT_FILE

    def read_checkpoint(self, map_location: str | torch.device = "cpu") -> dict | None:
        """The saved state of this run's folder, or None when there is none."""
        return read_checkpoint(self.out_dir, map_location)

    def resume_from(self, state: dict | None, compare: Callable[[dict], bool] | None = None) -> bool:
        """Continue from a checkpoint read by `read_checkpoint` (None: start afresh).
        compare(saved identity) says whether it was trained as this run is (default:
        equality); when not, the run is refused rather than mixed."""
        if state is None:
            if self.ctx.is_main:
                self.out_dir.mkdir(parents=True, exist_ok=True)
            return False
        same = compare(state["identity"]) if compare is not None else state["identity"] == self.identity
        if not same:
            raise InputError(f"{self.checkpoint_path} was trained with a different {self.name} config; use "
                             "another --out folder or --no-resume")
        if state["train_config"] != self.train_config:
            log.warning("train config differs from the checkpoint's; continuing with the new one")
        self.model.load_state_dict(state["model"])
        for name, phase in self.phases.items():
            phase.optimizer.load_state_dict(state["optimizers"][name])
            phase.scheduler.load_state_dict(state["schedulers"][name])
        torch.set_rng_state(state["torch_rng"].cpu())
        if self.ctx.device.type == "cuda" and state.get("cuda_rng") is not None:
            torch.cuda.set_rng_state(state["cuda_rng"].cpu(), self.ctx.device)
        self.steps, self.history = dict(state["steps"]), state["history"]
        self.val_history, self.extra = state["val_history"], state.get("extra", {})
        for v in self.val_history:
            self._validated[v.get("stage", "")] = v["step"]
        log.info("resumed %s from %s at %s", self.name, self.checkpoint_path,
                 ", ".join(f"{k} step {v}" for k, v in self.steps.items()))
        return True

    @property
    def mean_step_time(self) -> float | None:
        times = self.step_times[2:] or self.step_times
        return float(np.mean(times)) if times else None

    def save(self, **log_fields) -> None:
        """Write the checkpoint, log.json and the curve (rank 0 only)."""
        if not self.ctx.is_main:
            return
        single = {"step": next(iter(self.steps.values()))} if len(self.steps) == 1 else {}
        ddp.save_atomic({
            "identity": self.identity, "train_config": self.train_config, "steps": self.steps, **single,
            "model": self.model.state_dict(),
            "optimizers": {n: p.optimizer.state_dict() for n, p in self.phases.items()},
            "schedulers": {n: p.scheduler.state_dict() for n, p in self.phases.items()},
            "torch_rng": torch.get_rng_state(),
            "cuda_rng": torch.cuda.get_rng_state(self.ctx.device) if self.ctx.device.type == "cuda" else None,
            "history": self.history, "val_history": self.val_history, "extra": self.extra,
        }, self.checkpoint_path)
        payload = {**self.identity, "train_config": self.train_config, "steps": self.steps, **single,
                   "world_size": self.ctx.world_size, "device": str(self.ctx.device),
                   "step_time_s": self.mean_step_time, **(self.log_fields() if self.log_fields else {}),
                   **self.extra, **log_fields, "history": self.history, "val_history": self.val_history}
        write_json_atomic(self.out_dir / LOG_FILE, payload)
        if self.curve is not None:
            self.curve(self.history, self.val_history, self.out_dir / CURVE_FILE)

    # --- the loop ------------------------------------------------------------------------
    def validate(self, phase: str, validate_fn: Callable[[int], dict | None]) -> None:
        """validate_fn(step) on every rank (it may hold a barrier); its metrics (rank 0's,
        None for no entry) join val_history."""
        step = self.steps[phase]
        self._validated[phase] = step
        metrics = validate_fn(step)
        if metrics is not None and self.ctx.is_main:
            entry = {"step": step, **metrics}
            if len(self.phases) > 1:
                entry = {"stage": phase, **entry}
            self.val_history.append(entry)

    def run(self, phase: str, stop: int, step_fn: StepFn, validate_fn: Callable[[int], dict | None],
            on_step: Callable[[int], None] | None = None) -> None:
        """Optimise `phase` until its step `stop` (≤ its schedule's steps).

        step_fn(step) → (loss, log_fn): the loss of that step's batch (computed through the
        DDP-wrapped model, `ddp.wrap_ddp`, by the caller) and, for the log steps, a function
        returning more entries of the history record (it runs on every rank, so it may
        all-reduce). Validation at every val_every steps and at the schedule's end; a
        checkpoint every checkpoint_every steps."""
        p = self.phases[phase]
        s = p.schedule
        params = list(p.parameters) if p.parameters is not None else list(self.model.parameters())
        self.model.train()
        desc = self.name if len(self.phases) == 1 else f"{self.name} {phase}"
        progress = tqdm(total=stop, initial=self.steps[phase], desc=desc, disable=not self.ctx.is_main,
                        dynamic_ncols=True)
        while self.steps[phase] < stop:
            start = time.perf_counter()
            loss, log_fn = step_fn(self.steps[phase])
            p.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if s.grad_clip:
                torch.nn.utils.clip_grad_norm_(params, s.grad_clip)
            p.optimizer.step()
            p.scheduler.step()
            self.steps[phase] += 1
            step = self.steps[phase]
            if on_step is not None:
                on_step(step)
            self.step_times.append(time.perf_counter() - start)
            progress.update(1)
            if step % s.log_every == 0 or step == stop:
                mean_loss = float(ddp.all_reduce_mean(loss.detach().float(), self.ctx))
                record = {"step": step, "loss": mean_loss, **(log_fn() if log_fn is not None else {}),
                          "lr": p.scheduler.get_last_lr()[0], "step_time_s": self.step_times[-1]}
                if len(self.phases) > 1:
                    record = {"stage": phase, **record}
                self.history.append(record)
                progress.set_postfix(loss=f"{mean_loss:.4f}")
            if step % s.val_every == 0 or step == s.steps:
                self.validate(phase, validate_fn)
                self.model.train()
            if step % s.checkpoint_every == 0 and step < stop:
                self.save()
        progress.close()

    def validated(self, phase: str) -> bool:
        return self._validated.get(phase, -1) == self.steps[phase]

    def finish(self, validate_fns: dict[str, Callable[[int], dict | None]]) -> list[str]:
        """Validate each phase whose last step was not validated yet (a run stopped early or
        resumed past its end), compare the replicas and save. → the replicas' digests."""
        for phase, fn in validate_fns.items():
            if self.steps[phase] and not self.validated(phase):
                self.validate(phase, fn)
        digests = ddp.gather_digests(self.model, self.ctx)
        if self.ctx.is_main and len(set(digests)) != 1:
            log.error("replicas diverged: %s", digests)
        if self.ctx.distributed:
            self.extra["replica_digests"] = digests
        self.save()
        if self.ctx.is_main and self.mean_step_time is not None:
            log.info("%s: mean step time %.3f s", self.name, self.mean_step_time)
        return digests
