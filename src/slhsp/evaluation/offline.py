"""Offline evaluation: teacher-forced exact match ``v_exact`` (Eq. 12) of any policy.

The policy predicts the action (and object class) at every step of each expert episode given
the expert history (``Policy.teacher_forced``, or a method's offline predictor that loads only
the networks this needs). Matches are counted per ground-truth subtask
(:func:`slhsp.data.matching.action_matches`), so the metrics come overall and per subtask kind.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from tqdm.auto import tqdm

from slhsp.agent.instructions import INSTRUCTION_SOURCES, SKILL_SOURCES, check_source
from slhsp.agent.policy import Policy, TeacherForced
from slhsp.data.episode import Episode
from slhsp.data.matching import ActionMatch, action_matches, exact_match_metrics


def policy_teacher_forced(policy: Policy) -> TeacherForced:
    """The teacher-forced predictor of a policy (its ``teacher_forced`` method)."""
    method = getattr(policy, "teacher_forced", None)
    if not callable(method):
        raise TypeError(f"{type(policy).__name__} has no teacher_forced(episodes, instructions)")
    return lambda episodes, instructions: method(episodes, instructions)


@dataclass(frozen=True)
class OfflineResult:
    """``v_exact`` metrics of one instruction source, and the per-episode matches."""

    source: str
    metrics: dict[str, float]
    matches: list[list[ActionMatch]]
    seconds: float


def evaluate_offline(
    predict: TeacherForced,
    episodes: Sequence[Episode],
    sources: Sequence[str] = INSTRUCTION_SOURCES,
    log: Callable[[str], None] | None = None,
    progress: bool = False,
) -> list[OfflineResult]:
    """``v_exact`` of ``predict`` on ``episodes`` for each instruction source (``progress``: a
    bar over the sources)."""
    results = []
    for source in tqdm(sources, desc="offline v_exact", unit="source", disable=not progress):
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
