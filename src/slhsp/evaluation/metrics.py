"""The paper's metrics (section 4.5), as plain functions over per-episode outcomes.

(``v_exact`` itself is :func:`slhsp.data.matching.exact_match_metrics`, which training
validation uses too.)

- ``v_task`` (Eq. 10): the fraction of evaluation tasks whose goal is reached.
- ``v_subtask`` (Eq. 11): the fraction of subtasks achieved by the low-level policy when each
  is started after the expert prefix, reported per subtask kind, over all subtasks, and as the
  mean over kinds (Table 3's "Avg.").
- ``v_exact`` (Eq. 12): the fraction of expert actions that the policy predicts exactly under
  teacher forcing; an interaction counts only when its object class matches too.
- Path-length-weighted success as ALFRED defines it (``models/eval/eval_task.py``): a success
  scores ``w* / max(w*, w_hat)`` (expert length over the longer of expert and agent lengths), a
  failure 0, and the scores are averaged with weights ``w*`` (``v_task_plw``;
  ``v_task_spl`` is the plain mean). The paper's Eq. 13 writes the ratio the other way round
  (``w_hat / max(w*, w_hat)``), which would reward long paths rather than discount them; we
  follow ALFRED's definition.
- Goal-condition success (ALFRED's GC): goal conditions met over all goal conditions, summed
  over episodes (``gc``), and its path-length-weighted version (``gc_plw``).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from slhsp.evaluation.supervision import REPLANNED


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
    goal_conditions: tuple[int, int] = (0, 1)  # (met, total) at the end (ALFRED's GC)
    subgoals_completed: int | None = None  # expert-plan subgoals completed in order
    subgoals: int | None = None  # subgoals of the expert plan
    verdict: str = ""  # success, subtask_failed, plan_ended (supervision.Verdict)
    failed_subgoal: str = ""  # the subgoal kind the first failed instruction waited for
    failed_instruction: int = -1  # that instruction's position
    failed_subgoal_pose_free: str = ""  # the first interaction subgoal never completed
    records: tuple[dict, ...] = ()  # one per instruction (supervision.InstructionRecord)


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


def path_length_weight(expert_steps: int, agent_steps: int) -> float:
    """ALFRED's path-length weight ``w* / max(w*, w_hat)`` of one successful episode."""
    if expert_steps <= 0:
        raise ValueError(f"expert path length must be positive, got {expert_steps}")
    return expert_steps / max(expert_steps, agent_steps)


def task_metrics(outcomes: Sequence[TaskOutcome]) -> dict[str, float]:
    """``v_task``, GC and their path-length-weighted versions (all in %), with counts."""
    if not outcomes:
        return {"episodes": 0}
    successes = [o for o in outcomes if o.success]
    weights = sum(o.expert_steps for o in outcomes)
    efficiency = [path_length_weight(o.expert_steps, o.steps) for o in outcomes]
    met = sum(o.goal_conditions[0] for o in outcomes)
    total = sum(o.goal_conditions[1] for o in outcomes)
    plw = sum(o.expert_steps * e for o, e in zip(outcomes, efficiency, strict=True) if o.success)
    gc_plw = sum(
        o.expert_steps * e * o.goal_conditions[0] / o.goal_conditions[1]
        for o, e in zip(outcomes, efficiency, strict=True)
    )
    return {
        "episodes": len(outcomes),
        "successes": len(successes),
        "v_task": 100.0 * len(successes) / len(outcomes),
        "v_task_plw": 100.0 * plw / weights,
        "v_task_spl": 100.0 * sum(e for o, e in zip(outcomes, efficiency, strict=True)
                                  if o.success) / len(outcomes),
        "gc": 100.0 * met / total if total else 0.0,
        "gc_plw": 100.0 * gc_plw / weights,
        "mean_steps": sum(o.steps for o in outcomes) / len(outcomes),
    }  # fmt: skip


def failure_summary(outcomes: Sequence[TaskOutcome]) -> dict[str, dict]:
    """How the episodes ended: verdict counts, the kind of the expert subgoal at which each
    failed episode's first failed instruction stopped (overall and per task type), the first
    interaction subgoal the pose-free index never passed (``first_failed_subgoal_pose_free``:
    which interaction failed, where a navigator stood elsewhere than the expert), and how many
    navigation instructions the navigator refused, per reason (the policy executed them), and
    how many of those the describer replaced instead (``replanned``, ``agent.replan_absent``;
    with ``agent.replan_steps`` interactions too), and how many planned steps it rewrote before
    the Go to that led to them (``replanned_next``), and how many Go tos it wrote after one
    that ended out of reach of the next step (``replaced_unreached``,
    ``agent.replan_unreached``)."""
    verdicts: dict[str, int] = defaultdict(int)
    first: dict[str, int] = defaultdict(int)
    pose_free: dict[str, int] = defaultdict(int)
    by_type: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    refused: dict[str, int] = defaultdict(int)
    replanned = replanned_next = unreached = 0
    for outcome in outcomes:
        verdicts[outcome.verdict or "unknown"] += 1
        for record in outcome.records:
            replanned_next += len(record.get("next_refused", ()))
            unreached += int(record.get("after_unreached", 0) > 0)
            if record.get("end") == REPLANNED:
                replanned += 1
            elif record.get("navigator_refused"):
                refused[record["navigator_refused"]] += 1
        if outcome.success or not outcome.failed_subgoal:
            continue
        first[outcome.failed_subgoal] += 1
        if outcome.failed_subgoal_pose_free:
            pose_free[outcome.failed_subgoal_pose_free] += 1
        by_type[outcome.task_type or "all"][outcome.failed_subgoal] += 1
    return {
        "verdicts": dict(sorted(verdicts.items())),
        "first_failed_subgoal": dict(sorted(first.items())),
        "first_failed_subgoal_by_type": {
            t: dict(sorted(k.items())) for t, k in sorted(by_type.items())
        },
        "first_failed_subgoal_pose_free": dict(sorted(pose_free.items())),
        "navigator_refused": dict(sorted(refused.items())),
        "replanned": replanned,
        "replanned_next": replanned_next,
        "replaced_unreached": unreached,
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
