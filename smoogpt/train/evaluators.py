"""Training of the two evaluators: the text–motion retrieval model and the style classifier.

    model_cfg, train_cfg = load_retrieval_recipe("configs/retrieval.json")
    train_retrieval(model_cfg, train_cfg, "runs/retrieval", export_dir="assets/evaluators/retrieval")
    model_cfg, train_cfg = load_style_recipe("configs/style_classifier.json")
    train_style_classifier(model_cfg, train_cfg, "runs/style_classifier",
                           export_dir="assets/evaluators/style_classifier")

Both are evaluators: they learn from real Bandai takes only and never from generated
motion. Each step's batch is a pure function of (seed, step), and the checkpoint keeps the
model, optimiser, schedule, torch RNG and history, so a rerun resumes where a stopped run
left off and draws the batches the uninterrupted run would have drawn. Every
`checkpoint_every` steps the run folder gets `checkpoint.pt`, `log.json` and
`loss_curve.png`; when the schedule is complete the model is measured on its test takes
(`validity` in log.json) and exported in fp16 with `save_pretrained`. The loop is
smoogpt.train.loop's; under torchrun each process takes its share of every step's batch.

Retrieval: each sample is a random crop of a `train` take (whole when shorter), of one
length per batch drawn from `min_seconds`–`max_seconds`, with a random paraphrase of its
label (`LabelTexts`). Takes are drawn with weight (size of their (content, style)
group)^-`group_balance`, so Bandai-1's one-take groups are not drowned by Bandai-2's
35–105-take groups without being repeated as often. Loss: symmetric InfoNCE with
same-label pairs masked out as negatives. The sentence embeddings of every training and
evaluation text are computed once with the frozen all-MiniLM-L6-v2 and cached in the run
folder (`text_embeddings.npz`). With `part_text_share` > 0 a sample is instead paired, with
that probability, with its take's six body-part texts from the kinematic describer
(`smoogpt.text.describer.describe`, joined by `join_part_texts`; cached in
`part_texts.json`): composed part texts then land near the motions they describe.
A recipe with `"data": "open"` (configs/retrieval_open.json) trains the same model on the
open shard's CMU and DeepMimic segments instead (`open_retrieval_takes`; HDM05 never).

Style classifier: takes split by `classifier_split`; each sample draws a (dataset, style)
group uniformly (Bandai-1's 11-take styles weigh as much as Bandai-2's 300-take styles),
a take in it, one of its versions (the recording, its mirror image by `mirror_joints`
then `features_from_joints`, and with `generated_form_tokenizer` both as that tokenizer
reconstructs them and a generator ships them, all precomputed), and a random crop of
`crop_frames`. Loss: cross-entropy with label smoothing. Why the reconstructions: trained on
recordings alone, the classifier called 56 % of real test walks "normal" once they had
passed through the shipped tokenizer and the rigid fit (locomotion accuracy 0.96 → 0.44),
which capped every generator's SRA there, whatever it generated.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import torch
from torch.nn import functional as F
from tqdm import tqdm

from smoogpt.checkpoint import config_from_dict, read_recipe
from smoogpt.errors import InputError
from smoogpt.eval.retrieval import (LabelTexts, RetrievalConfig, TextMotionRetrieval,
                                    cached_sentence_embeddings, evaluation_texts, info_nce,
                                    join_part_texts, retrieval_validity, training_data_record)
from smoogpt.evaluators.encoders import pad_batch
from smoogpt.eval.bench.evaluators import plot_confusion
from smoogpt.eval.style_classifier import classifier_validity, generated_form_validity
from smoogpt.evaluators.style_classifier import StyleClassifier, StyleClassifierConfig, classifier_split, style_labels
from smoogpt.motion.representation import Normalizer, features_from_joints, mirror_joints
from smoogpt.skeleton import FPS
from smoogpt.train import distributed as ddp
from smoogpt.train import loop

log = logging.getLogger(__name__)

TEXT_CACHE_FILE = "text_embeddings.npz"
RETRIEVAL_DATA = ("bandai", "open")
OPEN_EVALUATOR_LICENSE = ("trained on CMU Graphics Lab Motion Capture Database segments (mocap.cs.cmu.edu, "
                          "funded by NSF EIA-0196217; free to use, not to be resold as data) and the DeepMimic "
                          "reference motions (MIT licence, Copyright (c) 2018 Xue Bin Peng); no Bandai Namco or "
                          "HDM05 data")
PART_TEXT_CACHE_FILE = "part_texts.json"
CONFUSION_FILE = "confusion.png"


@dataclass(frozen=True)
class EvaluatorTrainConfig:
    """Optimisation settings shared by both evaluators."""

    steps: int = 3000
    batch_size: int = 128
    lr: float = 5e-4
    min_lr_ratio: float = 0.05    # cosine decays to lr · min_lr_ratio
    warmup_steps: int = 100
    weight_decay: float = 0.01
    grad_clip: float = 1.0        # max global gradient norm (0: off)
    val_every: int = 250
    checkpoint_every: int = 250
    log_every: int = 10
    seed: int = 0
    threads: int = 1              # torch intra-op threads (0: leave as is)
    device: str = "cpu"           # "auto": cuda when available

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "val_every", "checkpoint_every", "log_every"):
            if getattr(self, name) <= 0:
                raise InputError(f"train config {name} must be positive, got {getattr(self, name)}")
        if self.lr <= 0 or not 0 <= self.min_lr_ratio <= 1 or self.warmup_steps < 0:
            raise InputError("train config needs lr > 0, 0 <= min_lr_ratio <= 1, warmup_steps >= 0")
        if self.threads < 0:
            raise InputError("train config threads must be >= 0")

    @classmethod
    def from_dict(cls, data: dict):
        return config_from_dict(cls, data, "evaluator train")


@dataclass(frozen=True)
class RetrievalTrainConfig(EvaluatorTrainConfig):
    """Retrieval training: crops of min_seconds–max_seconds, take weights by group size."""

    min_seconds: float = 2.0
    max_seconds: float = 8.0
    group_balance: float = 0.5    # take weight = (takes in its label group) ** -group_balance
    pool_size: int = 32           # R-Precision pools (validation)
    part_text_share: float = 0.0  # share of samples paired with the take's part texts
    # "bandai": the built Bandai takes; "open": the open shard's labelled segments (CMU and
    # DeepMimic, `open_retrieval_takes`; never HDM05, whose CC BY-SA licence no shipped model takes).
    data: str = "bandai"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0 < self.min_seconds <= self.max_seconds:
            raise InputError("retrieval train config needs 0 < min_seconds <= max_seconds")
        if self.data not in RETRIEVAL_DATA:
            raise InputError(f"retrieval train config data must be one of {RETRIEVAL_DATA}, got {self.data!r}")
        if not 0 <= self.part_text_share <= 1:
            raise InputError("retrieval train config part_text_share must lie in [0, 1]")


@dataclass(frozen=True)
class StyleTrainConfig(EvaluatorTrainConfig):
    """Style classifier training: crops of the model's crop_frames, mirror augmentation."""

    mirror: bool = True
    label_smoothing: float = 0.1
    noise_std: float = 0.05       # Gaussian noise on normalised features (augmentation)
    # A part-tokenizer folder: each train take (and its mirror) also joins as that tokenizer
    # reconstructs it and a generator ships it (`reconstruct_as_generated`), so the classifier
    # reads a generated motion's style, not the recompute's rotation channels; None: recordings only.
    generated_form_tokenizer: str | None = None
    # Leave the held-out styles out altogether: for the pipeline's own style recogniser, which
    # must not know what the held-out protocols keep from every generator (and is not the judge).
    seen_styles_only: bool = False


def load_retrieval_recipe(path: str | Path) -> tuple[RetrievalConfig, RetrievalTrainConfig]:
    """Read {"model": {...RetrievalConfig}, "train": {...RetrievalTrainConfig}}."""
    data = read_recipe(path, "retrieval", ("model", "train"))
    return (RetrievalConfig.from_dict(data.get("model", {})),
            RetrievalTrainConfig.from_dict(data.get("train", {})))


def load_style_recipe(path: str | Path) -> tuple[dict, StyleTrainConfig]:
    """Read {"model": {...StyleClassifierConfig without labels}, "train": {...}}; the labels
    come from the dataset at training time. → (model fields dict, StyleTrainConfig)."""
    data = read_recipe(path, "style classifier", ("model", "train"))
    model = dict(data.get("model", {}))
    if "labels" in model:
        raise InputError(f"style classifier recipe {path}: 'labels' come from the dataset, "
                         "remove them from the model section")
    StyleClassifierConfig.from_dict({"labels": ("a", "b"), **model})  # validate the fields
    return model, StyleTrainConfig.from_dict(data.get("train", {}))


@dataclass(frozen=True)
class EvaluatorTrainResult:
    """What a training run ended with."""

    out_dir: Path
    export_dir: Path | None
    step: int
    validity: dict | None       # test measurements once the schedule is complete
    step_time_s: float | None   # mean wall time of one optimisation step in this run
    train_seconds: float        # wall time of this call


def _run(name: str, ctx, out_dir: Path, model: torch.nn.Module, model_config: dict, cfg: EvaluatorTrainConfig,
         resume: bool, val_keys: Sequence[str]) -> loop.TrainingRun:
    optimizer = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    schedule = loop.Schedule.of(cfg)
    run = loop.TrainingRun(name, out_dir, ctx, model, [loop.Phase("train", optimizer, schedule)],
                           identity={"config": model_config}, train_config=asdict(cfg),
                           curve=lambda h, v, path: loop.plot_curve(h, v, path, name, val_keys=val_keys,
                                                                    val_ylim=(0, 1)))
    run.resume_from(run.read_checkpoint(ctx.device) if resume else None)
    return run


def _optimise(run: loop.TrainingRun, ctx, cfg: EvaluatorTrainConfig, max_steps: int | None, step_fn,
              measure: Callable[[], dict]) -> int:
    """Train to the schedule's end (or max_steps), validating with measure() on rank 0. → the step reached."""
    stop = min(cfg.steps, max_steps if max_steps is not None else cfg.steps)

    def validate(step: int) -> dict | None:
        return _validated(ctx, measure)
    run.run("train", stop, step_fn, validate)
    run.finish({"train": validate} if run.step_times else {})
    return run.steps["train"]


def _on_rank_zero_first(ctx, compute):
    """compute() on rank 0 first (it writes the run folder's cache), then on the other ranks,
    which read that cache: two processes writing one cache file raced, and a rank that failed
    left the other waiting at its next collective."""
    result = compute() if ctx.is_main else None
    ddp.barrier(ctx)
    return result if ctx.is_main else compute()


def _finish(run: loop.TrainingRun, begin: float, validity: dict, model, export_dir, what: str) -> Path | None:
    """Record the test measurements in the run's log, save, and export (rank 0, schedule done)."""
    run.extra["validity"] = validity
    run.extra["train_seconds_last_call"] = round(time.perf_counter() - begin, 1)
    run.save()
    if export_dir is None:
        return None
    exported = model.save_pretrained(export_dir)
    log.info("exported the %s to %s", what, exported)
    return exported


def _validated(ctx, measure: Callable[[], dict]) -> dict | None:
    """measure() on rank 0, the others wait; → its metrics (None elsewhere, or when empty)."""
    metrics = measure() if ctx.is_main else None
    ddp.barrier(ctx)
    if metrics:
        log.info("%s", ", ".join(f"{k} {v:.3f}" for k, v in metrics.items()))
    return metrics or None


def _setup(cfg: EvaluatorTrainConfig) -> ddp.DistContext:
    ctx = ddp.init_distributed(cfg.device)
    if cfg.batch_size % ctx.world_size:
        ddp.shutdown(ctx)
        raise InputError(f"batch_size {cfg.batch_size} is not divisible by the {ctx.world_size} processes")
    if cfg.threads:
        torch.set_num_threads(max(1, cfg.threads // ctx.world_size))
    ddp.quiet_non_main_ranks(ctx)
    ddp.seed_everything(cfg.seed, ctx.rank)
    return ctx


def _crop(rng: np.random.Generator, length: int, size: int) -> tuple[int, int]:
    """A random [start, end) of `size` frames inside `length` (the whole take when shorter)."""
    if length <= size:
        return 0, length
    start = int(rng.integers(length - size + 1))
    return start, start + size


# --- retrieval --------------------------------------------------------------------------
class RetrievalBatches:
    """Training batches of (motion crop, label paraphrase) pairs as a pure function of step.

    takes: normalised features (T_i, 263) with their label index; label_text_rows[l]: rows
    of `text_embeddings` (M, 384) holding label l's paraphrases; take_text_rows (N,): the
    row of each take's own part texts, drawn instead of a label text with probability
    cfg.part_text_share (None: never)."""

    def __init__(self, features: list[np.ndarray], labels: np.ndarray,
                 label_text_rows: list[np.ndarray], text_embeddings: np.ndarray,
                 cfg: RetrievalTrainConfig, multiple: int,
                 take_text_rows: np.ndarray | None = None):
        self.features, self.labels = features, np.asarray(labels)
        self.label_text_rows, self.text_embeddings = label_text_rows, text_embeddings
        self.take_text_rows = take_text_rows
        self.cfg, self.multiple = cfg, multiple
        counts = np.bincount(self.labels)
        weight = counts[self.labels].astype(np.float64) ** -cfg.group_balance
        self.prob = weight / weight.sum()
        self.min_frames = max(multiple, int(round(cfg.min_seconds * FPS)))
        self.max_frames = max(self.min_frames, int(round(cfg.max_seconds * FPS)))

    def batch(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """→ (x (B, T, 263), mask (B, T), sentence embeddings (B, 384), label ids (B,))."""
        rng = np.random.default_rng([self.cfg.seed, step])
        chosen = rng.choice(len(self.features), size=self.cfg.batch_size, p=self.prob)
        # One crop length per batch: padding to the longest crop of a batch of mixed lengths
        # would cost the compute of max_seconds crops on every step.
        size = int(rng.integers(self.min_frames, self.max_frames + 1))
        crops, rows = [], []
        for i in chosen:
            start, end = _crop(rng, len(self.features[i]), size)
            crops.append(self.features[i][start:end])
            options = self.label_text_rows[self.labels[i]]
            own = rng.random() < self.cfg.part_text_share
            rows.append(self.take_text_rows[i] if own and self.take_text_rows is not None
                        else options[rng.integers(len(options))])
        x, mask = pad_batch(crops, self.multiple)
        return x, mask, self.text_embeddings[rows], self.labels[chosen]


def _load_split(split: str, cache_dir, takes: dict | None):
    if takes is not None:
        return list(takes.get(split, []))
    from smoogpt.data import load_takes

    return load_takes(split, cache_dir=cache_dir)


def _normalizer(cache_dir, takes: dict | None) -> Normalizer:
    if takes is not None:
        return Normalizer.fit(np.concatenate([t.features for t in takes["train"]]))
    from smoogpt.data import load_normalizer

    return load_normalizer(cache_dir)


def open_retrieval_takes(cache_dir=None) -> dict[str, list]:
    """The open shard's labelled segments (`smoogpt.data.open_contents`, CMU and DeepMimic) as
    retrieval takes, {"train": [...], "test": [...]} by the frozen per-source split. HDM05 (CC
    BY-SA 3.0) is not in that shard; a segment of a share-alike source reaching it anyway is an
    error, so no evaluator trained here can be derived from it."""
    from smoogpt.data.open_contents import open_content_segments
    from smoogpt.data.open_sources import SHARE_ALIKE_SOURCES

    takes = {split: open_content_segments(split, shard="open", cache_dir=cache_dir) for split in ("train", "test")}
    leaked = [t.take_id for split in takes.values() for t in split if t.source in SHARE_ALIKE_SOURCES]
    if leaked:
        raise InputError(f"share-alike segments reached the open evaluator's data: {leaked[:3]}")
    return takes


def _part_texts(takes: Sequence, cache_path: Path) -> list[str]:
    """The describer's six part texts of each take (seed 0), joined by `join_part_texts`;
    cached by take id in a JSON file, since describing 2,000 takes takes minutes."""
    from smoogpt.text.describer import describe

    cache = json.loads(cache_path.read_text()) if cache_path.is_file() else {}
    missing = [t for t in takes if t.take_id not in cache]
    for take in tqdm(missing, desc="describing takes", disable=not missing):
        cache[take.take_id] = join_part_texts(describe(take.joints, seed=0, max_words=None)["parts"])
    if missing:
        cache_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache_path.with_name(cache_path.name + ".tmp")
        tmp.write_text(json.dumps(cache, indent=0) + "\n")
        tmp.replace(cache_path)
    return [cache[t.take_id] for t in takes]


def train_retrieval(config: RetrievalConfig, train_cfg: RetrievalTrainConfig,
                    out_dir: str | Path, resume: bool = True,
                    export_dir: str | Path | None = None, cache_dir: str | Path | None = None,
                    max_steps: int | None = None, takes: dict | None = None,
                    label_texts: LabelTexts | None = None, sentence_encoder=None,
                    eval_splits: Sequence[str] = ("test", "heldout_test")
                    ) -> EvaluatorTrainResult:
    """Train (or resume) the retrieval model into `out_dir`; export to `export_dir` when done.

    max_steps: stop after this step without changing the schedule (a later call resumes);
        the test measurement and export happen only once train_cfg.steps is reached.
    takes: {"train": [...], "val": [...], split: [...]} of `Take`-like objects instead of
        the built dataset (tests); the normaliser is then fitted on takes["train"].
        With train_cfg.data "open" and no takes: the open shard's segments
        (`open_retrieval_takes`, CMU + DeepMimic), cache_dir naming the open sources' cache.
    sentence_encoder: anything with .encode(list[str]) → (N, 384) and .fingerprint
        (default: a `SentenceEncoder`).
    Runs unchanged under torchrun: each process takes its share of every step's batch
    (the contrastive loss then sees that share's negatives); rank 0 writes every file."""
    licence = None
    if takes is None and train_cfg.data == "open":
        # cache_dir names the open sources' cache here (default .cache/smoogpt-open).
        takes, cache_dir, licence = open_retrieval_takes(cache_dir), None, OPEN_EVALUATOR_LICENSE
    ctx = _setup(train_cfg)
    try:
        return _train_retrieval(ctx, config, train_cfg, Path(out_dir), resume, export_dir, cache_dir, max_steps,
                                takes, label_texts, sentence_encoder, eval_splits, licence)
    finally:
        ddp.shutdown(ctx)


def _train_retrieval(ctx, config, train_cfg, out_dir, resume, export_dir, cache_dir, max_steps, takes,
                     label_texts, sentence_encoder, eval_splits, licence=None) -> EvaluatorTrainResult:
    begin = time.perf_counter()
    device = ctx.device
    label_texts = label_texts or LabelTexts()
    train_takes = _load_split("train", cache_dir, takes)
    val_takes = _load_split("val", cache_dir, takes)
    if not train_takes:
        raise InputError("no training takes for the retrieval model")
    normalizer = _normalizer(cache_dir, takes)

    label_names = sorted({(t.content, t.style) for t in train_takes})
    label_index = {name: i for i, name in enumerate(label_names)}
    label_lists = [label_texts.texts(c, s) for c, s in label_names]
    val_texts = evaluation_texts(val_takes, label_texts, train_cfg.seed)
    if ctx.is_main:
        out_dir.mkdir(parents=True, exist_ok=True)
    part_texts = (_on_rank_zero_first(ctx, lambda: _part_texts(train_takes, out_dir / PART_TEXT_CACHE_FILE))
                  if train_cfg.part_text_share > 0 else [])
    all_texts = sorted({t for texts in label_lists for t in texts} | set(val_texts)
                       | set(part_texts))
    if sentence_encoder is None:
        from smoogpt.text.grounding import SentenceEncoder

        sentence_encoder = SentenceEncoder()
    embeddings = _on_rank_zero_first(
        ctx, lambda: cached_sentence_embeddings(all_texts, sentence_encoder, out_dir / TEXT_CACHE_FILE))
    row = {t: i for i, t in enumerate(all_texts)}
    label_rows = [np.array([row[t] for t in texts]) for texts in label_lists]
    val_text_emb = embeddings[[row[t] for t in val_texts]] if val_takes else None

    model = TextMotionRetrieval(config, normalizer.mean, normalizer.std).to(device)
    model.sentence_encoder = sentence_encoder
    model.text_encoder_fingerprint = getattr(sentence_encoder, "fingerprint", None)
    model.licence = licence
    model.trained_on = training_data_record(train_takes)
    batches = RetrievalBatches(
        [normalizer.normalize(t.features).astype(np.float32) for t in train_takes],
        np.array([label_index[(t.content, t.style)] for t in train_takes]),
        label_rows, embeddings, train_cfg, model.frame_multiple,
        np.array([row[t] for t in part_texts]) if part_texts else None)
    log.info("retrieval: %d train takes, %d labels, %d texts, %d val takes; batch %d on %s",
             len(train_takes), len(label_names), len(all_texts), len(val_takes),
             train_cfg.batch_size, device)
    run = _run("retrieval", ctx, out_dir, model, config.to_dict(), train_cfg, resume,
               ("r_precision_top1", "r_precision_top3"))

    def contrastive(m, x, mask, text, groups) -> torch.Tensor:
        return info_nce(m.embed_motion(x, mask), m.embed_text(text), m.logit_scale, groups)

    net = ddp.wrap_ddp(loop.LossModule(model, contrastive), ctx)

    def step_fn(step: int):
        x, mask, text, groups = loop.rank_slice(batches.batch(step), ctx)
        return net(*(torch.from_numpy(a).to(device) for a in (x, mask, text, groups))), None

    pool = train_cfg.pool_size

    def measure() -> dict:
        if not val_takes or len({(t.content, t.style) for t in val_takes}) < pool:
            return {}
        result = retrieval_validity(model, val_takes, label_texts, train_cfg.seed, pool,
                                    text_embeddings=val_text_emb)
        return {k: result[k] for k in ("r_precision_top1", "r_precision_top3", "mm_dist")}

    step = _optimise(run, ctx, train_cfg, max_steps, step_fn, measure)
    validity, exported = None, None
    if step >= train_cfg.steps and ctx.is_main:
        validity = {}
        for split in eval_splits:
            split_takes = _load_split(split, cache_dir, takes)
            if len({(t.content, t.style) for t in split_takes}) >= pool:
                validity[split] = retrieval_validity(model, split_takes, label_texts,
                                                     train_cfg.seed, pool)
                log.info("retrieval on real %s: R-Precision top-1 %.3f, top-3 %.3f, MM-Dist %.3f",
                         split, validity[split]["r_precision_top1"],
                         validity[split]["r_precision_top3"], validity[split]["mm_dist"])
        exported = _finish(run, begin, validity, model, export_dir, "retrieval model")
    return EvaluatorTrainResult(out_dir, exported, step, validity, run.mean_step_time,
                                time.perf_counter() - begin)


# --- style classifier ---------------------------------------------------------------------
class StyleBatches:
    """Training batches of (crop, style index) as a pure function of step.

    variants[i]: the versions of take i (normalised features: the original, its mirror
    image when mirroring, their generated forms with a tokenizer); groups: lists of take indices, drawn uniformly."""

    def __init__(self, variants: list[list[np.ndarray]], targets: np.ndarray,
                 groups: list[np.ndarray], cfg: StyleTrainConfig, crop_frames: int,
                 multiple: int):
        self.variants, self.targets, self.groups = variants, np.asarray(targets), groups
        self.cfg, self.crop_frames, self.multiple = cfg, crop_frames, multiple

    def batch(self, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """→ (x (B, T, 263), mask (B, T), target indices (B,))."""
        rng = np.random.default_rng([self.cfg.seed, step])
        crops, targets = [], []
        for g in rng.integers(len(self.groups), size=self.cfg.batch_size):
            i = self.groups[g][rng.integers(len(self.groups[g]))]
            version = self.variants[i][rng.integers(len(self.variants[i]))]
            start, end = _crop(rng, len(version), self.crop_frames)
            crops.append(version[start:end])
            targets.append(self.targets[i])
        x, mask = pad_batch(crops, self.multiple)
        if self.cfg.noise_std:
            x = x + rng.normal(0.0, self.cfg.noise_std, size=x.shape).astype(np.float32)
        return x, mask, np.asarray(targets)


def _mirrored_features(features: np.ndarray, joints: np.ndarray) -> np.ndarray | None:
    """Features of the mirror image of a take (T-1, 263), None for a take too short."""
    if len(joints) < 3:
        return None
    return features_from_joints(mirror_joints(joints))


def _generated_form_tokenizer(train_cfg: StyleTrainConfig):
    if train_cfg.generated_form_tokenizer is None:
        return None
    from smoogpt.tokenizer import PartTokenizer

    folder = Path(train_cfg.generated_form_tokenizer)
    if not folder.is_dir():
        raise InputError(f"generated_form_tokenizer {folder} is not a part-tokenizer folder")
    return PartTokenizer.from_pretrained(folder).eval()


def train_style_classifier(model_fields: dict, train_cfg: StyleTrainConfig, out_dir: str | Path,
                           resume: bool = True, export_dir: str | Path | None = None,
                           cache_dir: str | Path | None = None, max_steps: int | None = None,
                           takes: Sequence | None = None) -> EvaluatorTrainResult:
    """Train (or resume) the style classifier into `out_dir`; export to `export_dir` when done.

    model_fields: StyleClassifierConfig fields except `labels` (the union of the takes'
        styles). takes: every take (all splits, `Take`-like) instead of the built dataset
        (tests); the normaliser is then fitted on the classifier-train takes.
    The classifier-test measurement, its confusion matrix (`confusion.png`) and the export
    happen once train_cfg.steps is reached. Runs unchanged under torchrun (each process
    takes its share of every step's batch; rank 0 writes every file)."""
    ctx = _setup(train_cfg)
    try:
        return _train_style_classifier(ctx, model_fields, train_cfg, Path(out_dir), resume, export_dir,
                                       cache_dir, max_steps, takes)
    finally:
        ddp.shutdown(ctx)


def _train_style_classifier(ctx, model_fields, train_cfg, out_dir, resume, export_dir, cache_dir, max_steps,
                            takes) -> EvaluatorTrainResult:
    begin = time.perf_counter()
    device = ctx.device
    if takes is None:
        from smoogpt.data import load_normalizer, load_takes

        takes = load_takes(cache_dir=cache_dir)
        normalizer = load_normalizer(cache_dir)
    else:
        normalizer = None
    takes = list(takes)
    if train_cfg.seen_styles_only:
        from smoogpt.data import HELDOUT_STYLES

        takes = [t for t in takes if t.style not in HELDOUT_STYLES]
    split = classifier_split(takes)
    if not split["train"]:
        raise InputError("no training takes for the style classifier")
    if normalizer is None:
        normalizer = Normalizer.fit(np.concatenate([t.features for t in split["train"]]))
    config = StyleClassifierConfig(labels=style_labels(takes), **model_fields)
    label_index = {name: i for i, name in enumerate(config.labels)}

    model = StyleClassifier(config, normalizer.mean, normalizer.std).to(device)
    tokenizer = _generated_form_tokenizer(train_cfg)
    variants = []
    augmented = train_cfg.mirror or tokenizer is not None
    for take in tqdm(split["train"], desc="style classifier data", disable=not augmented):
        versions = [take.features]
        if train_cfg.mirror:
            mirrored = _mirrored_features(take.features, take.joints)
            if mirrored is not None:
                versions.append(mirrored)
        if tokenizer is not None:
            versions += [tokenizer.reconstruct_as_generated(v) for v in versions if len(v) >= 2]
        variants.append([normalizer.normalize(v).astype(np.float32) for v in versions])
    group_of: dict[tuple[int, str], list[int]] = {}
    for i, take in enumerate(split["train"]):
        group_of.setdefault((take.dataset, take.style), []).append(i)
    groups = [np.array(group_of[k]) for k in sorted(group_of)]
    batches = StyleBatches(variants, np.array([label_index[t.style] for t in split["train"]]),
                           groups, train_cfg, config.crop_frames, model.frame_multiple)
    log.info("style classifier: %d labels, %d (dataset, style) groups, %d train / %d val / "
             "%d test takes; batch %d on %s", len(config.labels), len(groups),
             len(split["train"]), len(split["val"]), len(split["test"]), train_cfg.batch_size,
             device)
    run = _run("style classifier", ctx, out_dir, model, config.to_dict(), train_cfg, resume,
               ("val_accuracy",))

    def classification(m, x, mask, target) -> torch.Tensor:
        return F.cross_entropy(m(x, mask), target, label_smoothing=train_cfg.label_smoothing)

    net = ddp.wrap_ddp(loop.LossModule(model, classification), ctx)

    def step_fn(step: int):
        x, mask, target = loop.rank_slice(batches.batch(step), ctx)
        return net(*(torch.from_numpy(a).to(device) for a in (x, mask, target))), None

    def measure() -> dict:
        if not split["val"]:
            return {}
        return {"val_accuracy": classifier_validity(model, split["val"])["accuracy"]}

    step = _optimise(run, ctx, train_cfg, max_steps, step_fn, measure)
    validity, exported = None, None
    if step >= train_cfg.steps and ctx.is_main:
        validity = classifier_validity(model, split["test"]) if split["test"] else {}
        if validity and tokenizer is not None:
            validity["generated_form"] = generated_form_validity(model, split["test"], tokenizer)
            log.info("... on the same takes through the tokenizer as generated: accuracy %.3f (locomotion %s)",
                     validity["generated_form"]["accuracy"], validity["generated_form"].get("accuracy_locomotion"))
        if validity:
            log.info("style classifier on real classifier-test takes: accuracy %.3f "
                     "(Bandai-1 %s, Bandai-2 %s)", validity["accuracy"],
                     validity.get("accuracy_dataset_1"), validity.get("accuracy_dataset_2"))
            plot_confusion(np.array(validity["confusion"]), config.labels,
                           out_dir / CONFUSION_FILE)
        exported = _finish(run, begin, validity, model, export_dir, "style classifier")
    return EvaluatorTrainResult(out_dir, exported, step, validity, run.mean_step_time,
                                time.perf_counter() - begin)
