"""Segmenting trajectories with the separator, and scoring boundaries against ground truth.

``predict_ends`` runs the separator over whole trajectories (it is causal, so one pass gives
every step's end probability) and keeps the steps above a threshold; the last step always
ends a subtask. ``boundary_scores`` compares predicted and true ends: a predicted end matches
a true one at the same step (or within ``tolerance`` steps, one-to-one, nearest first). The
last step is left out of the scores, since it is an end by construction on both sides.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from slhsp.models.separator import Separator
from slhsp.training.examples import SeparatorExample, collate_separator, map_batches


def ends_from_probabilities(probabilities: np.ndarray, threshold: float) -> tuple[int, ...]:
    """Inclusive subtask ends: steps whose end probability exceeds ``threshold``, plus the last."""
    ends = [int(t) for t in np.flatnonzero(probabilities[:-1] > threshold)]
    return (*ends, len(probabilities) - 1)


def end_probabilities(
    separator: Separator,
    examples: Sequence[SeparatorExample],
    batch_size: int,
    device: torch.device | str,
    progress: str | None = None,
    hindsight: bool = False,
) -> list[np.ndarray]:
    """The separator's end probability [T] of every step of every example (``hindsight``:
    its hindsight head's, read one step later)."""
    separator.eval()

    def run(batch: dict[str, torch.Tensor]) -> list[np.ndarray]:
        features = separator.features(
            batch["observations"], batch["actions"], batch["arguments"], batch["step_valid"],
            batch["goal"], batch["goal_mask"],
        )  # fmt: skip
        lengths = batch["step_valid"].sum(1).tolist()
        # hindsight: a row's last step reads padding, but the last step is an end anyway
        logits = (
            separator.hindsight_logits(features)
            if hindsight
            else separator.head(features).squeeze(-1)
        )
        probabilities = torch.sigmoid(logits).cpu().numpy()
        return [probabilities[i, :n] for i, n in enumerate(lengths)]

    lengths = [len(e) for e in examples]
    return map_batches(examples, collate_separator, run, batch_size, device, lengths, progress)


def predict_ends(
    separator: Separator,
    examples: Sequence[SeparatorExample],
    threshold: float,
    batch_size: int,
    device: torch.device | str,
    progress: str | None = None,
    hindsight: bool = False,
) -> list[tuple[int, ...]]:
    """Predicted subtask ends of every example (``hindsight``: by the hindsight head)."""
    probabilities = end_probabilities(separator, examples, batch_size, device, progress, hindsight)
    return [ends_from_probabilities(p, threshold) for p in probabilities]


def boundary_scores(
    predicted: Sequence[Sequence[int]], true: Sequence[Sequence[int]], tolerance: int = 0
) -> dict[str, float]:
    """Precision, recall and F1 of predicted ends (the last step of each trajectory excluded)."""
    hits = predicted_count = true_count = 0
    for guess, truth in zip(predicted, true, strict=True):
        last = max(truth[-1], guess[-1]) if guess else truth[-1]
        guess = [t for t in guess if t != last]
        truth = [t for t in truth if t != last]
        predicted_count += len(guess)
        true_count += len(truth)
        hits += _matches(guess, truth, tolerance)
    precision = hits / predicted_count if predicted_count else 0.0
    recall = hits / true_count if true_count else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return {"precision": precision, "recall": recall, "f1": f1, "boundaries": float(true_count)}


def _matches(guess: Sequence[int], truth: Sequence[int], tolerance: int) -> int:
    """One-to-one matches within ``tolerance``, closest pairs first."""
    pairs = sorted(
        (abs(g - t), i, j)
        for i, g in enumerate(guess)
        for j, t in enumerate(truth)
        if abs(g - t) <= tolerance
    )
    used_guess: set[int] = set()
    used_truth: set[int] = set()
    for _, i, j in pairs:
        if i not in used_guess and j not in used_truth:
            used_guess.add(i)
            used_truth.add(j)
    return len(used_guess)
