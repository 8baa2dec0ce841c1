"""Offline evaluation: teacher-forced exact match ``v_exact`` (Eq. 12) of any policy.

The policy predicts the action (and object class) at every step of each expert episode given
the expert history (``Policy.teacher_forced``; SLHSP's is
:func:`~slhsp.evaluation.teacher_forcing.slhsp_teacher_forced`). A step matches when the
predicted action is the expert's and, for an interaction, the predicted object class is the
expert's too. Matches are counted per ground-truth subtask (``ActionMatch``), so the figures
come overall and per subtask kind (:func:`~slhsp.evaluation.metrics.exact_match_metrics`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.evaluation.metrics import ActionMatch, exact_match_metrics
from slhsp.evaluation.teacher_forcing import (
    INSTRUCTION_SOURCES,
    SKILL_SOURCES,
    Predictions,
    check_source,
)

TeacherForced = Callable[[Sequence[Episode], str], Predictions]
"""``(episodes, instructions) -> predictions``: a policy's teacher-forced predictor."""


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


def policy_teacher_forced(policy: Any) -> TeacherForced:
    """The teacher-forced predictor of a policy: its ``teacher_forced`` method, or SLHSP's
    function for a :class:`~slhsp.agent.HierarchicalAgent` that lacks one."""
    method = getattr(policy, "teacher_forced", None)
    if callable(method):
        return lambda episodes, instructions: method(episodes, instructions)
    from slhsp.agent import HierarchicalAgent
    from slhsp.evaluation.teacher_forcing import slhsp_teacher_forced

    if isinstance(policy, HierarchicalAgent):
        return lambda episodes, instructions: slhsp_teacher_forced(
            policy.models, episodes, instructions, device=policy.device
        )
    raise TypeError(f"{type(policy).__name__} has no teacher_forced(episodes, instructions)")


@dataclass(frozen=True)
class OfflineResult:
    """``v_exact`` figures of one instruction source, and the per-episode matches."""

    source: str
    metrics: dict[str, float]
    matches: list[list[ActionMatch]]
    seconds: float


def evaluate_offline(
    predict: TeacherForced,
    episodes: Sequence[Episode],
    sources: Sequence[str] = INSTRUCTION_SOURCES,
    log: Callable[[str], None] | None = None,
) -> list[OfflineResult]:
    """``v_exact`` of ``predict`` on ``episodes`` for each instruction source."""
    results = []
    for source in sources:
        check_source(source, INSTRUCTION_SOURCES + SKILL_SOURCES)
        started = time.perf_counter()
        matches = action_matches(episodes, predict(episodes, source))
        metrics = exact_match_metrics(m for row in matches for m in row)
        seconds = time.perf_counter() - started
        results.append(OfflineResult(source, metrics, matches, seconds))
        if log is not None:
            log(f"offline v_exact ({source}): {metrics.get('v_exact', float('nan')):.2f} % "
                f"in {seconds:.1f} s")  # fmt: skip
    return results
