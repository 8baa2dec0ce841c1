"""+nav: the environment's navigator executes navigation instructions, the agent the rest."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from slhsp.data.episode import Episode
from slhsp.envs.alfred import ACTION_SPACE as ALFRED_SPACE
from slhsp.envs.alfred import AlfredEnv, SceneLibrary
from slhsp.envs.alfred.episodes import build_episodes
from slhsp.evaluation.metrics import subtask_metrics, task_metrics
from slhsp.evaluation.online import run_subtasks, run_tasks, subtask_jobs
from slhsp.evaluation.scripted import ExpertPolicy, RandomPolicy
from slhsp.training.synthetic import SPACE, SyntheticEnv, synthetic_episodes
from tests.envs.alfred.conftest import write_toy_root

EPISODES = synthetic_episodes(8, seed=4)


class _NavigatingSynthetic(SyntheticEnv):
    """The synthetic environment with a navigator: "go to the X" -> the expert's remaining
    steps of the current subtask."""

    def navigate(self, target: str, following: str | None = None) -> list[tuple[int, int]] | None:
        episode = self._require()
        if not target.startswith("go to the"):
            return None
        current = next(s for s in episode.subtasks if s.start <= self._t <= s.end)
        steps = range(self._t, current.end + 1)
        return [(int(episode.actions[t]), int(episode.action_args[t])) for t in steps]


def _goto_steps(episode: Episode) -> int:
    return sum(s.length for s in episode.subtasks if s.kind == "goto")


def test_the_navigator_executes_navigation_subtasks_of_the_plan() -> None:
    expert = ExpertPolicy(EPISODES, SPACE)
    plain = run_tasks(expert, [_NavigatingSynthetic() for _ in EPISODES], EPISODES)
    nav = run_tasks(expert, [_NavigatingSynthetic() for _ in EPISODES], EPISODES, navigate=True)
    assert task_metrics(nav)["v_task"] == task_metrics(plain)["v_task"] == 100.0
    assert [t.navigator_steps for t in plain] == [0] * len(EPISODES)
    assert [t.navigator_steps for t in nav] == [_goto_steps(e) for e in EPISODES]
    assert [t.instructions for t in nav] == [t.instructions for t in plain]
    ends = {(r["executor"], r["end"]) for t in nav for r in t.records}
    assert ("navigator", "navigator_arrived") in ends
    assert all(end != "separator" for _, end in ends)  # the expert has none; no stale reasons


def _split_by_kind(outcomes: list[Any], kind: str) -> tuple[list[Any], list[Any]]:
    return [o for o in outcomes if o.kind == kind], [o for o in outcomes if o.kind != kind]


def test_navigation_subtasks_go_to_the_navigator_others_stay_with_the_agent() -> None:
    policy = RandomPolicy(SPACE, seed=1, max_subtask_steps=4)
    jobs = subtask_jobs(EPISODES)
    plain = run_subtasks(policy, [_NavigatingSynthetic() for _ in jobs], jobs, 4)
    nav = run_subtasks(policy, [_NavigatingSynthetic() for _ in jobs], jobs, 4, navigate=True)
    goto_nav, other_nav = _split_by_kind(nav, "goto")
    goto_plain, other_plain = _split_by_kind(plain, "goto")
    assert all(o.success and o.navigator_steps == o.expert_steps for o in goto_nav)
    assert subtask_metrics(goto_plain)["v_subtask"] < 50.0
    assert other_nav == other_plain  # the same random actions where the navigator is not used


class _WithoutPlan:
    """A policy that cannot say its instruction before acting."""

    def __init__(self) -> None:
        self.inner = ExpertPolicy(EPISODES, SPACE)

    def start(self, *args: Any, **kwargs: Any) -> Any:
        return self.inner.start(*args, **kwargs)


def test_nav_needs_a_policy_that_plans_before_acting() -> None:
    with pytest.raises(TypeError, match="plan"):
        run_tasks(_WithoutPlan(), [_NavigatingSynthetic()], EPISODES[:1], navigate=True)


def _alfred_subtasks(episodes: list[Episode], library: SceneLibrary, navigate: bool) -> list:
    jobs = subtask_jobs(episodes)
    policy = RandomPolicy(ALFRED_SPACE, seed=0, max_subtask_steps=10)
    return run_subtasks(policy, AlfredEnv.many(len(jobs), library), jobs, 10, navigate)


def test_nav_on_the_toy_alfred_scene(tmp_path: Path) -> None:
    root = write_toy_root(tmp_path / "alfred")
    episode = build_episodes("train", root, progress=False).episodes[0]
    library = SceneLibrary(root)
    plain = _alfred_subtasks([episode], library, navigate=False)
    nav = _alfred_subtasks([episode], library, navigate=True)
    goto, other = _split_by_kind(nav, "GotoLocation")
    assert goto and all(o.success for o in goto) and sum(o.navigator_steps for o in goto) > 0
    assert other == _split_by_kind(plain, "GotoLocation")[1]
    unplannable = replace(episode, subtasks=tuple(replace(s, template="Go to the moon")
                                                  for s in episode.subtasks))  # fmt: skip
    lost = _alfred_subtasks([unplannable], library, navigate=True)
    assert all(o.navigator_steps == 0 for o in lost)  # no such class: the agent acts


@pytest.mark.alfred
def test_nav_on_real_alfred_subtasks(alfred_root: Path) -> None:
    episodes = build_episodes("valid_unseen", alfred_root, limit=2, progress=False).episodes
    library = SceneLibrary(alfred_root)
    plain = _alfred_subtasks(episodes, library, navigate=False)
    nav = _alfred_subtasks(episodes, library, navigate=True)
    goto_nav, other_nav = _split_by_kind(nav, "GotoLocation")
    goto_plain, other_plain = _split_by_kind(plain, "GotoLocation")
    assert subtask_metrics(goto_nav)["v_subtask"] >= 90.0
    assert subtask_metrics(goto_nav)["v_subtask"] > subtask_metrics(goto_plain)["v_subtask"]
    assert other_nav == other_plain
