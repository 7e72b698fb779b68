"""How well the body-part text space tells styles apart (the `style_separation` of
`bench text-space`).

    walks = separation_takes(takes)                 # Bandai-2 walks of the seen styles
    texts = describe_takes(walks)                   # canonical six-text sets
    result = style_separation(walks, texts, encoder, lexicon)

A generator conditioned on part texts can express only what the texts distinguish, so the
measure is a text-only style classifier: the sentence-encoder embeddings of the six part
texts, concatenated, into a logistic regression (scikit-learn). Reported: its accuracy from
the `train` split to `test`, stratified 5-fold accuracy over every take, per-style accuracy
(out-of-fold predictions), how many distinct six-text sets each style has, the largest share
of one style's takes whose texts equal some other style's take, and how often the style
lexicon's clauses agree with what the describer writes for that style's real takes.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from typing import Sequence

import numpy as np

from smoogpt.skeleton import PART_NAMES

# Bandai-2 walks: seven seen styles walk the same three contents (elderly is held out).
SEPARATION_DATASET = 2
SEPARATION_CONTENTS = ("walk", "walk-turn-left", "walk-turn-right")
SEPARATION_SPLITS = ("train", "val", "test")
FOLDS = 5


def separation_takes(takes: Sequence) -> list:
    """The Bandai-2 walks of the seen styles (every non-held-out split)."""
    return [t for t in takes if t.dataset == SEPARATION_DATASET and t.content in SEPARATION_CONTENTS
            and t.split in SEPARATION_SPLITS]


def describe_takes(takes: Sequence, thresholds=None) -> list[dict[str, str]]:
    """Canonical part texts ({part: text}) of each take: one wording per measured motion."""
    from smoogpt.text.describer import describe
    from smoogpt.motion.kinematics import THRESHOLDS

    th = thresholds if thresholds is not None else THRESHOLDS
    return [describe(t.joints, thresholds=th, canonical=True)["parts"] for t in takes]


def _embed(texts: Sequence[dict[str, str]], encoder) -> np.ndarray:
    flat = [parts[p] or "-" for parts in texts for p in PART_NAMES]
    vectors = encoder.encode(flat)
    return vectors.reshape(len(texts), len(PART_NAMES) * vectors.shape[1])


def _classifier():
    from sklearn.linear_model import LogisticRegression

    # Fixed solver and regularisation: the number is a property of the text space.
    return LogisticRegression(C=10.0, max_iter=2000)


def lexicon_agreement(walk_texts: dict[str, list[dict[str, str]]], lexicon) -> dict[str, float | None]:
    """{seen style: share of (lexicon clause, train walk of that style) pairs where the
    describer's text of that part has a clause of the same slot and graded words}
    (`lexicon_calibration.clause_agreement`); None for an entry that claims nothing.
    `walk_texts` is `lexicon_calibration.style_walk_texts` of the train takes."""
    from smoogpt.data import HELDOUT_STYLES
    from smoogpt.text.lexicon_calibration import clause_agreement

    out: dict[str, float | None] = {}
    for style in sorted(walk_texts):
        entry = lexicon.lookup(style)   # by name or alias, any capitals ("Angry")
        if style in HELDOUT_STYLES or entry is None:
            continue
        out[style] = clause_agreement(entry.parts, walk_texts[style])
    return out


def style_separation(takes: Sequence, texts: Sequence[dict[str, str]], encoder, lexicon=None,
                     walk_texts: dict[str, list[dict[str, str]]] | None = None) -> dict:
    """The separation figures of `texts` (canonical part texts of `takes`, in order);
    with `lexicon` and `walk_texts` also the lexicon's agreement with the describer."""
    from sklearn.model_selection import StratifiedKFold, cross_val_predict

    styles = np.array([t.style for t in takes])
    splits = np.array([t.split for t in takes])
    keys = [tuple(parts[p] for p in PART_NAMES) for parts in texts]
    styles_of_key = defaultdict(set)
    for key, style in zip(keys, styles):
        styles_of_key[key].add(style)
    per_style = {}
    for style in sorted(set(styles)):
        mine = [k for k, s in zip(keys, styles) if s == style]
        shared = sum(len(styles_of_key[k]) > 1 for k in mine)
        per_style[style] = {"takes": len(mine), "distinct_sets": len(set(mine)),
                            "identical_to_other_style": shared / len(mine)}
    features = _embed(texts, encoder)
    train, test = splits == "train", splits == "test"
    model = _classifier().fit(features[train], styles[train])
    test_accuracy = float((model.predict(features[test]) == styles[test]).mean())
    folds = StratifiedKFold(n_splits=FOLDS, shuffle=True, random_state=0)
    predicted = cross_val_predict(_classifier(), features, styles, cv=folds)
    per_style_accuracy = {s: float((predicted[styles == s] == s).mean()) for s in sorted(set(styles))}
    words = np.array([sum(len(parts[p].split()) for p in PART_NAMES) for parts in texts])
    confusion = Counter((str(a), str(b)) for a, b in zip(styles, predicted) if a != b)
    return {
        "takes": len(takes),
        "contents": list(SEPARATION_CONTENTS),
        "text_classifier_accuracy": test_accuracy,
        "train_takes": int(train.sum()), "test_takes": int(test.sum()),
        "five_fold_accuracy": float((predicted == styles).mean()),
        "per_style_accuracy": per_style_accuracy,
        "distinct_sets": len(set(keys)),
        "per_style": per_style,
        "max_identical_share": max(v["identical_to_other_style"] for v in per_style.values()),
        "lexicon_agreement": (lexicon_agreement(walk_texts, lexicon)
                              if lexicon is not None and walk_texts is not None else None),
        "words_per_set": {"median": float(np.median(words)), "max": int(words.max()),
                          "share_under_60": float((words < 60).mean())},
        "confusions": [{"style": a, "predicted": b, "takes": n} for (a, b), n in confusion.most_common(8)],
    }


TARGETS = {"text_classifier_accuracy": 0.92, "per_style_accuracy_min": 0.80, "max_identical_share": 0.20,
           "lexicon_agreement_min": 0.80, "words_per_set_max": 60}


def _fmt(value) -> str:
    return "–" if value is None else f"{value:.2f}" if isinstance(value, float) else str(value)


def separation_markdown(now: dict, before: dict | None = None, calibration=None) -> str:
    """The style-separation section of docs/text_space.md: targets, today's figures and,
    when given, the figures of the text space before the calibration."""
    def row(name, target, key):
        values = [key(now)] + ([key(before)] if before else [])
        return f"| {name} | {target} | " + " | ".join(_fmt(v) for v in values) + " |"

    def min_of(d, field):
        values = [v for v in (d.get(field) or {}).values() if v is not None]
        return min(values) if values else None

    head = "| figure | target | now |" + (" before |" if before else "")
    lines = [
        "## Style separation: can the texts tell styles apart?",
        "",
        f"The {now['takes']} Bandai-2 walks ({', '.join(now['contents'])}) of the six seen styles, each described "
        "once in the canonical wording. The text-only classifier embeds the six part texts with the frozen "
        "sentence encoder and fits a logistic regression (scikit-learn): trained on the train split, scored on "
        f"test ({now['train_takes']} → {now['test_takes']} takes), and stratified 5-fold over all takes "
        "(per-style accuracy from the out-of-fold predictions). *Identical* counts a take whose six texts equal "
        "those of some take of another style. Lexicon agreement: per seen style, the share of (entry clause, "
        "train walk) pairs where the describer's text of that part has a clause of the same slot and the same "
        "graded words (`smoogpt.text.lexicon_calibration.clause_agreement`).",
        "",
        head, "|---|---|---:|" + ("---:|" if before else ""),
        row("text-only classifier, train → test", f"≥ {TARGETS['text_classifier_accuracy']}",
            lambda d: d["text_classifier_accuracy"]),
        row("text-only classifier, 5-fold", "", lambda d: d["five_fold_accuracy"]),
        row("lowest per-style accuracy", f"≥ {TARGETS['per_style_accuracy_min']}",
            lambda d: min_of(d, "per_style_accuracy")),
        row("distinct six-text sets", "", lambda d: f"{d['distinct_sets']} of {d['takes']}"),
        row("largest share of a style's takes identical to another style's", f"≤ {TARGETS['max_identical_share']}",
            lambda d: d["max_identical_share"]),
        row("lowest lexicon agreement of a seen style", f"≥ {TARGETS['lexicon_agreement_min']}",
            lambda d: min_of(d, "lexicon_agreement")),
        row("words per six-text set, median", "", lambda d: d["words_per_set"]["median"]),
        row("share of six-text sets under 60 words", "all", lambda d: d["words_per_set"].get("share_under_60")),
        "",
        "| style | takes | distinct sets | identical to another style | accuracy (5-fold) |"
        + (" accuracy before |" if before else ""),
        "|---|---:|---:|---:|---:|" + ("---:|" if before else ""),
    ]
    for style, info in now["per_style"].items():
        lines.append(f"| {style} | {info['takes']} | {info['distinct_sets']} | {info['identical_to_other_style']:.2f} | "
                     f"{now['per_style_accuracy'][style]:.2f} |"
                     + (f" {before['per_style_accuracy'].get(style, float('nan')):.2f} |" if before else ""))
    if now.get("lexicon_agreement"):
        lines += ["", "Lexicon agreement per seen style: " + ", ".join(
            f"{s} {v:.2f}" for s, v in now["lexicon_agreement"].items() if v is not None) + "."]
    if calibration is not None:
        walk = calibration.edges["walk"]
        lines += ["", "### Calibrated grade boundaries (walks)", "",
                  "Each quality word is a grade of one statistic; the boundaries are quantiles of that statistic "
                  f"over the {calibration.takes.get('walk', 0)} walking train takes of all styles "
                  "(`python -m smoogpt data calibrate`, assets/lexicon/describer_calibration.json; runs and "
                  "in-place motions have their own).", "",
                  "| statistic | quantiles | boundaries |", "|---|---|---|"]
        for name, edges in walk.items():
            lines.append(f"| {name} | {', '.join(f'{q:.2f}' for q in calibration.quantiles[name])} | "
                         f"{', '.join(f'{e:.3g}' for e in edges)} |")
    return "\n".join(lines) + "\n"
