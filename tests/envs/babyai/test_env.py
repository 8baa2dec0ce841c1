"""BabyAIEnv: expert replay reaches the goal, subtask checks after expert prefixes, failures."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from slhsp.data.episode import Episode
from slhsp.envs.babyai.demos import DemoSet
from slhsp.envs.babyai.env import BabyAIEnv
from slhsp.envs.babyai.observation import OBSERVATION_SPEC
from slhsp.envs.base import Environment

FORWARD, DONE = 2, 6


def subtask_pass_steps(
    env: BabyAIEnv, episode: Episode, index: int, actions: np.ndarray
) -> int | None:
    """Replay subtask ``index``'s expert prefix, arm it, run ``actions``: first step it holds."""
    subtask = episode.subtasks[index]
    env.replay(episode, subtask.start)
    env.start_subtask(episode, index)
    assert not env.subtask_done()
    for offset, action in enumerate(actions):
        env.step(int(action))
        if env.subtask_done():
            return subtask.start + offset
    return None


def assert_expert_replays(env: BabyAIEnv, episodes: list[Episode]) -> None:
    """Each expert episode reaches its goal and each subtask holds exactly at its last step."""
    for episode in episodes:
        observation = env.reset(episode)
        assert np.array_equal(observation, episode.observations[0])
        for t, action in enumerate(episode.actions):
            assert not env.goal_reached(), f"{episode.episode_id}: goal before step {t}"
            result = env.step(int(action))
            assert result.success, f"{episode.episode_id} step {t}: {result.reason}"
            if t + 1 < len(episode):
                assert np.array_equal(result.observation, episode.observations[t + 1])
        assert env.goal_reached() and result.done
        assert env.steps_taken == len(episode) and env.failures == 0
        for j, subtask in enumerate(episode.subtasks):
            expert = episode.actions[subtask.start : subtask.end + 1]
            assert subtask_pass_steps(env, episode, j, expert) == subtask.end, (
                f"{episode.episode_id} subtask {j} {subtask}"
            )


def test_is_an_environment() -> None:
    env = BabyAIEnv()
    assert isinstance(env, Environment)
    assert env.action_space.num_actions == 7 and env.action_space.num_arguments == 0
    assert env.observation_spec == OBSERVATION_SPEC
    assert env.navigate("red ball") is None
    assert env.describe() == "babyai: not reset"


def test_expert_replay_reaches_goal_and_every_subtask(boss_demos: DemoSet) -> None:
    assert_expert_replays(BabyAIEnv(), boss_demos.episodes)


def test_random_actions_do_not_pass(boss_demos: DemoSet) -> None:
    env = BabyAIEnv()
    rng = np.random.default_rng(0)
    goals = passed = total = 0
    for episode in boss_demos.episodes:
        env.reset(episode)
        for action in rng.integers(0, 6, size=len(episode)):
            env.step(int(action))
        goals += env.goal_reached()
        for j, subtask in enumerate(episode.subtasks):
            random_actions = rng.integers(0, 6, size=subtask.length)
            passed += subtask_pass_steps(env, episode, j, random_actions) is not None
            total += 1
    assert goals < len(boss_demos.episodes) // 2
    assert passed < total // 2


def test_failed_actions_are_counted_and_never_raise(boss_demos: DemoSet) -> None:
    env = BabyAIEnv()
    env.reset(boss_demos.episodes[0])
    blocked = None
    for _ in range(30):  # walk until something blocks the way
        result = env.step(FORWARD)
        if not result.success:
            blocked = result
            break
    assert blocked is not None and "forward changed nothing" in blocked.reason
    failures = env.failures
    assert not env.step(DONE).success
    assert not env.step(99).success
    assert env.failures == failures + 2
    assert "mission:" in env.describe() and "facing" in env.describe()


def test_goal_stays_reached_after_more_actions(boss_demos: DemoSet) -> None:
    env = BabyAIEnv()
    episode = boss_demos.episodes[0]
    env.replay(episode, len(episode))
    assert env.goal_reached()
    for _ in range(5):
        assert env.step(0).done
    assert env.goal_reached()


def test_max_steps_comes_from_the_level(boss_demos: DemoSet) -> None:
    env = BabyAIEnv()
    env.reset(boss_demos.episodes[0])
    assert env.max_steps >= 64 and env.max_failures == env.max_steps


def test_bad_episodes_are_refused(boss_demos: DemoSet) -> None:
    env = BabyAIEnv()
    episode = boss_demos.episodes[0]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    with pytest.raises(ValueError, match="builds mission"):
        env.reset(dataclasses.replace(episode, goal="go to the moon"))
    with pytest.raises(ValueError, match="info lacks subtask_leaves"):
        env.reset(dataclasses.replace(episode, info={"level": "BabyAI-BossLevel-v0", "seed": 1}))
    env.reset(episode)
    with pytest.raises(ValueError, match="is not the one reset"):
        env.start_subtask(boss_demos.episodes[1], 0)
    with pytest.raises(ValueError, match="subtasks"):
        env.start_subtask(episode, len(episode.subtasks))


def test_instances_are_cheap() -> None:
    start = time.perf_counter()
    envs = [BabyAIEnv() for _ in range(2000)]
    assert time.perf_counter() - start < 0.5 and len(envs) == 2000


def test_observation_in_words_names_the_objects_in_view_and_the_carried_one(
    boss_demos: DemoSet,
) -> None:
    from slhsp.envs.babyai.observation import read_observation

    episode = boss_demos.episodes[0]
    env = BabyAIEnv()
    first = read_observation(env.reset(episode))
    assert first.holding is None and not first.failed
    assert all(w.split()[-1] in ("key", "ball", "box", "door") for w in first.objects)
    held = [read_observation(o).holding for o in episode.observations]
    assert any(h is not None for h in held)  # BossLevel demonstrations pick things up
    seen = {w for o in episode.observations for w in read_observation(o).objects}
    assert seen and all(len(w.split()) == 2 for w in seen)
