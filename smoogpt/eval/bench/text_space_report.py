"""The markdown report of `bench text-space` (docs/text_space.md) from a
`run_text_space_bench` result (smoogpt/eval/bench/text_space.py)."""

from __future__ import annotations

import re
from collections import defaultdict
from typing import Callable, Sequence

import numpy as np

from smoogpt.eval.bench.text_space import (DATASET_SOURCES, IN_PLACE_CONTENTS, IN_PLACE_KEYS, REFERENCE_STYLE,
                                          RUN_CONTENTS, WALK_CONTENTS)
from smoogpt.text.claims import (CLAIM_RULES, DATASET_MARGINS, STATISTIC, TABLE_KEYS, TEXT_EVIDENCE_SHARE,
                                 VOCABULARY, Statistic)


def _separation_section(result: dict) -> list[str]:
    from smoogpt.eval.bench.separation import separation_markdown
    from smoogpt.text.calibration import load_calibration

    before = result.get("style_separation_before")
    text = separation_markdown(result["style_separation"], before, load_calibration())
    if before and result.get("style_separation_before_source"):
        text += f"\n*Before*: {result['style_separation_before_source']}.\n"
    return [text]


# --- markdown ---------------------------------------------------------------------------
_ABSOLUTE_UNITS = {"speed": "m/s", "step_length": "m", "cadence": "/min", "arm_swing": "m", "arm_speed": "m/s",
                   "pelvis_height": "m", "bounce": "m", "sway": "m", "stance_width": "m", "clearance": "m",
                   "twist_range_deg": "°", "roll_range_deg": "°"}
_MARKS = {"supported": "✓", "supported by the texts": "✓ (texts)", "weak": "~", "contradicted": "✗",
          "not measured": "–", "no rule": "no rule"}


def _absolute(s: Statistic, value: float) -> str:
    if not np.isfinite(value):
        return "–"
    unit = _ABSOLUTE_UNITS.get(s.key, s.unit if s.unit == "°" else "")
    if unit in ("°", "/min"):
        return f"{value:.0f}{unit}"
    return f"{value:.2f} {unit}".strip()


def style_table_markdown(rows: Sequence[dict], keys: Sequence[str] = TABLE_KEYS) -> str:
    """Style-vs-normal rows as a markdown table (the reference rows give absolute values)."""
    stats = [STATISTIC[k] for k in keys]
    head = "| dataset | style | takes | " + " | ".join(
        s.label + ("" if s.kind == "ratio" else f" ({s.unit})") for s in stats) + " |"
    lines = [head, "|---|---|---:|" + "---:|" * len(stats)]
    for r in rows:
        if r["style"] == REFERENCE_STYLE:
            cells = [_absolute(s, r["median"][s.key]) for s in stats]
            name = f"**{r['style']}** (absolute)"
        else:
            cells = [s.format(r["relative"][s.key]) for s in stats]
            name = r["style"]
        lines.append(f"| {r['dataset']} | {name} | {r['takes']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _measured(check: dict) -> str:
    s = STATISTIC.get(check["statistic"])
    if s is None or check["relative"] is None:
        return ""
    return f"{s.label} {s.format(check['relative'])}"


def _claims_markdown(checks: Sequence[dict]) -> str:
    """One row per (entry, dataset, part): each clause with its measurements and marks."""
    grouped: dict[tuple, dict[str, list[str]]] = defaultdict(dict)
    for c in checks:
        if c["verdict"] == "unclaimed":
            continue
        measured = _measured(c)
        grouped[(c["entry"], c["dataset"], c["part"])].setdefault(c["clause"], []).append(
            f"{measured + ': ' if measured else ''}{_MARKS[c['verdict']]}")
    lines = ["| entry | dataset | part | clauses (measured vs normal: verdict) |", "|---|---:|---|---|"]
    lines += [f"| {entry} | {dataset} | {part} | "
              + "; ".join(f"{clause} ({', '.join(marks)})" for clause, marks in clauses.items()) + " |"
              for (entry, dataset, part), clauses in grouped.items()]
    return "\n".join(lines)


def _unclaimed_markdown(checks: Sequence[dict]) -> str:
    grouped: dict[tuple, list[str]] = defaultdict(list)
    for c in checks:
        if c["verdict"] == "unclaimed":
            grouped[(c["entry"], c["dataset"])].append(f"{c['clause']} ({_measured(c)})")
    lines = ["| entry | dataset | measured but not said |", "|---|---:|---|"]
    lines += [f"| {entry} | {dataset} | {'; '.join(items)} |" for (entry, dataset), items in grouped.items()]
    return "\n".join(lines)


# Why a clause went although the measurement supports it (matched on the clause text).
REMOVAL_REASONS: tuple[tuple[str, str], ...] = (
    ("twists", "the describer's \"twists to the left\" is a held twist of the shoulders against the hips; "
               "more rotation with the steps has no phrase"),
    ("hangs relaxed at the side", "the arms swing; the describer says \"hangs\" only for an arm that does not"),
    ("drags the foot", "the describer's \"drags the foot\" is one foot lower than the other; both low is "
                       "\"shuffles\""),
    ("knee bent", "now the describer's whole phrase \"knee bent, legs flexed\""),
    ("held still in front of the body", "not vocabulary; now \"held still\""),
    ("hand at hip height", "the hands are held higher, at chest height"),
    ("sways from side to side", "moved to the part whose sway the data shows"),
    ("raised above the head and extended to the side in turn", "not vocabulary; now \"extended to the side\""),
    ("swings forward and back with the steps", "the two datasets disagree on the arm swing"),
    ("small swing", "the two datasets disagree on the arm swing"),
    ("elbow bent", "the two datasets disagree on the elbow"),
    ("wide swing", "the describer's texts say it, but the measured swing is as normal's"),
    ("narrow stance", "now the describer's whole phrase \"narrow stance, feet cross over\""),
    ("head up", "now \"head looks up\", the phrase for a lifted head without a lifted chest"),
)


def _removal_reason(item: dict) -> str:
    if not any(c["verdict"].startswith("supported") for c in item["checks"]):
        return ""
    return next((why for start, why in REMOVAL_REASONS if item["clause"].startswith(start)), "")


def _change_item(item: dict) -> str:
    verdicts = [f"d{c['dataset']} {_measured(c) + ' ' if _measured(c) else ''}{_MARKS[c['verdict']]}"
                for c in item["checks"]]
    why = _removal_reason(item) if item.get("removed") else ""
    return (f"{item['part']} \"{item['clause']}\"" + (f" ({', '.join(verdicts)}" if verdicts else "")
            + (f"; {why}" if why and verdicts else f" ({why}" if why else "")
            + (")" if verdicts or why else ""))


def _changes_markdown(changes: Sequence[dict]) -> list[str]:
    lines = []
    for c in changes:
        pieces = []
        if c["removed"]:
            pieces.append("removed " + "; ".join(_change_item({**i, "removed": True}) for i in c["removed"]))
        if c["added"]:
            pieces.append("added " + "; ".join(_change_item(i) for i in c["added"]))
        if c["definition_changed"]:
            pieces.append("definition rewritten to match")
        lines.append(f"- **{c['entry']}**: " + ". ".join(pieces) + ".")
    return lines


def _corpus_markdown(corpus: dict | None, corpus_dir: str | None) -> str:
    if corpus is None:
        return (f"No corpus statistics were found at `{corpus_dir}/stats.json` when this report was written; "
                "build the corpus (`python -m smoogpt corpus build --out runs/corpus`) and rerun the bench.")
    cells: dict[str, dict[str, int]] = defaultdict(dict)
    splits: list[str] = []
    for key, n in corpus["per_task_split"].items():
        task, split = key.split("|")
        cells[task][split] = n
        if split not in splits:
            splits.append(split)
    known = ("train", "val", "test", "heldout_test")
    order = [s for s in known if s in splits] + [s for s in splits if s not in known]
    lines = ["| task | " + " | ".join(order) + " | all |", "|---|" + "---:|" * (len(order) + 1)]
    for task in sorted(cells):
        lines.append(f"| {task} | " + " | ".join(str(cells[task].get(s, 0)) for s in order)
                     + f" | {sum(cells[task].values())} |")
    lines.append("| **all** | " + " | ".join(str(sum(cells[t].get(s, 0) for t in cells)) for s in order)
                 + f" | {corpus['records']} |")
    words = corpus.get("text_words", {})
    lines += ["", f"Texts (globals, part texts, composition inputs and targets, pre-training texts): "
                  f"{corpus['distinct_texts']} distinct; length in words median {words.get('median')}, "
                  f"90th percentile {words.get('p90')}, longest {words.get('max')}; vocabulary "
                  f"{corpus['vocabulary_words']} words (lower-cased, commas and full stops stripped)."]
    return "\n".join(lines)


def _weak_spots(result: dict) -> list[str]:
    """Measured weak spots of the describer and of the lexicon check, as markdown bullets."""
    lines = []
    never = [v for v in result["vocabulary"] if v["takes"] == 0]
    rare = [v for v in result["vocabulary"] if 0 < v["takes"] < 10]
    patterns = {v["phrase"]: next(p for g, ph, p in VOCABULARY if g == v["group"] and ph == v["phrase"])
                for v in never}
    users = sorted({f"{c['entry']} \"{c['clause']}\"" for c in result["lexicon_checks"]
                    if c["verdict"] != "unclaimed" and any(re.search(p, c["clause"]) for p in patterns.values())})
    if never:
        lines.append(f"- Never written on any of the {result['takes']} takes (no detector, or one that never "
                     "fires on this data): " + ", ".join(f"\"{v['phrase']}\" ({v['group']})" for v in never)
                     + ". The language model never sees them next to real motion" + (
                         "; Bandai entries that still say one (the measurement supports it): " + "; ".join(users)
                         if users else "") + ".")
    if rare:
        lines.append("- Written on fewer than 10 takes: " + ", ".join(
            f"\"{v['phrase']}\" ({v['group']}, {v['takes']})" for v in rare) + ".")
    walk = {(r["dataset"], r["style"]): r for r in result["styles"]["walk"]}
    chimpira = walk.get((1, "chimpira"))
    if chimpira is not None:
        rel = chimpira["relative"]
        lines.append(f"- Hands in the pockets: the chimpira walks swing the arms {rel['arm_swing']:.2f}× as much "
                     f"as normal with the hand {rel['hand_height']:+.2f} arm lengths higher, so either the "
                     "performer did not keep the hands in the pockets or a pocket pose swings like a free arm; "
                     "the describer has no pocket test (hand beside the hip, forearm still), and the lexicon "
                     "no longer claims it for chimpira.")
    stops = result["stop_phrases"]
    stoppers = [f"{r['style']} (dataset {r['dataset']})" for r in result["styles"]["walk"]
                if np.isfinite(r["relative"]["stopping"]) and r["relative"]["stopping"] >= TEXT_EVIDENCE_SHARE]
    if stops["texts"]:
        lines.append(f"- \"stops and starts\": the describer wrote it on {stops['texts']} takes, of which "
                     f"{stops['with_stop']} have a measured stop (a still phase between two moving ones; "
                     f"{stops['stops']} takes have one); the others come from a path split into more than "
                     "three direction phases (diagonal walks that wobble between forward and forward-left). "
                     + (f"Styles that stop on {TEXT_EVIDENCE_SHARE:.0%} more of their walk takes than normal: "
                        + ", ".join(stoppers) + "." if stoppers else
                        "No Bandai style stops on its walks measurably more often than normal, so the lexicon "
                        "no longer claims it."))
    missing = result["missing_steps"]
    ids = missing["walk"]["take_ids"] + missing["run"]["take_ids"]
    lines.append(f"- No steps found (cadence and step length 0, left out of their medians): "
                 f"{missing['walk']['missing']} of {missing['walk']['takes']} walk-content takes and "
                 f"{missing['run']['missing']} of {missing['run']['takes']} run takes"
                 + (f" ({', '.join(ids)})" if ids else "") + ". The foot-contact test (ankle or toe low and "
                 "slow) finds no landing in them"
                 + (f"; {sum(f'_{REFERENCE_STYLE}_' in i for i in ids)} of them are {REFERENCE_STYLE} takes, so "
                    "the styles of those contents lose that statistic or rest on one reference take (the "
                    "dataset-1 run table has no cadence or step length)" if any(f"_{REFERENCE_STYLE}_" in i
                                                                                 for i in ids) else "")
                 + ".")
    checks = [c for c in result["lexicon_checks"] if c["verdict"] == "supported" and c["text_share"] is not None]
    silent = [c for c in checks if c["text_share"] - c["normal_text_share"] < TEXT_EVIDENCE_SHARE]
    if checks:
        examples = sorted(silent, key=lambda c: -abs(STATISTIC[c["statistic"]].colour(c["relative"])))[:4]
        lines.append(f"- Relative claims, absolute words: the lexicon's clauses say how a style differs from "
                     f"normal, the describer's words are absolute classes. {len(silent)} of the {len(checks)} "
                     f"supported claims are phrases the describer writes on less than {TEXT_EVIDENCE_SHARE:.0%} "
                     "more of the style's takes than of normal's, e.g. " + "; ".join(
                         f"{c['entry']} \"{c['clause']}\" ({_measured(c)}, written on "
                         f"{c['text_share']:.0%} against {c['normal_text_share']:.0%})" for c in examples)
                     + ". Composed texts will name these changes; the describer's texts of the same takes "
                     "often will not.")
    normal = {d: walk.get((d, REFERENCE_STYLE)) for d in DATASET_SOURCES}
    styled = [r for (d, s), r in walk.items() if d == 1 and s != REFERENCE_STYLE]
    if normal[1] is not None and normal[2] is not None and styled:
        sway = [normal[d]["median"]["sway"] for d in (1, 2)]
        roll = [normal[d]["median"]["roll_range_deg"] for d in (1, 2)]
        lines.append(
            f"- Small, steady reference for dataset 1: each dataset-1 style row rests on about 5 walk-content "
            f"takes against {normal[1]['takes']} normal ones (one or two per content). Dataset-1 normal walks "
            f"sway {sway[0]:.2f} m at the pelvis and {roll[0]:.0f}° in the trunk (dataset 2: {sway[1]:.2f} m, "
            f"{roll[1]:.0f}°), and the median dataset-1 style sways "
            f"{np.median([r['relative']['sway'] for r in styled]):.1f}× and "
            f"{np.median([r['relative']['roll_range_deg'] for r in styled]):.1f}× as much as normal, hence the "
            f"{DATASET_MARGINS[(1, 'sway')]:g}× margin for dataset-1 sway claims (`DATASET_MARGINS`). "
            f"Dataset-2 rows rest on {min(r['takes'] for (d, _), r in walk.items() if d == 2)}-"
            f"{max(r['takes'] for (d, _), r in walk.items() if d == 2)} takes.")
    return lines


def text_space_markdown(result: dict, agreement_markdown: Callable[[list[dict]], str],
                        image: str = "text_space_styles.png") -> str:
    """The report docs/text_space.md from a `run_text_space_bench` result.

    `agreement_markdown` renders `agreement_table` rows (the describer bench's table,
    `smoogpt.cli.text_commands.agreement_markdown`); `image` is the heatmap's path
    relative to the report.
    """
    th = result["thresholds"]
    test_rows, all_rows = result["agreement"]["test"]["rows"], result["agreement"]["all"]["rows"]
    missing = [r["property"] for r in all_rows if r["property"] not in {t["property"] for t in test_rows}]
    checks = result["lexicon_checks"]
    verdicts: dict[str, int] = defaultdict(int)
    for c in checks:
        verdicts[c["verdict"]] += 1
    walk_desc = "; ".join(f"dataset {d}: {', '.join(c)}" for d, c in WALK_CONTENTS.items())
    run_desc = "; ".join(f"dataset {d}: {', '.join(c)}" for d, c in RUN_CONTENTS.items())
    rules = ", ".join(f"\"{r.phrase}\" → {r.expectation()}" for r in CLAIM_RULES[:6])
    out = [
        "# The text space: body-part texts, the describer and the style lexicon",
        "",
        f"Written by `{result.get('command', 'python -m smoogpt bench text-space')}` "
        f"(smoogpt/eval/bench/text_space.py, CLI in smoogpt/cli/text_space_commands.py) on {result['takes']} "
        f"takes, describer seed {result['seed']}; every number below comes from that run.",
        "",
        *(_separation_section(result) if result.get("style_separation") else []),
        "## What the text space is",
        "",
        "SMooGPT does not map a style name straight to motion. It says what each of the six body parts "
        "(root, backbone, left arm, right arm, left leg, right leg) does in a short lower-case text of one "
        "controlled vocabulary (\"moves forward slowly\", \"rounded back, head down\", \"small swing, "
        "elbow slightly bent\", \"walks with very short steps\"), composes a content's part texts with a "
        "style's part texts, and generates each part's motion tokens from its text. The texts come from two "
        "places that must speak the same language: the kinematic describer (smoogpt/text/describer.py), which "
        "measures a motion (smoogpt/motion/kinematics.py) and writes its part texts, and the style lexicon "
        "(assets/lexicon/styles.json), which gives each named style six part texts (\"moves as the content "
        "needs\" where the style leaves a part alone). The describer's texts of real takes are what the "
        "language model learns from; the lexicon's texts are what it is given for a named style. This report "
        "checks the describer against the content labels, the lexicon's Bandai styles against what the "
        "describer measures on the takes of those styles, and counts the corpus.",
        "",
        "## The describer's thresholds in brief",
        "",
        "Content decisions compare one measured number with a field of `Thresholds` in "
        "smoogpt/motion/kinematics.py; bodies are first scaled to HumanML3D's leg length, so metres mean the "
        "same for every performer. The qualities a style changes are graded against the train split "
        "(the calibrated boundaries above; `smoogpt/text/calibration.py`).",
        "",
        f"- root: still below {th['still_speed']} m/s; \"slowly\" below {th['slow_speed']} m/s mean moving "
        f"speed, \"quickly\" from {th['fast_speed']} m/s, a run from {th['run_speed']} m/s (or enough flight); "
        f"\"pelvis held low\" below {th['crouch_ratio']} × the standing pelvis height, \"pelvis high\" above "
        f"{th['high_pelvis_ratio']} ×. Graded: bounce (no / slight / clear / strong bounce), pelvis sway "
        "(slight sway / sways side to side).",
        f"- backbone (pelvis→neck pitch): \"leans forward strongly\" from {th['lean_strong_deg']:g}°, "
        f"\"leans back\" below {th['lean_back_deg']:g}°, \"hunched\" when the upper spine pitches "
        f"{th['hunch_deg']:g}° more than the lower trunk. Graded: lean (upright / leans forward slightly / leans "
        "forward about N degrees), chest (chest lifted / – / slightly rounded back / rounded back), head (head up "
        "/ – / head slightly down / head down), trunk roll (torso rocks slightly / side to side), shoulder "
        "rotation while walking (stiff / – / shoulders rotate).",
        f"- arms: a swing needs {th['swing_min']} m of forward wrist travel; hand height levels from (wrist − "
        "shoulder height) / arm length. Graded: swing size (very small / small / moderate / wide / very wide "
        "swing), elbow (bent / slightly bent / – / straight), carriage (arm held close / – / arm held out).",
        f"- legs: \"knee lifted high\" from {th['knee_lift_deg']:g}° thigh flexion; feet cross over on "
        f"{th['cross_share']:.0%} of contacts; \"shuffles\" below {th['shuffle_clearance']} m toe clearance; "
        f"\"on the toes\" on {th['toes_share']:.0%} of contact frames with the heel up. Graded: step length "
        "(very short / short / normal / long / very long steps), cadence (steps slowly / – / steps quickly), "
        "knee (leg straight / – / knee slightly bent / knee bent), stance (narrow / – / wide stance).",
        "",
        "## Describer agreement with the content labels",
        "",
        "Share of takes whose texts say what the content label implies (`agreement_table` in "
        f"smoogpt/text/describer.py). Test split ({result['agreement']['test']['takes']} takes):",
        "",
        agreement_markdown(test_rows),
        "",
        f"All takes ({result['agreement']['all']['takes']}):",
        "",
        agreement_markdown(all_rows),
        "",
    ]
    if missing:
        out += [f"The test split has no rows for {', '.join(missing)}: every dataset-1 content × style group "
                "except walk has a single take, and single-take groups go to train (and the held-out styles "
                "old, elderly, giant and musical are in heldout_test, not test).", ""]
    out += [
        "## Styles against normal",
        "",
        "For each style, content and dataset: the median over takes of each describer statistic, divided by "
        "(×) or minus (±) the `normal` median of the same content and dataset; then the median over the "
        f"contents. Walk contents ({walk_desc}); the `normal` rows give its absolute medians. Cadence and step "
        "length leave out takes where no steps were found.",
        "",
        style_table_markdown(result["styles"]["walk"]),
        "",
        f"![Bandai styles against normal, walk contents]({image})",
        "",
        f"Run contents ({run_desc}); the lexicon check below uses the walk contents only:",
        "",
        style_table_markdown(result["styles"]["run"]),
        "",
        "Contents done on the spot (" + "; ".join(f"dataset {d}: {', '.join(c)}"
                                                   for d, c in IN_PLACE_CONTENTS.items())
        + "), where the style's backbone and arm texts apply too:",
        "",
        style_table_markdown(result["styles"]["in_place"], IN_PLACE_KEYS),
        "",
        "## The lexicon against the measurements",
        "",
        "Each clause of a Bandai entry's part texts that one of `CLAIM_RULES` reads claims that one statistic "
        f"differs from normal by a margin ({rules}, ...). Against each dataset the entry comes from: "
        "✓ the margin is met; ✓ (texts) the statistic is in between but the describer writes the phrase on "
        f"{TEXT_EVIDENCE_SHARE:.0%} more of the style's takes than of normal's; ~ in between; ✗ the other way "
        "by the margin (or outside a band). Totals: "
        + ", ".join(f"{n} {k}" for k, n in sorted(verdicts.items())) + ".",
        "",
    ]
    if result.get("lexicon_changes"):
        out += ["### What changed in the Bandai entries", "",
                f"Against the previous lexicon (`{result.get('previous_lexicon')}`), each clause checked against "
                "these measurements:", ""]
        out += _changes_markdown(result["lexicon_changes"]) + [""]
    out += ["### Claims now", "", _claims_markdown(checks), ""]
    if verdicts.get("unclaimed"):
        out += ["### Measured but not said", "",
                "Effects at least one rule margin large that an entry does not claim; left out where the "
                "datasets of a merged entry disagree (active, feminine), where a dataset-1 effect rests on a "
                "very still normal, or to keep the texts short:", "",
                _unclaimed_markdown(checks), ""]
    in_place = result.get("in_place_checks") or []
    if in_place:
        held = sum(c["verdict"].startswith("supported") for c in in_place)
        against = [f"{c['entry']} \"{c['clause']}\" ({_measured(c)})" for c in in_place
                   if c["verdict"] == "contradicted"]
        out += ["### The backbone claims on the spot", "",
                f"The same backbone clauses checked against the in-place contents: {held} of {len(in_place)} "
                "hold there as well" + (", contradicted: " + "; ".join(against) if against else "") + ".", ""]
    out += ["## Corpus statistics", "", f"From `{result['corpus_dir']}/stats.json`:", "",
            _corpus_markdown(result["corpus"], result["corpus_dir"]), ""]
    match = result.get("corpus_lexicon")
    if match and match["records"]:
        if match["current"] < match["records"]:
            out += [f"Only {match['current']} of the corpus's {match['records']} compose records whose style "
                    "input is a lexicon entry carry that entry's current part texts: the corpus was built from "
                    "an earlier lexicon. Rebuild it (`python -m smoogpt corpus build --out runs/corpus`) before "
                    "training the language model.", ""]
        else:
            out += [f"All {match['records']} compose records whose style input is a lexicon entry carry its "
                    "current part texts.", ""]
    out += ["## Known weak spots", "", *_weak_spots(result), ""]
    return "\n".join(out)
