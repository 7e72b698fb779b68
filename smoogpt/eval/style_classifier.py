"""The style classifier's validity on real takes (accuracy overall, per dataset, on the
held-out styles and on locomotion, the confusion matrix): the numbers of `bench
evaluators` and of docs/evaluators.md, on the recordings and on the same takes passed through
a tokenizer as a generator ships them (`generated_form_validity`). The model is
smoogpt.evaluators.style_classifier."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from smoogpt.data import HELDOUT_STYLES
from smoogpt.errors import InputError
from smoogpt.eval import metrics
from smoogpt.evaluators.style_classifier import StyleClassifier


def classifier_validity(model: StyleClassifier, takes: Sequence) -> dict:
    """Accuracy of `model` on real takes (.features, .style, .dataset, .content), overall, per
    dataset, on the held-out styles, and on locomotion; plus the confusion matrix.
    → {"accuracy", "accuracy_dataset_1", "accuracy_dataset_2", "accuracy_heldout_styles",
       "accuracy_locomotion", "per_style", "confusion" (L×L list, rows true), "labels",
       "takes"}; a key is absent when no take falls under it."""
    takes = list(takes)
    if not takes:
        raise InputError("no takes to evaluate the style classifier on")
    pred, _ = model.predict([t.features for t in takes])
    truth = [t.style for t in takes]
    result = {"accuracy": metrics.style_recognition_accuracy(pred, truth), "takes": len(takes)}
    for dataset in (1, 2):
        idx = [i for i, t in enumerate(takes) if t.dataset == dataset]
        if idx:
            result[f"accuracy_dataset_{dataset}"] = metrics.style_recognition_accuracy(
                [pred[i] for i in idx], [truth[i] for i in idx])
            result[f"takes_dataset_{dataset}"] = len(idx)
    idx = [i for i, t in enumerate(takes) if t.style in HELDOUT_STYLES]
    if idx:
        result["accuracy_heldout_styles"] = metrics.style_recognition_accuracy(
            [pred[i] for i in idx], [truth[i] for i in idx])
    try:
        result["accuracy_locomotion"] = metrics.sra_locomotion(pred, truth,
                                                               [t.content for t in takes])
    except ValueError:
        pass
    result["per_style"] = {
        f"{d}:{s}": metrics.style_recognition_accuracy(
            [pred[i] for i, t in enumerate(takes) if (t.dataset, t.style) == (d, s)],
            [s] * sum(1 for t in takes if (t.dataset, t.style) == (d, s)))
        for d, s in sorted({(t.dataset, t.style) for t in takes})}
    result["labels"] = list(model.labels)
    result["confusion"] = metrics.confusion_matrix(pred, truth, model.labels).tolist()
    return result


@dataclass(frozen=True)
class _Reconstructed:
    features: np.ndarray
    style: str
    dataset: int
    content: str


def as_generated(takes: Sequence, tokenizer) -> list[_Reconstructed]:
    """The takes as a generator on `tokenizer` would ship them (`reconstruct_as_generated`):
    what a generated motion can at best be, so the classifier's accuracy on these is the
    ceiling of SRA for any generator on that tokenizer."""
    return [_Reconstructed(tokenizer.reconstruct_as_generated(t.features), t.style, t.dataset, t.content)
            for t in takes]


def generated_form_validity(model: StyleClassifier, takes: Sequence, tokenizer) -> dict:
    """`classifier_validity` on `as_generated(takes, tokenizer)`, without the confusion matrix,
    plus the tokenizer's fingerprint."""
    found = classifier_validity(model, as_generated(takes, tokenizer))
    found.pop("confusion", None)
    found["tokenizer"] = tokenizer.fingerprint()
    return found
