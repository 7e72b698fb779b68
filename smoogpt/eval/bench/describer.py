"""`bench describer`: how often the kinematic describer's texts agree with what a take's
content label implies (a raised arm for raise-up-*, travelling backward for walk-back, a
run faster than a walk of the same style...), and the same checks on texts a model wrote
or motions it generated (`text_agreement_rows`, used by `bench lm`)."""

from __future__ import annotations

import re
from typing import Callable, Iterable

from smoogpt.motion.kinematics import THRESHOLDS, Thresholds, measure
from smoogpt.text.describer import (ARM_PARTS, describe_stats, says_bowing, says_direction, says_moving, says_raised,
                                    says_turning, says_waving)


# What a content label implies about its part texts: (property, contents it applies to,
# check(content, texts) → bool). Used on the describer's own texts (agreement_table) and on
# texts a model wrote or motions it generated (text_agreement_rows).
PROPERTY_CHECKS: list[tuple[str, tuple[str, ...], Callable]] = [
    ("raised arm", ("raise-up-left-hand", "raise-up-right-hand", "raise-up-both-hands"),
     lambda content, t: all(says_raised(t["parts"][f"{side}_arm"]) for side in _sides(content))),
    ("other arm not raised", ("raise-up-left-hand", "raise-up-right-hand"),
     lambda content, t: not says_raised(t["parts"][f"{_other(content)}_arm"])),
    ("waving arm", ("wave-left-hand", "wave-right-hand", "wave-both-hands"),
     lambda content, t: all(says_waving(t["parts"][f"{side}_arm"]) for side in _sides(content))),
    ("other arm not waving", ("wave-left-hand", "wave-right-hand"),
     lambda content, t: not says_waving(t["parts"][f"{_other(content)}_arm"])),
    ("no waving when raising", ("raise-up-left-hand", "raise-up-right-hand", "raise-up-both-hands"),
     lambda content, t: not any(says_waving(t["parts"][p]) for p in ARM_PARTS.values())),
    ("stays in place", ("raise-up-left-hand", "raise-up-right-hand", "raise-up-both-hands", "wave-left-hand",
                        "wave-right-hand", "wave-both-hands", "bow"),
     lambda content, t: not says_moving(t["parts"]["root"])),
    ("backward", ("walk-back",), lambda content, t: says_direction(t["parts"]["root"], "backward")),
    ("left", ("walk-left",), lambda content, t: says_direction(t["parts"]["root"], "left")),
    ("right", ("walk-right",), lambda content, t: says_direction(t["parts"]["root"], "right")),
    ("turning left", ("walk-turn-left",), lambda content, t: says_turning(t["parts"]["root"], "left")),
    ("turning right", ("walk-turn-right",), lambda content, t: says_turning(t["parts"]["root"], "right")),
    ("moving forward", ("walk", "run", "dash"), lambda content, t: says_direction(t["parts"]["root"], "forward")),
    ("running", ("run", "dash"), lambda content, t: bool(re.search(r"\b(runs|sprints)\b", t.get("global") or ""))),
    ("walking, not running", ("walk",), lambda content, t: bool(re.search(r"\bwalks\b", t.get("global") or ""))),
    ("bow", ("bow",), lambda content, t: says_bowing(t["parts"]["backbone"])),
]


def text_agreement_rows(items: Iterable[tuple[str, dict]], with_global: bool = True) -> list[dict]:
    """Agreement of texts with their content labels: items are (content label, texts) with
    texts {"global": str | None, "parts": {part: text}}. One row per property that has
    items: {"property", "contents", "takes", "agree", "share"}. with_global=False skips the
    properties read from the global sentence (for answers that have none)."""
    items = list(items)
    rows = []
    for name, contents, check in PROPERTY_CHECKS:
        if not with_global and name in ("running", "walking, not running"):
            continue
        subset = [(content, texts) for content, texts in items if content in contents]
        if subset:
            agree = sum(1 for content, texts in subset if check(content, texts))
            rows.append({"property": name, "contents": ", ".join(contents), "takes": len(subset),
                         "agree": agree, "share": agree / len(subset)})
    return rows


def agreement_table(takes: Iterable, seed: int = 0, thresholds: Thresholds = THRESHOLDS) -> list[dict]:
    """How often the texts agree with what a take's content label implies.

    `takes`: objects with `.content`, `.style`, `.dataset` and `.joints` (T, 22, 3), such as
    `smoogpt.data.Take`. Returns one row per property that has takes:
    {"property", "contents", "takes", "agree", "share"}; share = agree / takes.
    """
    described = []
    for take in takes:
        stats = measure(take.joints, thresholds)
        described.append((take, stats, describe_stats(stats, seed, thresholds, max_words=None)))

    rows = text_agreement_rows([(take.content, texts) for take, _, texts in described])
    # Speed ordering: within a dataset and style, every run/dash take faster than every walk.
    pairs = agree = 0
    for take, s, _ in described:
        if take.content not in ("run", "dash"):
            continue
        for other, o, _ in described:
            if other.content == "walk" and other.dataset == take.dataset and other.style == take.style:
                pairs += 1
                agree += s.root.speed > o.root.speed
    if pairs:
        rows.append({"property": "faster than walk (same dataset and style)", "contents": "run, dash vs walk",
                     "takes": pairs, "agree": agree, "share": agree / pairs})
    return rows


def _sides(content: str) -> tuple[str, ...]:
    if "both" in content:
        return ("left", "right")
    return ("left",) if "left" in content else ("right",)


def _other(content: str) -> str:
    return "right" if "left" in content else "left"


def agreement_markdown(rows: list[dict]) -> str:
    """The rows of `agreement_table` as a markdown table."""
    lines = ["| property | contents | takes | agree | share |", "|---|---|---:|---:|---:|"]
    lines += [f"| {r['property']} | {r['contents']} | {r['takes']} | {r['agree']} | {100 * r['share']:.1f}% |"
              for r in rows]
    return "\n".join(lines)
