"""The whole evaluation: every method on every protocol, scored by the shipped evaluators,
written as the paper's three tables (JSON, markdown, bar charts) with a discussion.

    results = run_benchmark(pipeline, retrieval, classifier, load_takes(), FULL_CONFIG)
    results["rows"]        # [{"method", "protocol", "sra_l", "sra_l_ci", ..., "n"}, ...]
    write_outputs(results, json_path="docs/results.json", markdown_path="docs/results.md")   # suite_report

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
from smoogpt.eval.methods import run_method
from smoogpt.eval.bench.suite_latency import measure_latency
from smoogpt.eval.protocols import PROTOCOLS, Prompt, build_prompts, reference_motion

log = logging.getLogger(__name__)

METHODS = ("real", "smoogpt", "smoogpt-no-style-prior", "smoogpt-content-prior", "smoogpt-no-upload-windows",
           "smoogpt-no-constraints", "smoogpt-lm", "global-text", "retrieval", "smoogpt-no-pretrain",
           "smoogpt-no-diffusion", "smoogpt-no-compose")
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
# A judge that cannot see the style of a real take once it is tokenized caps every generated row.
GENERATED_FORM_LOCOMOTION_TARGET = 0.80
ELDERLY_READ_TARGET = 0.70      # issue 35: held-out elderly walks recognised as elderly (or old)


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
          ("smoogpt", "smoogpt-lm", "smoogpt-no-style-prior", "smoogpt-content-prior",
           "smoogpt-no-upload-windows", "smoogpt-no-constraints", "smoogpt-no-pretrain", "smoogpt-no-diffusion",
           "smoogpt-no-compose",
           "global-text"),
          "the language model as the generator instead of retrieval, retrieval without its label priors "
          "(neither the named style nor the grounded content breaks ties: the text space alone), with the "
          "content prior on, without an upload's own windows, without the text constraints and pace "
          "control (the motion as retrieved), w/o pre-training (stage 2 only), w/o "
          "diffusion head, w/o composition (content and style part texts concatenated), and global-text, "
          "which is also the paper's \"w/o body-part space\"."),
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
    """A shallow copy of `pipeline` whose reason, reason_with_model, reason_style,
    reason_content and compose answer a call with the same arguments (seed included) from
    memory. They are pure functions of their arguments (seeded decoding), so outputs are
    unchanged; the original pipeline is not touched."""
    shared = copy.copy(pipeline)
    for name in ("reason", "reason_with_model", "reason_style", "reason_content", "compose"):
        if hasattr(shared, name):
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
def _method_plan(pipeline, no_pretrain_pipeline) -> tuple[list[str], list[dict]]:
    """The methods to run and the rows that cannot be (with why)."""
    run, missing = ["smoogpt", "smoogpt-no-constraints"], []
    if getattr(pipeline, "retriever", None) is not None:
        run += ["smoogpt-no-style-prior", "smoogpt-content-prior", "smoogpt-no-upload-windows", "smoogpt-lm"]
        missing.append({"method": "smoogpt-no-upload-windows", "protocols": [p for p in PROTOCOLS if p.startswith("text")],
                        "reason": "a text protocol has no style motion: the row would repeat smoogpt"})
    else:
        missing += [{"method": m, "protocols": list(PROTOCOLS),
                     "reason": "no part-motion memory is loaded (assets/memory): the smoogpt row already "
                               "runs the language model"}
                    for m in ("smoogpt-no-style-prior", "smoogpt-content-prior", "smoogpt-no-upload-windows",
                              "smoogpt-lm")]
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
    style_motion = (reference_motion(prompt, takes_by_id, reference_seconds)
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
    seeds_scored, predicted, predicted_locomotion = [], Counter(), Counter()
    for seed in seeds:
        these = [c for c in good if c.prompt.seed == seed]
        if not these:
            continue
        scores = scorer.score(these, seed)
        seeds_scored.append(seed)
        for key in METRICS:
            per_seed_metrics[key].append(scores[key])
        predicted.update(f"{c.prompt.style}->{p}" for c, p in zip(these, scores["predicted"]))
        predicted_locomotion.update(f"{c.prompt.style}->{p}" for c, p in zip(these, scores["predicted"])
                                    if c.prompt.locomotion)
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
        "predicted_styles_locomotion": dict(sorted(predicted_locomotion.items())),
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


def evaluator_validity(retrieval, classifier, takes: Sequence, seed: int = 0, pool_size: int = 32,
                       tokenizer=None) -> dict:
    """`bench evaluators`' headline numbers on the given takes: retrieval R-Precision of real
    `test` (and `heldout_test`) takes against their own texts, style accuracy on the
    classifier's test takes (`classifier_split`), overall and per dataset, and with
    `tokenizer` on the same takes as a generator on it ships them (the ceiling of a
    generated row's SRA)."""
    from smoogpt.eval.retrieval import LabelTexts, retrieval_validity
    from smoogpt.eval.style_classifier import classifier_validity, generated_form_validity
    from smoogpt.evaluators.style_classifier import classifier_split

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
        if tokenizer is not None:
            generated = generated_form_validity(classifier, test, tokenizer)
            out["style_accuracy_generated_form"] = {
                "all": generated["accuracy"], "locomotion": generated.get("accuracy_locomotion"),
                "heldout_styles": generated.get("accuracy_heldout_styles")}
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
    for protocol in PROTOCOLS:      # issue 35: the constraints never lose a style the motion as retrieved has
        ours, base = value("smoogpt", protocol, "sra_l"), value("smoogpt-no-constraints", protocol, "sra_l")
        out.append({"name": f"{protocol} SRA-L of smoogpt minus smoogpt-no-constraints",
                    "value": None if ours is None or base is None else ours - base, "threshold": ">= 0",
                    "met": None if ours is None or base is None else bool(ours >= base - 1e-9)})
    row = by_key.get(("smoogpt", "text-heldout"))
    asked = {k: n for k, n in ((row or {}).get("predicted_styles_locomotion") or {}).items()
             if k.split("->")[0] == "elderly"}
    read_old = sum(n for k, n in asked.items() if style_family(k.split("->")[1]) == "old")
    share = read_old / sum(asked.values()) if asked else None
    out.append({"name": "text-heldout: generated elderly walks the style classifier reads as elderly or old",
                "value": share, "threshold": f">= {ELDERLY_READ_TARGET:.2f}",
                "met": None if share is None else bool(share >= ELDERLY_READ_TARGET)})
    rp = evaluators.get("retrieval_r_precision_top3_real")
    out.append({"name": "evaluator: retrieval R-P top-3 on real test takes", "value": rp,
                "threshold": ">= 0.80", "met": None if rp is None else bool(rp >= 0.80)})
    acc = evaluators.get("style_accuracy_real", {})
    for dataset, threshold in (("dataset_2", 0.90), ("dataset_1", 0.60)):
        v = acc.get(dataset)
        out.append({"name": f"evaluator: style accuracy on real test takes, Bandai-{dataset[-1]}",
                    "value": v, "threshold": f">= {threshold:.2f}", "met": None if v is None else bool(v >= threshold)})
    v = (evaluators.get("style_accuracy_generated_form") or {}).get("locomotion")
    out.append({"name": "evaluator: style accuracy on real test walks and runs as the tokenizer and rigid fit ship them "
                        "(the ceiling of a generated row's SRA-L)",
                "value": v, "threshold": f">= {GENERATED_FORM_LOCOMOTION_TARGET:.2f}",
                "met": None if v is None else bool(v >= GENERATED_FORM_LOCOMOTION_TARGET)})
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
                if (prompt.guidance == "motion" and method in TEXT_ONLY_METHODS) or \
                        (prompt.guidance == "text" and method == "smoogpt-no-upload-windows"):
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
    evaluators = evaluator_validity(retrieval, classifier, takes, seed=0, pool_size=config.pool_size,
                                    tokenizer=getattr(pipeline, "tokenizer", None))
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


__all__ = ["BenchConfig", "QUICK_CONFIG", "FULL_CONFIG", "METHODS", "METRICS", "TABLES", "run_benchmark",
           "with_shared_reasoning", "r_precision_against_bank", "style_family", "evaluator_validity"]
