"""`bench all`'s open-contents section: the contents of the open sources, generated from their
labels and scored against their real test segments.

    retrieval = TextMotionRetrieval.from_pretrained("assets/evaluators/retrieval-open")
    section = run_open_contents(pipeline, retrieval, seeds=(0, 1, 2))
    write_open_outputs(section, Path("docs/results_open.json"), Path("docs/results_open.md"),
                       results_markdown=Path("docs/results.md"))

`python -m smoogpt bench all --tables open` runs this section alone (`--tables paper open`, the
default, runs both).

What runs:
- Real: the test segments of the open shard (CMU + DeepMimic) and of the HDM05 shard (CC BY-SA
  3.0), by the frozen per-source split of docs/data.md (`smoogpt.data.open_contents`).
- Generated: for every content of those test segments and every seed, `pipeline.stylize` of a
  sentence of the label with the default style ("normal"), `clip_seconds` long. Seed 0 asks the
  label's canonical text ("{first alias} {first normal phrase}", `LabelTexts.canonical`), every
  other seed a seeded draw among the label's paraphrases (`LabelTexts.sample`): retrieval is
  deterministic, so a seed that only changed the seed argument would repeat the same clip.
- Scores, open shard: the open evaluator (`assets/evaluators/retrieval-open`, trained on the open
  shard's train segments only) ranks each clip against the canonical texts of every content of the
  open test pool ("within their own pool": the pool is all of them, so no draw), R-Precision top-1
  and top-3 and MM-Dist; FS-Ratio (`metrics.fs_ratio`) of each clip; per content and overall, for
  the generated clips and the real segments alike. `fs_ratio_to_real` = generated / real; overall,
  the ratio of the means over contents (`fs_ratio_content_mean`: the clips are balanced per content,
  the real segments are not), `fs_ratio` there being the plain mean over clips or segments.
- Reference: the real test segments as the pipeline's part tokenizer reconstructs them and the
  rigid fit ships them ("real_tokenized", `PartTokenizer.reconstruct_as_generated`; no foot
  cleaning or constraints): what the tokenizer alone does to these contents.
- HDM05 shard: FS-Ratio only. No evaluator may be trained on CC BY-SA data for this project, and
  the open evaluator never saw these takes, so no content score is given for them.

Nothing here writes part texts: a content grounded to an HDM05 template keeps its texts in that
shard's own files.
"""

from __future__ import annotations

import json
import logging
import time
from collections import defaultdict
from pathlib import Path
from typing import Sequence

import numpy as np
from tqdm import tqdm

from smoogpt.eval import metrics

log = logging.getLogger(__name__)

DEFAULT_STYLE = "normal"
DEFAULT_SEEDS = (0, 1, 2)
CLIP_SECONDS = 6.0
R_PRECISION_TARGET = 0.8       # issue 34: R-P top-3 within the open pool
FS_RATIO_TO_REAL_TARGET = 1.2  # issue 34: FS-Ratio at most 1.2x the real segments'
SHARDS = ("open", "hdm05")
LINK_BEGIN, LINK_END = "<!-- open-contents -->", "<!-- /open-contents -->"
HDM05_NOTE = ("HDM05 (CC BY-SA 3.0): FS-Ratio only. No evaluator of this project is trained on CC BY-SA "
              "data, and the open evaluator never saw these takes, so no content score is given.")


def label_text(label_texts, content: str, seed: int) -> str:
    """The sentence asked for `content` at `seed`: the canonical text at seed 0, else a seeded paraphrase."""
    if seed == 0:
        return label_texts.canonical(content, DEFAULT_STYLE)
    return label_texts.sample(content, DEFAULT_STYLE, np.random.default_rng([seed, sum(map(ord, content))]))


def bank_ranks(motion_emb: np.ndarray, own_index: Sequence[int], bank_emb: np.ndarray) -> np.ndarray:
    """Rank of each motion's own text among every bank text, by Euclidean distance (0: nearest);
    the pool is the whole bank. motion_emb (N, D), own_index (N,), bank_emb (L, D) → int (N,)."""
    motion_emb = np.asarray(motion_emb, dtype=np.float64)
    bank_emb = np.asarray(bank_emb, dtype=np.float64)
    own = np.asarray(own_index, dtype=np.int64)
    dist = np.linalg.norm(motion_emb[:, None, :] - bank_emb[None, :, :], axis=-1)    # (N, L)
    return (dist < dist[np.arange(len(own)), own][:, None]).sum(1)


def _retrieval_scores(ranks: np.ndarray, dists: np.ndarray) -> dict:
    return {"r_precision_top1": round(float(np.mean(ranks < 1)), 4),
            "r_precision_top3": round(float(np.mean(ranks < 3)), 4),
            "mm_dist": round(float(np.mean(dists)), 4)}


def _ratio(generated: float | None, real: float | None) -> float | None:
    if generated is None or real is None or real <= 0:
        return None
    return round(generated / real, 3)


def _generate(pipeline, content: str, text: str, seed: int, seconds: float) -> dict:
    started = time.perf_counter()
    result = pipeline.stylize(content=text, style=DEFAULT_STYLE, seconds=seconds, seed=seed)
    texts = result.content
    understanding = texts.understanding or {}
    return {"content": content, "text": text, "seed": seed, "joints": result.generation.joints,
            "features": result.generation.features, "source": texts.source, "grounded_to": texts.grounded_to,
            "known": bool(understanding.get("known", True)), "note": (understanding.get("note") or "")[:200] or None,
            "seconds": round(time.perf_counter() - started, 3)}


def _group_scores(items: Sequence[tuple[str, np.ndarray, np.ndarray]], contents: Sequence[str], retrieval,
                  bank: np.ndarray | None) -> tuple[dict, dict, np.ndarray | None]:
    """items: (content, features, joints) of one group (real segments, their reconstructions, clips).
    → ({content: scores}, overall scores, each item's rank or None)."""
    fs = np.array([metrics.fs_ratio(joints) for _, _, joints in items])
    labels = np.array([content for content, _, _ in items])
    ranks = dists = None
    if bank is not None and items:
        emb = retrieval.encode_motion([features for _, features, _ in items])
        own = np.array([list(contents).index(c) for c in labels])
        ranks, dists = bank_ranks(emb, own, bank), np.linalg.norm(emb - bank[own], axis=1)

    def scores(mask: np.ndarray) -> dict:
        if not mask.any():
            return {"n": 0, "fs_ratio": None}
        out = {"n": int(mask.sum()), "fs_ratio": round(float(fs[mask].mean()), 4)}
        if ranks is not None:
            out.update(_retrieval_scores(ranks[mask], dists[mask]))
        return out
    return ({c: scores(labels == c) for c in contents}, scores(np.ones(len(items), bool)), ranks)


def _score_shard(shard: str, segments: Sequence, clips: Sequence[dict], retrieval, label_texts,
                 tokenizer=None) -> dict:
    """Per-content and overall scores of one shard's generated clips, real segments and (with a
    tokenizer) the real segments as that tokenizer reconstructs them and a generator ships them."""
    from smoogpt.motion.representation import joints_from_features

    contents = sorted({s.content for s in segments})
    scored = retrieval is not None and shard == "open" and len(contents) >= 3
    bank = (retrieval.encode_text([label_texts.canonical(c, DEFAULT_STYLE) for c in contents]) if scored else None)
    groups = {"real": [(s.content, s.features, s.joints) for s in segments],
              "smoogpt": [(c["content"], c["features"], c["joints"]) for c in clips]}
    if tokenizer is not None:
        shipped = [tokenizer.reconstruct_as_generated(s.features) for s in segments]
        groups["real_tokenized"] = [(s.content, f, joints_from_features(f)) for s, f in zip(segments, shipped)]
    per_content = {c: {} for c in contents}
    overall = {}
    for name, items in groups.items():
        by_content, overall[name], ranks = _group_scores(items, contents, retrieval, bank)
        for c in contents:
            per_content[c][name] = by_content[c]
        if name == "smoogpt" and ranks is not None:
            for clip, rank in zip(clips, ranks):
                clip["rank"] = int(rank)
    # The overall ratio compares content means: the clips are balanced per content, the real
    # segments are not (6 of the 17 open ones are dances, 4 basketball).
    for name in groups:
        values = [per_content[c][name]["fs_ratio"] for c in contents if per_content[c][name]["fs_ratio"] is not None]
        overall[name]["fs_ratio_content_mean"] = round(float(np.mean(values)), 4) if values else None
    key = {None: "fs_ratio_content_mean"}
    for content, row in [*per_content.items(), (None, overall)]:
        mine = [c for c in clips if content is None or c["content"] == content]
        row["smoogpt"]["known_share"] = round(float(np.mean([c["known"] for c in mine])), 4) if mine else None
        # Paraphrases often ground to one template, and retrieval is deterministic: n counts clips,
        # this counts different motions among them.
        row["smoogpt"]["distinct_clips"] = len({(c["content"], np.asarray(c["joints"]).tobytes()) for c in mine})
        fs = key.get(content, "fs_ratio")
        row["fs_ratio_to_real"] = _ratio(row["smoogpt"][fs], row["real"][fs])
        if "real_tokenized" in row:
            row["tokenized_fs_ratio_to_real"] = _ratio(row["real_tokenized"][fs], row["real"][fs])
    out = {"contents": contents, "pool_size": len(contents) if scored else None, "scored_by_evaluator": scored,
           "overall": overall, "per_content": per_content, "test_segments": [s.take_id for s in segments]}
    if shard == "hdm05":
        out["note"] = HDM05_NOTE
    return out


def evaluator_record(retrieval, section: dict, compare_with_data: bool) -> dict | None:
    """What the open evaluator learnt from, and whether that is still the open shard's train
    segments (`current`; None when not compared) and covers every content of the open pool."""
    if retrieval is None:
        return None
    from smoogpt.eval.retrieval import training_data_record

    trained = getattr(retrieval, "trained_on", None) or {}
    out = {"licence": getattr(retrieval, "licence", None), "trained_on": trained or None, "current": None,
           "unknown_contents": sorted(set(section["shards"].get("open", {}).get("contents", []))
                                      - set(trained.get("contents", []))) if trained else None}
    if compare_with_data and trained:
        from smoogpt.data.open_contents import open_content_segments

        now = training_data_record(open_content_segments("train", shard="open"))
        out["current"] = now["fingerprint"] == trained.get("fingerprint")
        if not out["current"]:
            log.warning("the open evaluator was trained on other segments than the open shard's train "
                        "segments now (%d then, %d now): retrain it (configs/retrieval_open.json)",
                        trained.get("takes", 0), now["takes"])
    return out


def check_open_targets(section: dict) -> list[dict]:
    """The issue's two targets on the open contents (R-P top-3 on the open shard; FS-Ratio ratio on both)."""
    out = []
    open_ = section["shards"].get("open")
    if open_ and open_["scored_by_evaluator"]:
        v = open_["overall"]["smoogpt"].get("r_precision_top3")
        out.append({"target": "open contents, smoogpt: R-P top-3 within the open pool", "value": v,
                    "threshold": f">= {R_PRECISION_TARGET}", "met": None if v is None else bool(v >= R_PRECISION_TARGET),
                    "failing_contents": sorted(c for c, row in open_["per_content"].items()
                                               if (row["smoogpt"].get("r_precision_top3") or 0) < R_PRECISION_TARGET)})
    for shard, data in section["shards"].items():
        v = data["overall"]["fs_ratio_to_real"]
        out.append({"target": f"{shard} contents, smoogpt: FS-Ratio / real test segments' FS-Ratio", "value": v,
                    "threshold": f"<= {FS_RATIO_TO_REAL_TARGET}",
                    "met": None if v is None else bool(v <= FS_RATIO_TO_REAL_TARGET),
                    "failing_contents": sorted(c for c, row in data["per_content"].items()
                                               if row["fs_ratio_to_real"] is not None
                                               and row["fs_ratio_to_real"] > FS_RATIO_TO_REAL_TARGET)})
    return out


def run_open_contents(pipeline, retrieval, seeds: Sequence[int] = DEFAULT_SEEDS, seconds: float = CLIP_SECONDS,
                      shards: Sequence[str] = SHARDS, segments: dict | None = None, label_texts=None,
                      progress: bool = True, tokenized_reference: bool = True) -> dict:
    """Generate every test content of `shards` with `pipeline` over `seeds` and score it (module doc).

    retrieval: the open evaluator (None: FS-Ratio only everywhere). segments: {shard: [Segment]}
    instead of the open test segments (tests). tokenized_reference: also score the real segments
    as the pipeline's part tokenizer reconstructs them (`reconstruct_as_generated`), the ceiling
    of anything generated through it. → the JSON-able section."""
    from smoogpt.data.open_sources import SourceMissingError
    from smoogpt.data.open_contents import open_content_segments
    from smoogpt.eval.retrieval import LabelTexts

    started = time.perf_counter()
    label_texts = label_texts or LabelTexts()
    section = {"about": "bench all, open contents: smoogpt generations of every open test content's label "
                        "(default style) against the real test segments (smoogpt/eval/bench/open_contents_suite.py)",
               "style": DEFAULT_STYLE, "seeds": list(seeds), "clip_seconds": seconds, "shards": {}, "missing": []}
    records = []
    for shard in shards:
        if segments is not None:
            shard_segments = list(segments.get(shard, []))
        else:
            try:
                shard_segments = open_content_segments("test", shard=shard)
            except SourceMissingError as error:
                section["missing"].append({"shard": shard, "reason": str(error)})
                continue
        if not shard_segments:
            section["missing"].append({"shard": shard, "reason": "no test segments"})
            continue
        contents = sorted({s.content for s in shard_segments})
        jobs = [(c, seed) for c in contents for seed in seeds]
        clips = [_generate(pipeline, c, label_text(label_texts, c, seed), seed, seconds)
                 for c, seed in tqdm(jobs, desc=f"open contents ({shard})", unit="clip", disable=not progress)]
        tokenizer = getattr(pipeline, "tokenizer", None) if tokenized_reference else None
        section["shards"][shard] = _score_shard(shard, shard_segments, clips, retrieval, label_texts, tokenizer)
        for clip in clips:
            records.append({"shard": shard, **{k: v for k, v in clip.items() if k not in ("joints", "features")},
                            "fs_ratio": round(float(metrics.fs_ratio(clip["joints"])), 4)})
    section["evaluator"] = evaluator_record(retrieval, section, segments is None)
    section["clips"] = records
    section["seconds_per_6s_clip"] = (round(float(np.median([r["seconds"] for r in records])) * 6.0 / seconds, 3)
                                      if records else None)
    section["targets"] = check_open_targets(section)
    section["wall_seconds"] = round(time.perf_counter() - started, 1)
    return section


# --- report --------------------------------------------------------------------------------
def _cell(value) -> str:
    return "–" if value is None else (f"{value:.3f}" if isinstance(value, float) else str(value))


def plot_per_content(section: dict, path: Path) -> Path:
    """Bar charts per content: R-P top-3 (open shard) and FS-Ratio (both shards), real (and as the
    tokenizer ships it) vs smoogpt."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = []
    open_ = section["shards"].get("open")
    if open_ and open_["scored_by_evaluator"]:
        panels.append(("open: R-P top-3 (pool of %d)" % open_["pool_size"], open_, "r_precision_top3",
                       R_PRECISION_TARGET))
    for shard, data in section["shards"].items():
        panels.append((f"{shard}: FS-Ratio", data, "fs_ratio", None))
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 3.2 * len(panels)), squeeze=False)
    for ax, (title, data, key, line) in zip(axes[:, 0], panels):
        names = data["contents"]
        x = np.arange(len(names))
        bars = [(who, color) for who, color in (("real", "#888888"), ("real_tokenized", "#c7a252"),
                                                  ("smoogpt", "#2b6cb0")) if who in data["overall"]]
        width = 0.8 / len(bars)
        for i, (who, color) in enumerate(bars):
            values = [data["per_content"][c][who].get(key) for c in names]
            ax.bar(x + (i - (len(bars) - 1) / 2) * width, [np.nan if v is None else v for v in values], width,
                   label={"real_tokenized": "real via tokenizer"}.get(who, who), color=color)
        if line is not None:
            ax.axhline(line, color="#c53030", linestyle="--", linewidth=1, label=f"target {line}")
        ax.set_xticks(x, names, rotation=30, ha="right")
        ax.set_title(title)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def open_markdown(section: dict, figure: str | None = None) -> str:
    lines = ["# bench all: open contents", "",
             "Every content of the open sources' test segments (docs/data.md: frozen per-source split), generated by "
             f"`smoogpt` from its label with the default style ({section['style']}), seeds {section['seeds']} (seed 0 the "
             "label's canonical text, the others seeded paraphrases), "
             f"{section['clip_seconds']:g}-s clips, against the real test segments. R-P and MM-Dist from the open "
             "evaluator (`assets/evaluators/retrieval-open`, trained on the open shard's CMU and DeepMimic train "
             "segments only; validity in docs/evaluators.md), each clip against the canonical texts of every content "
             "of the open test pool. Written by `python -m smoogpt bench all --tables open` "
             "(`smoogpt/eval/bench/open_contents_suite.py`).", "", "## Targets (issue 34)", "",
             "| target | value | threshold | met | failing contents |", "|---|---|---|---|---|"]
    evaluator = section.get("evaluator") or {}
    if evaluator.get("current") is False or evaluator.get("unknown_contents"):
        lines.insert(-4, f"**The open evaluator is out of date**: trained on other segments than the open shard's "
                         f"train segments now (contents it never saw: {', '.join(evaluator.get('unknown_contents') or []) or 'none'}); "
                         "retrain it with configs/retrieval_open.json.\n")
    for t in section["targets"]:
        lines.append(f"| {t['target']} | {_cell(t['value'])} | {t['threshold']} | "
                     f"{'–' if t['met'] is None else ('yes' if t['met'] else 'no')} | {', '.join(t['failing_contents']) or '–'} |")
    for shard, data in section["shards"].items():
        lines += ["", f"## {shard} shard ({len(data['test_segments'])} real test segments, {len(data['contents'])} contents)", ""]
        if data.get("note"):
            lines += [data["note"], ""]
        keys = ("n", "r_precision_top3", "mm_dist", "fs_ratio") if data["scored_by_evaluator"] else ("n", "fs_ratio")
        titles = {"n": "n", "r_precision_top3": "R-P top-3", "mm_dist": "MM-Dist", "fs_ratio": "FS"}
        groups = [g for g in ("real", "real_tokenized", "smoogpt") if g in data["overall"]]
        names = {"real": "real", "real_tokenized": "real via tokenizer", "smoogpt": "smoogpt"}
        head = ["content"] + [f"{names[g]} {titles[k]}" for g in groups for k in keys] + ["smoogpt FS / real"]
        if "real_tokenized" in groups:
            head.append("tokenized FS / real")
        head.append("known")
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        overall = data["overall"]
        by_content_mean = {g: {"fs_ratio": overall[g]["fs_ratio_content_mean"]} for g in groups}
        plain = {g: {k: v for k, v in overall[g].items() if k != "fs_ratio_content_mean"} for g in groups}
        rows = list(data["per_content"].items()) + [
            ("**overall** (every clip / segment)", {**plain, "fs_ratio_to_real": None}),
            ("**overall, mean over contents** (the targets' ratio)",
             {**by_content_mean, **{k: overall[k] for k in ("fs_ratio_to_real", "tokenized_fs_ratio_to_real")
                                   if k in overall}})]
        for content, row in rows:
            cells = [_cell(row[g].get(k)) for g in groups for k in keys] + [_cell(row.get("fs_ratio_to_real"))]
            if "real_tokenized" in groups:
                cells.append(_cell(row.get("tokenized_fs_ratio_to_real")))
            cells.append(_cell(row["smoogpt"].get("known_share")))
            lines.append(f"| {content} | " + " | ".join(cells) + " |")
        if "real_tokenized" in groups:
            lines += ["", "\"real via tokenizer\": the real test segments as the shipped part tokenizer reconstructs "
                      "them and the rigid fit ships them (`PartTokenizer.reconstruct_as_generated`; no foot cleaning "
                      "or constraints): what that tokenizer alone does to these contents."]
    if figure:
        lines += ["", f"![per-content R-P top-3 and FS-Ratio, real vs smoogpt]({figure})"]
    lines += ["", "## Every generated clip", "", "| shard | content | text | seed | source | grounded to | known | rank | FS |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in section["clips"]:
        lines.append(f"| {r['shard']} | {r['content']} | {r['text']} | {r['seed']} | {r['source']} | "
                     f"{r['grounded_to'] or '–'} | {'yes' if r['known'] else 'no'} | {_cell(r.get('rank'))} | {r['fs_ratio']:.3f} |")
    lines += ["", "## Reading these numbers", "",
              "- smoogpt makes an open content from the open memory shard, whose windows are the open *train* "
              "segments the open evaluator learnt from (as the paper tables' memory and evaluator share the Bandai "
              "train takes): a high R-P says the clip is recognisably that content's motion, not that it is new "
              "motion. The real rows are test segments neither saw.",
              "- Paraphrases often ground to the same content template and retrieval is deterministic, so a "
              "content's clips may repeat (`distinct_clips` in the JSON): n counts clips, not independent motions.",
              "- Most contents have one real test segment, so a per-content real FS-Ratio is one take's; the "
              "targets' ratio compares the means over contents.",
              "- HDM05 test segments are short; one under 2.4 s is held still on its first and last pose "
              "(`open_contents.lengthen`), which counts as no skating.",
              "- A content the tokenizer cannot reproduce is said to be not known and stands calmly (`known` 0; "
              f"here: {', '.join(sorted({r['content'] for r in section['clips'] if not r['known']})) or 'none'}): "
              "its FS-Ratio is that of a standing idle."]
    for m in section["missing"]:
        lines += ["", f"Not measured: {m['shard']} ({m['reason']})"]
    lines += ["", f"Wall time {section['wall_seconds']} s; median {section['seconds_per_6s_clip']} s per 6-s clip."]
    return "\n".join(lines) + "\n"


def _link_block(markdown_path: Path, results_markdown: Path, section: dict) -> str:
    import os

    rel = os.path.relpath(markdown_path, results_markdown.parent)
    summary = "; ".join(f"{t['target']}: {_cell(t['value'])} ({t['threshold']})" for t in section["targets"])
    return f"{LINK_BEGIN}\n## Open contents (CMU, DeepMimic, HDM05)\n\n[{rel}]({rel}): {summary}.\n{LINK_END}\n"


def write_open_outputs(section: dict, json_path: Path | None, markdown_path: Path | None,
                       results_markdown: Path | None = None) -> dict[str, Path]:
    """JSON, markdown and the per-content bar chart (`<markdown stem>_per_content.png`); with
    `results_markdown`, a marked link block in that file is replaced (or appended)."""
    written = {}
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(section, indent=1) + "\n")
        written["json"] = json_path
    if markdown_path is not None:
        figure = plot_per_content(section, markdown_path.with_name(markdown_path.stem + "_per_content.png"))
        markdown_path.write_text(open_markdown(section, figure.name))
        written.update(markdown=markdown_path, figure=figure)
        if results_markdown is not None and results_markdown.is_file():
            text = results_markdown.read_text()
            block = _link_block(markdown_path, results_markdown, section)
            if LINK_BEGIN in text and LINK_END in text:
                head, rest = text.split(LINK_BEGIN, 1)
                text = head + block + rest.split(LINK_END, 1)[1].lstrip("\n")
            else:
                text = text.rstrip("\n") + "\n\n" + block
            results_markdown.write_text(text)
            written["link"] = results_markdown
    return written


__all__ = ["run_open_contents", "write_open_outputs", "check_open_targets", "bank_ranks", "label_text",
           "open_markdown", "HDM05_NOTE"]
