"""Online evaluation of any Policy: whole tasks (``v_task``, PLW) and subtasks (``v_subtask``).

Both run one lockstep batch: every step makes one batched ``policy.act`` call for all running
episodes, then steps each environment.

Tasks (as ALFRED's own evaluation). Each environment is reset to its episode's task and the
full agent acts from the goal. An episode ends when the environment reports done (ALFRED: a
successful Stop, 1000 steps or 10 failed actions; BabyAI: the mission's verdict or its step
limit), when the agent ends it (its end of plan counts as Stop), or at the environment's
``max_steps`` / ``max_failures``. End reasons: ``env_done``, ``max_steps``, ``max_failures``,
or ``policy:<the policy's reason>`` (``policy:end_of_plan``, ...). Success is
``env.goal_reached()`` at that moment: an ALFRED episode is *not* ended early because the goal
holds. The path length is every action taken (failed ones too). Each outcome also holds the
goal conditions met (ALFRED's GC), the expert plan's subgoals completed in order, one record
per instruction (who executed it, its steps, why it ended, the subgoal index before and
after) and a verdict that tells a failed subtask from a plan that ended early
(:mod:`slhsp.evaluation.supervision`).

Subtasks (Eq. 11, as ALFRED's subgoal evaluation). For subtask j of an episode the environment
replays the expert's steps before it (``env.replay``), arms the subtask's check
(``env.start_subtask``), and the policy runs in low-level mode with the subtask's plan text and
the expert prefix as its history. The subtask succeeds when ``env.subtask_done()`` holds after
a step (end reason ``condition_met``; it then ends at once); it fails when the policy ends it
first (``policy:<reason>``), after ``max_subtask_steps`` steps of its own (the navigator's do not
count), or at the environment's limits.

With ``navigate=True`` (+nav) a rule-based navigator executes navigation instructions, and
``oracles`` replace learned parts of the agent by ground truth in whole tasks
(:mod:`slhsp.evaluation.supervision`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slhsp.agent.policy import Prefix
from slhsp.data.episode import Episode
from slhsp.envs.base import Environment, StepResult
from slhsp.evaluation.metrics import SubtaskOutcome, TaskOutcome
from slhsp.evaluation.supervision import Oracles, Supervisor, record_rows

MAX_STEPS = "max_steps"
MAX_FAILURES = "max_failures"
ENV_DONE = "env_done"
CONDITION_MET = "condition_met"
MAX_SUBTASK_STEPS = "max_subtask_steps"
POLICY = "policy:"
"""Prefix of the end reasons a policy gives itself (``policy:end_of_plan``, ...)."""

OnDone = Callable[[int], None]
"""Called with the number of episodes (or subtasks) that just finished."""


@dataclass(frozen=True)
class SubtaskJob:
    """Subtask ``index`` of ``episode``, to be run after its expert prefix."""

    episode: Episode
    index: int


def subtask_jobs(episodes: Sequence[Episode]) -> list[SubtaskJob]:
    """Every subtask of every episode, in episode order."""
    return [SubtaskJob(e, j) for e in episodes for j in range(len(e.subtasks))]


def environment_end(env: Environment, result: StepResult) -> str:
    """Why the environment ends the episode after ``result`` ("" while it goes on)."""
    if env.steps_taken >= env.max_steps:
        return MAX_STEPS
    if env.failures >= env.max_failures:
        return MAX_FAILURES
    return ENV_DONE if result.done else ""


def task_type(episode: Episode) -> str:
    """The episode's task type (ALFRED's seven types, BabyAI's level)."""
    return str(episode.info.get("task_type") or episode.info.get("level") or "")


def run_tasks(
    policy: Any,
    envs: Sequence[Environment],
    episodes: Sequence[Episode],
    navigate: bool = False,
    on_done: OnDone | None = None,
    oracles: Oracles | None = None,
) -> list[TaskOutcome]:
    """The full policy on the tasks of ``episodes`` in one lockstep batch (one env each)."""
    envs = _enough(envs, len(episodes), "episodes")
    observations: list[Any] = [env.reset(e) for env, e in zip(envs, episodes, strict=True)]
    state = policy.start([e.goal for e in episodes], episode_ids=[e.episode_id for e in episodes])
    supervisor = Supervisor(policy, state, envs, episodes, navigate, oracles)

    def end_after_step(i: int, result: StepResult) -> str:
        return environment_end(envs[i], result)

    try:
        ends = _lockstep(policy, state, envs, observations, supervisor, end_after_step, on_done)
    finally:
        supervisor.close()
    outcomes = []
    for i, (env, e) in enumerate(zip(envs, episodes, strict=True)):
        success = bool(env.goal_reached())
        records = supervisor.records(i, ends[i])
        verdict = supervisor.verdict(i, success, ends[i])
        met, total = env.goal_conditions()
        spans = env.subtask_subgoals(e)
        outcomes.append(
            TaskOutcome(
                episode_id=e.episode_id,
                success=success,
                steps=env.steps_taken,
                expert_steps=len(e),
                failures=env.failures,
                end_reason=ends[i],
                task_type=task_type(e),
                instructions=tuple(state.plans[i]),
                navigator_steps=sum(r.forced_steps for r in records if r.executor == "navigator"),
                goal_conditions=(int(met), int(total)),
                subgoals_completed=env.subgoals_completed(),
                subgoals=spans[-1][1] + 1 if spans else None,
                verdict=verdict.kind,
                failed_subgoal=verdict.failed_subgoal,
                failed_instruction=verdict.failed_instruction,
                failed_subgoal_pose_free=verdict.failed_subgoal_pose_free,
                records=tuple(record_rows(records)),
            )
        )
    return outcomes


def run_subtasks(
    policy: Any,
    envs: Sequence[Environment],
    jobs: Sequence[SubtaskJob],
    max_subtask_steps: int,
    navigate: bool = False,
    on_done: OnDone | None = None,
) -> list[SubtaskOutcome]:
    """Each job's subtask by the low-level policy after its expert prefix, in one batch."""
    envs = _enough(envs, len(jobs), "subtasks")
    subtasks = [job.episode.subtasks[job.index] for job in jobs]
    observations: list[Any] = []
    for env, job, subtask in zip(envs, jobs, subtasks, strict=True):
        observations.append(env.replay(job.episode, subtask.start))
        env.start_subtask(job.episode, job.index)
    first_steps = [env.steps_taken for env in envs]
    first_failures = [env.failures for env in envs]
    prefixes = [
        Prefix.of_episode(job.episode, s.start) for job, s in zip(jobs, subtasks, strict=True)
    ]
    state = policy.start(
        [job.episode.goal for job in jobs],
        instructions=[s.plan_text or "" for s in subtasks],
        prefixes=prefixes,
        episode_ids=[job.episode.episode_id for job in jobs],
    )
    supervisor = Supervisor(policy, state, envs, [job.episode for job in jobs], navigate)

    def forced(i: int) -> int:
        return sum(r.forced_steps for r in supervisor.tracks[i].records)

    def end_after_step(i: int, result: StepResult) -> str:
        env = envs[i]
        if env.subtask_done():
            return CONDITION_MET
        if env.steps_taken - first_steps[i] - forced(i) >= max_subtask_steps:
            return MAX_SUBTASK_STEPS
        return environment_end(env, result)

    ends = _lockstep(policy, state, envs, observations, supervisor, end_after_step, on_done)
    return [
        SubtaskOutcome(
            episode_id=job.episode.episode_id,
            index=job.index,
            kind=subtask.kind,
            success=bool(env.subtask_done()),
            steps=env.steps_taken - first_steps[i],
            expert_steps=subtask.length,
            failures=env.failures - first_failures[i],
            end_reason=ends[i],
            navigator_steps=forced(i),
        )
        for i, (env, job, subtask) in enumerate(zip(envs, jobs, subtasks, strict=True))
    ]


def _enough(envs: Sequence[Environment], count: int, what: str) -> list[Environment]:
    if len(envs) < count:
        raise ValueError(f"{len(envs)} environments for {count} {what}")
    return list(envs[:count])


def _lockstep(
    policy: Any,
    state: Any,
    envs: Sequence[Environment],
    observations: list[Any],
    supervisor: Supervisor,
    end_after_step: Callable[[int, StepResult], str],
    on_done: OnDone | None,
) -> list[str]:
    """Step every running episode until all have ended; the end reason of each."""
    ends = [""] * len(envs)
    reported = np.zeros(len(envs), dtype=bool)
    observe = getattr(policy, "observe", None)  # a grounded planner reads before it plans
    while state.running:
        if observe is not None:
            observe(state, observations)
        forced, forced_arguments = supervisor.forced()
        actions, arguments = policy.act(state, observations, forced, forced_arguments)
        supervisor.acted(actions, forced, arguments)
        stopped = []
        for i in np.flatnonzero(actions >= 0):  # the last action of an ending episode too
            result = envs[i].step(int(actions[i]), int(arguments[i]))
            observations[i] = result.observation
            if not result.success:
                supervisor.failed(int(i))
            reason = "" if ends[i] else end_after_step(int(i), result)
            if reason:
                ends[i] = reason
                if not state.done[i]:
                    stopped.append(int(i))
        if stopped:
            policy.stop(state, stopped)
        supervisor.stepped()
        _report(state, reported, ends, on_done)
    return ends


def _report(state: Any, reported: np.ndarray, ends: list[str], on_done: OnDone | None) -> None:
    """Record the policy's own end reasons and count newly finished episodes."""
    newly = [i for i in np.flatnonzero(~reported) if state.done[i]]
    for i in newly:
        if not ends[i]:
            ends[i] = POLICY + (state.reasons[i] or "stopped")
        reported[i] = True
    if newly and on_done is not None:
        on_done(len(newly))
