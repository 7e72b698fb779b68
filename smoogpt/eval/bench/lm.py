"""`bench lm`: what the language model gets right, and how fast the whole chain runs.

    results = benchmark_lm(SMooGPT.from_pretrained(), "runs/corpus", per_task=24)
    print(to_markdown(results))

On the corpus records of `test` and `heldout_test` (the held-out styles never trained on):
- reasoning and composition (reason from text, reason from motion, compose; the pipeline's part-wise prompts): chrF per part
  (sacrebleu, corpus level) and exact-match share of the generated part texts against the
  describer's texts of the real take, plus the describer-property agreement
  (`text_agreement_rows`) of the generated texts with the take's content label, next to
  the same agreement of the targets themselves (the ceiling);
- generation from the real take's part texts: token accuracy per part, root-aligned MPJPE of
  the decoded motion against the real take (and, as the floor the tokenizer sets, of the
  decoded real tokens), and the property agreement of the describer's reading of the
  generated motion (does it do the content?);
- combinations the data never shows together ("walks with both arms raised" etc., part texts
  spliced from two takes): share of generated motions whose measured texts show both halves;
- composition against the clause rules (`compose_rules`: the rule-composed records, lexicon
  and describer style texts; on heldout_test the held-out styles' entries);
- style effect: "a person walks forward" in seen and held-out styles, stylize() with three
  seeds, and the measured speed, step length, lean, hunch, head pitch and arm swing of the
  result beside the unstyled walk, and beside real walks of that style where the data has
  them (Bandai: old, elderly, tired, proud);
- pace: walks generated from root texts of three paces and legs texts of three step
  lengths (`PACE_PROBES`): measured speed, step length and cadence, as the language model
  decodes them and after the pipeline's pace control (`smoogpt.refine.pace`);
- speed on this CPU: per-stage seconds and end-to-end for 6-second clips, the ratio
  end-to-end / clip duration, models kept in memory (loading timed separately).
Texts are decoded greedily, motion tokens sampled with the pipeline's defaults (seed 0);
the diffusion head is left out of the quality rows (its own benchmark measures it) and
included in the speed rows when shipped.
"""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from smoogpt import skeleton as sk
from smoogpt.errors import InputError

# Rows of the text table: (row, the records' task, pipeline options). "compose" records are
# real styled takes; "compose_rules" records have the clause rules' answers (the rules score
# 100 there by construction, so only the model is measured on them).
PART_TEXT_ROWS = (("reason_text", "reason_text", {}),
                  ("reason_text (reranked, 6 candidates)", "reason_text", {"candidates": 6}),
                  ("reason_motion", "reason_motion", {}),
                  ("compose (rules)", "compose", {"composer": "rules"}),
                  ("compose (model)", "compose", {"composer": "model"}),
                  ("compose_rules (model)", "compose_rules", {"composer": "model"}))
PART_TEXT_TASKS = tuple(row for row, _, _ in PART_TEXT_ROWS)
SPEED_PROMPTS = (("a person walks forward", "old"), ("a person waves with the right hand", "like a zombie"),
                 ("a person runs forward", "happily"))
# Combination probes: (name, locomotion content, arm content, checks on the measured texts)
COMBINATIONS = (("walks with both arms raised", "walk", "raise-up-both-hands"),
                ("walks while waving the right hand", "walk", "wave-right-hand"),
                ("walks backward with the left hand raised", "walk-back", "raise-up-left-hand"))
TARGETS = {"end_to_end_ratio_6s": 0.33}
# Style-effect probe: (style as typed, the dataset style whose real walks it is compared to).
STYLE_PROBES = (("normal", "normal"), ("old", "old"), ("elderly", "elderly"), ("tired", "tired"),
                ("proud", "proud"), ("like a zombie", None))
STYLE_MEASURES = ("speed", "step_length", "lean_deg", "hunch_deg", "head_pitch_deg", "arm_swing")
# Pace probe: (root text, legs text) pairs, the other parts a plain walk's texts. Which part
# texts does the generated walk's speed follow?
PACE_PROBES = (("moves forward at a slow pace", "walks, taking short steps"),
               ("moves forward at an even pace", "walks, taking normal steps"),
               ("moves forward at a fast pace", "walks, taking long steps"),
               ("moves forward at a slow pace", "walks, taking normal steps"),
               ("moves forward at an even pace", "walks, taking short steps"))
PACE_WALK_PARTS = {"backbone": "keeps the back upright", "left_arm": "swings forward and back with the steps",
                   "right_arm": "swings forward and back with the steps"}
PACE_MEASURES = ("speed", "step_length", "cadence")


def _chrf(hypotheses: list[str], references: list[str]) -> float:
    from sacrebleu.metrics import CHRF

    return float(CHRF().corpus_score(hypotheses, [references]).score)


def _root_aligned_mpjpe_mm(a: np.ndarray, b: np.ndarray) -> float:
    n = min(len(a), len(b))
    a, b = a[:n] - a[:n, :1], b[:n] - b[:n, :1]
    return float(np.linalg.norm(a - b, axis=-1).mean() * 1000.0)


def _share_rows(rows: list[dict]) -> dict:
    agree, takes = sum(r["agree"] for r in rows), sum(r["takes"] for r in rows)
    return {"agree": agree, "checks": takes, "share": agree / takes if takes else None,
            "per_property": {r["property"]: round(r["share"], 4) for r in rows}}


def _batches(items: list, size: int):
    for start in range(0, len(items), size):
        yield items[start:start + size]


def _sample(records: list[dict], count: int, rng: np.random.Generator) -> list[dict]:
    if len(records) <= count:
        return records
    return [records[i] for i in sorted(rng.choice(len(records), size=count, replace=False))]


def _answer(pipeline, record: dict, source, options: dict | None = None) -> dict[str, str]:
    """The pipeline's answer to a reason or compose record (its part-wise prompts)."""
    from smoogpt.lm.prompts import window_tokens

    options = options or {}
    if record["task"] == "compose":
        return pipeline.compose(record["content_parts"], record["style_parts"], **options)
    if record.get("source") == "text":
        return pipeline.reason_with_model(record["global"], **options).parts
    return pipeline.reason_tokens(window_tokens(record, source, pipeline.lm.vocab)).parts


def part_text_quality(pipeline, records: list[dict], source, progress: bool = True, desc: str = "",
                      options: dict | None = None) -> dict:
    """Generated vs target part texts for reason/compose records (one task)."""
    from smoogpt.eval.bench.describer import text_agreement_rows

    predictions = []
    start = time.perf_counter()
    for record in tqdm(records, desc=desc, disable=not progress, dynamic_ncols=True):
        predictions.append(_answer(pipeline, record, source, options))
    seconds = time.perf_counter() - start
    targets = [record["target_parts"] for record in records]
    contents = [r["meta"]["content"] for r in records]
    chrf = {p: _chrf([x[p] for x in predictions], [t[p] for t in targets]) for p in sk.PART_NAMES}
    return {
        "n": len(records),
        "chrf": chrf,
        "chrf_mean": float(np.mean(list(chrf.values()))),
        "exact_match": {p: float(np.mean([x[p] == t[p] for x, t in zip(predictions, targets)]))
                        for p in sk.PART_NAMES},
        "property_agreement": _share_rows(text_agreement_rows(
            [(c, {"global": None, "parts": x}) for c, x in zip(contents, predictions)], with_global=False)),
        "property_agreement_targets": _share_rows(text_agreement_rows(
            [(c, {"global": None, "parts": t}) for c, t in zip(contents, targets)], with_global=False)),
        "seconds_per_answer": seconds / max(1, len(records)),
        "examples": [{"input": r.get("global") or r["task"], "target": t, "generated": x}
                     for r, t, x in list(zip(records, targets, predictions))[:3]],
    }


RUN_CONTENTS = ("run", "dash")


def content_reasoning(pipeline, aliases_per_content: int = 3, candidates=(1, "content")) -> list[dict]:
    """Plain content sentences (the content lexicon's aliases, as the pipeline reasons them,
    without a style phrase) → part texts, read by the describer's content checks and by a
    gait check (a locomotion content's legs say "runs" exactly for run and dash), once per
    reasoning mode: greedy (candidates=1) and reason_content's reranking ("content")."""
    from smoogpt.eval.bench.describer import text_agreement_rows
    from smoogpt.text.lexicon import load_content_lexicon

    items = [(entry.name, alias, entry.locomotion) for entry in load_content_lexicon()
             for alias in entry.aliases[:aliases_per_content]]
    rows = []
    for mode in candidates:
        answers = [(pipeline.reason_content(alias) if mode == "content" else pipeline.reason_with_model(alias, candidates=mode)).parts
                   for _, alias, _ in items]
        checks = _share_rows(text_agreement_rows([(c, {"global": None, "parts": a})
                                                  for (c, _, _), a in zip(items, answers)], with_global=False))
        gait = [("runs" in a["left_leg"] or "runs" in a["right_leg"]) == (c in RUN_CONTENTS)
                for (c, _, loco), a in zip(items, answers) if loco]
        rows.append({"mode": "reason_content (reranked)" if mode == "content" else f"greedy ({mode} candidate)",
                     "candidates": mode, "sentences": len(items), "content_checks": checks,
                     "gait_right": int(sum(gait)), "gait_sentences": len(gait)})
    return rows


def _decode(pipeline, tokens: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    from smoogpt.motion.representation import joints_from_features

    with torch.no_grad():
        latents = pipeline.tokenizer.latents({p: torch.as_tensor(t) for p, t in tokens.items()})
        features = pipeline.tokenizer.decode_latents(latents).cpu().numpy().astype(np.float32)
    return features, joints_from_features(features)


def generation_quality(pipeline, records: list[dict], source, takes: dict, progress: bool = True,
                       desc: str = "") -> dict:
    """Tokens generated from a real take's part texts vs that take's tokens and motion."""
    from smoogpt.lm.prompts import window_tokens
    from smoogpt.eval.bench.describer import text_agreement_rows
    from smoogpt.text.describer import describe

    lm = pipeline.lm
    accuracy = {p: [] for p in sk.PART_NAMES}
    mpjpe, floor, generated_texts, contents = [], [], [], []
    tokens_out, start = 0, time.perf_counter()
    for record in tqdm(records, desc=desc, disable=not progress, dynamic_ncols=True):
        real = window_tokens(record, source, lm.vocab)
        length = len(real[sk.PART_NAMES[0]])
        seconds = length * pipeline.frames_per_token / sk.FPS
        generation = pipeline.generate(record["parts"], seconds=max(seconds, 1.0), use_diffusion=False)
        generated = {p: t[:length] for p, t in generation.tokens.items()}
        length = min(length, len(generated[sk.PART_NAMES[0]]))
        tokens_out += length * len(sk.PART_NAMES)
        for p in sk.PART_NAMES:
            accuracy[p].append(float(np.mean(generated[p][:length] == real[p][:length])))
        take = takes[record["meta"]["take_id"]]
        first, end = record["window"]
        real_joints = take.joints[first:end]
        features, joints = _decode(pipeline, generated)
        mpjpe.append(_root_aligned_mpjpe_mm(joints, real_joints))
        floor.append(_root_aligned_mpjpe_mm(_decode(pipeline, real)[1], real_joints))
        generated_texts.append(describe(features, max_words=None))
        contents.append(record["meta"]["content"])
    seconds = time.perf_counter() - start
    return {
        "n": len(records),
        "token_accuracy": {p: float(np.mean(v)) for p, v in accuracy.items()},
        "token_accuracy_mean": float(np.mean([np.mean(v) for v in accuracy.values()])),
        "mpjpe_root_aligned_mm": float(np.mean(mpjpe)),
        "mpjpe_root_aligned_mm_tokenizer_floor": float(np.mean(floor)),
        "motion_property_agreement": _share_rows(text_agreement_rows(zip(contents, generated_texts))),
        "ms_per_motion_token": 1000.0 * seconds / max(1, tokens_out),
    }


def text_sensitivity(pipeline, records: list[dict], texts_per_part: int = 12, length: int = 30) -> dict:
    """Does each part's stream depend on its text? Greedy streams from distinct part texts of
    the records, per part: the share of distinct streams and the mean share of positions
    where two streams differ (1.0 / 1.0: every text its own stream; 1/n / 0: text ignored)."""
    from smoogpt.lm.decoding import generate_part_motion
    from smoogpt.lm.prompts import text_to_part_prompt

    out = {}
    for part in sk.PART_NAMES:
        texts = list(dict.fromkeys(r["parts"][part] for r in records if r.get("parts")))[:texts_per_part]
        if len(texts) < 2:
            continue
        prompts = [text_to_part_prompt(part, t, length) for t in texts]
        streams = generate_part_motion(pipeline.lm, prompts, part, length, temperature=0.0, top_k=0).cpu().numpy()
        pairs = [(i, j) for i in range(len(texts)) for j in range(i + 1, len(texts))]
        out[part] = {"texts": len(texts),
                     "distinct_stream_share": len({tuple(s) for s in streams}) / len(texts),
                     "mean_disagreement": float(np.mean([np.mean(streams[i] != streams[j]) for i, j in pairs]))}
    return out


def combination_probe(pipeline, takes: list, seconds: float = 4.0, per_combination: int = 3,
                      progress: bool = True) -> list[dict]:
    """Part texts of a locomotion take and an arm take spliced; does the generated motion show both?"""
    from smoogpt.eval.bench.describer import PROPERTY_CHECKS
    from smoogpt.text.describer import describe

    checks = {name: (contents, fn) for name, contents, fn in PROPERTY_CHECKS}
    frames = int(seconds * sk.FPS)
    rows = []
    for name, walk_content, arm_content in tqdm(COMBINATIONS, desc="combinations", disable=not progress,
                                                dynamic_ncols=True):
        walks, arms = (_probe_takes(takes, content, frames, per_combination) for content in (walk_content, arm_content))
        ok = {"locomotion": 0, "arms": 0, "both": 0}
        count = 0
        for k in range(min(per_combination, len(walks), len(arms))):
            walk_texts, arm_texts = (describe(walks[k].features[:frames], max_words=None),
                                    describe(arms[k].features[:frames], max_words=None))
            parts = {**walk_texts["parts"], "left_arm": arm_texts["parts"]["left_arm"],
                     "right_arm": arm_texts["parts"]["right_arm"]}
            generation = pipeline.generate(parts, seconds=seconds, seed=k, use_diffusion=False)
            measured = describe(generation.features, max_words=None)
            loco = all(fn(walk_content, measured) for prop, (contents, fn) in checks.items()
                       if walk_content in contents and prop not in ("running", "walking, not running"))
            arm = all(fn(arm_content, measured) for prop, (contents, fn) in checks.items()
                      if arm_content in contents and prop not in ("stays in place",))
            ok["locomotion"] += loco
            ok["arms"] += arm
            ok["both"] += loco and arm
            count += 1
        rows.append({"combination": name, "n": count, **{f"{k}_share": (v / count if count else None)
                                                         for k, v in ok.items()}})
    return rows


def style_effect_probe(pipeline, content: str = "a person walks forward", seconds: float = 6.0,
                       seeds: int = 3, data_cache=None, real_walks: dict | None = None,
                       probes=STYLE_PROBES, composers=("rules", "model"), without_pace_control=("old",),
                       progress: bool = True) -> list[dict]:
    """Measured walk qualities per style: generated (mean of seeds) and real walks of that
    style (real_walks: style → joint arrays; default every Bandai walk take). Styles in
    without_pace_control get one more row (first composer) with the pace control off."""
    from smoogpt.motion.kinematics import measure

    if real_walks is None:
        from smoogpt.data import load_takes

        real_walks = {}
        for take in load_takes(cache_dir=data_cache):
            if take.content == "walk":
                real_walks.setdefault(take.style, []).append(take.joints)
    real = {style: [measure(j).summary() for j in joints] for style, joints in real_walks.items()}
    rows = []
    runs = [(style, data_style, composer, True) for style, data_style in probes
            for composer in ((None,) if style == "normal" else composers)]
    runs += [(style, data_style, composers[0], False) for style, data_style in probes if style in without_pace_control]
    for style, data_style, composer, control in tqdm(runs, desc="style effect", disable=not progress,
                                                     dynamic_ncols=True):
        measured, composed = [], None
        for seed in range(seeds):
            if style == "normal":
                parts = pipeline.reason_content(content, seed=seed).parts
                generation = pipeline.generate(parts, seconds=seconds, seed=seed, pace_control=control)
                composed = parts
            else:
                result = pipeline.stylize(content=content, style=style, seconds=seconds, seed=seed, composer=composer,
                                          pace_control=control)
                generation, composed = result.generation, result.composed
            measured.append(measure(generation.joints).summary())
        row = {"style": style, "composer": composer, "pace_control": control, "data_style": data_style,
               "seeds": seeds, "composed": composed,
               "generated": {k: float(np.mean([m[k] for m in measured])) for k in STYLE_MEASURES}}
        takes = real.get(data_style or "", [])
        row["real"] = {k: float(np.mean([m[k] for m in takes])) for k in STYLE_MEASURES} if takes else None
        row["real_takes"] = len(takes)
        rows.append(row)
    return rows


def pace_probe(pipeline, seconds: float = 6.0, seeds: int = 3, probes=PACE_PROBES) -> list[dict]:
    """Measured speed, step length and cadence of walks generated (diffusion head as
    shipped) from each (root text, legs text) pair, mean of `seeds` seeds: as the language
    model decodes them ("model") and after the pipeline's pace control ("controlled")."""
    from smoogpt.motion.kinematics import measure

    rows = []
    for root_text, legs_text in probes:
        parts = {"root": root_text, **PACE_WALK_PARTS, "left_leg": legs_text, "right_leg": legs_text}
        row = {"root": root_text, "legs": legs_text, "seeds": seeds}
        for key, control in (("model", False), ("controlled", True)):
            measured = [measure(pipeline.generate(parts, seconds=seconds, seed=seed, pace_control=control).joints
                                ).summary() for seed in range(seeds)]
            row[key] = {k: float(np.mean([m[k] for m in measured])) for k in PACE_MEASURES}
        rows.append(row)
    return rows


def _probe_takes(takes: list, content: str, frames: int, count: int) -> list:
    """Takes of a content long enough for the probe: normal style first, then any style."""
    long_enough = [t for t in takes if t.content == content and len(t.joints) >= frames]
    return sorted(long_enough, key=lambda t: (t.style != "normal", t.take_id))[:count]


def speed(pipeline, repeats: int = 3, seconds: float = 6.0) -> dict:
    """Per-stage and end-to-end seconds of stylize() for 6-s clips (models in memory)."""
    pipeline.stylize(content=SPEED_PROMPTS[0][0], style=SPEED_PROMPTS[0][1], seconds=seconds, seed=0)  # warm-up
    runs = []
    for r in range(repeats):
        for content, style in SPEED_PROMPTS:
            result = pipeline.stylize(content=content, style=style, seconds=seconds, seed=r)
            runs.append(dict(result.timings))
    stages = sorted({k for run in runs for k in run})
    median = {k: float(np.median([run.get(k, 0.0) for run in runs])) for k in stages}
    return {"clip_seconds": seconds, "runs": len(runs), "median_seconds": median,
            "end_to_end_median_seconds": median["total"],
            "end_to_end_ratio": median["total"] / seconds,
            "end_to_end_max_seconds": float(max(run["total"] for run in runs)),
            "used_diffusion": pipeline.diffusion is not None}


def benchmark_lm(pipeline, corpus_dir: str | Path, splits: tuple[str, ...] = ("test", "heldout_test"),
                 per_task: int = 24, generate_count: int = 12, speed_repeats: int = 3,
                 tokenizer_dir: str | Path | None = None, data_cache: str | Path | None = None,
                 seed: int = 0, progress: bool = True) -> dict:
    """Every measurement of the module docstring → a JSON-ready dict."""
    from smoogpt.data import load_takes
    from smoogpt.lm.prompts import load_corpus
    from smoogpt.pipeline import DEFAULT_ASSETS
    from smoogpt.lm.token_source import token_source_from_tokenizer

    torch.manual_seed(seed)
    corpus_dir = Path(corpus_dir)
    source = token_source_from_tokenizer(tokenizer_dir or DEFAULT_ASSETS / "tokenizer", data_cache)
    results: dict = {"benchmark": "lm", "splits": {}, "targets": TARGETS}
    for split in splits:
        path = corpus_dir / f"{split}.jsonl"
        if not path.is_file():
            raise InputError(f"{path} not found: build the corpus first (python -m smoogpt corpus build --out {corpus_dir})")
        records = load_corpus([path])
        rng = np.random.default_rng(seed)
        takes = {t.take_id: t for t in load_takes(split, cache_dir=data_cache)}
        real = [r for r in records if r.get("meta", {}).get("take_id") in takes]
        by_task = {
            "reason_text": [r for r in real if r["task"] == "reason" and r.get("source") == "text"],
            "reason_motion": [r for r in real if r["task"] == "reason" and r.get("source") == "motion"],
            "compose": [r for r in real if r["task"] == "compose" and r["meta"].get("kind") == "compose"],
            "compose_rules": [r for r in records if r["task"] == "compose" and r["meta"].get("kind") == "rule_compose"],
            "generate": [r for r in real if r["task"] == "generate" and r["meta"].get("kind") == "take"],
        }
        split_results = {}
        chosen_by_task = {task: _sample(records_, per_task, rng) for task, records_ in by_task.items()
                          if task != "generate"}
        for row, task, options in PART_TEXT_ROWS:
            if chosen_by_task.get(task):
                split_results[row] = part_text_quality(pipeline, chosen_by_task[task], source, progress=progress,
                                                       desc=f"{split} {row}", options=options)
        split_results["text_sensitivity"] = text_sensitivity(pipeline, by_task["generate"])
        chosen = _sample(by_task["generate"], generate_count, rng)
        if chosen:
            split_results["generate"] = generation_quality(pipeline, chosen, source, takes, progress=progress,
                                                           desc=f"{split} generate")
        results["splits"][split] = split_results
    results["combinations"] = combination_probe(pipeline, load_takes("test", cache_dir=data_cache),
                                                progress=progress)
    results["content_reasoning"] = content_reasoning(pipeline)
    results["style_effect"] = style_effect_probe(pipeline, data_cache=data_cache, progress=progress)
    results["pace"] = pace_probe(pipeline)
    results["speed"] = speed(pipeline, repeats=speed_repeats)
    results["machine"] = {"cpu_count": os.cpu_count(), "load_average_1min": os.getloadavg()[0],
                          "torch_threads": torch.get_num_threads(), "machine": platform.machine()}
    return results


def to_markdown(results: dict) -> str:
    """The benchmark's tables (the text of docs/lm.md's measurement section)."""
    lines = ["| split | task | n | chrF (mean of parts) | exact match (mean) | property agreement | "
             "targets' agreement |", "|---|---|---|---|---|---|---|"]
    for split, tasks in results["splits"].items():
        for task in PART_TEXT_TASKS:
            if task in tasks:
                r = tasks[task]
                agree, ceiling = r["property_agreement"], r["property_agreement_targets"]
                lines.append(f"| {split} | {task} | {r['n']} | {r['chrf_mean']:.1f} | "
                             f"{np.mean(list(r['exact_match'].values())):.2f} | "
                             f"{_fmt_share(agree)} | {_fmt_share(ceiling)} |")
    lines += ["", "chrF per part:", "", "| split | task | " + " | ".join(sk.PART_LABELS[p] for p in sk.PART_NAMES) + " |",
              "|---|---|" + "---|" * len(sk.PART_NAMES)]
    for split, tasks in results["splits"].items():
        for task in PART_TEXT_TASKS:
            if task in tasks:
                lines.append(f"| {split} | {task} | " + " | ".join(f"{tasks[task]['chrf'][p]:.1f}"
                                                                 for p in sk.PART_NAMES) + " |")
    lines += ["", "Generation from the real take's part texts (sampled at the pipeline's default temperature, "
              "seed 0, no diffusion head):", "",
              "| split | n | token accuracy (mean) | MPJPE root-aligned (mm) | tokenizer floor (mm) | "
              "motion does the content | ms / motion token |", "|---|---|---|---|---|---|---|"]
    for split, tasks in results["splits"].items():
        if "generate" in tasks:
            g = tasks["generate"]
            lines.append(f"| {split} | {g['n']} | {g['token_accuracy_mean']:.3f} | {g['mpjpe_root_aligned_mm']:.1f} | "
                         f"{g['mpjpe_root_aligned_mm_tokenizer_floor']:.1f} | "
                         f"{_fmt_share(g['motion_property_agreement'])} | {g['ms_per_motion_token']:.1f} |")
    lines += ["", "Does a part's stream depend on its text? Greedy 30-token streams from distinct part texts "
              "of the split's takes: share of distinct streams / mean share of positions where two streams differ:",
              "", "| split | " + " | ".join(sk.PART_LABELS[p] for p in sk.PART_NAMES) + " |",
              "|---|" + "---|" * len(sk.PART_NAMES)]
    for split, tasks in results["splits"].items():
        sens = tasks.get("text_sensitivity", {})
        if sens:
            lines.append(f"| {split} | " + " | ".join(
                f"{sens[p]['distinct_stream_share']:.2f} / {sens[p]['mean_disagreement']:.2f}" if p in sens else "–"
                for p in sk.PART_NAMES) + " |")
    lines += ["", "Combinations never seen together (part texts spliced from two takes, 4-s clips):", "",
              "| combination | n | locomotion shown | arms shown | both |", "|---|---|---|---|---|"]
    for row in results["combinations"]:
        lines.append(f"| {row['combination']} | {row['n']} | {_pct(row['locomotion_share'])} | "
                     f"{_pct(row['arms_share'])} | {_pct(row['both_share'])} |")
    if results.get("content_reasoning"):
        lines += ["", "Content sentences alone (3 aliases of each of the 24 contents, as the pipeline reasons a "
                  "content text): describer content checks on the part texts, and walk-or-run of the legs for "
                  "locomotion contents:", "", "| reasoning | sentences | content checks | legs walk/run right |",
                  "|---|---|---|---|"]
        for row in results["content_reasoning"]:
            lines.append(f"| {row['mode']} | {row['sentences']} | {_fmt_share(row['content_checks'])} | "
                         f"{row['gait_right']}/{row['gait_sentences']} |")
    if results.get("style_effect"):
        lines += ["", "Style effect on \"a person walks forward\" (generated: mean of "
                  f"{results['style_effect'][0]['seeds']} seeds, 6 s, full pipeline; real: Bandai walks of that "
                  "style, both datasets; speed m/s, step length m, angles in degrees, arm swing m):", "",
                  "| style | composer | " + " | ".join(f"{k} gen / real" for k in STYLE_MEASURES) + " |",
                  "|---|---|" + "---|" * len(STYLE_MEASURES)]
        for row in results["style_effect"]:
            real = row["real"]
            cells = [f"{row['generated'][k]:.2f} / " + (f"{real[k]:.2f}" if real else "–") for k in STYLE_MEASURES]
            composer = (row.get("composer") or "–") + ("" if row.get("pace_control", True) else ", no pace control")
            lines.append(f"| {row['style']} | {composer} | " + " | ".join(cells) + " |")
    if results.get("pace"):
        lines += ["", f"Pace: walks generated from a root text and a legs text (the other parts a plain walk's; "
                  f"mean of {results['pace'][0]['seeds']} seeds, 6 s, diffusion head on), as the language model "
                  "decodes them / after pace control (m/s, m, steps per minute):", "",
                  "| root text | legs text | " + " | ".join(f"{k} model / controlled" for k in PACE_MEASURES) + " |",
                  "|---|---|" + "---|" * len(PACE_MEASURES)]
        for row in results["pace"]:
            digits = {k: 0 if k == "cadence" else 2 for k in PACE_MEASURES}
            lines.append(f"| {row['root']} | {row['legs']} | " + " | ".join(
                f"{row['model'][k]:.{digits[k]}f} / {row['controlled'][k]:.{digits[k]}f}" for k in PACE_MEASURES) + " |")
    s = results["speed"]
    lines += ["", f"Speed, {s['runs']} clips of {s['clip_seconds']:g} s (median seconds per stage; "
              f"diffusion head {'on' if s['used_diffusion'] else 'not shipped'}):", "",
              "| " + " | ".join(s["median_seconds"]) + " |", "|" + "---|" * len(s["median_seconds"]),
              "| " + " | ".join(f"{v:.3f}" for v in s["median_seconds"].values()) + " |", "",
              f"End to end (text → motion, no rendering): median {s['end_to_end_median_seconds']:.2f} s "
              f"for a {s['clip_seconds']:g}-s clip, ratio {s['end_to_end_ratio']:.2f} "
              f"(target ≤ {TARGETS['end_to_end_ratio_6s']}); slowest {s['end_to_end_max_seconds']:.2f} s."]
    return "\n".join(lines) + "\n"


# Five examples for docs/lm.md: seen and held-out styles, a lexicon style, free text and an
# arm content, so that both what works and what does not are shown.
EXAMPLE_PROMPTS = (("a person walks forward", "old"), ("a person walks forward", "happily"),
                   ("a person waves with the right hand", "like a zombie"),
                   ("a person raises both hands", "sadly"), ("a person runs forward", "like a giant"))


def write_examples(pipeline, out_dir: str | Path, seconds: float = 4.0, prompts=EXAMPLE_PROMPTS) -> list[dict]:
    """stylize() each prompt; write a filmstrip PNG of each result into out_dir and return
    the texts of every stage (for docs/lm.md). Only generated motion is drawn."""
    from smoogpt.render import filmstrip_png
    from smoogpt.text.describer import describe

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    examples = []
    for index, (content, style) in enumerate(prompts):
        result = pipeline.stylize(content=content, style=style, seconds=seconds, seed=0)
        strip = filmstrip_png(result.generation.joints, out_dir / f"example_{index + 1}.png", n=6, size=(240, 320))
        examples.append({"content": content, "style": style, "content_parts": result.content.parts,
                         "style_parts": result.style.parts, "style_source": result.style.source,
                         "grounded_to": result.style.grounded_to, "composed": result.composed,
                         "measured": describe(result.generation.features)["parts"],
                         "strip": strip.name, "seconds": seconds})
    return examples


def examples_markdown(examples: list[dict], image_prefix: str = "") -> str:
    """The examples as markdown tables with their strips."""
    lines = []
    for i, ex in enumerate(examples, 1):
        source = ex["style_source"] + (f", grounded to {ex['grounded_to']}" if ex.get("grounded_to") else "")
        lines += [f"### {i}. \"{ex['content']}\" × \"{ex['style']}\"", "",
                  f"Style texts from: {source}.", "",
                  "| part | content | style | composed | measured on the result |", "|---|---|---|---|---|"]
        for part in sk.PART_NAMES:
            lines.append(f"| {sk.PART_LABELS[part]} | {ex['content_parts'][part]} | {ex['style_parts'][part]} | "
                         f"{ex['composed'][part]} | {ex['measured'][part]} |")
        lines += ["", f"![example {i}]({image_prefix}{ex['strip']})", ""]
    return "\n".join(lines)


def plot_training(logs: dict[str, dict], path: str | Path) -> Path:
    """Per-task training and validation loss of both stages, one panel per stage.

    logs: {stage: the trainer's log.json}; the logged training losses are single batches of
    one task each, so each task gets its own smoothed line."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(5.0 * len(logs), 3.6), dpi=110)
    for index, (stage, log) in enumerate(logs.items()):
        axis = figure.add_subplot(1, len(logs), index + 1)
        history = log.get("history", [])
        for n, task in enumerate(sorted({h["task"] for h in history})):
            points = [(h["step"], h["loss"]) for h in history if h["task"] == task]
            steps, losses = np.array(points).T
            width = min(7, len(losses))
            smooth = np.convolve(losses, np.ones(width) / width, mode="valid")
            line, = axis.plot(steps[width - 1:], smooth, lw=1.4, label=f"{task} (train)")
            val = [(v["step"], v["val_loss_by_task"][task]) for v in log.get("val_history", [])
                   if task in v.get("val_loss_by_task", {})]
            if val:
                axis.plot(*np.array(val).T, "o--", color=line.get_color(), ms=4, lw=1, label=f"{task} (val)")
        minutes = sum(h.get("step_time_s", 0.0) for h in history) * (log["step"] / max(1, len(history))) / 60
        axis.set_title(f"{stage}: {log['step']} steps, about {minutes:.0f} min")
        axis.set_xlabel("step")
        axis.set_ylabel("answer cross-entropy (nats/token)")
        axis.set_yscale("log")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path)
    return path


def _fmt_share(row: dict) -> str:
    return "–" if row["share"] is None else f"{row['share']:.2f} ({row['agree']}/{row['checks']})"


def _pct(value) -> str:
    return "–" if value is None else f"{100 * value:.0f}%"


__all__ = ["plot_training", "write_examples", "examples_markdown", "benchmark_lm", "part_text_quality", "generation_quality", "combination_probe", "style_effect_probe", "text_sensitivity", "content_reasoning", "speed", "to_markdown"]
