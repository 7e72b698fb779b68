"""The whole evaluation: every method on every protocol, scored by the shipped evaluators,
written as the paper's three tables (JSON, markdown, bar charts) with a discussion.

    results = run_benchmark(pipeline, retrieval, classifier, load_takes(), FULL_CONFIG)
    results["rows"]        # [{"method", "protocol", "sra_l", "sra_l_ci", ..., "n"}, ...]
    write_outputs(results, json_path="docs/results.json", markdown_path="docs/results.md")

What runs (`python -m smoogpt bench all` is this module behind a command line):
- Prompts: `smoogpt.eval.protocols` (text-seen, text-heldout, motion-seen, motion-heldout),
  `per_seed` labels per protocol and seed, over `seeds`.
- Methods (`smoogpt.eval.methods`): smoogpt, smoogpt-no-diffusion (only when a diffusion
  head is loaded: otherwise smoogpt already runs without one and the row would repeat it),
  smoogpt-no-compose, global-text and retrieval (text protocols only: neither can read a
  style motion), smoogpt-no-pretrain (the smoogpt chain on a second language model trained
  without the pre-training stage, when one is given), and `real`: the prompt's real take.
  A row that cannot be measured is listed under `missing` with the reason, never faked.
- Reasoning shared between methods: the methods call the same deterministic reason and
  compose steps on the same inputs (smoogpt and smoogpt-no-compose reason about the same
  content text), so `with_shared_reasoning` answers a repeated call from memory; outputs
  are unchanged, and the per-stage latency is measured separately on uncached calls.
- Scores per seed (then mean and 95 % Student-t interval over seeds,
  `metrics.mean_confidence_interval`):
  SRA and SRA-L from the style classifier's prediction against the prompt's style label,
  where the label pairs the two datasets name differently for one style (old/elderly,
  tired/exhausted, masculinity/masculine: `STYLE_FAMILIES`) count as the same style
  (`sra_strict`, `sra_l_strict` keep them apart); SRA-L over locomotion contents only.
  MM-Dist, CLIP score and R-Precision from the retrieval evaluator: a clip against the
  label text of its prompt ("{content alias} {style phrase}", `LabelTexts.canonical`);
  R-Precision ranks it among `pool_size - 1` distractor texts of other labels drawn from
  the texts of every (content, style) label of the dataset (`r_precision_against_bank`),
  because one row holds fewer labels than a pool. FS-Ratio and jerk per clip on joints,
  averaged over the clips.
- Evaluator validity: the numbers of `bench evaluators` (R-Precision of real `test` takes
  against their own texts, style accuracy on the classifier's test takes).

Seeds: decoding is greedy, so a seed draws a prompt set (see `smoogpt.eval.protocols`):
the interval says how much a row moves with the labels, phrasings and takes drawn.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import json
import logging
import math
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from tqdm import tqdm

from smoogpt.errors import InputError
from smoogpt.eval import metrics
from smoogpt.eval.methods import global_sentence, run_method
from smoogpt.eval.protocols import PROTOCOLS, Prompt, build_prompts, centre_crop

log = logging.getLogger(__name__)

METHODS = ("real", "smoogpt", "smoogpt-no-style-prior", "smoogpt-lm", "global-text", "retrieval",
           "smoogpt-no-pretrain", "smoogpt-no-diffusion", "smoogpt-no-compose")
TEXT_ONLY_METHODS = ("global-text", "retrieval")
# metric key → (column title, higher is better)
METRICS = {
    "sra_l": ("SRA-L", True),
    "sra": ("SRA", True),
    "mm_dist": ("MM Dist", False),
    "r_precision_top3": ("R-P top-3", True),
    "r_precision_top1": ("R-P top-1", True),
    "clip_score": ("CLIP-score", True),
    "fs_ratio": ("FS-Ratio", False),
    "jerk": ("jerk (m/s³)", False),
    "sra_strict": ("SRA (strict labels)", True),
    "sra_l_strict": ("SRA-L (strict labels)", True),
}
TABLE_METRICS = ("sra_l", "sra", "mm_dist", "r_precision_top3", "clip_score", "fs_ratio")
# Labels the two datasets give one style, performed separately: counted as one for SRA.
STYLE_FAMILIES = {"elderly": "old", "exhausted": "tired", "masculine": "masculinity"}
# Issue targets for the central claim (held-out styles, text-guided).
SRA_L_RATIO_TARGET = 1.3
FS_RATIO_TO_REAL_TARGET = 1.2


@dataclass(frozen=True)
class Table:
    name: str
    title: str
    protocols: tuple[str, ...]
    methods: tuple[str, ...]
    about: str


TABLES = (
    Table("text", "Table 1: text-guided stylization", ("text-seen", "text-heldout"),
          ("real", "smoogpt", "global-text", "retrieval"),
          "Content sentence + style name. global-text is the paper's \"ChatGPT + text-to-motion\" "
          "row (one merged sentence, every part text masked); retrieval returns the nearest "
          "training take; real is a real take of the requested content and style."),
    Table("motion", "Table 2: motion-guided stylization", ("motion-seen", "motion-heldout"),
          ("real", "smoogpt"),
          "Content sentence + a reference take of the style (another content where one exists). "
          "motion-heldout is zero-shot: no generator saw those styles."),
    Table("ablations", "Table 3: ablations", PROTOCOLS,
          ("smoogpt", "smoogpt-no-pretrain", "smoogpt-no-diffusion", "smoogpt-no-compose",
           "global-text"),
          "w/o pre-training (stage 2 only), w/o diffusion head, w/o composition (content and "
          "style part texts concatenated), and global-text, which is also the paper's "
          "\"w/o body-part space\"."),
)


@dataclass(frozen=True)
class BenchConfig:
    """Sizes of one benchmark run."""

    per_seed: int                        # labels per protocol and seed
    seeds: tuple[int, ...] = (0, 1, 2)
    latency_prompts: int = 4             # uncached stylize calls per style kind for latency
    pool_size: int = 32                  # R-Precision pool (own text + distractors)
    min_seconds: float = 2.0
    max_seconds: float = 6.0
    reference_seconds: float = 6.0       # longest reference style clip (its middle is kept)

    def __post_init__(self) -> None:
        if self.per_seed <= 0 or self.latency_prompts < 0 or self.pool_size < 2:
            raise InputError("bench config needs per_seed > 0, latency_prompts >= 0, pool_size >= 2")
        if len(self.seeds) < 1 or len(set(self.seeds)) != len(self.seeds):
            raise InputError(f"bench config needs distinct seeds, got {self.seeds}")


# Sized for this machine (2 CPU cores). An untrained LM of the shipped size, which writes
# every part text to its 48-piece cap (the worst case), took 8-10 s per smoogpt clip with a
# style text (reason 3 s, compose 3-5 s, tokens 1.5-2.5 s) and 1.2 s per global-text clip
# here, with another training run on the other core; one label costs about 12 s on a text
# protocol (smoogpt, no-compose, global-text, retrieval) and 10 s on a motion protocol,
# +1.5 s per clip with a diffusion head (the no-diffusion row). Quick: 4 protocols × 3
# labels × 3 seeds, at worst about 8-9 minutes with loading and latency; full: 20 labels
# (60 clips per row), at worst about 50 minutes. A trained model writes shorter texts.
QUICK_CONFIG = BenchConfig(per_seed=3, latency_prompts=1)
FULL_CONFIG = BenchConfig(per_seed=20, latency_prompts=5)


@dataclass
class Clip:
    """One answer of one method to one prompt (features None when the method failed)."""

    prompt: Prompt
    method: str
    position: int                        # the prompt's index in its (protocol, seed) set
    features: np.ndarray | None
    joints: np.ndarray | None
    seconds: float                       # wall time of the call (shared reasoning reused)
    error: str | None = None
    note: str | None = None              # e.g. what the retrieval baseline returned


# --- shared reasoning -----------------------------------------------------------------------
def _cache_key(value):
    if isinstance(value, np.ndarray):
        data = np.ascontiguousarray(value)
        return ("array", data.shape, str(data.dtype), hashlib.sha1(data.tobytes()).hexdigest())
    if isinstance(value, dict):
        return ("dict", tuple(sorted((str(k), _cache_key(v)) for k, v in value.items())))
    if isinstance(value, (list, tuple)):
        return ("seq", tuple(_cache_key(v) for v in value))
    if isinstance(value, Path):
        return ("path", str(value))
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    raise TypeError(f"no cache key for {type(value).__name__}")


def _memoized(function):
    memory: dict = {}

    @functools.wraps(function)
    def call(*args, **kwargs):
        try:
            key = _cache_key((args, kwargs))
        except TypeError:            # an argument we cannot fingerprint: no sharing
            return function(*args, **kwargs)
        if key not in memory:
            memory[key] = function(*args, **kwargs)
        found = memory[key]
        return dict(found) if isinstance(found, dict) else found
    return call


def with_shared_reasoning(pipeline):
    """A shallow copy of `pipeline` whose reason, reason_style, reason_content and compose
    answer a call with the same arguments (seed included) from memory. They are pure
    functions of their arguments (seeded decoding), so outputs are unchanged; the original
    pipeline is not touched."""
    shared = copy.copy(pipeline)
    for name in ("reason", "reason_style", "reason_content", "compose"):
        setattr(shared, name, _memoized(getattr(shared, name)))
    return shared


# --- scoring --------------------------------------------------------------------------------
def style_family(label: str) -> str:
    """The style a label names, merging the datasets' two names for one style ("elderly" →
    "old"); other labels unchanged."""
    return STYLE_FAMILIES.get(label, label)


def r_precision_against_bank(motion_emb: np.ndarray, own_index: Sequence[int], bank_emb: np.ndarray,
                             top_k: Sequence[int] = (1, 3), pool_size: int = 32, seed: int = 0,
                             draw_keys: Sequence[int] | None = None) -> dict[int, float]:
    """R-Precision (HumanML3D protocol, as `metrics.r_precision`) with distractors drawn from
    a bank of texts, one per label: motion i is ranked by Euclidean distance against its own
    text bank_emb[own_index[i]] and `pool_size - 1` other bank texts (distinct labels).

    motion_emb (N, D), own_index (N,), bank_emb (L, D), L >= pool_size. draw_keys (N,): the
    distractor draw of motion i is a pure function of (seed, draw_keys[i]) (default i), so
    two methods answering the same prompts face the same pools. → {k: fraction}."""
    motion_emb = np.asarray(motion_emb, dtype=np.float64)
    bank_emb = np.asarray(bank_emb, dtype=np.float64)
    own_index = np.asarray(own_index, dtype=np.int64)
    if motion_emb.ndim != 2 or bank_emb.ndim != 2 or motion_emb.shape[1] != bank_emb.shape[1]:
        raise ValueError(f"expected (N, D) motions and (L, D) bank, got {motion_emb.shape}, {bank_emb.shape}")
    if len(own_index) != len(motion_emb) or not len(motion_emb):
        raise ValueError("need one own-text index per motion, and at least one motion")
    if len(bank_emb) < pool_size:
        raise ValueError(f"pools of {pool_size} need a bank of at least {pool_size} texts, got {len(bank_emb)}")
    ks = sorted({int(k) for k in top_k})
    if not ks or ks[0] < 1 or ks[-1] > pool_size:
        raise ValueError(f"top_k must lie in 1..{pool_size}, got {tuple(top_k)}")
    keys = np.arange(len(motion_emb)) if draw_keys is None else np.asarray(draw_keys, dtype=np.int64)
    hits = np.zeros(len(ks))
    for i, own in enumerate(own_index):
        rng = np.random.default_rng([int(seed), int(keys[i])])
        others = np.delete(np.arange(len(bank_emb)), own)
        chosen = rng.choice(others, size=pool_size - 1, replace=False)
        d_own = np.linalg.norm(motion_emb[i] - bank_emb[own])
        d_other = np.linalg.norm(bank_emb[chosen] - motion_emb[i], axis=1)
        rank = int((d_other < d_own).sum())
        hits += np.array([rank < k for k in ks])
    return {k: float(h / len(motion_emb)) for k, h in zip(ks, hits)}


class Scorer:
    """The shipped evaluators behind one call per set of clips."""

    def __init__(self, retrieval, classifier, labels: Sequence[tuple[str, str]], pool_size: int = 32):
        from smoogpt.eval.retrieval import LabelTexts

        self.retrieval, self.classifier = retrieval, classifier
        self.label_texts = LabelTexts()
        self.bank_labels = sorted(set(labels))
        self.bank_index = {label: i for i, label in enumerate(self.bank_labels)}
        self.bank_texts = [self.label_texts.canonical(c, s) for c, s in self.bank_labels]
        self.bank = retrieval.encode_text(self.bank_texts)
        self.pool_size = min(pool_size, len(self.bank_labels))

    def score(self, clips: Sequence[Clip], seed: int) -> dict[str, float | None]:
        """Metrics of one seed's clips (all answering prompts of one protocol)."""
        prompts = [c.prompt for c in clips]
        emb = self.retrieval.encode_motion([c.features for c in clips])
        own = np.asarray([self.bank_index[p.label] for p in prompts])
        top = r_precision_against_bank(emb, own, self.bank, (1, 3), self.pool_size, seed,
                                       draw_keys=[c.position for c in clips])
        predicted, _ = self.classifier.predict([c.features for c in clips])
        targets = [p.style for p in prompts]
        contents = [p.content for p in prompts]
        out: dict[str, float | None] = {
            "sra": metrics.style_recognition_accuracy([style_family(x) for x in predicted],
                                                      [style_family(x) for x in targets]),
            "sra_strict": metrics.style_recognition_accuracy(predicted, targets),
            "mm_dist": metrics.mm_dist(emb, self.bank[own]),
            "clip_score": metrics.clip_score(emb, self.bank[own]),
            "r_precision_top1": top[1], "r_precision_top3": top[3],
            "fs_ratio": float(np.mean([metrics.fs_ratio(c.joints) for c in clips])),
            "jerk": float(np.mean([metrics.jerk(c.joints) for c in clips if len(c.joints) >= 4] or [np.nan])),
        }
        try:
            out["sra_l"] = metrics.sra_locomotion([style_family(x) for x in predicted],
                                                  [style_family(x) for x in targets], contents)
            out["sra_l_strict"] = metrics.sra_locomotion(predicted, targets, contents)
        except ValueError:   # no locomotion prompt in this set
            out["sra_l"] = out["sra_l_strict"] = None
        out["predicted"] = predicted
        return out


# --- running --------------------------------------------------------------------------------
def _reference_motion(prompt: Prompt, takes_by_id: dict, seconds: float) -> np.ndarray:
    return centre_crop(takes_by_id[prompt.reference_take_id].features, seconds)


def _method_plan(pipeline, no_pretrain_pipeline) -> tuple[list[str], list[dict]]:
    """The methods to run and the rows that cannot be (with why)."""
    run, missing = ["smoogpt"], []
    if getattr(pipeline, "retriever", None) is not None:
        run += ["smoogpt-no-style-prior", "smoogpt-lm"]
    else:
        missing += [{"method": m, "protocols": list(PROTOCOLS),
                     "reason": "no part-motion memory is loaded (assets/memory): the smoogpt row already "
                               "runs the language model"} for m in ("smoogpt-no-style-prior", "smoogpt-lm")]
    if getattr(pipeline, "diffusion", None) is not None:
        run.append("smoogpt-no-diffusion")
    else:
        missing.append({"method": "smoogpt-no-diffusion", "protocols": list(PROTOCOLS),
                        "reason": "no diffusion head is loaded (assets/diffusion): the smoogpt row "
                                  "already runs without one, so this row would repeat it"})
    run += ["smoogpt-no-compose", "global-text", "retrieval"]
    if no_pretrain_pipeline is not None:
        run.append("smoogpt-no-pretrain")
    else:
        missing.append({"method": "smoogpt-no-pretrain", "protocols": list(PROTOCOLS),
                        "reason": "needs a language model trained with stage 2 only (no "
                                  "pre-training), which has not been trained; pass it with "
                                  "--no-pretrain-lm DIR"})
    for method in TEXT_ONLY_METHODS:
        missing.append({"method": method, "protocols": [p for p in PROTOCOLS if p.startswith("motion")],
                        "reason": "text-only baseline: it cannot read a style motion"})
    return run, missing


def _run_clip(method: str, prompt: Prompt, position: int, pipelines: dict, takes_by_id: dict,
              baseline, reference_seconds: float) -> Clip:
    if method == "real":
        take = takes_by_id[prompt.real_take_id]
        return Clip(prompt, method, position, take.features, take.joints, 0.0)
    style_motion = (_reference_motion(prompt, takes_by_id, reference_seconds)
                    if prompt.guidance == "motion" else None)
    pipeline = pipelines["no-pretrain" if method == "smoogpt-no-pretrain" else "main"]
    name = "smoogpt" if method == "smoogpt-no-pretrain" else method
    start = time.perf_counter()
    try:
        result = run_method(name, pipeline, content=prompt.content_text, style=prompt.style_text,
                            style_motion=style_motion, seconds=prompt.seconds, seed=prompt.seed)
    except InputError as error:      # e.g. a model answer that does not parse: counted, not hidden
        log.warning("%s on %s %s/%s failed: %s", method, prompt.protocol, prompt.content, prompt.style, error)
        return Clip(prompt, method, position, None, None, time.perf_counter() - start, str(error))
    seconds = time.perf_counter() - start
    note = None
    if method == "retrieval":
        found = baseline.retrieve(result.global_text, prompt.seed)
        note = "/".join(found.label)
    return Clip(prompt, method, position, result.features, result.joints, seconds, None, note)


def _summary(values: Sequence) -> tuple[float | None, float | None]:
    kept = [float(v) for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if not kept:
        return None, None
    mean, half = metrics.mean_confidence_interval(kept)
    return mean, (None if math.isnan(half) else half)


def _row(method: str, protocol: str, clips: Sequence[Clip], scorer: Scorer, seeds: Sequence[int],
         per_seed: int) -> dict | None:
    good = [c for c in clips if c.error is None]
    if not good:
        return None
    per_seed_metrics: dict[str, list] = {k: [] for k in METRICS}
    seeds_scored, predicted = [], Counter()
    for seed in seeds:
        these = [c for c in good if c.prompt.seed == seed]
        if not these:
            continue
        scores = scorer.score(these, seed)
        seeds_scored.append(seed)
        for key in METRICS:
            per_seed_metrics[key].append(scores[key])
        predicted.update(f"{c.prompt.style}->{p}" for c, p in zip(these, scores["predicted"]))
    row: dict = {"method": method, "protocol": protocol}
    for key in METRICS:
        row[key], row[f"{key}_ci"] = _summary(per_seed_metrics[key])
    row.update({
        "n": len(good), "n_per_seed": per_seed, "n_locomotion": sum(c.prompt.locomotion for c in good),
        "seeds": seeds_scored, "failed": len(clips) - len(good),
        "per_seed": {k: [None if v is None or math.isnan(v) else v for v in values]
                     for k, values in per_seed_metrics.items()},
        "seconds_per_clip": (round(float(np.mean([c.seconds for c in good])), 3) if method != "real" else None),
        "predicted_styles": dict(sorted(predicted.items())),
    })
    if protocol.endswith("heldout"):   # the "SRA on held-out styles" column, by name
        row["sra_heldout"], row["sra_heldout_ci"] = row["sra"], row["sra_ci"]
    errors = sorted({c.error for c in clips if c.error})
    if errors:
        row["errors"] = errors[:5]
    notes = Counter(f"{c.prompt.style}->{c.note}" for c in good if c.note)
    if notes:
        row["retrieved"] = dict(sorted(notes.items()))
    return row


def evaluator_validity(retrieval, classifier, takes: Sequence, seed: int = 0, pool_size: int = 32) -> dict:
    """`bench evaluators`' headline numbers on the given takes: retrieval R-Precision of real
    `test` (and `heldout_test`) takes against their own texts, style accuracy on the
    classifier's test takes (`classifier_split`), overall and per dataset."""
    from smoogpt.eval.retrieval import LabelTexts, retrieval_validity
    from smoogpt.eval.style_classifier import classifier_split, classifier_validity

    label_texts = LabelTexts()
    out: dict = {}
    for split, key in (("test", "real"), ("heldout_test", "heldout_real")):
        chosen = [t for t in takes if t.split == split]
        pool = min(pool_size, len({(t.content, t.style) for t in chosen}))
        if len(chosen) and pool >= 2:
            found = retrieval_validity(retrieval, chosen, label_texts, seed, pool)
            out[f"retrieval_r_precision_top1_{key}"] = found["r_precision_top1"]
            out[f"retrieval_r_precision_top3_{key}"] = found["r_precision_top3"]
            out[f"retrieval_style_top1_within_content_{key}"] = found["style_top1_within_content"]
            out[f"retrieval_{split}_takes"] = found["takes"]
            out[f"retrieval_{split}_pool"] = pool
    test = classifier_split(takes)["test"]
    if test:
        found = classifier_validity(classifier, test)
        out["style_accuracy_real"] = {"all": found["accuracy"], **{
            f"dataset_{d}": found[f"accuracy_dataset_{d}"] for d in (1, 2) if f"accuracy_dataset_{d}" in found}}
        out["style_accuracy_heldout_styles_real"] = found.get("accuracy_heldout_styles")
        out["style_classifier_test_takes"] = found["takes"]
    return out


def measure_latency(pipeline, baseline, prompts: dict[str, list[Prompt]], takes_by_id: dict,
                    count: int, reference_seconds: float = 6.0) -> dict:
    """Per-stage seconds of uncached calls: `count` text-seen prompts through the full chain
    with a style text, `count` motion-seen prompts with a reference motion, and the same
    text prompts through global-text and retrieval. A call that fails (InputError) is
    counted under "failed", not timed. → {"stages": {call: {stage: {"mean", "median"}}},
    "clips": {call: n timed}, "failed": {call: n}, "clip_seconds": mean motion length}."""
    out: dict = {"clips": {}, "failed": {}, "stages": {}}
    kinds = {"text style": prompts["text-seen"][:count], "motion style": prompts["motion-seen"][:count]}
    calls = {}
    for kind, chosen in kinds.items():
        calls[kind] = [(p, functools.partial(
            pipeline.stylize, content=p.content_text, seconds=p.seconds, seed=p.seed,
            **({"style": p.style_text} if p.guidance == "text"
               else {"style_motion": _reference_motion(p, takes_by_id, reference_seconds)})))
            for p in chosen]
    calls["global-text"] = [(p, functools.partial(
        pipeline.generate, None, seconds=p.seconds, seed=p.seed, use_diffusion=False,
        global_text=global_sentence(p.content_text, p.style_text))) for p in kinds["text style"]]
    calls["retrieval"] = [(p, functools.partial(
        baseline, pipeline, p.content_text, p.style_text, None, p.seconds, p.seed)) for p in kinds["text style"]]
    lengths = []
    for kind, chosen in calls.items():
        stages: dict[str, list[float]] = {}
        failed = 0
        for prompt, call in chosen:
            start = time.perf_counter()
            try:
                result = call()
            except InputError as error:
                log.warning("latency: %s on %s/%s failed: %s", kind, prompt.content, prompt.style, error)
                failed += 1
                continue
            total = time.perf_counter() - start
            timings = dict(getattr(result, "timings", {}) or {})
            if kind in ("global-text", "retrieval"):
                timings = {**timings, "total": round(total, 4)}
            lengths.append(prompt.seconds)
            for stage, seconds in timings.items():
                stages.setdefault(stage, []).append(float(seconds))
        out["clips"][kind] = len(chosen) - failed
        out["failed"][kind] = failed
        if stages:
            out["stages"][kind] = {s: {"mean": round(float(np.mean(v)), 4), "median": round(float(np.median(v)), 4)}
                                   for s, v in stages.items()}
    out["clip_seconds"] = round(float(np.mean(lengths)), 2) if lengths else None
    return out


def _paired(rows: dict, protocol: str, method: str, other: str, key: str) -> dict | None:
    a, b = rows.get((method, protocol)), rows.get((other, protocol))
    if a is None or b is None or a.get(key) is None or b.get(key) is None:
        return None
    by_seed_a = dict(zip(a["seeds"], a["per_seed"][key]))
    by_seed_b = dict(zip(b["seeds"], b["per_seed"][key]))
    diffs = [by_seed_a[s] - by_seed_b[s] for s in a["seeds"]
             if s in by_seed_b and by_seed_a[s] is not None and by_seed_b[s] is not None]
    if not diffs:
        return None
    mean, half = _summary(diffs)
    higher = METRICS[key][1]
    if half is None:
        verdict = "one seed"
    elif abs(mean) <= half:
        verdict = "tie"
    else:
        verdict = "better" if (mean > 0) == higher else "worse"
    return {"protocol": protocol, "method": method, "baseline": other, "metric": key,
            "difference": mean, "ci": half, "value": a[key], "baseline_value": b[key],
            "ratio": (a[key] / b[key]) if b[key] else None, "verdict": verdict}


def comparisons(rows: Sequence[dict]) -> list[dict]:
    """smoogpt against every other row of the same protocol, per metric, paired by seed:
    difference of the per-seed values, its 95 % interval, and a verdict (better / worse when
    the interval excludes 0, else tie)."""
    by_key = {(r["method"], r["protocol"]): r for r in rows}
    out = []
    for protocol in PROTOCOLS:
        for other in METHODS:
            if other == "smoogpt":
                continue
            for key in TABLE_METRICS:
                found = _paired(by_key, protocol, "smoogpt", other, key)
                if found:
                    out.append(found)
    return out


def check_targets(rows: Sequence[dict], evaluators: dict) -> list[dict]:
    """The issue's targets, each {"name", "value", "threshold", "met"} (met None when the
    rows needed are missing)."""
    by_key = {(r["method"], r["protocol"]): r for r in rows}

    def value(method, protocol, key):
        row = by_key.get((method, protocol))
        return None if row is None else row.get(key)

    out = []
    ours, base = value("smoogpt", "text-heldout", "sra_l"), value("global-text", "text-heldout", "sra_l")
    target = {"name": "text-heldout SRA-L of smoogpt / global-text", "value": None,
              "threshold": f">= {SRA_L_RATIO_TARGET}", "met": None}
    if ours is None or base is None:
        target["note"] = "rows missing"
    elif base > 0:
        target["value"] = ours / base
        target["met"] = bool(ours / base >= SRA_L_RATIO_TARGET)
    elif ours > 0:
        target.update(value=math.inf, met=True, note="the baseline's SRA-L is 0")
    else:
        target.update(met=False, note="both SRA-L are 0: the ratio is undefined and there is no gain")
    out.append(target)
    ours, base = value("smoogpt", "text-heldout", "r_precision_top3"), value("global-text", "text-heldout", "r_precision_top3")
    out.append({"name": "text-heldout R-P top-3 of smoogpt minus global-text",
                "value": None if ours is None or base is None else ours - base, "threshold": ">= 0",
                "met": None if ours is None or base is None else bool(ours >= base)})
    ours, real = value("smoogpt", "text-heldout", "fs_ratio"), value("real", "text-heldout", "fs_ratio")
    fs_ratio = None if ours is None or not real else ours / real
    out.append({"name": "text-heldout FS-Ratio of smoogpt / real", "value": fs_ratio,
                "threshold": f"<= {FS_RATIO_TO_REAL_TARGET}",
                "met": None if fs_ratio is None else bool(fs_ratio <= FS_RATIO_TO_REAL_TARGET)})
    rp = evaluators.get("retrieval_r_precision_top3_real")
    out.append({"name": "evaluator: retrieval R-P top-3 on real test takes", "value": rp,
                "threshold": ">= 0.80", "met": None if rp is None else bool(rp >= 0.80)})
    acc = evaluators.get("style_accuracy_real", {})
    for dataset, threshold in (("dataset_2", 0.90), ("dataset_1", 0.60)):
        v = acc.get(dataset)
        out.append({"name": f"evaluator: style accuracy on real test takes, Bandai-{dataset[-1]}",
                    "value": v, "threshold": f">= {threshold:.2f}", "met": None if v is None else bool(v >= threshold)})
    return out


def run_benchmark(pipeline, retrieval, classifier, takes: Sequence, config: BenchConfig = FULL_CONFIG,
                  no_pretrain_pipeline=None, encoder=None, baseline=None, quick: bool = False,
                  progress: bool = True, embedding_cache: str | Path | None = None) -> dict:
    """Every method × protocol, scored; → the JSON-able results (see the module doc).

    takes: every real take (all splits: prompts and real rows from `test`/`heldout_test`,
        the retrieval baseline's index from `train`, evaluator validity on its test takes).
    no_pretrain_pipeline: a pipeline whose LM was trained without pre-training (None: row missing).
    encoder: the sentence encoder for the retrieval baseline (default: the frozen one);
        baseline: a ready RetrievalBaseline instead."""
    from smoogpt.eval.baselines import RetrievalBaseline, using_baseline

    started = time.perf_counter()
    takes = list(takes)
    takes_by_id = {t.take_id: t for t in takes}
    prompts = build_prompts(takes, config.per_seed, config.seeds, min_seconds=config.min_seconds,
                            max_seconds=config.max_seconds)
    if baseline is None:
        baseline = RetrievalBaseline([t for t in takes if t.split == "train"], encoder=encoder,
                                     embedding_cache=embedding_cache)
    planned, missing = _method_plan(pipeline, no_pretrain_pipeline)
    pipelines = {"main": with_shared_reasoning(pipeline)}
    if no_pretrain_pipeline is not None:
        pipelines["no-pretrain"] = with_shared_reasoning(no_pretrain_pipeline)
    jobs = []
    for protocol in PROTOCOLS:
        positions: dict[int, int] = {}
        for prompt in prompts[protocol]:
            position = positions.get(prompt.seed, 0)
            positions[prompt.seed] = position + 1
            for method in ["real", *planned]:
                if prompt.guidance == "motion" and method in TEXT_ONLY_METHODS:
                    continue
                jobs.append((method, prompt, position))
    clips: dict[tuple[str, str], list[Clip]] = {}
    with using_baseline(baseline):
        bar = tqdm(jobs, desc="bench all", unit="clip", disable=not progress)
        for method, prompt, position in bar:
            bar.set_postfix_str(f"{prompt.protocol} {method}", refresh=False)
            clips.setdefault((method, prompt.protocol), []).append(
                _run_clip(method, prompt, position, pipelines, takes_by_id, baseline,
                          config.reference_seconds))
        generation_seconds = time.perf_counter() - started
        latency = measure_latency(pipeline, baseline, prompts, takes_by_id, config.latency_prompts,
                                  config.reference_seconds)

    scorer = Scorer(retrieval, classifier, [(t.content, t.style) for t in takes], config.pool_size)
    rows = []
    for method in METHODS:
        for protocol in PROTOCOLS:
            if (method, protocol) not in clips:
                continue
            row = _row(method, protocol, clips[(method, protocol)], scorer, config.seeds, config.per_seed)
            if row is None:
                first = clips[(method, protocol)][0].error
                missing.append({"method": method, "protocols": [protocol],
                                "reason": f"every clip failed (first error: {first})"})
            else:
                rows.append(row)
    evaluators = evaluator_validity(retrieval, classifier, takes, seed=0, pool_size=config.pool_size)
    return {
        "quick": bool(quick),
        "config": asdict(config),
        "rows": rows,
        "missing": missing,
        "evaluators": evaluators,
        "comparisons": comparisons(rows),
        "targets": check_targets(rows, evaluators),
        "latency": latency,
        "scoring": {"r_precision_pool": scorer.pool_size, "label_bank": len(scorer.bank_labels),
                    "style_families": dict(STYLE_FAMILIES),
                    "fs_thresholds": {"height_m": metrics.FS_HEIGHT_THRESHOLD_M,
                                      "speed_mps": metrics.FS_SPEED_THRESHOLD_MPS,
                                      "window": metrics.FS_AVERAGE_WINDOW}},
        "diffusion_head": getattr(pipeline, "diffusion", None) is not None,
        "prompts": {p: [x.to_json() for x in prompts[p]] for p in PROTOCOLS},
        "generation_seconds": round(generation_seconds, 1),
        "wall_seconds": round(time.perf_counter() - started, 1),
    }


# --- writing --------------------------------------------------------------------------------
def _fmt(value, ci=None, digits: int = 3) -> str:
    if value is None:
        return "–"
    text = f"{value:.{digits}f}"
    if ci is not None:
        text += f" ± {ci:.{digits}f}"
    return text


def _rows_of(results: dict, table: Table) -> list[dict]:
    by_key = {(r["method"], r["protocol"]): r for r in results["rows"]}
    return [by_key[(m, p)] for p in table.protocols for m in table.methods if (m, p) in by_key]


def _missing_of(results: dict, table: Table) -> list[str]:
    lines = []
    for item in results["missing"]:
        protocols = [p for p in item["protocols"] if p in table.protocols]
        if item["method"] in table.methods and protocols:
            lines.append(f"- `{item['method']}` ({', '.join(protocols)}): {item['reason']}.")
    return lines


def table_markdown(results: dict, table: Table) -> str:
    """One results table: a line per (protocol, method) row, value ± 95 % interval."""
    header = ["protocol", "method", *(f"{METRICS[k][0]} {'↑' if METRICS[k][1] else '↓'}" for k in TABLE_METRICS),
              "n", "s/clip"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in _rows_of(results, table):
        cells = [row["protocol"], f"`{row['method']}`", *(_fmt(row[k], row[f"{k}_ci"]) for k in TABLE_METRICS),
                 f"{row['n']}" + (f" ({row['failed']} failed)" if row["failed"] else ""),
                 "–" if row["seconds_per_clip"] is None else f"{row['seconds_per_clip']:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _verdicts(results: dict, protocol: str, other: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {"better": [], "worse": [], "tie": [], "one seed": []}
    for c in results["comparisons"]:
        if c["protocol"] == protocol and c["baseline"] == other:
            ci = "" if c["ci"] is None else f" ± {c['ci']:.3f}"
            out[c["verdict"]].append(f"{METRICS[c['metric']][0]} ({c['difference']:+.3f}{ci})")
    return out


def _verdict_sentence(results: dict, protocol: str, other: str) -> str | None:
    v = _verdicts(results, protocol, other)
    if not any(v.values()):
        return None
    parts = []
    if v["better"]:
        parts.append("better on " + ", ".join(v["better"]))
    if v["worse"]:
        parts.append("worse on " + ", ".join(v["worse"]))
    if v["tie"]:
        parts.append("no difference the seeds can resolve on " + ", ".join(v["tie"]))
    if v["one seed"]:
        parts.append("one seed only (no interval): " + ", ".join(v["one seed"]))
    return f"- {protocol}, smoogpt vs `{other}`: " + "; ".join(parts) + "."


def discussion(results: dict) -> list[str]:
    """Markdown lines that say, from the numbers, where SMooGPT wins and loses, and why
    where the reason follows from how a method works or how the evaluators were validated."""
    rows = {(r["method"], r["protocol"]): r for r in results["rows"]}
    lines = []
    if results.get("quick"):
        lines.append("This is the quick run: few labels per seed, so the intervals are wide and "
                     "most differences are not resolved; read it as a smoke test of the protocol, "
                     "not as the result.")
        lines.append("")
    lines.append("Paired differences (smoogpt minus the other row, per seed, then mean ± 95 % "
                 "interval; `better`/`worse` only when the interval excludes zero; differences "
                 "are in the metric's units, so a lower MM Dist or FS-Ratio is a negative "
                 "difference and counts as better):")
    lines.append("")
    for protocol in ("text-seen", "text-heldout"):
        for other in ("global-text", "retrieval", "real"):
            sentence = _verdict_sentence(results, protocol, other)
            if sentence:
                lines.append(sentence)
    for protocol in ("motion-seen", "motion-heldout"):
        sentence = _verdict_sentence(results, protocol, "real")
        if sentence:
            lines.append(sentence)
    for protocol in PROTOCOLS:
        for other in ("smoogpt-lm", "smoogpt-no-style-prior", "smoogpt-no-pretrain", "smoogpt-no-diffusion",
                      "smoogpt-no-compose"):
            sentence = _verdict_sentence(results, protocol, other)
            if sentence:
                lines.append(sentence)
    lines.append("")
    for target in results["targets"]:
        if target["name"].startswith("evaluator"):
            continue
        state = {True: "met", False: "not met", None: "not measurable"}[target["met"]]
        note = f" ({target['note']})" if target.get("note") else ""
        if target["met"] and target.get("value") == float("inf"):
            note += "; met only because the baseline scores 0 — both are near zero"
        lines.append(f"- Target, {target['name']}: {_fmt(target['value'])} (wanted {target['threshold']}): "
                     f"**{state}**{note}.")
    lines.append("")
    retrieval_seen, retrieval_heldout = rows.get(("retrieval", "text-seen")), rows.get(("retrieval", "text-heldout"))
    if retrieval_seen and retrieval_heldout:
        asked_right = sum(n for k, n in retrieval_seen.get("retrieved", {}).items()
                          if k.split("->")[0] == k.split("->")[1].split("/")[1])
        styles = Counter()
        for k, n in retrieval_heldout.get("retrieved", {}).items():
            styles[k.split("->")[1].split("/")[1]] += n
        strong = ": in distribution it is a strong reference" if asked_right >= 0.8 * retrieval_seen["n"] else ""
        lines.append(
            f"Why retrieval looks the way it does: it answers with real training motion, so its "
            f"FS-Ratio ({_fmt(retrieval_seen['fs_ratio'])} seen, {_fmt(retrieval_heldout['fs_ratio'])} held-out) "
            f"is that of real takes, and on seen styles it found a take of the requested style for "
            f"{asked_right} of {retrieval_seen['n']} prompts{strong}. It cannot compose: asked for a "
            f"held-out style it can only return seen ones (here "
            f"{', '.join(f'{s} ×{n}' for s, n in styles.most_common())}), so its held-out SRA "
            f"({_fmt(retrieval_heldout['sra'])}) is what the classifier makes of those.")
    ours, real = rows.get(("smoogpt", "text-heldout")), rows.get(("real", "text-heldout"))
    if ours and real:
        lines.append(
            f"Against real takes of the same content and style (the ceiling), smoogpt on held-out "
            f"styles reaches SRA-L {_fmt(ours['sra_l'])} vs {_fmt(real['sra_l'])}, R-P top-3 "
            f"{_fmt(ours['r_precision_top3'])} vs {_fmt(real['r_precision_top3'])}, FS-Ratio "
            f"{_fmt(ours['fs_ratio'])} vs {_fmt(real['fs_ratio'])}.")
    ev = results["evaluators"]
    if ev.get("retrieval_r_precision_top3_heldout_real") is not None:
        within = ev.get("retrieval_style_top1_within_content_heldout_real")
        line = (f"Reading R-Precision on held-out styles: the retrieval evaluator was trained on `train` "
                f"only; real held-out takes reach R-P top-3 "
                f"{_fmt(ev['retrieval_r_precision_top3_heldout_real'])} against their own texts (vs "
                f"{_fmt(ev.get('retrieval_r_precision_top3_real'))} on seen styles), and it picks the "
                f"right style among the same content's styles for {_fmt(within)} of them")
        if within is not None and within < 0.5:
            line += (": on held-out rows R-P, MM Dist and CLIP-score mostly measure the content, "
                     "the style shows in SRA")
        lines.append(line + ".")
    if not results.get("diffusion_head"):
        lines.append("No diffusion head was loaded, so every smoogpt row is the chain without it "
                     "(the `smoogpt-no-diffusion` row would repeat `smoogpt`).")
    lines.append("Texts are decoded greedily and motion tokens sampled with the pipeline's seeded "
                 "defaults, so each seed draws both a prompt set (labels, phrasing, reference and real "
                 "takes) and a sample; the intervals cover both.")
    return lines


LATENCY_STAGES = ("reason", "compose", "generate_tokens", "latents", "diffusion", "decode", "joints",
                  "retrieve", "total")


def latency_markdown(latency: dict) -> str:
    """Median seconds per stage and call kind, as a markdown table."""
    found_stages = {s for v in latency["stages"].values() for s in v}
    stages = [s for s in LATENCY_STAGES if s in found_stages] + sorted(found_stages - set(LATENCY_STAGES))
    header = ["call", "clips timed", "failed", *stages]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for kind, count in latency["clips"].items():
        found = latency["stages"].get(kind, {})
        cells = [kind, str(count), str(latency.get("failed", {}).get(kind, 0)),
                 *(f"{found[s]['median']:.3f}" if s in found else "–" for s in stages)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def results_markdown(results: dict, figures: dict[str, str] | None = None) -> str:
    """docs/results.md: the three tables, evaluator validity, targets, discussion, latency."""
    figures = figures or {}
    config = results["config"]
    kind = "quick run (`--quick`)" if results["quick"] else "full run"
    out = ["# Results", "",
           f"Generated by `python -m smoogpt bench all{' --quick' if results['quick'] else ''}` "
           f"({kind}; {results['wall_seconds'] / 60:.1f} min on this machine). Every number comes "
           f"from that command; nothing here is typed by hand.", "",
           f"Protocol: per protocol and seed, {config['per_seed']} (content, style) labels drawn "
           f"from the real takes (half locomotion where possible), seeds {list(config['seeds'])}; each row "
           f"reports the mean over seeds ± the 95 % Student-t half-width; `n` is the number of "
           f"clips scored in the row (labels × seeds). Clip length: the median length of the "
           f"label's real takes, clipped to [{config['min_seconds']:g}, {config['max_seconds']:g}] s. "
           f"See `smoogpt/eval/protocols.py` and `smoogpt/eval/suite.py` for the exact rules.", "",
           "Columns: SRA-L = style recognition accuracy on locomotion contents, SRA = on all "
           "contents (on held-out protocols: SRA on held-out styles); MM Dist, R-P top-3 and "
           "CLIP-score with the retrieval evaluator against the label text of the request "
           f"(R-Precision pools of {results['scoring']['r_precision_pool']} texts from "
           f"{results['scoring']['label_bank']} labels); FS-Ratio = share of foot-skating frame "
           f"steps (toe within {results['scoring']['fs_thresholds']['height_m'] * 100:.0f} cm of the "
           f"floor sliding faster than {results['scoring']['fs_thresholds']['speed_mps']} m/s); "
           "s/clip = mean wall seconds per clip in this run (reasoning shared between methods "
           "counted once). SRA counts old/elderly, tired/exhausted and masculinity/masculine as "
           "one style each (the two datasets' names for it); strict-label values are in the JSON.", ""]
    for table in TABLES:
        out += [f"## {table.title}", "", table.about, "", table_markdown(results, table)]
        missing = _missing_of(results, table)
        if missing:
            out += ["Rows not measured:", "", *missing, ""]
        if table.name in figures:
            out += [f"![{table.title}]({figures[table.name]})", ""]
    ev = results["evaluators"]
    acc = ev.get("style_accuracy_real", {})
    out += ["## Evaluator validity", "",
            "| evaluator | measured on | value |", "|---|---|---|",
            f"| retrieval R-P top-3 | real `test` takes against their own texts | {_fmt(ev.get('retrieval_r_precision_top3_real'))} |",
            f"| retrieval R-P top-3 | real `heldout_test` takes (styles it never saw) | {_fmt(ev.get('retrieval_r_precision_top3_heldout_real'))} |",
            f"| style classifier accuracy | classifier-test takes, all | {_fmt(acc.get('all'))} |",
            f"| style classifier accuracy | Bandai-1 | {_fmt(acc.get('dataset_1'))} |",
            f"| style classifier accuracy | Bandai-2 | {_fmt(acc.get('dataset_2'))} |",
            f"| style classifier accuracy | held-out styles | {_fmt(ev.get('style_accuracy_heldout_styles_real'))} |",
            "", "Details and how they were trained: [evaluators.md](evaluators.md).", ""]
    out += ["## Discussion", "", *discussion(results), ""]
    lat = results["latency"]
    out += ["## Per-stage latency", "",
            f"Median seconds per call, uncached, on this machine, for clips of about "
            f"{lat['clip_seconds']} s (`total` of a chain is the sum of its stages).", "",
            latency_markdown(lat)]
    return "\n".join(out)


def plot_tables(results: dict, directory: str | Path, stem: str = "results") -> dict[str, Path]:
    """One bar chart per table (a panel per metric, a group per protocol, a bar per method,
    95 % intervals as error bars): `directory/{stem}_{table}.png`. → {table name: path}."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    colours = dict(zip(METHODS, plt.get_cmap("tab10").colors))
    out = {}
    for table in TABLES:
        rows = _rows_of(results, table)
        if not rows:
            continue
        methods = [m for m in table.methods if any(r["method"] == m for r in rows)]
        fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
        width = 0.8 / len(methods)
        for ax, key in zip(axes.flat, TABLE_METRICS):
            for j, method in enumerate(methods):
                xs, ys, errs = [], [], []
                for i, protocol in enumerate(table.protocols):
                    row = next((r for r in rows if r["method"] == method and r["protocol"] == protocol), None)
                    if row is None or row[key] is None:
                        continue
                    xs.append(i - 0.4 + width * (j + 0.5))
                    ys.append(row[key])
                    errs.append(row[f"{key}_ci"] or 0.0)
                ax.bar(xs, ys, width, yerr=errs, capsize=2, color=colours[method], label=method)
            if key in ("sra_l", "sra", "r_precision_top3"):   # fractions: intervals clipped to [0, 1]
                ax.set_ylim(0, 1.05)
            ax.set_xticks(range(len(table.protocols)), table.protocols, fontsize=8)
            ax.set_title(f"{METRICS[key][0]} {'↑' if METRICS[key][1] else '↓'}", fontsize=10)
            ax.grid(axis="y", alpha=0.3)
        handles, labels = axes.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=len(methods), fontsize=9)
        fig.suptitle(f"{table.title}{' (quick run)' if results['quick'] else ''}")
        fig.tight_layout(rect=(0, 0.06, 1, 0.96))
        path = directory / f"{stem}_{table.name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        out[table.name] = path
    return out


def write_outputs(results: dict, json_path: str | Path | None = None, markdown_path: str | Path | None = None,
                  figure_dir: str | Path | None = None) -> dict[str, Path]:
    """Write the JSON, the markdown and the figures (next to the markdown unless
    `figure_dir` says otherwise; none when neither is given). → {what: path}."""
    written: dict[str, Path] = {}
    figures: dict[str, str] = {}
    if markdown_path is not None or figure_dir is not None:
        markdown_dir = Path(markdown_path).parent if markdown_path is not None else None
        target = Path(figure_dir) if figure_dir is not None else markdown_dir
        stem = Path(markdown_path).stem if markdown_path is not None else "results"
        for name, path in plot_tables(results, target, stem).items():
            written[f"figure_{name}"] = path
            figures[name] = (str(Path(path).resolve().relative_to(markdown_dir.resolve()))
                             if markdown_dir is not None and Path(path).resolve().is_relative_to(markdown_dir.resolve())
                             else str(path))
    if json_path is not None:
        json_path = Path(json_path)
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(results, indent=1, default=_json_default) + "\n")
        written["json"] = json_path
    if markdown_path is not None:
        markdown_path = Path(markdown_path)
        markdown_path.parent.mkdir(parents=True, exist_ok=True)
        markdown_path.write_text(results_markdown(results, figures))
        written["markdown"] = markdown_path
    return written


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


__all__ = ["BenchConfig", "QUICK_CONFIG", "FULL_CONFIG", "METHODS", "METRICS", "TABLES", "run_benchmark",
           "with_shared_reasoning", "r_precision_against_bank", "style_family", "evaluator_validity",
           "results_markdown", "plot_tables", "write_outputs"]
