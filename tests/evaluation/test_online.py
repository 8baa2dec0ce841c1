"""Online evaluation on the real rollout code path: expert, random and SLHSP policies, end rules."""

from __future__ import annotations

import numpy as np
import pytest

from slhsp.agent import HierarchicalAgent
from slhsp.data.episode import NO_ARGUMENT, Episode, Subtask
from slhsp.envs.babyai import ACTION_SPACE, BabyAIEnv
from slhsp.envs.base import ActionSpace, Environment, ObservationSpec, StepResult
from slhsp.evaluation.metrics import subtask_metrics, task_metrics
from slhsp.evaluation.online import (
    CONDITION_MET,
    MAX_FAILURES,
    MAX_SUBTASK_STEPS,
    run_subtasks,
    run_tasks,
    subtask_jobs,
)
from slhsp.evaluation.scripted import ExpertPolicy, RandomPolicy
from tests.training.fixtures import TrainedRun


def _envs(count: int) -> list[Environment]:
    return [BabyAIEnv() for _ in range(count)]


def test_the_expert_reaches_every_goal_and_subtask(babyai_valid: list[Episode]) -> None:
    expert = ExpertPolicy(babyai_valid, ACTION_SPACE)
    tasks = run_tasks(expert, _envs(len(babyai_valid)), babyai_valid)
    assert task_metrics(tasks)["v_task"] == 100.0
    assert task_metrics(tasks)["v_task_plw"] == 100.0
    assert [t.steps for t in tasks] == [len(e) for e in babyai_valid]
    assert [list(t.instructions) for t in tasks] == [
        [s.plan_text for s in e.subtasks] for e in babyai_valid
    ]
    jobs = subtask_jobs(babyai_valid)
    subtasks = run_subtasks(expert, _envs(len(jobs)), jobs, max_subtask_steps=200)
    assert subtask_metrics(subtasks)["v_subtask"] == 100.0
    assert {s.end_reason for s in subtasks} == {CONDITION_MET}
    assert all(s.steps <= s.expert_steps for s in subtasks)


def test_random_actions_score_low(babyai_valid: list[Episode]) -> None:
    policy = RandomPolicy(ACTION_SPACE, seed=0, max_steps=64, max_subtask_steps=20)
    tasks = run_tasks(policy, _envs(len(babyai_valid)), babyai_valid)
    assert task_metrics(tasks)["v_task"] <= 20.0
    assert all(t.steps <= 64 for t in tasks)
    jobs = subtask_jobs(babyai_valid)
    subtasks = run_subtasks(policy, _envs(len(jobs)), jobs, max_subtask_steps=20)
    assert subtask_metrics(subtasks)["v_subtask"] < 50.0
    again = run_subtasks(policy, _envs(len(jobs)), jobs, max_subtask_steps=20)
    assert again == subtasks  # seeded per episode


def test_the_slhsp_agent_runs_tasks_and_subtasks(
    babyai_run: TrainedRun, babyai_valid: list[Episode]
) -> None:
    agent = HierarchicalAgent.load(babyai_run.folder)
    episodes = babyai_valid[:3]
    done: list[int] = []
    tasks = run_tasks(agent, _envs(len(episodes)), episodes, on_done=done.append)
    assert sum(done) == len(episodes)
    for task, episode in zip(tasks, episodes, strict=True):
        assert task.episode_id == episode.episode_id and task.expert_steps == len(episode)
        assert task.end_reason and task.steps > 0
        assert len(task.instructions) <= agent.config.max_subtasks
    jobs = subtask_jobs(episodes)
    limit = agent.config.max_subtask_steps
    subtasks = run_subtasks(agent, _envs(len(jobs)), jobs, max_subtask_steps=limit)
    assert len(subtasks) == len(jobs)
    assert all(0 < s.steps <= limit for s in subtasks)
    assert all(s.success == (s.end_reason == CONDITION_MET) for s in subtasks)


class _Scripted(Environment):
    """One-observation environment whose goal holds during ``goal_steps`` steps and whose
    actions fail from ``fail_from`` on; it never ends by itself."""

    name = "scripted"
    action_space = ActionSpace(actions=("a", "b"))
    observation_spec = ObservationSpec("categorical", (1, 1), "int64", (2,))

    def __init__(self, goal_steps: range, fail_from: int = 10**9, max_failures: int = 3) -> None:
        self.goal_steps, self.fail_from = goal_steps, fail_from
        self.max_steps, self.max_failures = 100, max_failures
        self._steps = self._failures = 0

    def reset(self, episode: Episode) -> np.ndarray:
        self._steps = self._failures = 0
        return np.zeros((1, 1), np.int64)

    def step(self, action: int, argument: int = NO_ARGUMENT) -> StepResult:
        self._steps += 1
        ok = self._steps < self.fail_from
        self._failures += not ok
        return StepResult(np.zeros((1, 1), np.int64), ok)

    def goal_reached(self) -> bool:
        return self._steps in self.goal_steps

    def start_subtask(self, episode: Episode, index: int) -> None:
        pass

    def subtask_done(self) -> bool:
        return self.goal_reached()

    def describe(self) -> str:
        return ""


EPISODE = Episode(
    env="scripted", episode_id="s", trajectory_id="s", goal="do it",
    observations=np.zeros((3, 1, 1), np.int64), actions=np.zeros(3, np.int64),
    action_args=np.full(3, NO_ARGUMENT), subtasks=(Subtask(0, 2, "only", "do it"),),
)  # fmt: skip


def test_a_task_is_judged_when_it_ends_not_when_its_goal_first_holds() -> None:
    policy = RandomPolicy(_Scripted.action_space, max_steps=7)
    (held,) = run_tasks(policy, [_Scripted(range(0, 100))], [EPISODE])
    assert held.success and held.steps == 7 and held.end_reason == "policy:end_of_plan"
    (lost,) = run_tasks(policy, [_Scripted(range(2, 4))], [EPISODE])
    assert not lost.success and lost.steps == 7  # held at steps 2-3, not at the end
    (failed,) = run_tasks(policy, [_Scripted(range(0), fail_from=2)], [EPISODE])
    assert failed.end_reason == MAX_FAILURES and failed.steps == 4 and failed.failures == 3


def test_a_subtask_succeeds_as_soon_as_its_condition_holds() -> None:
    policy = RandomPolicy(_Scripted.action_space, max_subtask_steps=50)
    jobs = subtask_jobs([EPISODE])
    (reached,) = run_subtasks(policy, [_Scripted(range(3, 4))], jobs, max_subtask_steps=9)
    assert reached.success and reached.steps == 3 and reached.end_reason == CONDITION_MET
    (late,) = run_subtasks(policy, [_Scripted(range(20, 30))], jobs, max_subtask_steps=9)
    assert not late.success and late.steps == 9 and late.end_reason == MAX_SUBTASK_STEPS
    with pytest.raises(ValueError, match="environments"):
        run_subtasks(policy, [], jobs, max_subtask_steps=9)
