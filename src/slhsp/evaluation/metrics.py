"""The paper's metrics (section 4.5), as plain functions over per-episode outcomes.

- ``v_task`` (Eq. 10): the fraction of evaluation tasks whose goal is reached.
- ``v_subtask`` (Eq. 11): the fraction of subtasks achieved by the low-level policy when each
  is started after the expert prefix, reported per subtask kind, over all subtasks, and as the
  mean over kinds (Table 3's "Avg.").
- ``v_exact`` (Eq. 12): the fraction of expert actions that the policy predicts exactly under
  teacher forcing; an interaction counts only when its object class matches too.
- Path-length-weighted success as ALFRED defines it: a success scores ``w* / max(w*, w_hat)``
  (expert length over the longer of expert and agent lengths), a failure 0. The paper's Eq. 13
  writes the ratio the other way round (``w_hat / max(w*, w_hat)``), which would reward long
  paths rather than discount them; we follow ALFRED's definition.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class TaskOutcome:
    """How one online task episode ended."""

    episode_id: str
    success: bool
    steps: int
    expert_steps: int
    failures: int = 0
    end_reason: str = ""
    task_type: str = ""
    instructions: tuple[str, ...] = ()  # the plan the agent followed (its instructions)
    navigator_steps: int = 0  # steps taken by the navigator (+nav), included in ``steps``


@dataclass(frozen=True)
class SubtaskOutcome:
    """How one subtask, started after its expert prefix, ended."""

    episode_id: str
    index: int
    kind: str
    success: bool
    steps: int
    expert_steps: int
    failures: int = 0
    end_reason: str = ""
    navigator_steps: int = 0  # steps taken by the navigator (+nav), included in ``steps``


@dataclass(frozen=True)
class ActionMatch:
    """Teacher-forced predictions against the expert for the steps of one subtask."""

    kind: str
    matches: int
    total: int


def path_length_weight(expert_steps: int, agent_steps: int) -> float:
    """ALFRED's path-length weight ``w* / max(w*, w_hat)`` of one successful episode."""
    if expert_steps <= 0:
        raise ValueError(f"expert path length must be positive, got {expert_steps}")
    return expert_steps / max(expert_steps, agent_steps)


def task_metrics(outcomes: Sequence[TaskOutcome]) -> dict[str, float]:
    """``v_task`` and its path-length-weighted version (both in %), with the episode count."""
    if not outcomes:
        return {"episodes": 0}
    successes = [o for o in outcomes if o.success]
    weighted = sum(path_length_weight(o.expert_steps, o.steps) for o in successes)
    return {
        "episodes": len(outcomes),
        "successes": len(successes),
        "v_task": 100.0 * len(successes) / len(outcomes),
        "v_task_plw": 100.0 * weighted / len(outcomes),
        "mean_steps": sum(o.steps for o in outcomes) / len(outcomes),
    }


def task_metrics_by_type(outcomes: Sequence[TaskOutcome]) -> dict[str, dict[str, float]]:
    """``task_metrics`` per task type (ALFRED's seven types; one group when untyped)."""
    groups: dict[str, list[TaskOutcome]] = defaultdict(list)
    for outcome in outcomes:
        groups[outcome.task_type or "all"].append(outcome)
    return {kind: task_metrics(group) for kind, group in sorted(groups.items())}


def end_reasons(outcomes: Iterable[TaskOutcome | SubtaskOutcome]) -> dict[str, int]:
    """How many episodes ended for each reason (sorted by reason)."""
    counts: dict[str, int] = defaultdict(int)
    for outcome in outcomes:
        counts[outcome.end_reason or "unknown"] += 1
    return dict(sorted(counts.items()))


def subtask_metrics(outcomes: Iterable[SubtaskOutcome]) -> dict[str, float]:
    """``v_subtask`` in % per kind (``kind/<name>``), over all subtasks, and mean over kinds."""
    totals: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for outcome in outcomes:
        totals[outcome.kind][0] += int(outcome.success)
        totals[outcome.kind][1] += 1
    if not totals:
        return {"subtasks": 0}
    per_kind = {kind: 100.0 * done / count for kind, (done, count) in totals.items()}
    done_all = sum(done for done, _ in totals.values())
    count_all = sum(count for _, count in totals.values())
    result: dict[str, float] = {
        "subtasks": count_all,
        "v_subtask": 100.0 * done_all / count_all,
        "v_subtask_mean_over_kinds": sum(per_kind.values()) / len(per_kind),
    }
    result.update({f"kind/{kind}": rate for kind, rate in sorted(per_kind.items())})
    result.update({f"count/{kind}": count for kind, (_, count) in sorted(totals.items())})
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
