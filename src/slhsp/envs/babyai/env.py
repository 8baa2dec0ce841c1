"""BabyAI as an online ``Environment``: the task of a stored demonstration, stepped by an agent.

``reset(episode)`` rebuilds the level from ``episode.info`` (gymnasium id and env seed) and
checks that it gives the stored mission. ``goal_reached`` is the mission's own verifier (it
latches: once the mission succeeded it stays reached). ``start_subtask(episode, j)`` arms a fresh
check of the leaf (or merged leaves) of subtask ``j`` from the current state, keeping the object
sets resolved when the mission was built; ``subtask_done`` holds once each of those leaves has
succeeded since.

A failed action is one that changes nothing: the agent's position, heading and carried object
and the cell in front of it are the same after it as before (moving into a wall or object,
picking up or toggling nothing, dropping onto an occupied cell, ``done``). Failures are counted,
but as in BabyAI they do not end the episode (``max_failures`` is the step limit); the episode
ends when the mission succeeds (or fails, on strict debug levels) or at the level's step limit.

Instances are cheap: nothing is built before ``reset``, and each instance keeps one minigrid
env per level it has seen.
"""

from __future__ import annotations

import numpy as np
from minigrid.envs.babyai.core.roomgrid_level import RoomGridLevel

from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.envs.babyai.levels import make_level, quiet
from slhsp.envs.babyai.mission import LeafCheck, mission_leaves, parse_groups
from slhsp.envs.babyai.observation import OBSERVATION_SPEC, describe_state, encode_observation
from slhsp.envs.base import ActionSpace, Environment, StepResult

ACTION_SPACE = ActionSpace(actions=("left", "right", "forward", "pickup", "drop", "toggle", "done"))


class BabyAIEnv(Environment):
    """A BabyAI level set up from a stored episode (``info``: level, seed, subtask_leaves)."""

    name = "babyai"
    action_space = ACTION_SPACE
    observation_spec = OBSERVATION_SPEC

    def __init__(self) -> None:
        self._levels: dict[str, RoomGridLevel] = {}
        self._env: RoomGridLevel | None = None
        self._episode_id: str | None = None
        self._groups: list[tuple[int, ...]] = []
        self._checks: list[LeafCheck] = []
        self._status = "continue"
        self._steps = 0
        self._failures = 0
        self.max_steps = 0
        self.max_failures = 0

    def reset(self, episode: Episode) -> np.ndarray:
        """Build the level and env seed of ``episode`` and return the first observation."""
        level_id, seed, leaves_text = _task_of(episode)
        env = self._levels.get(level_id)
        if env is None:
            env = self._levels[level_id] = make_level(level_id)
        with quiet():
            observation, _ = env.reset(seed=seed)
        if env.mission != episode.goal:
            raise ValueError(
                f"episode {episode.episode_id!r}: {level_id} seed {seed} builds mission "
                f"{env.mission!r}, the episode's goal is {episode.goal!r} (another minigrid?)"
            )
        self._groups = parse_groups(leaves_text, len(mission_leaves(env.instrs)))
        if episode.subtasks and len(episode.subtasks) != len(self._groups):
            raise ValueError(
                f"episode {episode.episode_id!r}: {len(episode.subtasks)} subtasks but "
                f"subtask_leaves {leaves_text!r} has {len(self._groups)} groups"
            )
        self._env = env
        self._episode_id = episode.episode_id
        self._checks = []
        self._status = "continue"
        self._steps = 0
        self._failures = 0
        self.max_steps = int(env.max_steps)
        self.max_failures = self.max_steps
        return encode_observation(observation)

    def step(self, action: int, argument: int = NO_ARGUMENT) -> StepResult:
        """Execute minigrid action ``action`` (``argument`` is ignored: no action takes one)."""
        del argument
        env = self._require_env()
        if not 0 <= action < self.action_space.num_actions:
            self._steps += 1
            self._failures += 1
            observation = encode_observation(env.gen_obs())
            return StepResult(observation, False, f"unknown action {action}", self._done())
        before = _signature(env)
        observation, reward, terminated, _, _ = env.step(action)
        self._steps += 1
        if terminated and self._status == "continue":
            # BabyAI terminates only on the mission's verdict: reward > 0 on success, 0 on failure
            self._status = "success" if reward > 0 else "failure"
        for check in self._checks:
            check.after_step(action)
        success = _signature(env) != before
        if not success:
            self._failures += 1
        reason = "" if success else f"{self.action_space.actions[action]} changed nothing"
        return StepResult(encode_observation(observation), success, reason, self._done())

    def goal_reached(self) -> bool:
        """Whether the mission's verifier has reported success since the reset."""
        return self._status == "success"

    def start_subtask(self, episode: Episode, index: int) -> None:
        """Arm the check of subtask ``index`` (its leaf or merged leaves) from the current state."""
        env = self._require_env()
        if episode.episode_id != self._episode_id:
            raise ValueError(
                f"start_subtask: episode {episode.episode_id!r} is not the one reset "
                f"({self._episode_id!r})"
            )
        if not 0 <= index < len(self._groups):
            raise ValueError(
                f"episode {episode.episode_id!r} has {len(self._groups)} subtasks, not {index + 1}"
            )
        leaves = mission_leaves(env.instrs)
        self._checks = [LeafCheck(leaves[leaf], env) for leaf in self._groups[index]]

    def subtask_done(self) -> bool:
        """Whether every leaf of the armed subtask has succeeded since ``start_subtask``."""
        return bool(self._checks) and all(check.done for check in self._checks)

    def describe(self) -> str:
        """The mission, the step count and the agent's surroundings in one line."""
        if self._env is None:
            return "babyai: not reset"
        return (
            f"mission: {self._env.mission}; step {self._steps}/{self.max_steps}; "
            f"{describe_state(self._env)}"
        )

    def _done(self) -> bool:
        return self._status != "continue" or self._steps >= self.max_steps

    def _require_env(self) -> RoomGridLevel:
        if self._env is None:
            raise RuntimeError("BabyAIEnv: call reset(episode) first")
        return self._env


def _task_of(episode: Episode) -> tuple[str, int, str]:
    info = episode.info
    missing = [key for key in ("level", "seed", "subtask_leaves") if key not in info]
    if missing:
        raise ValueError(
            f"episode {episode.episode_id!r} is not a BabyAI episode: "
            f"info lacks {', '.join(missing)}"
        )
    return str(info["level"]), int(info["seed"]), str(info["subtask_leaves"])


def _signature(env: RoomGridLevel) -> tuple[object, ...]:
    """What an action can change: pose, carried object, the cell in front and its door state."""
    front = env.grid.get(*env.front_pos)
    door = (front.is_open, front.is_locked) if front is not None and front.type == "door" else None
    return (tuple(int(v) for v in env.agent_pos), env.agent_dir, id(env.carrying), id(front), door)
