"""Teacher-forced predictions against the expert, step by step and per subtask (``v_exact``).

A step matches when the predicted action is the expert's and, for an interaction, the predicted
object class is the expert's too (Eq. 12). Matches are counted per ground-truth subtask
(``ActionMatch``), so the metrics come overall and per subtask kind.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from slhsp.data.episode import NO_ARGUMENT, Episode

Predictions = list[tuple[np.ndarray, np.ndarray]]
"""Per episode: the predicted actions [T] and object arguments [T]."""


@dataclass(frozen=True)
class ActionMatch:
    """Teacher-forced predictions against the expert for the steps of one subtask."""

    kind: str
    matches: int
    total: int


def step_matches(episode: Episode, actions: np.ndarray, arguments: np.ndarray) -> np.ndarray:
    """[T] bool: the predicted action is the expert's, with its object class on interactions."""
    actions, arguments = np.asarray(actions), np.asarray(arguments)
    if actions.shape != (len(episode),) or arguments.shape != (len(episode),):
        raise ValueError(
            f"episode {episode.episode_id!r}: predictions of shape {actions.shape} and "
            f"{arguments.shape} for {len(episode)} steps"
        )
    right = actions == episode.actions
    takes = episode.action_args != NO_ARGUMENT
    return right & (~takes | (arguments == episode.action_args))


def action_matches(
    episodes: Sequence[Episode], predictions: Predictions
) -> list[list[ActionMatch]]:
    """Per episode, one ``ActionMatch`` per ground-truth subtask (one "all" when unsegmented)."""
    if len(predictions) != len(episodes):
        raise ValueError(f"{len(predictions)} predictions for {len(episodes)} episodes")
    result = []
    for episode, (actions, arguments) in zip(episodes, predictions, strict=True):
        matched = step_matches(episode, actions, arguments)
        spans = [(s.kind, s.start, s.end) for s in episode.subtasks] or [
            ("all", 0, len(episode) - 1)
        ]
        result.append(
            [
                ActionMatch(kind, int(matched[start : end + 1].sum()), end - start + 1)
                for kind, start, end in spans
            ]
        )
    return result


def exact_match_metrics(matches: Iterable[ActionMatch]) -> dict[str, float]:
    """``v_exact`` in % over all steps and per subtask kind (``kind/<name>``)."""
    totals: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for match in matches:
        totals[match.kind][0] += match.matches
        totals[match.kind][1] += match.total
    count_all = sum(count for _, count in totals.values())
    if count_all == 0:
        return {"steps": 0}
    result: dict[str, float] = {
        "steps": count_all,
        "v_exact": 100.0 * sum(done for done, _ in totals.values()) / count_all,
    }
    result.update(
        {f"kind/{kind}": 100.0 * done / count for kind, (done, count) in sorted(totals.items())}
    )
    result.update({f"count/{kind}": count for kind, (_, count) in sorted(totals.items())})
    return result
