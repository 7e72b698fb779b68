"""The results of a study: who is excluded, win rates with 95% intervals and tests, a chart.

    report = build_report(study, store.answer_rows(study.id), store.participant_rows(study.id))
    report.rates[0]   # {"comparison": "smoogpt vs global", "criterion": "style", "wins": 40, "n": 63,
                      #  "win_rate": 0.635, "ci_low": ..., "ci_high": ..., "p_value": ...}
    write_report(report, "out/study-report")   # answers.csv, win_rates.csv, report.json, report.md, preferences.png

Attention checks: a check is passed when the intact clip is chosen on every criterion.
A participant who failed more than `max_attention_failures` checks is excluded from the
win rates (their answers stay in answers.csv, flagged). By default only participants who
finished all their pairs count; `include_incomplete=True` also counts partial ones. A
participant who consented but answered nothing never counts (they would only inflate the
"counted" number); the report says how many there were (`started_without_answers`).

A comparison with no counted answers has n = 0 and no win rate: NaN in `rates`, null in
report.json and empty in win_rates.csv, "no answers" in report.md and on the chart, which
draws no bar for it (a 50/50 bar would read as a tie).

Statistics, per comparison (first method vs second) and criterion: the win rate is the
share of judgements choosing the first method; the 95% interval is Wilson's score interval
and the p-value a two-sided exact binomial test against 50% (both scipy.stats.binomtest).
Both treat every judgement as independent, as the paper's analysis does; judgements of one
participant are correlated, so the intervals are somewhat too narrow when participants
differ a lot (docs/user_study.md says so).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from smoogpt.render.figures import save_figure
from smoogpt.study.definition import Study

ANSWER_COLUMNS = ("participant", "sequence", "group", "position", "kind", "prompt_id", "left_method",
                  "right_method", "broken_side", "criterion", "choice", "chosen_method", "check_passed",
                  "participant_excluded", "participant_completed", "comment", "answered_at")
RATE_COLUMNS = ("comparison", "method", "other", "criterion", "wins", "n", "win_rate", "ci_low", "ci_high",
                "p_value")


@dataclass
class Report:
    study_id: str
    title: str
    rates: list[dict]
    answer_table: list[dict]            # one row per answer and criterion (ANSWER_COLUMNS)
    participants: dict = field(default_factory=dict)  # counts: started, started_without_answers, completed, ...
    excluded: list[str] = field(default_factory=list)  # tokens of excluded participants


def wilson_interval(wins: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    from scipy.stats import binomtest

    interval = binomtest(wins, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(interval.low), float(interval.high)


def binomial_p_value(wins: int, n: int) -> float:
    from scipy.stats import binomtest

    return float(binomtest(wins, n, 0.5, alternative="two-sided").pvalue)


def _check_passed(row: dict) -> bool:
    intact = "B" if row["broken_side"] == "A" else "A"
    return all(choice == intact for choice in row["choices"].values())


def attention_failures(answer_rows: list[dict]) -> dict[str, int]:
    """participant → number of failed attention checks among those answered."""
    failures: dict[str, int] = {}
    for row in answer_rows:
        if row["kind"] == "check":
            failures.setdefault(row["participant"], 0)
            if not _check_passed(row):
                failures[row["participant"]] += 1
    return failures


def _orient(study: Study, left: str, right: str) -> tuple[str, str]:
    for first, second in study.comparisons:
        if {first, second} == {left, right}:
            return first, second
    raise ValueError(f"the stored pair {left} / {right} is not a comparison of this study")


def build_report(study: Study, answer_rows: list[dict], participant_rows: list[dict],
                 include_incomplete: bool = False) -> Report:
    """Exclusions, the answers table and the win-rate statistics (see the module docstring)."""
    failures = attention_failures(answer_rows)
    excluded = sorted(p for p, n in failures.items() if n > study.max_attention_failures)
    completed = {r["participant"] for r in participant_rows if r["total"] and r["answered"] >= r["total"]}
    silent = {r["participant"] for r in participant_rows if not r["answered"]}
    included = {r["participant"] for r in participant_rows
                if r["participant"] not in excluded and r["participant"] not in silent
                and (include_incomplete or r["participant"] in completed)}

    table, tallies = [], {}
    for row in answer_rows:
        passed = _check_passed(row) if row["kind"] == "check" else None
        for criterion in study.criterion_ids:
            choice = row["choices"].get(criterion)
            chosen = row["left_method"] if choice == "A" else row["right_method"]
            if row["kind"] == "check":
                chosen = "broken" if choice == row["broken_side"] else row["left_method"]
            table.append({
                "participant": row["participant"], "sequence": row["sequence"], "group": row["group_index"],
                "position": row["position"] + 1, "kind": row["kind"], "prompt_id": row["prompt_id"],
                "left_method": row["left_method"], "right_method": row["right_method"],
                "broken_side": row["broken_side"] or "", "criterion": criterion, "choice": choice,
                "chosen_method": chosen, "check_passed": "" if passed is None else int(passed),
                "participant_excluded": int(row["participant"] in excluded),
                "participant_completed": int(row["participant"] in completed),
                "comment": row["comment"] or "", "answered_at": _iso(row["created_at"]),
            })
            if row["kind"] != "pair" or row["participant"] not in included:
                continue
            first, second = _orient(study, row["left_method"], row["right_method"])
            wins, n = tallies.get((first, second, criterion), (0, 0))
            tallies[(first, second, criterion)] = (wins + (chosen == first), n + 1)

    rates = []
    for first, second in study.comparisons:
        for criterion in study.criterion_ids:
            wins, n = tallies.get((first, second, criterion), (0, 0))
            low, high = wilson_interval(wins, n) if n else (float("nan"), float("nan"))
            rates.append({
                "comparison": f"{study.label(first)} vs {study.label(second)}", "method": first, "other": second,
                "criterion": criterion, "wins": wins, "n": n, "win_rate": wins / n if n else float("nan"),
                "ci_low": low, "ci_high": high, "p_value": binomial_p_value(wins, n) if n else float("nan"),
            })
    counts = {"started": len(participant_rows), "started_without_answers": len(silent),
              "completed": len(completed), "excluded": len(excluded),
              "included": len(included), "answers": len(answer_rows),
              "attention_checks_answered": sum(1 for r in answer_rows if r["kind"] == "check"),
              "include_incomplete": include_incomplete}
    return Report(study.id, study.title, rates, table, counts, excluded)


def _iso(value) -> str:
    return value.isoformat() if hasattr(value, "isoformat") else str(value or "")


def plural(count: int, noun: str) -> str:
    """'1 participant', '2 participants': counts in the chart title and report.md read as English."""
    return f"{count} {noun}" + ("" if count == 1 else "s")


def json_rates(report: Report) -> list[dict]:
    """The rates with None where a comparison has no answers: NaN is not JSON (report.json would be
    unreadable for strict parsers, and the admin's progress.json failed with a 500)."""
    return [{key: None if isinstance(value, float) and math.isnan(value) else value for key, value in rate.items()}
            for rate in report.rates]


def answers_csv(report: Report) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=ANSWER_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(report.answer_table)
    return buffer.getvalue()


def write_report(report: Report, study: Study, out_dir: str | Path) -> dict[str, Path]:
    """answers.csv, win_rates.csv, report.json, report.md and preferences.png in out_dir."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {name: out / name for name in ("answers.csv", "win_rates.csv", "report.json", "report.md",
                                           "preferences.png")}
    paths["answers.csv"].write_text(answers_csv(report))
    with paths["win_rates.csv"].open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=RATE_COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(json_rates(report))        # empty cells, not "nan", where n = 0
    paths["report.json"].write_text(json.dumps({
        "study": report.study_id, "title": report.title, "participants": report.participants,
        "excluded_participants": report.excluded, "win_rates": json_rates(report),
        "statistics": "win rate = share of judgements preferring `method`; 95% Wilson interval; two-sided exact "
                      "binomial test against 0.5 (scipy.stats.binomtest); participants failing more than "
                      f"{study.max_attention_failures} attention check(s) excluded",
    }, indent=2, allow_nan=False) + "\n")
    paths["report.md"].write_text(report_markdown(report, study))
    preference_chart(report, study, paths["preferences.png"])
    return paths


def report_markdown(report: Report, study: Study) -> str:
    c = report.participants
    lines = [f"# {report.title}", "",
             f"{plural(c['started'], 'participant')} started ({c['started_without_answers']} without answering, "
             f"never counted), {c['completed']} completed, {c['excluded']} excluded by attention checks, "
             f"{c['included']} counted"
             + (" (including incomplete ones)." if c["include_incomplete"] else " (completed only)."), "",
             "| comparison | criterion | preferred first | 95% CI (Wilson) | n | p (binomial vs 50%) |",
             "|---|---|---|---|---|---|"]
    for r in report.rates:
        if r["n"]:
            lines.append(f"| {r['comparison']} | {r['criterion']} | {100 * r['win_rate']:.1f}% | "
                         f"{100 * r['ci_low']:.1f}–{100 * r['ci_high']:.1f}% | {r['n']} | {r['p_value']:.3g} |")
        else:
            lines.append(f"| {r['comparison']} | {r['criterion']} | no answers (n = 0) | — | 0 | — |")
    return "\n".join(lines) + "\n"


def preference_chart(report: Report, study: Study, path: str | Path) -> Path:
    """Horizontal stacked bars like the paper's user-study figure: per comparison and
    criterion, the share preferring each method, with the 95% interval and the 50% line.
    A criterion with no answers gets no bar, only a "no answers" label, so it cannot be
    mistaken for a tie; the legend is drawn from fixed patches so it is there even then."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    colours = ("#2f6db3", "#c9c9c9")
    comparisons = study.comparisons
    criteria = study.criteria
    fig, axes = plt.subplots(len(comparisons), 1, figsize=(9.5, 0.6 + 0.55 * len(criteria) * len(comparisons)
                                                           + 0.5 * len(comparisons) + 0.3), squeeze=False)
    by_key = {(r["method"], r["other"], r["criterion"]): r for r in report.rates}
    for ax, (first, second) in zip(axes[:, 0], comparisons):
        rows = [by_key[(first, second, criterion.id)] for criterion in criteria]
        y = list(range(len(criteria)))[::-1]
        answered = [(yy, r) for yy, r in zip(y, rows) if r["n"]]
        if answered:
            ys = [yy for yy, _ in answered]
            shares = [100 * r["win_rate"] for _, r in answered]
            ax.barh(ys, shares, color=colours[0])
            ax.barh(ys, [100 - s for s in shares], left=shares, color=colours[1])
            ax.errorbar(shares, ys, xerr=[[s - 100 * r["ci_low"] for s, (_, r) in zip(shares, answered)],
                                          [100 * r["ci_high"] - s for s, (_, r) in zip(shares, answered)]],
                        fmt="none", ecolor="black", capsize=4, lw=1)
        for yy, r in zip(y, rows):
            if r["n"]:
                ax.text(2, yy, f"{100 * r['win_rate']:.0f}%  (n={r['n']}, p={r['p_value']:.2g})", va="center",
                        ha="left", color="white" if r["win_rate"] > 0.35 else "black", fontsize=8)
            else:
                ax.text(2, yy, "no answers (n = 0)", va="center", ha="left", color="#555555", fontsize=8,
                        style="italic")
        ax.axvline(50, color="black", ls="--", lw=0.8)
        ax.set_yticks(y, [criterion.id for criterion in criteria])
        ax.set_ylim(-0.6, len(criteria) - 0.4)
        ax.set_xlim(0, 100)
        ax.set_xlabel("preference (%)")
        ax.set_title(f"{study.label(first)} vs {study.label(second)}", fontsize=10)
        ax.legend(handles=[Patch(color=colours[0], label=study.label(first)),
                           Patch(color=colours[1], label=study.label(second))],
                  loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    fig.suptitle(chart_title(report), fontsize=11)
    return save_figure(fig, path, dpi=120)


def chart_title(report: Report) -> str:
    """The study's title (often a question, so nothing is appended to it) over a line with the
    counts: "Which motion is better?" / "4 participants counted, 1 excluded"."""
    c = report.participants
    return f"{report.title}\n{plural(c['included'], 'participant')} counted, {c['excluded']} excluded"
