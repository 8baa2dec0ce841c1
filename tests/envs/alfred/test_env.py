"""The Environment contract: reset, step, limits, replay, subtask checks, navigation, many envs."""

from __future__ import annotations

import numpy as np
import pytest

from slhsp.envs.alfred.actions import MOVE_AHEAD, PICKUP, ROTATE_LEFT, STOP
from slhsp.envs.alfred.env import ACTION_SPACE, AlfredEnv
from slhsp.envs.alfred.episodes import build_episodes
from slhsp.envs.alfred.objects import CLASS_ID, CLASSES
from slhsp.envs.alfred.scene import SceneLibrary


@pytest.fixture
def episodes(toy_root):  # type: ignore[no-untyped-def]
    return build_episodes("train", toy_root, progress=False).episodes


def test_action_space_is_the_fixed_table() -> None:
    assert ACTION_SPACE.num_actions == 13 and ACTION_SPACE.arguments == CLASSES
    assert ACTION_SPACE.interactions == frozenset(range(5, 12))
    assert ACTION_SPACE.needs_argument(PICKUP) and not ACTION_SPACE.needs_argument(STOP)


def test_expert_reaches_the_goal_and_limits_hold(toy_library: SceneLibrary, episodes) -> None:  # type: ignore[no-untyped-def]
    env = AlfredEnv(toy_library)
    episode = episodes[0]
    first = env.reset(episode)
    assert np.array_equal(first, episode.observations[0])
    for t in range(len(episode)):
        assert np.array_equal(env.observation(), episode.observations[t])
        result = env.step(int(episode.actions[t]), int(episode.action_args[t]))
        assert result.success, result.reason
    assert env.goal_reached() and env.steps_taken == len(episode) and env.failures == 0
    assert env.step(STOP).done
    assert env.step(MOVE_AHEAD).reason == "episode is over"

    env = AlfredEnv(toy_library, max_failures=3)
    env.reset(episode)
    results = [env.step(PICKUP, CLASS_ID["Toilet"]) for _ in range(3)]
    assert [r.done for r in results] == [False, False, True] and env.failures == 3
    env = AlfredEnv(toy_library, max_steps=2)
    env.reset(episode)
    assert not env.step(ROTATE_LEFT).done and env.step(ROTATE_LEFT).done


def test_replay_and_subtask_checks(toy_library: SceneLibrary, episodes) -> None:  # type: ignore[no-untyped-def]
    env = AlfredEnv(toy_library)
    episode = episodes[0]
    for j, subtask in enumerate(episode.subtasks):
        observation = env.replay(episode, subtask.start)
        assert np.array_equal(observation, episode.observations[subtask.start])
        assert env.steps_taken == 0
        env.start_subtask(episode, j)
        for t in range(subtask.start, subtask.end + 1):
            env.step(int(episode.actions[t]), int(episode.action_args[t]))
        assert env.subtask_done(), (j, subtask.kind)
    env.replay(episode, episode.subtasks[1].start)
    env.start_subtask(episode, 1)
    assert not env.subtask_done()  # nothing picked up yet


def test_navigate(toy_library: SceneLibrary, episodes) -> None:  # type: ignore[no-untyped-def]
    env = AlfredEnv(toy_library)
    env.reset(episodes[0])
    # in reach already (static reach: 80 degrees, 2 m), but it steps as close as experts stand
    assert [a for a, _ in env.navigate("fridge") or [None]] == [MOVE_AHEAD, ROTATE_LEFT]
    env.reset(episodes[0])
    path = env.navigate("Go to the sink")  # behind the agent
    assert path is not None and len(path) == 2
    for action, argument in path:
        assert env.step(action, argument).success
    assert any(env.state.classes[i] == CLASS_ID["SinkBasin"] for i in env.state.view().reach)
    assert env.navigate("Go to the unicorn") is None
    assert env.navigate("toilet") is None  # no toilet in this kitchen


def test_many_envs_share_scenes_and_stay_independent(toy_library: SceneLibrary, episodes) -> None:  # type: ignore[no-untyped-def]
    envs = AlfredEnv.many(3, toy_library)
    for env in envs:
        env.reset(episodes[0])
    envs[0].step(MOVE_AHEAD)
    envs[0].step(PICKUP, CLASS_ID["Apple"])
    assert envs[0].state.held >= 0 and envs[1].state.held == -1
    assert envs[0].state.scene is envs[1].state.scene
    assert not np.array_equal(envs[0].observation(), envs[1].observation())
    envs[1].reset(episodes[0])
    assert np.array_equal(envs[1].observation(), episodes[0].observations[0])
