"""`bench evaluators`: the validity of the trained evaluators on real takes (R-Precision of
real test motions against their own texts, style accuracy on the classifier's test takes),
its markdown table and the confusion-matrix figure (also drawn when training ends)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Sequence

import numpy as np

from smoogpt.eval.retrieval import LabelTexts, TextMotionRetrieval, retrieval_validity
from smoogpt.eval.style_classifier import classifier_validity, generated_form_validity
from smoogpt.evaluators.style_classifier import StyleClassifier, classifier_split
from smoogpt.render.figures import save_figure


def plot_confusion(matrix: np.ndarray, labels: Sequence[str], path: str | Path,
                   title: str = "style classifier on real classifier-test takes (rows: true style)") -> Path:
    """Write a confusion-matrix PNG: rows true labels, columns predictions, row-normalised
    colour with the counts printed in each non-empty cell."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    matrix = np.asarray(matrix)
    share = matrix / np.maximum(matrix.sum(1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(9, 8))
    ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(labels)), labels, rotation=60, ha="right")
    ax.set_yticks(range(len(labels)), labels)
    for r in range(len(labels)):
        for c in range(len(labels)):
            if matrix[r, c]:
                ax.text(c, r, str(matrix[r, c]), ha="center", va="center", fontsize=7,
                        color="white" if share[r, c] > 0.5 else "black")
    ax.set_xlabel("predicted style")
    ax.set_ylabel("true style")
    ax.set_title(title)
    return save_figure(fig, path, dpi=100)


# --- validity of the trained evaluators -------------------------------------------------
def measure_evaluators(retrieval: TextMotionRetrieval | None, classifier: StyleClassifier | None,
                       cache_dir: str | Path | None = None, seed: int = 0,
                       pool_size: int = 32, tokenizer=None) -> dict:
    """The validity numbers of the evaluators on real takes of the built dataset.

    Retrieval on `test` (and `heldout_test`, styles it never saw): R-Precision top-1/top-3
    with pools of `pool_size` distinct (content, style) labels, MM-Dist, CLIP score. Style
    classifier on its classifier-test takes (`classifier_split`): accuracy overall and per
    dataset, on held-out styles, on locomotion, per style, and the confusion matrix; with a
    part `tokenizer`, also on the same takes as a generator on it ships them
    (`generated_form_validity`: `style_classifier_generated_form`).
    → a JSON-able dict; the headline keys are `retrieval_r_precision_top1_real`,
    `retrieval_r_precision_top3_real` and `style_accuracy_real` ({"all", "dataset_1",
    "dataset_2"})."""
    from smoogpt.data import load_takes

    results: dict = {"seed": seed}
    if retrieval is not None:
        label_texts = LabelTexts()
        start = time.perf_counter()
        for split in ("test", "heldout_test"):
            results[f"retrieval_{split}"] = retrieval_validity(
                retrieval, load_takes(split, cache_dir=cache_dir), label_texts, seed, pool_size)
        results["retrieval_seconds"] = round(time.perf_counter() - start, 1)
        results["retrieval_r_precision_top1_real"] = results["retrieval_test"]["r_precision_top1"]
        results["retrieval_r_precision_top3_real"] = results["retrieval_test"]["r_precision_top3"]
    if classifier is not None:
        start = time.perf_counter()
        test = classifier_split(load_takes(cache_dir=cache_dir))["test"]
        found = classifier_validity(classifier, test)
        results["style_classifier_test"] = found
        if tokenizer is not None:
            results["style_classifier_generated_form"] = generated_form_validity(classifier, test, tokenizer)
        results["style_classifier_seconds"] = round(time.perf_counter() - start, 1)
        results["style_accuracy_real"] = {
            "all": found["accuracy"],
            **{f"dataset_{d}": found[f"accuracy_dataset_{d}"] for d in (1, 2)
               if f"accuracy_dataset_{d}" in found}}
    return results


def validity_markdown(results: dict) -> str:
    """A markdown table of `measure_evaluators` results."""
    lines = ["| evaluator | measured on | metric | value |", "|---|---|---|---|"]
    for split in ("test", "heldout_test"):
        r = results.get(f"retrieval_{split}")
        if r:
            where = f"real `{split}` takes ({r['takes']}, {r['labels']} labels)"
            for key in ("r_precision_top1", "r_precision_top3", "mm_dist", "clip_score"):
                lines.append(f"| retrieval | {where} | {key} | {r[key]:.3f} |")
            if r.get("style_top1_within_content") is not None:
                lines.append(f"| retrieval | {where} | style top-1 among the same content's "
                             f"styles (≈{r['style_candidates_within_content']:.1f} candidates) "
                             f"| {r['style_top1_within_content']:.3f} |")
    c = results.get("style_classifier_test")
    if c:
        for key, name in (("accuracy", "all"), ("accuracy_dataset_1", "Bandai-1"),
                          ("accuracy_dataset_2", "Bandai-2"),
                          ("accuracy_heldout_styles", "held-out styles"),
                          ("accuracy_locomotion", "locomotion")):
            if key in c:
                count = c.get(f"takes_{key.split('_', 1)[1]}", "") if "dataset" in key else ""
                lines.append(f"| style classifier | classifier-test, {name}"
                             f"{f' ({count} takes)' if count else ''} | accuracy | {c[key]:.3f} |")
    g = results.get("style_classifier_generated_form")
    if g:
        for key, name in (("accuracy", "all"), ("accuracy_heldout_styles", "held-out styles"),
                          ("accuracy_locomotion", "locomotion")):
            if key in g:
                lines.append(f"| style classifier | classifier-test, {name}, as the tokenizer and rigid fit "
                             f"ship them | accuracy | {g[key]:.3f} |")
    return "\n".join(lines) + "\n"
