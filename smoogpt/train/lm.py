"""Training loop of SMooGPT's language model: pre-training and instruction tuning, one
process or DDP.

    recipe = load_lm_recipe("configs/lm.json")
    source = token_source_from_tokenizer("assets/tokenizer")   # smoogpt.lm.token_source
    train_lm("pretrain", recipe, ["corpus/"], source, "runs/lm/pretrain")
    train_lm("instruct", recipe, ["corpus/"], source, "runs/lm/instruct",
             init="runs/lm/pretrain/export")

    torchrun --nproc_per_node=N -m smoogpt train lm --stage pretrain ...   # the same on N processes

Stages (the paper's two): "pretrain" translates one part's motion tokens ↔ that part's
text (every `part_text` record gives both directions); "instruct" mixes the four tasks
reason_text, reason_motion, compose and generate (and, with a weight, the pre-training
pair) with the ratios of the stage's `mix`, and masks the generate inputs (`mask_prob`).

Data: the corpus is JSONL (`smoogpt.lm.prompts`); records of split "train" train, "val"
validates; a record whose meta.heldout is true in either is an error (the held-out styles
must never be trained on). Every example is tokenized once up front; each step picks a
task by the mix weights, then a batch of examples of similar length (drawn from a window
of `bucket_factor` × batch neighbours in that task's length order), padded only to the
longest in the batch. Batches are a pure function of (seed, step, rank), so a resumed run
draws what the uninterrupted run would have drawn.

Model: without `init`, a sentencepiece text tokenizer is trained on the train records'
texts and a T5 of the recipe's LMConfig is built from scratch; `init` is either a folder
saved by `SMooGPTLanguageModel.save_pretrained` (e.g. the pre-training export) or a plain
pretrained T5 folder (e.g. Flan-T5-Base, loaded from disk only). AdamW with linear warmup
and cosine decay, gradient clipping, bf16 autocast on CUDA. Rank 0 writes
`checkpoint.pt` every `checkpoint_every` steps (model, optimiser, scheduler, step, RNG,
history), `log.json`, `loss_curve.png`, and when the schedule is complete the export
folder loadable by `SMooGPTLanguageModel.from_pretrained`.
"""

from __future__ import annotations

import logging
import re
from collections import Counter
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from smoogpt.checkpoint import config_from_dict, read_recipe
from smoogpt.errors import InputError
from smoogpt.lm.model import LMConfig, SMooGPTLanguageModel, is_saved_model
from smoogpt.lm.motion_tokens import MotionVocab
from smoogpt.lm.prompts import (INSTRUCT_TASKS, PRETRAIN_TASKS, CorpusError, TokenSource,
                                example_tasks, examples_from_record, is_heldout,
                                load_corpus, record_texts)
from smoogpt.lm.text_tokenizer import (extend_pretrained_tokenizer, load_text_tokenizer,
                                       save_tokenizer, train_text_tokenizer)
from smoogpt.train import distributed as ddp
from smoogpt.train import loop

log = logging.getLogger(__name__)

TOKENIZER_DIR = "tokenizer"
EXPORT_DIR = "export"
STAGES = ("pretrain", "instruct")
STAGE_TASKS = {"pretrain": PRETRAIN_TASKS, "instruct": INSTRUCT_TASKS + PRETRAIN_TASKS}


DEFAULT_MIX = {
    "pretrain": {"part_to_text": 1.0, "text_to_part": 1.0},
    "instruct": {"reason_text": 1.0, "reason_motion": 1.0, "compose": 1.0, "generate": 2.0},
}


@dataclass(frozen=True)
class LMTrainConfig:
    """Optimisation recipe of one stage (the architecture is LMConfig)."""

    steps: int = 20000
    batch_size: int = 16          # examples per step, over all ranks together
    lr: float = 2e-4
    min_lr_ratio: float = 0.1     # cosine decays to lr · min_lr_ratio
    warmup_steps: int = 500
    weight_decay: float = 0.01
    grad_clip: float = 1.0        # max global gradient norm (0: off)
    mix: dict[str, float] = field(default_factory=dict)  # task → weight ({}: DEFAULT_MIX)
    mask_prob: float = 0.5        # share of generate examples with an input masked
    # Share of the decoder's input tokens (the shifted answer) replaced by <mask> during
    # training. Answers are long and formulaic, so a decoder can drive its loss down as an
    # unconditional language model and stop reading the encoder (measured here: instruction
    # tuning without it lost the prompt dependence pre-training had); hiding part of the
    # history makes the prompt the more reliable source.
    decoder_dropout: float = 0.0
    bucket_factor: int = 8        # a batch comes from bucket_factor·batch length neighbours
    # Examples are drawn with weight count^-balance_inputs, count = how many examples of the
    # task share the same input (digits ignored). The part texts are skewed ("upright" is
    # most backbone texts): without it the generator learned one backbone stream for every
    # backbone text (measured here on the first shipped model).
    balance_inputs: float = 0.0
    val_every: int = 500
    checkpoint_every: int = 500
    log_every: int = 10
    max_val_examples: int = 256
    seed: int = 0
    threads: int = 0              # torch intra-op threads per process (0: leave as is)
    device: str = "auto"          # "auto": cuda:<local rank> when available, else cpu
    amp: str = "auto"             # "auto"/"bf16": bf16 autocast on CUDA; "off"

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "val_every", "checkpoint_every", "log_every",
                     "bucket_factor", "max_val_examples"):
            if getattr(self, name) <= 0:
                raise InputError(f"LM train config {name} must be positive, got {getattr(self, name)}")
        if not 0 <= self.balance_inputs <= 1:
            raise InputError(f"balance_inputs must lie in [0, 1], got {self.balance_inputs}")
        if not 0 <= self.decoder_dropout < 1:
            raise InputError(f"decoder_dropout must lie in [0, 1), got {self.decoder_dropout}")
        if self.lr <= 0 or not 0 <= self.min_lr_ratio <= 1 or self.warmup_steps < 0:
            raise InputError("LM train config needs lr > 0, 0 <= min_lr_ratio <= 1, warmup_steps >= 0")
        if not 0 <= self.mask_prob <= 1:
            raise InputError(f"mask_prob must be in [0, 1], got {self.mask_prob}")
        if self.amp not in ("auto", "bf16", "off"):
            raise InputError(f"amp must be 'auto', 'bf16' or 'off', got {self.amp!r}")
        if self.mix and (any(float(w) < 0 for w in self.mix.values())
                         or not any(float(w) > 0 for w in self.mix.values())):
            raise InputError(f"mix needs non-negative weights, one positive: {self.mix}")

    @classmethod
    def from_dict(cls, data: dict) -> "LMTrainConfig":
        return config_from_dict(cls, data, "LM train")


@dataclass(frozen=True)
class TextTokenizerConfig:
    vocab_size: int = 3000

    @classmethod
    def from_dict(cls, data: dict) -> "TextTokenizerConfig":
        return config_from_dict(cls, data, "text tokenizer")


@dataclass(frozen=True)
class LMRecipe:
    """A recipe file: the model, the text tokenizer and one train config per stage."""

    model: LMConfig
    text_tokenizer: TextTokenizerConfig
    pretrain: LMTrainConfig
    instruct: LMTrainConfig

    def stage(self, name: str) -> LMTrainConfig:
        if name not in STAGES:
            raise InputError(f"unknown stage {name!r}; choose one of {STAGES}")
        return getattr(self, name)


def load_lm_recipe(path: str | Path) -> LMRecipe:
    """Read {"model": LMConfig, "text_tokenizer": {...}, "pretrain": {...}, "instruct": {...}}."""
    data = read_recipe(path, "LM", ("model", "text_tokenizer", "pretrain", "instruct"))
    return LMRecipe(LMConfig.from_dict(data.get("model", {})),
                    TextTokenizerConfig.from_dict(data.get("text_tokenizer", {})),
                    LMTrainConfig.from_dict(data.get("pretrain", {})),
                    LMTrainConfig.from_dict(data.get("instruct", {})))




# --- examples and batches -------------------------------------------------------------------
class ExamplePool:
    """Tokenized examples of one split, grouped by task in length order.

    Items are (record index, example index within the record); `tokens[i]` holds the
    (input ids, target ids) of item i without masking."""

    def __init__(self, records: list[dict], tasks: tuple[str, ...], lm: SMooGPTLanguageModel,
                 source: TokenSource | None):
        self.records = records
        self.items: list[tuple[int, int, str]] = []
        inputs, targets = [], []
        for r, record in enumerate(records):
            if not set(example_tasks(record)) & set(tasks):
                continue
            for e, example in enumerate(examples_from_record(record, source, lm.vocab)):
                if example.task in tasks:
                    self.items.append((r, e, example.task))
                    inputs.append(example.input)
                    targets.append(example.target)
        tok = lm.tokenizer
        in_ids = tok(inputs)["input_ids"] if inputs else []
        out_ids = tok(targets)["input_ids"] if targets else []
        keep = [i for i in range(len(self.items))
                if len(in_ids[i]) <= lm.config.max_input_length
                and len(out_ids[i]) <= lm.config.max_target_length]
        if len(keep) < len(self.items):
            log.warning("dropped %d of %d examples longer than the model's limits (%d input, "
                        "%d target tokens)", len(self.items) - len(keep), len(self.items),
                        lm.config.max_input_length, lm.config.max_target_length)
        self.items = [self.items[i] for i in keep]
        self.input_keys = [_DIGITS.sub("#", inputs[i]) for i in keep]
        self.tokens = [(np.asarray(in_ids[i], np.int32), np.asarray(out_ids[i], np.int32))
                       for i in keep]
        self.by_task: dict[str, np.ndarray] = {}
        for task in tasks:
            idx = [i for i, item in enumerate(self.items) if item[2] == task]
            if idx:
                cost = [len(self.tokens[i][0]) + len(self.tokens[i][1]) for i in idx]
                self.by_task[task] = np.asarray(idx)[np.argsort(cost, kind="stable")]

    def __len__(self) -> int:
        return len(self.items)

    def counts(self) -> dict[str, int]:
        return {task: len(idx) for task, idx in self.by_task.items()}


_DIGITS = re.compile(r"\d+")


def input_balance_weights(pool: ExamplePool, exponent: float) -> np.ndarray:
    """Per-item sampling weight count^-exponent, count = items of its task with the same
    input (digits ignored); all ones when exponent is 0."""
    weights = np.ones(len(pool.items))
    if exponent <= 0:
        return weights
    counts = Counter((item[2], key) for item, key in zip(pool.items, pool.input_keys))
    for i, (item, key) in enumerate(zip(pool.items, pool.input_keys)):
        weights[i] = counts[(item[2], key)] ** -exponent
    return weights


class BatchSampler:
    """Length-bucketed batches: `batch(step, rank, size)` → (task, item indices, the
    generator that then drives this batch's input masking), a pure function of
    (seed, step, rank)."""

    def __init__(self, pool: ExamplePool, mix: dict[str, float], bucket_factor: int, seed: int,
                 balance_inputs: float = 0.0):
        self.item_weights = input_balance_weights(pool, balance_inputs)
        self.balanced = balance_inputs > 0
        weights = {t: float(w) for t, w in mix.items() if float(w) > 0 and t in pool.by_task}
        missing = [t for t, w in mix.items() if float(w) > 0 and t not in pool.by_task]
        if missing:
            log.warning("no training examples for the tasks %s; mixing the others", missing)
        if not weights:
            raise CorpusError(f"no training examples for any task of the mix {dict(mix)}")
        self.pool = pool
        self.tasks = sorted(weights)
        total = sum(weights.values())
        self.prob = np.array([weights[t] / total for t in self.tasks])
        self.bucket_factor = bucket_factor
        self.seed = seed

    def batch(self, step: int, rank: int, size: int) -> tuple[str, np.ndarray, np.random.Generator]:
        rng = np.random.default_rng([self.seed, step, rank])
        task = self.tasks[int(rng.choice(len(self.tasks), p=self.prob))]
        order = self.pool.by_task[task]
        window = min(len(order), self.bucket_factor * size)
        start = int(rng.integers(0, len(order) - window + 1))
        if self.balanced:
            w = self.item_weights[order[start:start + window]]
            pick = rng.choice(window, size=size, replace=True, p=w / w.sum())
        else:
            pick = rng.choice(window, size=size, replace=window < size)
        return task, order[start + pick], rng


def _padded(seqs: list[np.ndarray], fill: int) -> tuple[torch.Tensor, torch.Tensor]:
    width = max(len(s) for s in seqs)
    ids = torch.full((len(seqs), width), fill, dtype=torch.long)
    mask = torch.zeros((len(seqs), width), dtype=torch.long)
    for row, seq in enumerate(seqs):
        ids[row, :len(seq)] = torch.from_numpy(seq.astype(np.int64))
        mask[row, :len(seq)] = 1
    return ids, mask


def collate(pool: ExamplePool, items: np.ndarray, lm: SMooGPTLanguageModel,
            source: TokenSource | None, rng: np.random.Generator | None,
            mask_prob: float) -> dict[str, torch.Tensor]:
    """Item indices → {input_ids, attention_mask, labels} on the model's device, padded to
    the batch's longest; generate inputs re-rendered with masking when rng is given."""
    inputs, targets = [], []
    remask = []
    for n, i in enumerate(items):
        r, e, task = pool.items[int(i)]
        in_ids, out_ids = pool.tokens[int(i)]
        inputs.append(in_ids)
        targets.append(out_ids)
        if task == "generate" and rng is not None and mask_prob > 0:
            remask.append((n, r, e))
    if remask:
        texts = [examples_from_record(pool.records[r], source, lm.vocab, rng, mask_prob)[e].input
                 for _, r, e in remask]
        for (n, _, _), ids in zip(remask, lm.tokenizer(texts)["input_ids"]):
            inputs[n] = np.asarray(ids[:lm.config.max_input_length], np.int32)
    input_ids, attention_mask = _padded(inputs, lm.ids.pad_id)
    labels, _ = _padded(targets, -100)
    device = lm.device
    return {"input_ids": input_ids.to(device), "attention_mask": attention_mask.to(device),
            "labels": labels.to(device)}


def drop_decoder_inputs(lm: SMooGPTLanguageModel, labels: torch.Tensor, share: float,
                        rng: np.random.Generator) -> torch.Tensor:
    """The teacher-forced decoder input (labels shifted right behind the start id) with
    `share` of its answer tokens replaced by <mask>; the start position is kept."""
    inputs = lm.t5._shift_right(labels)
    drop = torch.from_numpy(rng.random(tuple(inputs.shape)) < share).to(inputs.device)
    drop[:, 0] = False
    drop &= labels.ne(-100).roll(1, dims=1)     # only positions that hold an answer token
    return inputs.masked_fill(drop, lm.ids.mask_id)


def _autocast(device: torch.device, amp: str):
    if device.type == "cuda" and amp in ("auto", "bf16"):
        return torch.autocast("cuda", dtype=torch.bfloat16)
    return nullcontext()


@torch.no_grad()
def evaluate(lm: SMooGPTLanguageModel, pool: ExamplePool, items: np.ndarray, batch_size: int,
             amp: str = "auto", shuffle_prompts: bool = False) -> dict:
    """Token-weighted mean cross-entropy of the answers of `items`, overall and per task.

    shuffle_prompts: pair each answer with the prompt of its neighbour in the batch instead
    (a model that ignores its prompt scores the same both ways)."""
    was_training = lm.training
    lm.eval()
    sums: dict[str, float] = {}
    counts: dict[str, int] = {}
    order = sorted(items.tolist(), key=lambda i: len(pool.tokens[i][0]) + len(pool.tokens[i][1]))
    for start in range(0, len(order), batch_size):
        chunk = np.asarray(order[start:start + batch_size])
        batch = collate(pool, chunk, lm, None, None, 0.0)
        if shuffle_prompts:
            batch["input_ids"] = batch["input_ids"].roll(1, dims=0)
            batch["attention_mask"] = batch["attention_mask"].roll(1, dims=0)
        with _autocast(lm.device, amp):
            logits = lm(batch["input_ids"], batch["attention_mask"], labels=batch["labels"]).logits
        labels = batch["labels"]
        nll = torch.nn.functional.cross_entropy(logits.float().transpose(1, 2), labels,
                                                ignore_index=-100, reduction="none").sum(1)
        ntok = (labels != -100).sum(1)
        for i, loss, n in zip(chunk.tolist(), nll.tolist(), ntok.tolist()):
            task = pool.items[i][2]
            sums[task] = sums.get(task, 0.0) + loss
            counts[task] = counts.get(task, 0) + n
    lm.train(was_training)
    total = sum(counts.values())
    return {"val_loss": sum(sums.values()) / max(total, 1),
            "val_loss_by_task": {t: sums[t] / max(counts[t], 1) for t in sorted(sums)}}


def _val_items(pool: ExamplePool, limit: int) -> np.ndarray:
    """Up to `limit` validation items, spread evenly over each task's length order."""
    if not len(pool):
        return np.zeros(0, dtype=np.int64)
    per_task = max(1, limit // max(1, len(pool.by_task)))
    chosen = []
    for task in sorted(pool.by_task):
        order = pool.by_task[task]
        take = min(per_task, len(order))
        chosen.append(order[np.linspace(0, len(order) - 1, take).round().astype(int)])
    return np.unique(np.concatenate(chosen))[:limit]


# --- run bookkeeping --------------------------------------------------------------------------
def _write_curve(history: list[dict], val: list[dict], path: Path, stage: str) -> None:
    loop.plot_curve(history, val, path, f"language model, {stage}", log_scale=True,
                    val_title="val answer cross-entropy (nats/token)")


def _split_records(records: list[dict]) -> tuple[list[dict], list[dict]]:
    train = [r for r in records if r["split"] == "train"]
    val = [r for r in records if r["split"] == "val"]
    heldout = [r for r in train + val if is_heldout(r)]
    if heldout:
        raise CorpusError(f"{len(heldout)} train/val records are marked meta.heldout (first: "
                          f"task {heldout[0]['task']}, meta {heldout[0].get('meta')}); held-out "
                          "styles must not be trained on")
    return train, val


def _build_model(ctx, recipe: LMRecipe, out_dir: Path, init: Path | None, train_records,
                 vocab: MotionVocab, state: dict | None, text_corpus: list[dict]
                 ) -> SMooGPTLanguageModel:
    tok_dir = out_dir / TOKENIZER_DIR
    if state is not None:
        lm = SMooGPTLanguageModel.from_config(LMConfig.from_dict(state["identity"]["lm_config"]),
                                              load_text_tokenizer(tok_dir),
                                              vocab_size=state["identity"]["vocab_size"])
    elif init is not None and is_saved_model(init):
        lm = SMooGPTLanguageModel.from_pretrained(init)
        log.info("starting from the SMooGPT model %s (its LMConfig replaces the recipe's)", init)
    elif init is not None:
        lm = SMooGPTLanguageModel.from_init(init, extend_pretrained_tokenizer(init, vocab),
                                            recipe.model.max_input_length,
                                            recipe.model.max_target_length,
                                            dropout_rate=recipe.model.dropout_rate)
    else:
        if ctx.is_main:
            texts = [t for r in train_records + text_corpus for t in record_texts(r)]
            train_text_tokenizer(texts, tok_dir, recipe.text_tokenizer.vocab_size, vocab)
        ddp.barrier(ctx)
        lm = SMooGPTLanguageModel.from_config(recipe.model, load_text_tokenizer(tok_dir))
    if lm.vocab != vocab:
        raise InputError(f"the model's motion vocabulary {lm.vocab.to_dict()} differs from the "
                         f"part tokenizer's {vocab.to_dict()}")
    if ctx.is_main and not (tok_dir / "tokenizer.json").is_file():
        save_tokenizer(lm.tokenizer, tok_dir)
    return lm


# --- the loop -----------------------------------------------------------------------------------
def train_lm(stage: str, config: LMRecipe | str | Path, corpus_paths, token_source: TokenSource | None,
             out_dir: str | Path, init: str | Path | None = None, resume: bool = True,
             max_steps: int | None = None, export_dir: str | Path | None = None,
             vocab: MotionVocab | None = None, text_corpus_paths=None) -> loop.TrainResult:
    """Train (or resume) one stage into `out_dir`; export when the schedule is complete.

    config: an LMRecipe or the path of its JSON. corpus_paths: JSONL files or folders.
    token_source: resolves the records' take ids to part codes (None only for corpora
    without motion records). init: a SMooGPT model folder or a pretrained T5 folder.
    max_steps: stop after this global step without changing the LR schedule (a later call
    resumes). export_dir: default out_dir/export. vocab: the part tokenizer's motion
    vocabulary (default 512 codes per part). text_corpus_paths: extra corpus files whose
    texts join the text tokenizer's training text (when one is trained).
    Runs unchanged under torchrun; rank 0 writes every file."""
    recipe = config if isinstance(config, LMRecipe) else load_lm_recipe(config)
    train_cfg = recipe.stage(stage)
    ctx = ddp.init_distributed(train_cfg.device)
    try:
        return _train(ctx, stage, recipe, train_cfg, list(map(Path, _as_list(corpus_paths))),
                      token_source, Path(out_dir), None if init is None else Path(init), resume,
                      max_steps, Path(export_dir) if export_dir else Path(out_dir) / EXPORT_DIR,
                      vocab or MotionVocab(), _as_list(text_corpus_paths or []))
    finally:
        ddp.shutdown(ctx)


def _as_list(paths) -> list:
    return [paths] if isinstance(paths, (str, Path)) else list(paths)


def _train(ctx, stage, recipe, train_cfg, corpus_paths, source, out_dir, init, resume, max_steps,
           export_dir, vocab, text_corpus_paths) -> loop.TrainResult:
    if train_cfg.batch_size % ctx.world_size:
        raise InputError(f"batch_size {train_cfg.batch_size} is not divisible by the "
                         f"{ctx.world_size} processes")
    mix = dict(train_cfg.mix) or DEFAULT_MIX[stage]
    unknown = set(mix) - set(STAGE_TASKS[stage])
    if unknown:
        raise InputError(f"the {stage} mix names tasks {sorted(unknown)}; {stage} has "
                         f"{list(STAGE_TASKS[stage])}")
    if train_cfg.threads:
        torch.set_num_threads(train_cfg.threads)
    ddp.quiet_non_main_ranks(ctx)
    ddp.seed_everything(train_cfg.seed, ctx.rank)
    local_batch = train_cfg.batch_size // ctx.world_size

    train_records, val_records = _split_records(load_corpus(corpus_paths))
    extra_texts = [r for r in load_corpus(text_corpus_paths) if r["split"] == "train"
                   and not is_heldout(r)] if text_corpus_paths else []
    state = loop.read_checkpoint(out_dir) if resume else None
    if state is not None and state["identity"]["stage"] != stage:
        raise InputError(f"{out_dir / loop.CHECKPOINT_FILE} is a {state['identity']['stage']} run, not {stage}; "
                         "use another out folder or resume=False")
    if ctx.is_main:
        out_dir.mkdir(parents=True, exist_ok=True)
    ddp.barrier(ctx)
    lm = _build_model(ctx, recipe, out_dir, init, train_records, vocab, state, extra_texts)
    lm = lm.to(ctx.device)
    tasks = tuple(t for t in STAGE_TASKS[stage] if float(mix.get(t, 0)) > 0)
    pool = ExamplePool(train_records, tasks, lm, source)
    val_pool = ExamplePool(val_records, tasks, lm, source)
    val_items = _val_items(val_pool, train_cfg.max_val_examples)
    sampler = BatchSampler(pool, mix, train_cfg.bucket_factor, train_cfg.seed, train_cfg.balance_inputs)
    log.info("lm %s: %d train examples %s, %d val examples; %s parameters; %d process(es) on "
             "%s, %d examples per step", stage, len(pool), pool.counts(), len(val_items),
             f"{lm.num_parameters():,}", ctx.world_size, ctx.device, train_cfg.batch_size)

    decay = [p for n, p in lm.named_parameters() if p.ndim >= 2 and "layer_norm" not in n]
    no_decay = [p for n, p in lm.named_parameters() if p.ndim < 2 or "layer_norm" in n]
    optimizer = torch.optim.AdamW([{"params": decay, "weight_decay": train_cfg.weight_decay},
                                   {"params": no_decay, "weight_decay": 0.0}], lr=train_cfg.lr)
    schedule = loop.Schedule.of(train_cfg)
    run = loop.TrainingRun(
        f"lm {stage}", out_dir, ctx, lm.t5, [loop.Phase(stage, optimizer, schedule, list(lm.parameters()))],
        identity={"stage": stage, "lm_config": lm.config.to_dict(), "vocab_size": lm.t5.config.vocab_size},
        train_config=asdict(train_cfg), curve=lambda h, v, path: _write_curve(h, v, path, stage),
        log_fields=lambda: {"parameters": lm.num_parameters(), "train_examples": pool.counts()})
    run.resume_from(state, compare=lambda saved: saved["stage"] == stage)
    net = ddp.wrap_ddp(lm.t5, ctx)
    stop = min(train_cfg.steps, max_steps if max_steps is not None else train_cfg.steps)

    def step_fn(step: int):
        task, items, rng = sampler.batch(step, ctx.rank, local_batch)
        batch = collate(pool, items, lm, source, rng, train_cfg.mask_prob)
        extra = {}
        if train_cfg.decoder_dropout > 0:
            extra["decoder_input_ids"] = drop_decoder_inputs(lm, batch["labels"], train_cfg.decoder_dropout, rng)
        with _autocast(ctx.device, train_cfg.amp):
            loss = net(input_ids=batch["input_ids"], attention_mask=batch["attention_mask"],
                       labels=batch["labels"], **extra).loss
        return loss, lambda: {"task": task, "input_tokens": int(batch["attention_mask"].sum()),
                              "target_tokens": int((batch["labels"] != -100).sum())}

    def validate(step: int) -> dict | None:
        metrics = None
        if ctx.is_main and len(val_items):
            measured = evaluate(lm, val_pool, val_items, local_batch, train_cfg.amp)
            shuffled = evaluate(lm, val_pool, val_items, local_batch, train_cfg.amp, shuffle_prompts=True)
            # nats/token the prompt is worth: ~0 means the decoder ignores its input
            gain = {t: shuffled["val_loss_by_task"][t] - v for t, v in measured["val_loss_by_task"].items()}
            metrics = {**measured, "val_prompt_gain_by_task": gain}
            log.info("step %d: val loss %.4f %s; prompt gain %s", step, measured["val_loss"],
                     {t: round(v, 4) for t, v in measured["val_loss_by_task"].items()},
                     {t: round(v, 3) for t, v in gain.items()})
        ddp.barrier(ctx)
        return metrics

    run.run(stage, stop, step_fn, validate)
    run.finish({stage: validate})
    step, val_history, step_time = run.steps[stage], run.val_history, run.mean_step_time
    final_export = None
    if ctx.is_main:
        if step >= train_cfg.steps:
            lm.eval()
            lm.trained_tasks = tuple(sorted(set(getattr(lm, "trained_tasks", None) or ()) | set(tasks)))
            final_export = lm.save_pretrained(
                export_dir, tokenizer_fingerprint=getattr(source, "tokenizer_fingerprint", None))
            log.info("exported the language model to %s", final_export)
        if step_time is not None:
            log.info("mean step time %.3f s (%.1f examples/s)", step_time,
                     train_cfg.batch_size / step_time)
    return loop.TrainResult(out_dir, final_export, step, step_time, val_history[-1] if val_history else {})
