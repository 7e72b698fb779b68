"""What `bench all` writes: the paper's three tables as markdown, the discussion, the bar
charts and the JSON (docs/results.md, docs/results.json, docs/results_*.png)."""

from __future__ import annotations

import logging
from collections import Counter
from pathlib import Path


from smoogpt.eval.bench.suite import METHODS, METRICS, TABLE_METRICS, TABLES, Table
from smoogpt.eval.bench.suite_latency import latency_markdown
from smoogpt.eval.bench.report import write_report
from smoogpt.eval.protocols import PROTOCOLS

CONFUSION_METHOD = "smoogpt"        # the row whose generated clips the confusion plot reads

log = logging.getLogger(__name__)


# --- writing --------------------------------------------------------------------------------
def _fmt(value, ci=None, digits: int = 3) -> str:
    if value is None:
        return "–"
    text = f"{value:.{digits}f}"
    if ci is not None:
        text += f" ± {ci:.{digits}f}"
    return text


def _rows_of(results: dict, table: Table) -> list[dict]:
    by_key = {(r["method"], r["protocol"]): r for r in results["rows"]}
    return [by_key[(m, p)] for p in table.protocols for m in table.methods if (m, p) in by_key]


def _missing_of(results: dict, table: Table) -> list[str]:
    lines = []
    for item in results["missing"]:
        protocols = [p for p in item["protocols"] if p in table.protocols]
        if item["method"] in table.methods and protocols:
            lines.append(f"- `{item['method']}` ({', '.join(protocols)}): {item['reason']}.")
    return lines


def table_markdown(results: dict, table: Table) -> str:
    """One results table: a line per (protocol, method) row, value ± 95 % interval."""
    header = ["protocol", "method", *(f"{METRICS[k][0]} {'↑' if METRICS[k][1] else '↓'}" for k in TABLE_METRICS),
              "n", "s/clip"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in _rows_of(results, table):
        cells = [row["protocol"], f"`{row['method']}`", *(_fmt(row[k], row[f"{k}_ci"]) for k in TABLE_METRICS),
                 f"{row['n']}" + (f" ({row['failed']} failed)" if row["failed"] else ""),
                 "–" if row["seconds_per_clip"] is None else f"{row['seconds_per_clip']:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _verdicts(results: dict, protocol: str, other: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {"better": [], "worse": [], "tie": [], "one seed": []}
    for c in results["comparisons"]:
        if c["protocol"] == protocol and c["baseline"] == other:
            ci = "" if c["ci"] is None else f" ± {c['ci']:.3f}"
            out[c["verdict"]].append(f"{METRICS[c['metric']][0]} ({c['difference']:+.3f}{ci})")
    return out


def _verdict_sentence(results: dict, protocol: str, other: str) -> str | None:
    v = _verdicts(results, protocol, other)
    if not any(v.values()):
        return None
    parts = []
    if v["better"]:
        parts.append("better on " + ", ".join(v["better"]))
    if v["worse"]:
        parts.append("worse on " + ", ".join(v["worse"]))
    if v["tie"]:
        parts.append("no difference the seeds can resolve on " + ", ".join(v["tie"]))
    if v["one seed"]:
        parts.append("one seed only (no interval): " + ", ".join(v["one seed"]))
    return f"- {protocol}, smoogpt vs `{other}`: " + "; ".join(parts) + "."


def discussion(results: dict) -> list[str]:
    """Markdown lines that say, from the numbers, where SMooGPT wins and loses, and why
    where the reason follows from how a method works or how the evaluators were validated."""
    rows = {(r["method"], r["protocol"]): r for r in results["rows"]}
    lines = []
    if results.get("quick"):
        lines.append("This is the quick run: few labels per seed, so the intervals are wide and "
                     "most differences are not resolved; read it as a smoke test of the protocol, "
                     "not as the result.")
        lines.append("")
    lines.append("Paired differences (smoogpt minus the other row, per seed, then mean ± 95 % "
                 "interval; `better`/`worse` only when the interval excludes zero; differences "
                 "are in the metric's units, so a lower MM Dist or FS-Ratio is a negative "
                 "difference and counts as better):")
    lines.append("")
    for protocol in ("text-seen", "text-heldout"):
        for other in ("global-text", "retrieval", "real"):
            sentence = _verdict_sentence(results, protocol, other)
            if sentence:
                lines.append(sentence)
    for protocol in ("motion-seen", "motion-heldout"):
        sentence = _verdict_sentence(results, protocol, "real")
        if sentence:
            lines.append(sentence)
    for protocol in PROTOCOLS:
        for other in ("smoogpt-lm", "smoogpt-no-style-prior", "smoogpt-content-prior", "smoogpt-no-upload-windows",
                      "smoogpt-no-constraints", "smoogpt-no-pretrain", "smoogpt-no-diffusion", "smoogpt-no-compose"):
            sentence = _verdict_sentence(results, protocol, other)
            if sentence:
                lines.append(sentence)
    lines.append("")
    for target in results["targets"]:
        if target["name"].startswith("evaluator"):
            continue
        state = {True: "met", False: "not met", None: "not measurable"}[target["met"]]
        note = f" ({target['note']})" if target.get("note") else ""
        if target["met"] and target.get("value") == float("inf"):
            note += "; met only because the baseline scores 0 — both are near zero"
        lines.append(f"- Target, {target['name']}: {_fmt(target['value'])} (wanted {target['threshold']}): "
                     f"**{state}**{note}.")
    lines.append("")
    retrieval_seen, retrieval_heldout = rows.get(("retrieval", "text-seen")), rows.get(("retrieval", "text-heldout"))
    if retrieval_seen and retrieval_heldout:
        asked_right = sum(n for k, n in retrieval_seen.get("retrieved", {}).items()
                          if k.split("->")[0] == k.split("->")[1].split("/")[1])
        styles = Counter()
        for k, n in retrieval_heldout.get("retrieved", {}).items():
            styles[k.split("->")[1].split("/")[1]] += n
        strong = ": in distribution it is a strong reference" if asked_right >= 0.8 * retrieval_seen["n"] else ""
        lines.append(
            f"Why retrieval looks the way it does: it answers with real training motion, so its "
            f"FS-Ratio ({_fmt(retrieval_seen['fs_ratio'])} seen, {_fmt(retrieval_heldout['fs_ratio'])} held-out) "
            f"is that of real takes, and on seen styles it found a take of the requested style for "
            f"{asked_right} of {retrieval_seen['n']} prompts{strong}. It cannot compose: asked for a "
            f"held-out style it can only return seen ones (here "
            f"{', '.join(f'{s} ×{n}' for s, n in styles.most_common())}), so its held-out SRA "
            f"({_fmt(retrieval_heldout['sra'])}) is what the classifier makes of those.")
    ours, real = rows.get(("smoogpt", "text-heldout")), rows.get(("real", "text-heldout"))
    if ours and real:
        lines.append(
            f"Against real takes of the same content and style (the ceiling), smoogpt on held-out "
            f"styles reaches SRA-L {_fmt(ours['sra_l'])} vs {_fmt(real['sra_l'])}, R-P top-3 "
            f"{_fmt(ours['r_precision_top3'])} vs {_fmt(real['r_precision_top3'])}, FS-Ratio "
            f"{_fmt(ours['fs_ratio'])} vs {_fmt(real['fs_ratio'])}.")
    ev = results["evaluators"]
    if ev.get("retrieval_r_precision_top3_heldout_real") is not None:
        within = ev.get("retrieval_style_top1_within_content_heldout_real")
        line = (f"Reading R-Precision on held-out styles: the retrieval evaluator was trained on `train` "
                f"only; real held-out takes reach R-P top-3 "
                f"{_fmt(ev['retrieval_r_precision_top3_heldout_real'])} against their own texts (vs "
                f"{_fmt(ev.get('retrieval_r_precision_top3_real'))} on seen styles), and it picks the "
                f"right style among the same content's styles for {_fmt(within)} of them")
        if within is not None and within < 0.5:
            line += (": on held-out rows R-P, MM Dist and CLIP-score mostly measure the content, "
                     "the style shows in SRA")
        lines.append(line + ".")
    if not results.get("diffusion_head"):
        lines.append("No diffusion head was loaded, so every smoogpt row is the chain without it "
                     "(the `smoogpt-no-diffusion` row would repeat `smoogpt`).")
    lines.append("Texts are decoded greedily and motion tokens sampled with the pipeline's seeded "
                 "defaults, so each seed draws both a prompt set (labels, phrasing, reference and real "
                 "takes) and a sample; the intervals cover both.")
    return lines


def results_markdown(results: dict, figures: dict[str, str] | None = None) -> str:
    """docs/results.md: the three tables, evaluator validity, targets, discussion, latency."""
    figures = figures or {}
    config = results["config"]
    kind = "quick run (`--quick`)" if results["quick"] else "full run"
    out = ["# Results", "",
           f"Generated by `python -m smoogpt bench all{' --quick' if results['quick'] else ''}` "
           f"({kind}; {results['wall_seconds'] / 60:.1f} min on this machine). Every number comes "
           f"from that command; nothing here is typed by hand.", "",
           f"Protocol: per protocol and seed, {config['per_seed']} (content, style) labels drawn "
           f"from the real takes (half locomotion where possible), seeds {list(config['seeds'])}; each row "
           f"reports the mean over seeds ± the 95 % Student-t half-width; `n` is the number of "
           f"clips scored in the row (labels × seeds). Clip length: the median length of the "
           f"label's real takes, clipped to [{config['min_seconds']:g}, {config['max_seconds']:g}] s. "
           f"See `smoogpt/eval/protocols.py` and `smoogpt/eval/bench/suite.py` for the exact rules.", "",
           "Columns: SRA-L = style recognition accuracy on locomotion contents, SRA = on all "
           "contents (on held-out protocols: SRA on held-out styles); MM Dist, R-P top-3 and "
           "CLIP-score with the retrieval evaluator against the label text of the request "
           f"(R-Precision pools of {results['scoring']['r_precision_pool']} texts from "
           f"{results['scoring']['label_bank']} labels); FS-Ratio = share of foot-skating frame "
           f"steps (toe within {results['scoring']['fs_thresholds']['height_m'] * 100:.0f} cm of the "
           f"floor sliding faster than {results['scoring']['fs_thresholds']['speed_mps']} m/s); "
           "s/clip = mean wall seconds per clip in this run (reasoning shared between methods "
           "counted once). SRA counts old/elderly, tired/exhausted and masculinity/masculine as "
           "one style each (the two datasets' names for it); strict-label values are in the JSON.", ""]
    for table in TABLES:
        out += [f"## {table.title}", "", table.about, "", table_markdown(results, table)]
        missing = _missing_of(results, table)
        if missing:
            out += ["Rows not measured:", "", *missing, ""]
        if table.name in figures:
            out += [f"![{table.title}]({figures[table.name]})", ""]
    if "confusion" in figures:
        out += ["## Style confusion of generated motions", "",
                f"What the style classifier reads on the `{CONFUSION_METHOD}` row's locomotion clips (those "
                "SRA-L scores), per protocol: rows are the styles asked, columns the styles read, counts "
                "over all seeds (style families merged as for SRA); the counts are in the JSON rows as "
                "`predicted_styles_locomotion`.", "", f"![Style confusion]({figures['confusion']})", ""]
    ev = results["evaluators"]
    acc = ev.get("style_accuracy_real", {})
    gen = ev.get("style_accuracy_generated_form") or {}
    out += ["## Evaluator validity", "",
            "| evaluator | measured on | value |", "|---|---|---|",
            f"| retrieval R-P top-3 | real `test` takes against their own texts | {_fmt(ev.get('retrieval_r_precision_top3_real'))} |",
            f"| retrieval R-P top-3 | real `heldout_test` takes (styles it never saw) | {_fmt(ev.get('retrieval_r_precision_top3_heldout_real'))} |",
            f"| style classifier accuracy | classifier-test takes, all | {_fmt(acc.get('all'))} |",
            f"| style classifier accuracy | Bandai-1 | {_fmt(acc.get('dataset_1'))} |",
            f"| style classifier accuracy | Bandai-2 | {_fmt(acc.get('dataset_2'))} |",
            f"| style classifier accuracy | held-out styles | {_fmt(ev.get('style_accuracy_heldout_styles_real'))} |",
            *([f"| style classifier accuracy | the same takes as the tokenizer and rigid fit ship them: all / "
               f"locomotion / held-out styles | {_fmt(gen.get('all'))} / {_fmt(gen.get('locomotion'))} / "
               f"{_fmt(gen.get('heldout_styles'))} |"] if gen else []),
            "", "Details and how they were trained: [evaluators.md](evaluators.md).", ""]
    out += ["## Discussion", "", *discussion(results), ""]
    lat = results["latency"]
    out += ["## Per-stage latency", "",
            f"Median seconds per call, uncached, on this machine, for clips of about "
            f"{lat['clip_seconds']} s (`total` of a chain is the sum of its stages).", "",
            latency_markdown(lat)]
    return "\n".join(out)


def plot_tables(results: dict, directory: str | Path, stem: str = "results") -> dict[str, Path]:
    """One bar chart per table (a panel per metric, a group per protocol, a bar per method,
    95 % intervals as error bars): `directory/{stem}_{table}.png`. → {table name: path}."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    palette = plt.get_cmap("tab20").colors            # more methods than tab10 has colours
    colours = {m: palette[i % len(palette)] for i, m in enumerate(METHODS)}
    out = {}
    for table in TABLES:
        rows = _rows_of(results, table)
        if not rows:
            continue
        methods = [m for m in table.methods if any(r["method"] == m for r in rows)]
        fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
        width = 0.8 / len(methods)
        for ax, key in zip(axes.flat, TABLE_METRICS):
            for j, method in enumerate(methods):
                xs, ys, errs = [], [], []
                for i, protocol in enumerate(table.protocols):
                    row = next((r for r in rows if r["method"] == method and r["protocol"] == protocol), None)
                    if row is None or row[key] is None:
                        continue
                    xs.append(i - 0.4 + width * (j + 0.5))
                    ys.append(row[key])
                    errs.append(row[f"{key}_ci"] or 0.0)
                ax.bar(xs, ys, width, yerr=errs, capsize=2, color=colours[method], label=method)
            if key in ("sra_l", "sra", "r_precision_top3"):   # fractions: intervals clipped to [0, 1]
                ax.set_ylim(0, 1.05)
            ax.set_xticks(range(len(table.protocols)), table.protocols, fontsize=8)
            ax.set_title(f"{METRICS[key][0]} {'↑' if METRICS[key][1] else '↓'}", fontsize=10)
            ax.grid(axis="y", alpha=0.3)
        handles, labels = axes.flat[0].get_legend_handles_labels()
        columns = min(len(methods), 5)      # more methods wrap onto a second legend row
        fig.legend(handles, labels, loc="lower center", ncol=columns, fontsize=9)
        fig.suptitle(f"{table.title}{' (quick run)' if results['quick'] else ''}")
        rows_of_legend = -(-len(methods) // columns)
        fig.tight_layout(rect=(0, 0.035 + 0.035 * rows_of_legend, 1, 0.96))
        path = directory / f"{stem}_{table.name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        out[table.name] = path
    return out


def confusion_of(row: dict) -> tuple[list[str], list[str], "np.ndarray"]:
    """(requested styles, predicted styles, counts (R, P)) of a row's locomotion clips (SRA-L's),
    both in style families (old/elderly, tired/exhausted, masculinity/masculine as one)."""
    import numpy as np

    from smoogpt.eval.bench.suite import style_family

    pairs = Counter()
    for key, n in (row.get("predicted_styles_locomotion") or {}).items():
        asked, said = key.split("->")
        pairs[(style_family(asked), style_family(said))] += n
    asked = sorted({a for a, _ in pairs})
    said = asked + sorted({s for _, s in pairs} - set(asked))
    counts = np.zeros((len(asked), len(said)), dtype=np.int64)
    for (a, s), n in pairs.items():
        counts[asked.index(a), said.index(s)] += n
    return asked, said, counts


def plot_confusion(results: dict, directory: str | Path, stem: str = "results",
                   method: str = CONFUSION_METHOD) -> Path | None:
    """The style classifier's confusion matrix on `method`'s generated locomotion clips, one
    panel per protocol (rows: the style asked, columns: the style read; shares of the row,
    counts written in): `directory/{stem}_confusion.png`, or None without those rows."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    rows = {r["protocol"]: r for r in results["rows"] if r["method"] == method}
    panels = [(p, confusion_of(rows[p])) for p in PROTOCOLS if p in rows and rows[p].get("predicted_styles_locomotion")]
    if not panels:
        return None
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 5.0), squeeze=False)
    for ax, (protocol, (asked, said, counts)) in zip(axes[0], panels):
        shares = counts / counts.sum(axis=1, keepdims=True).clip(1)
        ax.imshow(shares, cmap="Blues", vmin=0, vmax=1, aspect="auto")
        for i in range(len(asked)):
            for j in range(len(said)):
                if counts[i, j]:
                    ax.text(j, i, str(counts[i, j]), ha="center", va="center", fontsize=7,
                            color="white" if shares[i, j] > 0.6 else "black")
        ax.set_xticks(range(len(said)), said, rotation=60, ha="right", fontsize=7)
        ax.set_yticks(range(len(asked)), asked, fontsize=7)
        right = int(sum(counts[i, said.index(a)] for i, a in enumerate(asked)))
        ax.set_title(f"{protocol}: {right}/{int(counts.sum())} read as asked", fontsize=9)
        ax.set_xlabel("style the classifier reads", fontsize=8)
        ax.set_ylabel("style asked", fontsize=8)
    fig.suptitle(f"Style classifier on `{method}` locomotion clips (SRA-L's){' (quick run)' if results['quick'] else ''}")
    fig.tight_layout()
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{stem}_confusion.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def write_outputs(results: dict, json_path: str | Path | None = None, markdown_path: str | Path | None = None,
                  figure_dir: str | Path | None = None) -> dict[str, Path]:
    """Write the JSON, the markdown and the figures (next to the markdown unless
    `figure_dir` says otherwise; none when neither is given). → {what: path}."""
    written: dict[str, Path] = {}
    figures: dict[str, str] = {}
    if json_path is not None:      # first: an hour of generation must outlive a failing figure
        written["json"], = write_report(results, json_path)
    if markdown_path is not None or figure_dir is not None:
        markdown_dir = Path(markdown_path).parent if markdown_path is not None else None
        target = Path(figure_dir) if figure_dir is not None else markdown_dir
        stem = Path(markdown_path).stem if markdown_path is not None else "results"
        plotted = plot_tables(results, target, stem)
        confusion = plot_confusion(results, target, stem)
        if confusion is not None:
            plotted["confusion"] = confusion
        for name, path in plotted.items():
            written[f"figure_{name}"] = path
            figures[name] = (str(Path(path).resolve().relative_to(markdown_dir.resolve()))
                             if markdown_dir is not None and Path(path).resolve().is_relative_to(markdown_dir.resolve())
                             else str(path))
    if markdown_path is not None:
        written["markdown"], = write_report(markdown=results_markdown(results, figures), markdown_path=markdown_path)
    return written


__all__ = ["results_markdown", "table_markdown", "plot_tables", "write_outputs"]
