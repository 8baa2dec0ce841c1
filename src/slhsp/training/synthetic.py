"""Synthetic episodes with learnable structure, for tests and benchmarks without an environment.

Each episode is a short plan of subtasks over a few object names ("go to the red box", "pick up
the red box", "open the red box"). The action pattern of a subtask follows from its kind and
its object: going there is 1 + (object index) forward steps then a turn; picking up and opening
are one interaction action whose argument is the object's class. Observations are categorical
[rows, 3] arrays whose first row names the object of the current subtask and its kind, and
whose other rows are random clutter (some rows empty), so a network can learn the actions from
observations and history, the boundaries from the kind change, and the instructions from the
goal. ``SyntheticEnv`` replays such an episode online.
"""

from __future__ import annotations

import numpy as np

from slhsp.data.episode import NO_ARGUMENT, Episode, Subtask
from slhsp.envs.base import ActionSpace, Environment, ObservationSpec, StepResult

OBJECTS = ("red box", "blue ball", "green key", "grey door")
KINDS = ("goto", "pickup", "open")
ROWS = 6
SPEC = ObservationSpec(
    kind="categorical",
    shape=(ROWS, 3),
    dtype="int16",
    vocab_sizes=(len(OBJECTS) + 1, len(KINDS) + 1, 5),
)
FORWARD, LEFT, RIGHT, PICKUP, OPEN = range(5)
SPACE = ActionSpace(
    actions=("forward", "left", "right", "pickup", "open"),
    arguments=OBJECTS,
    interactions=frozenset({PICKUP, OPEN}),
)
_VERB = {"goto": "go to the", "pickup": "pick up the", "open": "open the"}


def synthetic_episodes(count: int, seed: int = 0, env: str = "synthetic") -> list[Episode]:
    """``count`` annotated episodes (one per trajectory), deterministic in ``seed``."""
    rng = np.random.default_rng(seed)
    return [_episode(rng, index, env) for index in range(count)]


def _episode(rng: np.random.Generator, index: int, env: str) -> Episode:
    objects = rng.choice(len(OBJECTS), size=int(rng.integers(1, 3)), replace=False)
    plan: list[tuple[str, int]] = []
    for obj in objects:
        plan.append(("goto", int(obj)))
        plan.append((KINDS[1 + int(rng.integers(0, 2))], int(obj)))
    actions: list[int] = []
    arguments: list[int] = []
    rows: list[np.ndarray] = []
    subtasks = []
    for kind, obj in plan:
        start = len(actions)
        if kind == "goto":
            steps = [FORWARD] * (1 + obj) + [LEFT if obj % 2 else RIGHT]
            args = [NO_ARGUMENT] * len(steps)
        else:
            steps = [PICKUP if kind == "pickup" else OPEN]
            args = [obj]
        for _ in steps:
            rows.append(_observation(rng, kind, obj))
        actions += steps
        arguments += args
        text = f"{_VERB[kind]} {OBJECTS[obj]}"
        template = text if kind == "goto" else None
        human = f"walk over to the {OBJECTS[obj]}" if kind == "goto" else text
        subtasks.append(Subtask(start, len(actions) - 1, kind, human, template))
    goal = " and ".join(
        f"{plan[i + 1][0]} the {OBJECTS[plan[i][1]]}" for i in range(0, len(plan), 2)
    )
    return Episode(
        env=env,
        episode_id=f"synthetic-{index}",
        trajectory_id=f"synthetic-{index}",
        goal=goal,
        observations=np.stack(rows).astype(np.int16),
        actions=np.asarray(actions, dtype=np.int64),
        action_args=np.asarray(arguments, dtype=np.int64),
        subtasks=tuple(subtasks),
        info={"index": index},
    )


def _observation(rng: np.random.Generator, kind: str, obj: int) -> np.ndarray:
    observation = np.zeros((ROWS, 3), dtype=np.int16)
    observation[0] = (obj + 1, KINDS.index(kind) + 1, 0)
    for row in range(1, ROWS):
        if rng.random() < 0.6:
            observation[row] = (
                rng.integers(1, len(OBJECTS) + 1),
                rng.integers(1, len(KINDS) + 1),
                rng.integers(0, 5),
            )
    return observation


class SyntheticEnv(Environment):
    """An environment that follows a synthetic episode: only the expert's next action advances.

    The observation is the episode's observation at the current expert step; any other action
    fails and changes nothing. The goal is reached after the last expert action; subtask ``j``
    is done once its last action has been taken.
    """

    name = "synthetic"
    action_space = SPACE
    observation_spec = SPEC

    def __init__(self, max_steps: int = 100, max_failures: int = 20) -> None:
        self.max_steps = max_steps
        self.max_failures = max_failures
        self._episode: Episode | None = None
        self._t = 0
        self._steps = 0
        self._failures = 0
        self._armed: int | None = None

    def reset(self, episode: Episode) -> np.ndarray:
        """Start at the first expert step of ``episode``."""
        self._episode, self._t, self._steps, self._failures = episode, 0, 0, 0
        self._armed = None
        return episode.observations[0]

    def step(self, action: int, argument: int = NO_ARGUMENT) -> StepResult:
        """Advance when ``action`` (and its argument) is the expert's."""
        episode = self._require()
        self._steps += 1
        expected = int(episode.actions[self._t]), int(episode.action_args[self._t])
        success = (int(action), int(argument)) == expected
        if success:
            self._t += 1
        else:
            self._failures += 1
        done = self._t >= len(episode) or self._steps >= self.max_steps
        observation = episode.observations[min(self._t, len(episode) - 1)]
        return StepResult(observation, success, "" if success else "not the expert action", done)

    def goal_reached(self) -> bool:
        """Whether every expert action was taken."""
        return self._episode is not None and self._t >= len(self._episode)

    def start_subtask(self, episode: Episode, index: int) -> None:
        """Arm the check of subtask ``index``."""
        self._armed = index

    def subtask_done(self) -> bool:
        """Whether the armed subtask's last action was taken."""
        episode = self._require()
        return self._armed is not None and self._t > episode.subtasks[self._armed].end

    def describe(self) -> str:
        """The expert step the environment is at."""
        return f"at expert step {self._t}"

    def _require(self) -> Episode:
        if self._episode is None:
            raise RuntimeError("reset the environment first")
        return self._episode
