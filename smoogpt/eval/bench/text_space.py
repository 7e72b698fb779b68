"""The text space measured: how each Bandai style moves compared with `normal`, whether the
style lexicon says the same, how well the describer agrees with the content labels, and
what the language model's corpus holds (the report docs/text_space.md). The rules that
read a clause's claim are data in smoogpt/text/claims.py; the markdown report is written by
smoogpt/eval/bench/text_space_report.py.

    measured = measure_takes(load_takes())                  # describer numbers + texts, once per take
    rows = style_comparison(measured)                       # style vs normal, same content and dataset
    checks = check_lexicon(load_style_lexicon(), rows, phrase_shares(measured))
    result = run_text_space_bench(takes, corpus_dir=Path("runs/corpus"))   # all of it, JSON-able
    plot_style_heatmap(result["styles"]["walk"], Path("docs/text_space_styles.png"))
    report = text_space_markdown(result, agreement_markdown, "text_space_styles.png")   # text_space_report

Style vs normal. For each dataset, style and content, a statistic's value is the median
over that group's takes (the mean for 0/1 flags) of `MotionStats.summary()` plus a few
per-side means (`measure_takes`); the style's relative value is that divided by the
`normal` value of the same content and dataset (ratios: speed, step length, ...) or minus
it (differences: angles in degrees, hand height and reach in arm lengths, shares), and a
style's row is the median of its per-content relative values. Content sets:
`WALK_CONTENTS` (dataset 1: walk, walk-back, walk-left, walk-right with one or two takes
per style each; dataset 2: walk, walk-turn-left, walk-turn-right with 17-41), `RUN_CONTENTS`
and `IN_PLACE_CONTENTS`. A cadence or step length of 0 means the foot contacts gave no
steps; such takes are left out of that statistic instead of counting as zero.

Lexicon check. Each Bandai entry's part texts are split into clauses (keeping the
describer's two-clause phrases such as "stiff, no rotation" whole); a clause that one of
`CLAIM_RULES` reads claims that one statistic differs from normal in one direction by the
rule's margin (`DATASET_MARGINS` raises it for dataset-1 sway). Against each dataset the
entry comes from, the claim is "supported" (margin met), "contradicted" (the other way by
the margin, or outside a band such as "at a moderate pace"), "supported by the texts" (in
between, but the describer writes the phrase on `TEXT_EVIDENCE_SHARE` more of the style's
takes than of normal's) or "weak"; a clause no rule reads is "no rule". Effects a margin
large that no clause claims are listed as "unclaimed", so that the lexicon can say them.
"""

from __future__ import annotations

import json
import logging
import math
import re
from collections import defaultdict
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
from tqdm import tqdm

from smoogpt import skeleton as sk
from smoogpt.render.figures import save_figure
from smoogpt.eval.bench.describer import agreement_table
from smoogpt.text.describer import describe_stats
from smoogpt.motion.kinematics import THRESHOLDS, Thresholds, measure
from smoogpt.text.claims import (CLAIM_RULES, DATASET_MARGINS, STATISTIC, STATISTICS, TABLE_KEYS,
                                 TEXT_EVIDENCE_SHARE, UNCLAIMED, VOCABULARY, ClaimRule, Statistic)
from smoogpt.text.lexicon import NEUTRAL_PART_TEXT, StyleLexicon

log = logging.getLogger(__name__)

REFERENCE_STYLE = "normal"
# Contents that every style of a dataset walks; run and dash are compared on their own.
WALK_CONTENTS: dict[int, tuple[str, ...]] = {1: ("walk", "walk-back", "walk-left", "walk-right"),
                                             2: ("walk", "walk-turn-left", "walk-turn-right")}
RUN_CONTENTS: dict[int, tuple[str, ...]] = {1: ("run", "dash"), 2: ("run",)}
# Contents done on the spot: the style's backbone and arm texts apply to them too.
IN_PLACE_CONTENTS: dict[int, tuple[str, ...]] = {
    1: ("bow", "bye", "byebye", "guide"),
    2: ("raise-up-both-hands", "raise-up-left-hand", "raise-up-right-hand", "wave-both-hands", "wave-left-hand",
        "wave-right-hand")}
CONTENT_SETS = {"walk": WALK_CONTENTS, "run": RUN_CONTENTS, "in_place": IN_PLACE_CONTENTS}
IN_PLACE_KEYS = ("lean_deg", "hunch_deg", "head_pitch_deg", "roll_range_deg", "twist_range_deg", "elbow_deg",
                 "hand_height", "arm_speed", "knee_flexion_deg", "stance_width", "pelvis_height")
DATASET_SOURCES = {1: "bandai-1", 2: "bandai-2"}
# The content thresholds the report lists.
THRESHOLD_KEYS = ("still_speed", "slow_speed", "fast_speed", "run_speed", "lean_slight_deg", "lean_strong_deg",
                   "lean_back_deg", "hunch_deg", "sway_min", "crouch_ratio", "high_pelvis_ratio", "swing_min",
                   "elbow_bent_deg", "elbow_straight_deg", "knee_lift_deg", "cross_share", "shuffle_clearance",
                   "toes_share")
_NOT_MEASURED_WHEN_ZERO = ("cadence", "step_length")




_GROUP_PARTS = {"root": ("root",), "backbone": ("backbone",), "arm": ("left_arm", "right_arm"),
                "leg": ("left_leg", "right_leg")}


@dataclass(frozen=True)
class MeasuredTake:
    """One take's labels, its describer numbers (`values`, NaN = not measured) and texts."""

    take_id: str
    dataset: int
    content: str
    style: str
    split: str
    values: dict
    parts: dict
    global_text: str


def measure_takes(takes: Iterable, seed: int = 0, thresholds: Thresholds = THRESHOLDS,
                  progress: bool = False) -> list[MeasuredTake]:
    """Measure and describe takes (objects like `smoogpt.data.Take`) once each.

    `values` holds `MotionStats.summary()` plus, as means of the two sides, `toes_share`,
    `heels_share`, `cross_share`, `side_reach` and `forward_reach`, and 0/1 flags
    `stopping` (a still phase between moving ones) and `hopping`; a cadence or step
    length of 0 becomes NaN (no steps found).
    """
    measured = []
    for take in tqdm(list(takes), desc="describe", disable=not progress):
        stats = measure(take.joints, thresholds)
        values = dict(stats.summary())
        legs, arms = (stats.left_leg, stats.right_leg), (stats.left_arm, stats.right_arm)
        values.update(
            toes_share=float(np.mean([leg.toes_share for leg in legs])),
            heels_share=float(np.mean([leg.heels_share for leg in legs])),
            cross_share=float(np.mean([leg.cross_share for leg in legs])),
            side_reach=float(np.mean([arm.side_reach for arm in arms])),
            forward_reach=float(np.mean([arm.forward_reach for arm in arms])),
            stopping=float(stats.root.stops > 0), hopping=float(stats.root.hops > 0))
        for key in _NOT_MEASURED_WHEN_ZERO:
            if values[key] <= 0:
                values[key] = math.nan
        texts = describe_stats(stats, seed, thresholds, max_words=None)
        measured.append(MeasuredTake(take.take_id, take.dataset, take.content, take.style, take.split,
                                     values, texts["parts"], texts["global"]))
    return measured


def style_comparison(measured: Sequence[MeasuredTake], contents: dict[int, tuple[str, ...]] = WALK_CONTENTS,
                     reference: str = REFERENCE_STYLE) -> list[dict]:
    """Each dataset's styles against `reference`, over `contents` (dataset → content names).

    Returns one row per (dataset, style), the reference included, sorted by dataset then
    style (the reference first): {"dataset", "style", "takes", "reference_takes", "contents", "median" (the
    style's own median, or mean for 0/1 flags, over all its takes of these contents),
    "reference_median", "relative" (median over contents of the per-content relative
    value), "per_content" ({content: {"takes", "relative"}})}; values keyed by STATISTICS keys.
    """
    groups: dict[tuple[int, str, str], list[MeasuredTake]] = defaultdict(list)
    for m in measured:
        if m.content in contents.get(m.dataset, ()):
            groups[(m.dataset, m.style, m.content)].append(m)
    rows = []
    for dataset in sorted(contents):
        styles = sorted({s for d, s, _ in groups if d == dataset}, key=lambda s: (s != reference, s))
        if reference not in styles:
            continue
        ref = [m for (d, s, _), ms in groups.items() if d == dataset and s == reference for m in ms]
        for style in styles:
            own = [m for (d, s, _), ms in groups.items() if d == dataset and s == style for m in ms]
            per_content = {}
            for content in contents[dataset]:
                a, b = groups.get((dataset, style, content)), groups.get((dataset, reference, content))
                if not a or not b:
                    continue
                per_content[content] = {
                    "takes": len(a),
                    "relative": {s.key: s.relative(s.summarise([m.values[s.key] for m in a]),
                                                   s.summarise([m.values[s.key] for m in b])) for s in STATISTICS}}
            if not per_content:
                continue
            relative = {}
            for s in STATISTICS:
                finite = [c["relative"][s.key] for c in per_content.values() if np.isfinite(c["relative"][s.key])]
                relative[s.key] = float(np.median(finite)) if finite else math.nan
            rows.append({
                "dataset": dataset, "style": style, "takes": len(own), "reference_takes": len(ref),
                "contents": list(per_content),
                "median": {s.key: s.summarise([m.values[s.key] for m in own]) for s in STATISTICS},
                "reference_median": {s.key: s.summarise([m.values[s.key] for m in ref]) for s in STATISTICS},
                "relative": relative,
                "per_content": per_content,
            })
    return rows


def phrase_shares(measured: Sequence[MeasuredTake], contents: dict[int, tuple[str, ...]] = WALK_CONTENTS
                  ) -> dict[str, dict[str, float]]:
    """Share of takes (arms and legs: of take sides) whose describer text has each VOCABULARY phrase.

    Keys "dataset/style" (e.g. "2/elderly") → {phrase: share}, over `contents`.
    """
    groups: dict[str, list[MeasuredTake]] = defaultdict(list)
    for m in measured:
        if m.content in contents.get(m.dataset, ()):
            groups[f"{m.dataset}/{m.style}"].append(m)
    result = {}
    for key in sorted(groups):
        shares = {}
        for group, phrase, pattern in VOCABULARY:
            texts = [m.parts[p] for m in groups[key] for p in _GROUP_PARTS[group]]
            shares[_phrase_key(group, phrase)] = sum(bool(re.search(pattern, t)) for t in texts) / len(texts)
        result[key] = shares
    return result


def _phrase_key(group: str, phrase: str) -> str:
    return f"{group}: {phrase}"


def vocabulary_coverage(measured: Sequence[MeasuredTake]) -> list[dict]:
    """How many takes' describer texts use each VOCABULARY phrase: [{"group", "phrase", "takes"}]."""
    rows = []
    for group, phrase, pattern in VOCABULARY:
        count = sum(any(re.search(pattern, m.parts[p]) for p in _GROUP_PARTS[group]) for m in measured)
        rows.append({"group": group, "phrase": phrase, "takes": count})
    return rows


def stop_phrase_audit(measured: Sequence[MeasuredTake]) -> dict:
    """Root texts saying "stops and starts" against a measured stop (a still phase between moving ones).

    Returns {"texts": takes whose root text says it, "with_stop": of those, takes with a
    measured stop, "stops": takes with a measured stop}.
    """
    says = [m for m in measured if re.search(r"stops and starts|stopping and starting", m.parts["root"])]
    return {"texts": len(says), "with_stop": sum(m.values["stopping"] > 0 for m in says),
            "stops": sum(m.values["stopping"] > 0 for m in measured)}


# Describer phrases whose second clause belongs to the first ("stiff, no rotation"):
# the lexicon check keeps them in one clause.
_COMPOUND_PHRASES = ("stiff, no rotation", "knee bent, legs flexed", "pelvis held low, crouched")


def _clauses(text: str) -> list[str]:
    protected = text
    for phrase in _COMPOUND_PHRASES:
        protected = protected.replace(phrase, phrase.replace(", ", "\0"))
    return [c.strip().replace("\0", ", ") for c in re.split(r"[,.;]", protected) if c.strip()]


def _group(part: str) -> str:
    return part.split("_")[-1] if "_" in part else part


def _rule_for(rule: ClaimRule, dataset: int) -> ClaimRule:
    margin = DATASET_MARGINS.get((dataset, rule.statistic))
    return rule if margin is None or rule.direction != "up" else replace(rule, margin=margin)


def _part_clauses(entry) -> list[tuple[str, str, str]]:
    """(part label, group, clause) of an entry's non-neutral part texts; a left/right pair
    with the same text is listed once, labelled "arms" / "legs"."""
    items = []
    for part in sk.PART_NAMES:
        text, group = entry.parts[part], _group(part)
        if text == NEUTRAL_PART_TEXT:
            continue
        mirror = part.replace("left_", "right_") if part.startswith("left_") else part.replace("right_", "left_")
        if part.startswith("right_") and entry.parts[mirror] == text:
            continue
        label = f"{group}s" if mirror != part and entry.parts[mirror] == text else part
        items += [(label, group, clause) for clause in _clauses(text)]
    return items


def _check_clause(rule: ClaimRule, row: dict, shares: dict | None, reference: dict | None) -> dict:
    rule = _rule_for(rule, row["dataset"])
    relative = row["relative"][rule.statistic]
    verdict = rule.verdict(relative)
    share = ref_share = None
    if shares is not None and reference is not None and rule.phrase:
        key = _phrase_key(rule.group, rule.phrase)
        share, ref_share = shares[key], reference[key]
        if verdict == "weak" and share - ref_share >= TEXT_EVIDENCE_SHARE:
            verdict = "supported by the texts"
    return {"statistic": rule.statistic, "expected": rule.expectation(),
            "relative": relative if np.isfinite(relative) else None, "verdict": verdict,
            "text_share": share, "normal_text_share": ref_share}


def check_lexicon(lexicon: StyleLexicon, rows: Sequence[dict], shares: dict | None = None) -> list[dict]:
    """Every claim of the Bandai entries checked against `style_comparison` rows.

    `shares`: `phrase_shares` of the same contents, the second line of evidence (a weak
    claim whose phrase the describer writes on TEXT_EVIDENCE_SHARE more of the style's
    takes than of normal's is "supported by the texts"). Returns one dict per (entry,
    dataset, part, clause, rule): {"entry", "style", "dataset", "part", "clause",
    "statistic", "expected", "relative", "verdict", "text_share", "normal_text_share"},
    verdict one of "supported", "supported by the texts", "weak", "contradicted", "not
    measured", "no rule"; then per (entry, dataset) the effects no clause claims (verdict
    "unclaimed", clause = the phrase that would say it). A left/right pair with the same
    text is checked once, as part "arms" / "legs".
    """
    checks = []
    for row in rows:
        dataset, style = row["dataset"], row["style"]
        entry = lexicon.lookup(style)
        if entry is None or DATASET_SOURCES[dataset] not in entry.sources:
            continue
        key = f"{dataset}/{style}"
        own = shares.get(key) if shares else None
        reference = shares.get(f"{dataset}/{REFERENCE_STYLE}") if shares else None
        base = {"entry": entry.name, "style": style, "dataset": dataset}
        claimed: set[str] = set()
        for label, group, clause in _part_clauses(entry):
            rules = [r for r in CLAIM_RULES if r.group == group and re.search(r.pattern, clause)]
            if not rules:
                checks.append({**base, "part": label, "clause": clause, "statistic": "", "expected": "",
                               "relative": None, "verdict": "no rule", "text_share": None,
                               "normal_text_share": None})
            for rule in rules:
                claimed.add(rule.statistic)
                checks.append({**base, "part": label, "clause": clause, **_check_clause(rule, row, own, reference)})
        if style == REFERENCE_STYLE:
            continue
        for (statistic, direction), phrase in UNCLAIMED.items():
            rule = _rule_for(next(r for r in CLAIM_RULES if r.statistic == statistic and r.direction == direction),
                             dataset)
            if statistic in claimed or rule.verdict(row["relative"][statistic]) != "supported":
                continue
            checks.append({**base, "part": rule.group, "clause": phrase,
                           **_check_clause(rule, row, own, reference), "verdict": "unclaimed"})
    return checks




def lexicon_changes(previous: StyleLexicon, current: StyleLexicon, rows: Sequence[dict],
                    shares: dict | None = None) -> list[dict]:
    """What changed in the Bandai entries from `previous` to `current`, with the verdicts.

    Returns one dict per Bandai entry whose definition or part texts differ: {"entry",
    "definition_changed", "removed", "added"}; "removed" / "added" list {"part", "clause",
    "checks": [{"dataset", "statistic", "relative", "verdict"}]} of the clauses only one
    of the two lexicons has, checked against the same `style_comparison` rows.
    """
    def index(lexicon):
        found = defaultdict(list)
        for c in check_lexicon(lexicon, rows, shares):
            if c["verdict"] != "unclaimed":
                found[(c["entry"], c["part"], c["clause"])].append(
                    {k: c[k] for k in ("dataset", "statistic", "relative", "verdict")})
        return found

    before, after = index(previous), index(current)
    changes = []
    for entry in current:
        if not set(entry.sources) & set(DATASET_SOURCES.values()) or entry.name not in previous:
            continue
        old = previous.get(entry.name)
        if old.parts == entry.parts and old.definition == entry.definition:
            continue
        old_clauses = [(label, clause) for label, _, clause in _part_clauses(old)]
        new_clauses = [(label, clause) for label, _, clause in _part_clauses(entry)]
        changes.append({
            "entry": entry.name, "definition_changed": old.definition != entry.definition,
            "removed": [{"part": label, "clause": clause, "checks": before[(entry.name, label, clause)]}
                        for label, clause in old_clauses if (label, clause) not in new_clauses],
            "added": [{"part": label, "clause": clause, "checks": after[(entry.name, label, clause)]}
                      for label, clause in new_clauses if (label, clause) not in old_clauses],
        })
    return changes


def missing_steps(measured: Sequence[MeasuredTake]) -> dict:
    """Locomotion takes whose foot contacts gave no cadence: {"walk"/"run": {"takes", "missing", "take_ids"}}."""
    result = {}
    for name, contents in (("walk", WALK_CONTENTS), ("run", RUN_CONTENTS)):
        chosen = [m for m in measured if m.content in contents.get(m.dataset, ())]
        ids = [m.take_id for m in chosen if not np.isfinite(m.values["cadence"])]
        result[name] = {"takes": len(chosen), "missing": len(ids), "take_ids": ids}
    return result


def corpus_lexicon_match(corpus_dir: Path, lexicon: StyleLexicon) -> dict | None:
    """Whether the corpus's lexicon-sourced compose records carry this lexicon's part texts.

    Returns {"records": compose records whose style input is the lexicon, "current":
    those whose style parts equal the entry's parts now} over every {split}.jsonl, or None
    without a corpus. Fewer current than records: the corpus predates the lexicon.
    """
    files = sorted(Path(corpus_dir).glob("*.jsonl")) if corpus_dir is not None else []
    if not files:
        return None
    records = current = 0
    for path in files:
        with open(path) as f:
            for line in f:
                if '"style_input": "lexicon"' not in line:
                    continue
                record = json.loads(line)
                entry = lexicon.lookup(record["meta"]["style"])
                records += 1
                current += entry is not None and record["style_parts"] == entry.parts
    return {"records": records, "current": current}


def corpus_statistics(corpus_dir: Path) -> dict | None:
    """The corpus builder's stats.json of `corpus_dir` (None when it is not there)."""
    path = Path(corpus_dir) / "stats.json"
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def run_text_space_bench(takes: Sequence, corpus_dir: Path | None = None, lexicon: StyleLexicon | None = None,
                         previous_lexicon: StyleLexicon | None = None, seed: int = 0,
                         thresholds: Thresholds = THRESHOLDS, progress: bool = False) -> dict:
    """The whole bench on `takes` (every take of the dataset, `smoogpt.data.Take`s).

    `lexicon` defaults to the shipped style lexicon; with `previous_lexicon` the result
    also lists what changed in the Bandai entries. Returns a JSON-able dict (NaN where a
    value was not measured): "styles" ({"walk": rows, "run": rows} of `style_comparison`),
    "phrases" (`phrase_shares` over the walk contents), "lexicon_checks",
    "lexicon_changes" (or None), "agreement" ({"test": {"takes", "rows"}, "all": ...}),
    "vocabulary" (`vocabulary_coverage` over every take), "stop_phrases",
    "missing_steps", "in_place_checks" (the backbone claims against the in-place
    contents), "corpus" (stats.json or None), "corpus_lexicon" (`corpus_lexicon_match`),
    "corpus_dir", "thresholds", "seed", "takes".
    """
    from smoogpt.text.lexicon import load_style_lexicon

    lexicon = lexicon if lexicon is not None else load_style_lexicon()
    takes = list(takes)
    log.info("describing %d takes", len(takes))
    measured = measure_takes(takes, seed, thresholds, progress=progress)
    styles = {name: style_comparison(measured, contents) for name, contents in CONTENT_SETS.items()}
    phrases = phrase_shares(measured)
    log.info("describer agreement on the test split and on all takes")
    agreement = {split: {"takes": len(chosen), "rows": agreement_table(chosen, seed=seed, thresholds=thresholds)}
                 for split, chosen in (("test", [t for t in takes if t.split == "test"]), ("all", takes))}
    corpus = corpus_statistics(corpus_dir) if corpus_dir is not None else None
    log.info("style separation of the Bandai-2 walks")
    separation = _style_separation(takes, lexicon)
    if corpus_dir is not None and corpus is None:
        log.warning("no corpus statistics at %s/stats.json", corpus_dir)
    return {
        "seed": seed,
        "takes": len(takes),
        "style_separation": separation,
        "styles": styles,
        "phrases": phrases,
        "lexicon_checks": check_lexicon(lexicon, styles["walk"], phrases),
        "lexicon_changes": (lexicon_changes(previous_lexicon, lexicon, styles["walk"], phrases)
                            if previous_lexicon is not None else None),
        "agreement": agreement,
        "vocabulary": vocabulary_coverage(measured),
        "stop_phrases": stop_phrase_audit(measured),
        "missing_steps": missing_steps(measured),
        "in_place_checks": [c for c in check_lexicon(lexicon, styles["in_place"])
                            if c["part"] == "backbone" and c["verdict"] != "unclaimed"],
        "corpus_lexicon": corpus_lexicon_match(corpus_dir, lexicon) if corpus is not None else None,
        "corpus": corpus,
        "corpus_dir": str(corpus_dir) if corpus_dir is not None else None,
        "thresholds": {k: getattr(thresholds, k) for k in THRESHOLD_KEYS},
    }


def _style_separation(takes: Sequence, lexicon: StyleLexicon) -> dict:
    from smoogpt.eval.bench.separation import describe_takes, separation_takes, style_separation
    from smoogpt.text.grounding import SentenceEncoder
    from smoogpt.text.lexicon_calibration import style_walk_texts

    walks = separation_takes(takes)
    return style_separation(walks, describe_takes(walks), SentenceEncoder(), lexicon, style_walk_texts(takes))


# --- plot -------------------------------------------------------------------------------
HEATMAP_KEYS = TABLE_KEYS + ("twist_range_deg", "sway", "knee_lift_deg", "clearance", "hand_height", "cross_share")


def _axis_label(s: Statistic) -> str:
    if s.kind == "ratio":
        return f"{s.label} (×{2 ** s.scale:.2g})" if s.scale != 1.0 else s.label
    unit = "°" if s.unit == "°" else f" {s.unit}"
    return f"{s.label} (±{s.scale:g}{unit})"


def plot_style_heatmap(rows: Sequence[dict], path: Path, keys: Sequence[str] = HEATMAP_KEYS) -> Path:
    """Heatmap of style × statistic relative to normal (`style_comparison` rows) → PNG.

    Red: more than normal, blue: less; each cell carries its value (ratio or difference).
    Full colour at ½× / 2× for ratios unless the column label gives another factor, and at
    the ± amount in the label for differences. One block per dataset, normal left out.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    shown = [r for r in rows if r["style"] != REFERENCE_STYLE]
    stats = [STATISTIC[k] for k in keys]
    colours = np.array([[s.colour(r["relative"][s.key]) for s in stats] for r in shown])
    labels = [f"{r['style']} (d{r['dataset']}, {r['takes']} takes)" for r in shown]
    fig, ax = plt.subplots(figsize=(1.6 + 0.8 * len(stats), 1.9 + 0.42 * len(shown)))
    image = ax.imshow(np.ma.masked_invalid(colours), cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    for i in range(len(shown)):
        for k, s in enumerate(stats):
            strong = np.isfinite(colours[i, k]) and abs(colours[i, k]) > 0.6
            ax.text(k, i, s.format(shown[i]["relative"][s.key]), ha="center", va="center", fontsize=7.5,
                    color="white" if strong else "black")
    ax.set_xticks(range(len(stats)), [_axis_label(s) for s in stats], rotation=40, ha="right", fontsize=9)
    ax.set_yticks(range(len(shown)), labels, fontsize=9)
    for i in range(1, len(shown)):
        if shown[i]["dataset"] != shown[i - 1]["dataset"]:
            ax.axhline(i - 0.5, color="black", linewidth=2)
    ax.set_title("Bandai styles vs normal of the same dataset and content (walk contents):\n"
                 "ratio (×) or difference (±; hand height and reach in arm lengths, shares of contact frames)",
                 fontsize=10)
    bar = fig.colorbar(image, ax=ax, fraction=0.025, pad=0.01)
    bar.set_ticks([-1, 0, 1], labels=["less\n(½× or −)", "as normal", "more\n(2× or +)"], fontsize=8)
    return save_figure(fig, path, dpi=110)
