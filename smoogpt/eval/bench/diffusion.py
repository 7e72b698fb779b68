"""Benchmark of the diffusion head and the style adapter: with against without, on `test`.

    results = benchmark_diffusion(head, tokenizer)          # JSON-ready dict
    print(to_markdown(results))

Harmonisation (every `test` take, batch 1 as at inference). Token sources: the take's own
tokens ("clean") and the same tokens corrupted by `TokenCorruptor` at a fixed rate with a
fixed seed per take ("corrupted", standing in for language-model errors; the trained
language model did not exist when this was written), and, when a language-model pipeline
is given, tokens the model generates from the describer's part texts of the take ("lm";
not aligned with the take, so no MPJPE). For each source, decoded without the head
(`decode_latents` of the code vectors) and with it (`refine`, then `decode_latents`):
  - FS-Ratio and jerk (`smoogpt.eval.metrics`), also of the real takes for reference;
  - MPJPE (mm) to the real take, root-aligned and global;
  - part discontinuity: the bones that join two parts' decoders (pelvis–hips and
    pelvis–spine1 between Root and the legs/Backbone, spine3–collars between Backbone and
    the arms). Each part decodes its own joints, so where the parts disagree these bones
    stretch and shrink: `bone_error_mm` is the mean |length − rest length|
    (`skeleton.BONE_LENGTHS`), `bone_drift_mm` the mean |Δ length| between frames;
  - extra seconds per 6-second clip of `refine` (mean of repeated runs after a warm-up,
    one thread), next to the decode time.

Motion-guided stylization (`style_protocols`): content tokens from a `test` take in style
"normal", a reference motion of the target style with another content, the result
decoded without the adapter (head only) and with it (guidance 1). Seen styles: targets are
the non-normal, non-held-out styles of `test`, references `test` takes. Zero-shot:
references are `heldout_test` takes of the styles in `HELDOUT_STYLES`, which neither the
head nor the adapter ever saw. Reported: style recognition accuracy of the shipped style
classifier (all contents and locomotion only), content preservation (cosine of the
retrieval evaluator's motion embeddings to the content take's), FS-Ratio.
"""

from __future__ import annotations

import time
from collections import defaultdict

import numpy as np
import torch

from smoogpt import skeleton as sk
from smoogpt.data import HELDOUT_STYLES, LOCOMOTION_CONTENTS
from smoogpt.eval import metrics
from smoogpt.motion.representation import joints_from_features
from smoogpt.refine.corruption import CorruptionConfig, TokenCorruptor
from smoogpt.skeleton import PART_NAMES

TARGETS = {"mpjpe_increase_max": 0.05, "extra_seconds_per_clip_max": 0.3}
BENCH_RATE = 0.2           # substitution rate of the "corrupted" source
CLIP_SECONDS = 6.0
# Bones whose two joints belong to different parts (parent part → child part).
CROSS_PART_BONES = {
    "pelvis-left_hip": (0, 1), "pelvis-right_hip": (0, 2), "pelvis-spine1": (0, 3),
    "spine3-left_collar": (9, 13), "spine3-right_collar": (9, 14),
}


def part_discontinuity(joints: np.ndarray) -> dict[str, float]:
    """Cross-part bone lengths of joints (T, 22, 3) → {"bone_error_mm", "bone_drift_mm"}."""
    errors, drifts = [], []
    for parent, child in CROSS_PART_BONES.values():
        length = np.linalg.norm(joints[:, child] - joints[:, parent], axis=-1)
        errors.append(np.abs(length - sk.BONE_LENGTHS[child]).mean())
        drifts.append(np.abs(np.diff(length)).mean() if len(length) > 1 else 0.0)
    return {"bone_error_mm": float(np.mean(errors)) * 1000.0, "bone_drift_mm": float(np.mean(drifts)) * 1000.0}


def clip_metrics(joints: np.ndarray, real: np.ndarray | None) -> dict[str, float]:
    out = {"fs_ratio": metrics.fs_ratio(joints), "jerk": metrics.jerk(joints), **part_discontinuity(joints)}
    if real is not None:
        out["mpjpe_global_mm"] = float(np.linalg.norm(joints - real, axis=-1).mean() * 1000.0)
        out["mpjpe_root_aligned_mm"] = float(np.linalg.norm(
            (joints - joints[:, :1]) - (real - real[:, :1]), axis=-1).mean() * 1000.0)
    return out


def _mean(rows: list[dict]) -> dict[str, float]:
    return {k: float(np.mean([r[k] for r in rows])) for k in rows[0]} if rows else {}


def _split_tokens(tokens: dict) -> dict[str, torch.Tensor]:
    return {p: torch.as_tensor(tokens[p]).long() for p in PART_NAMES}


@torch.no_grad()
def _decode(tokenizer, head, tokens: dict, length: int, seed: int, style=None, guidance: float = 1.0,
            use_head: bool = True) -> np.ndarray:
    latents = tokenizer.latents(_split_tokens(tokens))
    if use_head:
        latents = head.refine(latents, seed=seed, style_features=style, guidance=guidance)
    return tokenizer.decode_latents(latents, length=length).cpu().numpy()


@torch.no_grad()
def harmonisation(head, tokenizer, takes, rate: float = BENCH_RATE, seed: int = 0) -> dict:
    """With/without rows on real takes (objects with .features): {"clean", "corrupted"} →
    {"without_head", "with_head"} → mean metrics; plus "real" (the takes themselves)."""
    corruptor = TokenCorruptor(tokenizer, CorruptionConfig())
    rows: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    real_rows = []
    for k, take in enumerate(takes):
        feats = np.asarray(take.features, dtype=np.float32)
        real = joints_from_features(feats)
        real_rows.append(clip_metrics(real, None))
        clean = tokenizer.encode(feats)
        sources = {"clean": clean,
                   "corrupted": corruptor(clean, np.random.default_rng([seed, k]), rate=rate)}
        for name, tokens in sources.items():
            for use_head in (False, True):
                out = _decode(tokenizer, head, tokens, len(feats), seed + k, use_head=use_head)
                rows[name]["with_head" if use_head else "without_head"].append(
                    clip_metrics(joints_from_features(out), real))
    result = {name: {variant: _mean(r) for variant, r in by.items()} for name, by in rows.items()}
    result["real"] = _mean(real_rows)
    result["takes"] = len(takes)
    result["corruption_rate"] = rate
    return result


@torch.no_grad()
def lm_harmonisation(pipeline, takes, seed: int = 0) -> dict:
    """Tokens from the language model (part texts of the describer → generate), decoded
    without and with the pipeline's head (pace control off in both, so only the head
    differs): FS-Ratio, jerk and discontinuity (no MPJPE: the generated motion is not
    aligned with the take)."""
    from smoogpt.text.describer import describe

    rows = defaultdict(list)
    for k, take in enumerate(takes):
        parts = describe(np.asarray(take.features), max_words=None)["parts"]
        seconds = min(max(len(take.features) / sk.FPS, 1.0), 12.0)
        # One generation; the head refines the same tokens, so only the head differs.
        first = pipeline.generate(parts, seconds=seconds, seed=seed + k, use_diffusion=False, pace_control=False)
        latents = pipeline.tokenizer.latents(_split_tokens(first.tokens))
        refined = pipeline.diffusion.refine(latents, seed=seed + k)
        with_head = pipeline.tokenizer.decode_latents(refined).cpu().numpy()
        rows["without_head"].append(clip_metrics(first.joints, None))
        rows["with_head"].append(clip_metrics(joints_from_features(with_head), None))
    return {"without_head": _mean(rows["without_head"]), "with_head": _mean(rows["with_head"]),
            "takes": len(takes)}


@torch.no_grad()
def refine_timing(head, tokenizer, repeats: int = 20, seconds: float = CLIP_SECONDS, seed: int = 0) -> dict:
    """Wall time (s) of refine and of decode_latents for one clip of `seconds`."""
    n = int(round(seconds * sk.FPS / tokenizer.downsample))
    g = torch.Generator().manual_seed(seed)
    tokens = {p: torch.randint(0, tokenizer.config.codebook_sizes[p], (n,), generator=g) for p in PART_NAMES}
    latents = tokenizer.latents(tokens)
    head.refine(latents, seed=0)            # warm-up: imports, first-call allocations
    tokenizer.decode_latents(latents)
    times = {"refine": [], "decode": []}
    for i in range(repeats):
        t0 = time.perf_counter()
        head.refine(latents, seed=i)
        times["refine"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        tokenizer.decode_latents(latents)
        times["decode"].append(time.perf_counter() - t0)
    return {"clip_seconds": seconds, "tokens_per_part": n, "sampling_steps": head.config.sampling_steps,
            "sampler": head.config.sampler, "threads": torch.get_num_threads(),
            "refine_seconds": float(np.mean(times["refine"])),
            "refine_seconds_p90": float(np.percentile(times["refine"], 90)),
            "decode_seconds": float(np.mean(times["decode"]))}


def style_pairs(content_takes, reference_takes, target_styles, max_pairs: int, seed: int = 0) -> list[tuple]:
    """(content take, reference take, target style) triples: content takes in style
    "normal", references in a target style with another content of the same dataset;
    a seeded sample of at most max_pairs, spread over the styles."""
    rng = np.random.default_rng(seed)
    normal = [t for t in content_takes if t.style == "normal"]
    refs = defaultdict(list)
    for t in reference_takes:
        if t.style in target_styles:
            refs[(t.dataset, t.style)].append(t)
    pairs = []
    for content in normal:
        for (dataset, style), candidates in sorted(refs.items()):
            others = [r for r in candidates if dataset == content.dataset and r.content != content.content]
            if others:
                pairs.append((content, others[int(rng.integers(len(others)))], style))
    if len(pairs) > max_pairs:
        pairs = [pairs[i] for i in sorted(rng.choice(len(pairs), max_pairs, replace=False))]
    return pairs


@torch.no_grad()
def stylization(head, tokenizer, classifier, retrieval, pairs, guidance: float = 1.0, seed: int = 0) -> dict:
    """Decode each pair's content tokens with the head alone and with the style adapter."""
    outputs = {"head_only": [], "with_adapter": []}
    for k, (content, reference, _) in enumerate(pairs):
        tokens = tokenizer.encode(np.asarray(content.features, dtype=np.float32))
        length = len(content.features)
        outputs["head_only"].append(_decode(tokenizer, head, tokens, length, seed + k))
        outputs["with_adapter"].append(_decode(tokenizer, head, tokens, length, seed + k,
                                               style=np.asarray(reference.features, dtype=np.float32),
                                               guidance=guidance))
    labels = [style for _, _, style in pairs]
    contents = [c.content for c, _, _ in pairs]
    content_emb = retrieval.encode_motion([np.asarray(c.features, dtype=np.float32) for c, _, _ in pairs])
    result = {"pairs": len(pairs), "styles": sorted(set(labels)), "guidance": guidance}
    locomotion = [i for i, c in enumerate(contents) if c in LOCOMOTION_CONTENTS]
    for name, motions in outputs.items():
        pred, _ = classifier.predict(motions)
        emb = retrieval.encode_motion(motions)
        row = {"style_accuracy": metrics.style_recognition_accuracy(pred, labels),
               "content_cosine": float(np.mean(np.sum(emb * content_emb, axis=1))),
               "fs_ratio": float(np.mean([metrics.fs_ratio(joints_from_features(m)) for m in motions]))}
        if locomotion:
            row["style_accuracy_locomotion"] = metrics.style_recognition_accuracy(
                [pred[i] for i in locomotion], [labels[i] for i in locomotion])
        result[name] = row
    ref_pred, _ = classifier.predict([np.asarray(r.features, dtype=np.float32) for _, r, _ in pairs])
    result["reference_style_accuracy"] = metrics.style_recognition_accuracy(ref_pred, labels)
    result["locomotion_pairs"] = len(locomotion)
    return result


SECTIONS = ("harmonisation", "stylization")


def benchmark_diffusion(head, tokenizer, cache_dir=None, max_takes: int | None = None, max_pairs: int = 120,
                        pipeline=None, lm_takes: int = 20, seed: int = 0,
                        sections: tuple[str, ...] = SECTIONS) -> dict:
    """Everything in the module docstring on the dataset's test / heldout_test splits
    (`sections` picks the harmonisation and/or the stylization part; timing always runs)."""
    from smoogpt.data import load_takes

    test = load_takes("test", cache_dir=cache_dir)
    takes = test[:max_takes] if max_takes else test
    results = {"timing": refine_timing(head, tokenizer)}
    if "harmonisation" in sections:
        results["harmonisation"] = harmonisation(head, tokenizer, takes, seed=seed)
        if pipeline is not None and pipeline.diffusion is not None:
            results["lm"] = lm_harmonisation(pipeline, takes[:lm_takes], seed=seed)
    if "stylization" in sections and head.has_style_adapter:
        from smoogpt.eval.retrieval import TextMotionRetrieval
        from smoogpt.evaluators.style_classifier import StyleClassifier
        from smoogpt.pipeline import DEFAULT_ASSETS

        classifier = StyleClassifier.from_pretrained(DEFAULT_ASSETS / "evaluators" / "style_classifier")
        retrieval = TextMotionRetrieval.from_pretrained(DEFAULT_ASSETS / "evaluators" / "retrieval")
        seen = sorted({t.style for t in test} - set(HELDOUT_STYLES) - {"normal"})
        heldout = load_takes("heldout_test", cache_dir=cache_dir)
        results["stylization"] = {
            "seen_styles": stylization(head, tokenizer, classifier, retrieval,
                                       style_pairs(test, test, seen, max_pairs, seed), seed=seed),
            "heldout_styles": stylization(head, tokenizer, classifier, retrieval,
                                          style_pairs(test, heldout, HELDOUT_STYLES, max_pairs, seed), seed=seed)}
    if "harmonisation" in results:
        results["targets"] = check_targets(results)
    return results


def check_targets(results: dict) -> dict:
    """The issue's targets, measured on the corrupted tokens."""
    rows = results["harmonisation"]["corrupted"]
    without, with_ = rows["without_head"], rows["with_head"]
    increase = with_["mpjpe_root_aligned_mm"] / without["mpjpe_root_aligned_mm"] - 1.0
    return {
        "fs_ratio_lower": with_["fs_ratio"] < without["fs_ratio"],
        "discontinuity_lower": (with_["bone_error_mm"] < without["bone_error_mm"]
                                and with_["bone_drift_mm"] < without["bone_drift_mm"]),
        "mpjpe_root_aligned_increase": increase,
        "mpjpe_within_5_percent": increase <= TARGETS["mpjpe_increase_max"],
        "extra_seconds_per_clip": results["timing"]["refine_seconds"],
        "time_within_budget": results["timing"]["refine_seconds"] <= TARGETS["extra_seconds_per_clip_max"],
    }


# --- report -----------------------------------------------------------------------------
_HARM_COLUMNS = (("fs_ratio", "FS-Ratio ↓", "{:.4f}"), ("jerk", "jerk (m/s³) ↓", "{:.1f}"),
                 ("bone_error_mm", "cross-part bone error (mm) ↓", "{:.2f}"),
                 ("bone_drift_mm", "cross-part bone drift (mm/frame) ↓", "{:.2f}"),
                 ("mpjpe_root_aligned_mm", "MPJPE root-aligned (mm) ↓", "{:.1f}"),
                 ("mpjpe_global_mm", "MPJPE global (mm) ↓", "{:.1f}"))


def _harm_row(label: str, row: dict) -> str:
    cells = [fmt.format(row[key]) if key in row else "–" for key, _, fmt in _HARM_COLUMNS]
    return f"| {label} | " + " | ".join(cells) + " |"


def to_markdown(results: dict) -> str:
    lines = _harmonisation_markdown(results) if "harmonisation" in results else []
    if "stylization" in results:
        lines += _stylization_markdown(results)
    return "\n".join(lines) + "\n"


def _harmonisation_markdown(results: dict) -> list[str]:
    harm = results["harmonisation"]
    lines = [f"Harmonisation on {harm['takes']} `test` takes (corruption rate {harm['corruption_rate']:g}):", "",
             "| tokens → decoder | " + " | ".join(title for _, title, _ in _HARM_COLUMNS) + " |",
             "|---" * (len(_HARM_COLUMNS) + 1) + "|",
             _harm_row("real takes (reference)", harm["real"])]
    for source in ("clean", "corrupted"):
        lines.append(_harm_row(f"{source} tokens, without head", harm[source]["without_head"]))
        lines.append(_harm_row(f"{source} tokens, **with head**", harm[source]["with_head"]))
    if "lm" in results:
        lm = results["lm"]
        lines.append(_harm_row(f"language-model tokens ({lm['takes']} takes), without head", lm["without_head"]))
        lines.append(_harm_row(f"language-model tokens ({lm['takes']} takes), **with head**", lm["with_head"]))
    t = results["timing"]
    lines += ["", f"Extra time per {t['clip_seconds']:g}-s clip: refine {t['refine_seconds']:.3f} s "
              f"(p90 {t['refine_seconds_p90']:.3f} s; {t['sampler'].upper()}, {t['sampling_steps']} steps, "
              f"{t['threads']} thread); decode alone {t['decode_seconds']:.3f} s."]
    tg = results["targets"]
    lines += ["", "| target | met |", "|---|---|",
              f"| lower FS-Ratio on corrupted tokens | {'yes' if tg['fs_ratio_lower'] else 'no'} |",
              f"| lower part discontinuity (error and drift) | {'yes' if tg['discontinuity_lower'] else 'no'} |",
              f"| root-aligned MPJPE up by ≤ 5 % (measured {100 * tg['mpjpe_root_aligned_increase']:+.1f} %) | "
              f"{'yes' if tg['mpjpe_within_5_percent'] else 'no'} |",
              f"| ≤ 0.3 s extra per clip (measured {tg['extra_seconds_per_clip']:.3f} s) | "
              f"{'yes' if tg['time_within_budget'] else 'no'} |"]
    return lines


def _stylization_markdown(results: dict) -> list[str]:
    lines = ["", "Motion-guided stylization (content: `test` takes in style normal; guidance 1):", "",
             "| protocol | pairs | decoder input | style accuracy ↑ | style accuracy, locomotion ↑ | "
             "content cosine ↑ | FS-Ratio ↓ |", "|---|---|---|---|---|---|---|"]
    for name, label in (("seen_styles", "seen styles (test)"), ("heldout_styles", "held-out styles (zero-shot)")):
        r = results["stylization"][name]
        for variant, vlabel in (("head_only", "head, no style"), ("with_adapter", "head + style adapter")):
            row = r[variant]
            loco = f"{row['style_accuracy_locomotion']:.3f}" if "style_accuracy_locomotion" in row else "–"
            lines.append(f"| {label} | {r['pairs']} | {vlabel} | {row['style_accuracy']:.3f} | {loco} | "
                         f"{row['content_cosine']:.3f} | {row['fs_ratio']:.4f} |")
        lines.append(f"| {label} | {r['pairs']} | the reference motions themselves | "
                     f"{r['reference_style_accuracy']:.3f} | – | – | – |")
    return lines


def write_strip(head, tokenizer, path, cache_dir=None, content: str = "walk", seed: int = 0, n: int = 8) -> dict:
    """Stick-figure strip of one `test` take of `content`: the real take, its corrupted
    tokens decoded without the head, and with it (side view, so foot sliding shows).
    → {"take_id", "path"}."""
    from smoogpt.data import load_takes
    from smoogpt.render.filmstrip import stick_figure_strip

    takes = [t for t in load_takes("test", cache_dir=cache_dir) if t.content == content]
    take = sorted(takes, key=lambda t: (t.style != "normal", t.take_id))[0]
    feats = np.asarray(take.features, dtype=np.float32)
    corruptor = TokenCorruptor(tokenizer, CorruptionConfig())
    tokens = corruptor(tokenizer.encode(feats), np.random.default_rng([seed, 0]), rate=BENCH_RATE)
    rows = [("real", joints_from_features(feats))]
    for use_head, label in ((False, "no head"), (True, "with head")):
        rows.append((label, joints_from_features(_decode(tokenizer, head, tokens, len(feats), seed, use_head=use_head))))
    written = stick_figure_strip(rows, path, n=n, views=("side",))
    return {"take_id": take.take_id, "path": str(written), "corruption_rate": BENCH_RATE}
