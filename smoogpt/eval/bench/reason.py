"""`bench reason`: does content reasoning say what the sentence says?

    results = run_reason_bench(pipeline, takes)        # takes: test takes for motion reading
    write_reason_report(results, "docs/reason.json", "docs/reason.md")

The sentences are `assets/bench/reason_sentences.json`: 208 hand-written sentences (every
content in six phrasings of the developers' own, ten locomotion + gesture combinations and
54 sentences outside the data), each annotated with what it states — content, travel
direction, turn side, limb side, gait, speed, repeats. A third of the first 184 is the
frozen `heldback` split: no rule, threshold or lexicon entry was tuned on it, and it is
reported apart. `heldback-2` (24 out-of-data sentences) was written later, after one
heldback answer was known to be wrong and before the unknown-motion lexicon was widened; its
one blind run, with the old lexicon, found 21 of 24 honest. The widening then took in the
three motions it missed as well, so neither split measures the widened lexicon blind;
`heldback-3` (20 more) was written after the widening and before any run on it: blind to
its results, though not to the lexicon (the same developer wrote both).

Per split and reasoner (`grounded`: `SMooGPT.reason_content`, the default; `model`: the
language model's reasoner as shipped before grounding, `reason_content(grounded=False)`):
- content checks: the describer's content-label claims (`PROPERTY_CHECKS`: a raised arm,
  a waving arm, stays in place, backward, turning left, ...) and the gait (both legs walk,
  run or stand), read from the six texts with the describer's own readers;
- modifier accuracy: each stated direction, limb side and turn sign found in the texts
  (and never its opposite) — speed and repeats are reported beside it;
- grounding top-1: the content the reasoner used (grounded) or the nearest known content
  shown to the user (model) equals the annotation;
- out-of-data sentences (outside the Bandai data): none may crash; a claim of a known content
  counts as honest only when the annotation lists it as an acceptable nearest one, or as one of
  the open sources' contents that answer the sentence rightly (`open_data`, annotated once the
  open data held them: "someone sits down on a chair" answered by "sit down"). Both the shares
  with and without `open_data` are reported, so the figure is comparable with earlier runs.
Motion reading: on real test takes, the describer and the model's motion reasoner, scored
by the same content checks, and how often both legs name the same gait.
Free style texts (`assets/bench/style_phrases.json`, tune and frozen heldback splits): the
body-part clauses each states are in its part texts, the clauses it negates are not, and the
style it names is the one used — the phrase reading (`reason_style`, default) against
grounding the whole text (`reason_style(read_phrases=False)`).
"""

from __future__ import annotations

import json
import re
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from tqdm import tqdm

from smoogpt.paths import ASSETS_DIR
from smoogpt.eval.bench.content import shown_parts
from smoogpt.eval.bench.describer import text_agreement_rows
from smoogpt.eval.bench.report import write_report
from smoogpt.text.describer import says_direction, says_raised, says_turning, says_waving

DEFAULT_SENTENCES = ASSETS_DIR / "bench" / "reason_sentences.json"
DEFAULT_STYLE_PHRASES = ASSETS_DIR / "bench" / "style_phrases.json"
STYLE_READERS = ("phrases", "whole")
# heldback-2: out-of-data sentences written later, before the unknown-motion lexicon was widened (once
# run blind with the old lexicon: 21 of 24 honest)
# heldback-3: out-of-data sentences written after the widening, before any run on them
SPLITS = ("tune", "heldback", "heldback-2", "heldback-3")
REASONERS = ("grounded", "model")
TARGETS = {"content_checks": 0.95, "modifier_accuracy": 0.98, "grounding_top1": 0.95}
MOTION_TAKES_PER_CONTENT = 3

_RUNS = re.compile(r"\b(runs|sprints)\b")
_WALKS = re.compile(r"\b(walks|takes (?:short|normal|long) steps)\b")
_STANDS = re.compile(r"\b(stands|stays planted)\b")
_SLOW = re.compile(r"\b(slowly|slow pace)\b")
_FAST = re.compile(r"\b(quickly|fast|fast pace|very quickly|full speed)\b")
_COUNT = {1: "once", 2: "twice", 3: "three times"}


def load_sentences(path: str | Path | None = None) -> list[dict]:
    data = json.loads(Path(path or DEFAULT_SENTENCES).read_text())
    return list(data["sentences"])


def _leg_gait(text: str) -> str | None:
    """The gait a leg text names; a leg that only kicks stands its ground (a kick in place)."""
    if _RUNS.search(text):
        return "run"
    if _WALKS.search(text):
        return "walk"
    return "still" if _STANDS.search(text) or re.search(r"\bkicks\b", text) else None


def _gait_check(gait: str, parts: dict) -> bool:
    return all(_leg_gait(parts[f"{side}_leg"]) == gait for side in ("left", "right"))


def _acts(content: str, parts: dict, side: str) -> bool | None:
    """Whether the `side` limb does the content's action, by the describer's readers (None:
    no reader for this content)."""
    if content.startswith("wave"):
        return says_waving(parts[f"{side}_arm"])
    if content.startswith("raise-up"):
        return says_raised(parts[f"{side}_arm"])
    if content == "kick":
        return bool(re.search(r"\bkicks\b", parts[f"{side}_leg"]))
    if content == "punch":
        return bool(re.search(r"\bpunch", parts[f"{side}_arm"]))
    return None


def sentence_checks(entry: dict, parts: dict) -> dict[str, list[bool]]:
    """The annotation of one sentence checked against six part texts: {kind: [passed, ...]}
    for kinds "content", "direction", "side", "turn", "speed", "repeats"."""
    checks: dict[str, list[bool]] = defaultdict(list)
    content, gesture = entry["content"], entry.get("gesture")
    rows = text_agreement_rows([(content, {"global": None, "parts": parts})], with_global=False)
    if gesture:   # the gesture's arm claims; its "stays in place" does not hold on a walk
        rows += [r for r in text_agreement_rows([(gesture, {"global": None, "parts": parts})], with_global=False)
                 if r["property"] != "stays in place"]
    checks["content"] += [r["agree"] == r["takes"] for r in rows]
    if entry.get("gait") in ("walk", "run", "still"):
        checks["content"].append(_gait_check(entry["gait"], parts))
    if entry.get("direction"):
        checks["direction"].append(says_direction(parts["root"], entry["direction"]))
    if entry.get("turn"):
        other = "right" if entry["turn"] == "left" else "left"
        checks["turn"].append(says_turning(parts["root"], entry["turn"]) and not says_turning(parts["root"], other))
    actor = gesture or content
    if entry.get("sides"):
        for side in ("left", "right"):
            acts = _acts(actor, parts, side)
            if acts is not None:
                checks["side"].append(acts == (side in entry["sides"]))
    if entry.get("speed"):
        where = parts["root"] if (content or "").startswith(("walk", "run", "dash")) else " ".join(parts.values())
        reader = _SLOW if entry["speed"] == "slow" else _FAST
        checks["speed"].append(bool(reader.search(where)))
    if entry.get("repeats") in _COUNT:
        checks["repeats"].append(_COUNT[entry["repeats"]] in " ".join(parts.values()))
    return dict(checks)


def _share(values: list[bool]) -> float | None:
    return round(float(np.mean(values)), 4) if values else None


def _reason(pipeline, reasoner: str, text: str):
    return pipeline.reason_content(text, grounded=(reasoner == "grounded"))


def score_sentences(pipeline, entries: list[dict], reasoner: str, progress: bool = True) -> dict:
    """One reasoner on a list of sentences → shares and per-sentence rows."""
    pooled: dict[str, list[bool]] = defaultdict(list)
    grounding, rows, seconds, crashes, claims, bandai_claims = [], [], [], 0, [], []
    for entry in tqdm(entries, desc=f"reason ({reasoner})", disable=not progress, dynamic_ncols=True):
        start = time.perf_counter()
        try:
            texts = _reason(pipeline, reasoner, entry["text"])
        except Exception as error:   # a crash is a result here: counted and reported
            crashes += 1
            rows.append({"text": entry["text"], "error": f"{type(error).__name__}: {error}"})
            continue
        seconds.append(time.perf_counter() - start)
        understanding = texts.understanding or {}
        used = understanding.get("content") if reasoner == "grounded" else texts.grounded_to
        row = {"text": entry["text"], "content": entry["content"], "used": used,
               "gesture_used": understanding.get("gesture"), "note": understanding.get("note"),
               "parts": shown_parts(pipeline, texts.parts, used)}
        if entry["known"]:
            checks = sentence_checks(entry, texts.parts)
            for kind, values in checks.items():
                pooled[kind] += values
            right = used == entry["content"] and (not entry.get("gesture") or reasoner != "grounded"
                                                   or understanding.get("gesture") == entry["gesture"])
            grounding.append(right)
            row["checks"] = {k: [bool(v) for v in vs] for k, vs in checks.items()}
        else:
            known = bool(understanding.get("known")) if reasoner == "grounded" else texts.grounded_to is not None
            honest = not known or used in (entry.get("nearest") or [])
            answered = known and used in (entry.get("open_data") or [])
            claims.append(honest or answered)
            bandai_claims.append(honest)
            row["claimed_known"] = known
            row["honest"] = honest or answered
            row["answered_by_open_data"] = answered
        rows.append(row)
    modifiers = pooled["direction"] + pooled["side"] + pooled["turn"]
    return {
        "sentences": len(entries),
        "known_sentences": sum(1 for e in entries if e["known"]),
        "content_checks": _share(pooled["content"]),
        "modifier_accuracy": _share(modifiers),
        "modifiers": {k: {"share": _share(pooled[k]), "checks": len(pooled[k])}
                      for k in ("direction", "side", "turn", "speed", "repeats")},
        "grounding_top1": _share(grounding),
        "out_of_data": {"sentences": len(claims), "honest": _share(claims), "crashes": crashes,
                        "honest_without_open_data": _share(bandai_claims),
                        "answered_by_open_data": sum(1 for r in rows if r.get("answered_by_open_data"))},
        "seconds_per_sentence": round(float(np.mean(seconds)), 4) if seconds else None,
        "rows": rows,
    }


def motion_reading(pipeline, takes, per_content: int = MOTION_TAKES_PER_CONTENT, progress: bool = True) -> dict:
    """Real takes read by the describer and by the model's motion reasoner: content checks and
    leg gait agreement. Takes: the first `per_content` of each content (sorted by id)."""
    by_content: dict[str, list] = defaultdict(list)
    for take in sorted(takes, key=lambda t: t.take_id):
        if len(by_content[take.content]) < per_content:
            by_content[take.content].append(take)
    chosen = [t for group in by_content.values() for t in group]
    out = {}
    for reasoner in ("describer", "model"):
        items, legs_agree = [], []
        start = time.perf_counter()
        for take in tqdm(chosen, desc=f"motion ({reasoner})", disable=not progress, dynamic_ncols=True):
            texts = pipeline.reason_motion(take.features, reasoner=reasoner)
            items.append((take.content, {"global": None, "parts": texts.parts}))
            legs_agree.append(_leg_gait(texts.parts["left_leg"]) == _leg_gait(texts.parts["right_leg"]))
        rows = text_agreement_rows(items, with_global=False)
        agree = sum(r["agree"] for r in rows)
        total = sum(r["takes"] for r in rows)
        out[reasoner] = {"takes": len(chosen), "content_checks": round(agree / total, 4) if total else None,
                         "legs_agree": _share(legs_agree), "rows": rows,
                         "seconds_per_take": round((time.perf_counter() - start) / max(1, len(chosen)), 4)}
    return out


def load_style_phrases(path: str | Path | None = None) -> list[dict]:
    return json.loads(Path(path or DEFAULT_STYLE_PHRASES).read_text())["texts"]


def _has_clause(parts: dict, part: str, clause: str) -> list[bool]:
    """One check per side of "arms" / "legs", else one: the part's text contains `clause`."""
    names = {"arms": ("left_arm", "right_arm"), "legs": ("left_leg", "right_leg")}.get(part, (part,))
    return [clause in (parts.get(name) or "") for name in names]


def score_style_phrases(pipeline, entries: list[dict], reader: str, progress: bool = True) -> dict:
    """One style reader on free style texts: `phrases` (`reason_style`, the default) or
    `whole` (`reason_style(read_phrases=False)`: the whole text grounded, else the model)."""
    stated, negated, styles, seconds, rows, crashes = [], [], [], [], [], 0
    for entry in tqdm(entries, desc=f"style phrases ({reader})", disable=not progress, dynamic_ncols=True):
        start = time.perf_counter()
        try:
            texts = pipeline.reason_style(entry["text"], read_phrases=(reader == "phrases"))
        except Exception as error:   # a crash is a result here: counted and reported
            crashes += 1
            rows.append({"text": entry["text"], "error": f"{type(error).__name__}: {error}"})
            continue
        seconds.append(time.perf_counter() - start)
        row = {"text": entry["text"], "source": texts.source, "grounded_to": texts.grounded_to,
               "parts": dict(texts.parts), "missed": [], "negated_found": []}
        for want in entry["expect"]:
            found = _has_clause(texts.parts, want["part"], want["clause"])
            stated += found
            if not all(found):
                row["missed"].append(f"{want['part']}: {want['clause']}")
        for unwanted in entry["absent"]:
            found = _has_clause(texts.parts, unwanted["part"], unwanted["clause"])
            negated += [not f for f in found]
            if any(found):
                row["negated_found"].append(f"{unwanted['part']}: {unwanted['clause']}")
        if entry.get("style"):
            styles.append(texts.grounded_to == entry["style"])
        rows.append(row)
    return {"texts": len(entries), "stated_clauses": _share(stated), "stated_checks": len(stated),
            "negated_absent": _share(negated), "negated_checks": len(negated),
            "style_named": _share(styles), "style_checks": len(styles), "crashes": crashes,
            "seconds_per_text": round(float(np.mean(seconds)), 4) if seconds else None, "rows": rows}


def run_reason_bench(pipeline, takes=None, sentences: list[dict] | None = None, progress: bool = True,
                     reasoners: tuple[str, ...] = REASONERS, style_phrases: list[dict] | None = None) -> dict:
    sentences = sentences if sentences is not None else load_sentences()
    style_phrases = style_phrases if style_phrases is not None else load_style_phrases()
    results = {"targets": TARGETS, "sentences_file": str(DEFAULT_SENTENCES.relative_to(ASSETS_DIR.parent)),
               "style_phrases_file": str(DEFAULT_STYLE_PHRASES.relative_to(ASSETS_DIR.parent)),
               "splits": {}, "style_phrases": {}}
    for split in SPLITS:
        entries = [e for e in sentences if e["split"] == split]
        results["splits"][split] = {r: score_sentences(pipeline, entries, r, progress) for r in reasoners}
    for split in SPLITS:
        entries = [e for e in style_phrases if e["split"] == split]
        if entries:
            results["style_phrases"][split] = {r: score_style_phrases(pipeline, entries, r, progress)
                                               for r in STYLE_READERS}
    if takes:
        results["motion_reading"] = motion_reading(pipeline, takes, progress=progress)
    return results


def _fmt(value) -> str:
    return "–" if value is None else f"{value:.2f}"


def reason_markdown(results: dict) -> str:
    t = results["targets"]
    lines = ["# Content reasoning (`bench reason`)", "",
             f"Sentences: `{results['sentences_file']}` (hand-written; the `heldback` split is frozen — no rule, "
             "threshold or lexicon entry was tuned on it; `heldback-2`, 24 sentences outside the data, was written "
             "after the heldback split's one dishonest answer (\"salutes\") was known and before the unknown-motion "
             "lexicon was widened: its one blind run, with the old lexicon, found 21 of 24 honest, and the widening "
             "then took in the three motions it missed too, so neither split measures the widened lexicon blind; "
             "`heldback-3`, 20 more, was written after the widening and before any run on it: blind to its "
             "results, not to the lexicon). "
             "`grounded` is the default reasoner "
             "(`SMooGPT.reason_content`: real takes' texts of the nearest known content, the sentence's "
             "modifiers written in); `model` is the language model's reasoner as shipped before it "
             "(`reason_content(grounded=False)`, six sampled candidates per part, reranked). Measured on this "
             "2-core CPU.", "",
             f"| split | reasoner | sentences | content checks (target ≥ {t['content_checks']}) | modifier accuracy "
             f"(≥ {t['modifier_accuracy']}) | direction | side | turn sign | speed | repeats | grounding top-1 "
             f"(≥ {t['grounding_top1']}) | out-of-data honest | crashes | s / sentence |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for split, by_reasoner in results["splits"].items():
        for reasoner, r in by_reasoner.items():
            m = r["modifiers"]
            cells = " | ".join(f"{_fmt(m[k]['share'])} ({m[k]['checks']})" for k in ("direction", "side", "turn", "speed", "repeats"))
            o = r["out_of_data"]
            lines.append(f"| {split} | {reasoner} | {r['sentences']} | {_fmt(r['content_checks'])} | "
                         f"{_fmt(r['modifier_accuracy'])} | {cells} | {_fmt(r['grounding_top1'])} | "
                         f"{_fmt(o['honest'])} of {o['sentences']} | {o['crashes']} | {_fmt(r['seconds_per_sentence'])} |")
    lines += ["", "Modifier cells: share (number of checks). Out-of-data honest: the share of sentences outside the "
              "data that were not claimed as a known content, or were claimed as one the annotation accepts as "
              "the nearest, or as an open source's content that answers it (`open_data`; the share without those "
              "is in the JSON as `honest_without_open_data`, comparable with runs before session 20). A sentence outside the data goes to the language model's reasoner, which takes about "
              "a second: heldback-2, out-of-data sentences only, reports that time."]
    if results.get("style_phrases"):
        lines += ["", "## Free style texts, read phrase by phrase", "",
                  f"Texts: `{results['style_phrases_file']}` (hand-written; the tune split was written after the "
                  "phrase rules of `smoogpt/text/style_reasoning.py` and measures their coverage, the heldback "
                  "split before its first run, frozen). `phrases` is `reason_style` as shipped; `whole` grounds the "
                  "whole text (a lexicon style at 0.60 or more, else the model's reasoner), as before the phrase "
                  "reading. Stated clauses: the part's text contains each clause the text states (arms and legs: "
                  "both sides); negated: a clause the text negates is absent; style named: the lexicon style the "
                  "text names is the one used.", "",
                  "| split | reader | texts | stated clauses | negated absent | style named | crashes | s / text |",
                  "|---|---|---:|---:|---:|---:|---:|---:|"]
        for split, by_reader in results["style_phrases"].items():
            for reader, r in by_reader.items():
                lines.append(f"| {split} | {reader} | {r['texts']} | {_fmt(r['stated_clauses'])} "
                             f"({r['stated_checks']}) | {_fmt(r['negated_absent'])} ({r['negated_checks']}) | "
                             f"{_fmt(r['style_named'])} ({r['style_checks']}) | {r['crashes']} | "
                             f"{_fmt(r['seconds_per_text'])} |")
        for split, by_reader in results["style_phrases"].items():
            misses = [row for row in by_reader.get("phrases", {}).get("rows", [])
                      if row.get("missed") or row.get("negated_found") or "error" in row]
            if misses:
                lines += ["", f"Misses of the phrase reading ({split}):", ""]
                lines += [f"- “{row['text']}”: " + "; ".join(
                    [f"missing {m}" for m in row.get("missed", [])] + [f"negated but present {m}"
                                                                      for m in row.get("negated_found", [])]
                    + ([row["error"]] if "error" in row else [])) for row in misses]
    if "motion_reading" in results:
        lines += ["", "## Reading real motion (test takes)", "",
                  "| reader | takes | content checks | both legs name the same gait | s / take |", "|---|---:|---:|---:|---:|"]
        for reader, r in results["motion_reading"].items():
            lines.append(f"| {reader} | {r['takes']} | {_fmt(r['content_checks'])} | {_fmt(r['legs_agree'])} | "
                         f"{_fmt(r['seconds_per_take'])} |")
    for split in results["splits"]:
        grounded = results["splits"][split].get("grounded")
        if not grounded:
            continue
        misses = [row for row in grounded["rows"] if "checks" in row and
                  (not all(all(v) for v in row["checks"].values()) or row["used"] != row["content"])]
        if misses:
            lines += ["", f"## Misses of the grounded reasoner ({split})", ""]
            for row in misses[:25]:
                failed = [k for k, vs in row["checks"].items() if not all(vs)]
                lines.append(f"- “{row['text']}” → {row['used']}"
                             f"{' (wanted ' + row['content'] + ')' if row['used'] != row['content'] else ''}"
                             f"{'; failed: ' + ', '.join(failed) if failed else ''}")
    return "\n".join(lines) + "\n"


def write_reason_report(results: dict, json_path: Path | None, markdown_path: Path | None) -> list[Path]:
    return write_report(results, json_path, reason_markdown(results) if markdown_path else None, markdown_path)


__all__ = ["load_sentences", "load_style_phrases", "sentence_checks", "score_sentences", "score_style_phrases",
           "motion_reading",
           "run_reason_bench", "reason_markdown", "write_reason_report"]
