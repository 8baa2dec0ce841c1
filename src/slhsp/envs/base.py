"""The small contract every environment implements (BabyAI, symbolic ALFRED, a third one).

Environments know nothing of models. A model only sees the tensor layout that an
environment's ``ObservationSpec`` declares, the number of actions, and the number of object
classes that interaction actions take as their argument.

An environment is set up from an :class:`~slhsp.data.episode.Episode` (its ``info`` holds the
environment's ids), which is how online evaluation runs the tasks of a stored split.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from slhsp.data.episode import NO_ARGUMENT, Episode


@dataclass(frozen=True)
class ObservationSpec:
    """Shape and meaning of one observation.

    ``kind`` is ``"categorical"`` for an int array of shape [rows, features] whose column f
    takes values in ``range(vocab_sizes[f])`` (BabyAI's grid cells, ALFRED's symbolic view), or
    ``"features"`` for a float array of any shape (precomputed ResNet-18 maps, 512 x 7 x 7).
    """

    kind: str
    shape: tuple[int, ...]
    dtype: str
    vocab_sizes: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in ("categorical", "features"):
            raise ValueError(f"unknown observation kind {self.kind!r}")
        if self.kind == "categorical" and (
            len(self.shape) != 2 or len(self.vocab_sizes) != self.shape[1]
        ):
            raise ValueError("a categorical observation is [rows, features] with one vocab each")


@dataclass(frozen=True)
class ActionSpace:
    """The discrete actions and the object classes that interaction actions take."""

    actions: tuple[str, ...]
    arguments: tuple[str, ...] = ()
    interactions: frozenset[int] = frozenset()

    @property
    def num_actions(self) -> int:
        """Number of discrete actions."""
        return len(self.actions)

    @property
    def num_arguments(self) -> int:
        """Number of object classes (0 when actions take no argument)."""
        return len(self.arguments)

    def needs_argument(self, action: int) -> bool:
        """Whether ``action`` names an object class."""
        return action in self.interactions

    def step_name(self, action: int, argument: int = NO_ARGUMENT) -> str:
        """``MoveAhead``, or ``PickupObject(Apple)`` for an action that names an object class
        (an id out of range is written as the number)."""
        name = self.actions[action] if 0 <= action < self.num_actions else str(action)
        if argument == NO_ARGUMENT or not self.needs_argument(action):
            return name
        what = self.arguments[argument] if 0 <= argument < self.num_arguments else str(argument)
        return f"{name}({what})"

    def interaction_mask(self) -> np.ndarray:
        """[A] bool: which actions name an object class."""
        mask = np.zeros(self.num_actions, dtype=bool)
        mask[sorted(self.interactions)] = True
        return mask


@dataclass(frozen=True)
class StepResult:
    """What one step did: the new observation, whether the action took effect and why not."""

    observation: np.ndarray
    success: bool
    reason: str = ""
    done: bool = False


class Environment(ABC):
    """An online environment whose tasks come from stored episodes.

    Usage: ``reset(episode)``, then ``step`` until ``StepResult.done``; ``goal_reached()``
    tells whether the task goal holds. For subtask evaluation, ``replay(episode, step)`` sets up
    the state after the expert prefix, ``start_subtask`` arms the check of one subtask and
    ``subtask_done`` reports it after each step.
    """

    name: str = ""
    action_space: ActionSpace
    observation_spec: ObservationSpec
    max_steps: int = 1000
    max_failures: int = 10
    _steps: int = 0  # actions executed since the last reset
    _failures: int = 0  # failed actions since the last reset

    @abstractmethod
    def reset(self, episode: Episode) -> np.ndarray:
        """Set up the task of ``episode`` and return the first observation."""

    @abstractmethod
    def step(self, action: int, argument: int = NO_ARGUMENT) -> StepResult:
        """Execute one action; a failed action returns ``success=False`` and never raises."""

    @abstractmethod
    def goal_reached(self) -> bool:
        """Whether the current state satisfies the episode's goal."""

    @abstractmethod
    def start_subtask(self, episode: Episode, index: int) -> None:
        """Arm the success check of subtask ``index`` of ``episode`` from the current state."""

    @abstractmethod
    def subtask_done(self) -> bool:
        """Whether the armed subtask's condition holds after the last step."""

    @abstractmethod
    def describe(self) -> str:
        """The current observation as a short text for people."""

    def replay(self, episode: Episode, until_step: int) -> np.ndarray:
        """Reset to ``episode`` and execute its expert actions before ``until_step``."""
        observation = self.reset(episode)
        for t in range(until_step):
            result = self.step(int(episode.actions[t]), int(episode.action_args[t]))
            observation = result.observation
        return observation

    def navigate(self, target: str, following: str | None = None) -> list[tuple[int, int]] | None:
        """Actions of a rule-based navigator for the navigation instruction ``target``
        (``following``: the planned instruction after it); None: no navigator, or not a
        navigation instruction."""
        del target, following
        return None

    def is_navigation(self, text: str) -> bool:
        """Whether ``text`` is a navigation instruction (one a navigator can execute)."""
        del text
        return False

    def navigation_refusal(self, text: str) -> str:
        """Why :meth:`navigate` gave no path for the navigation instruction ``text``: ``absent``
        (nothing it names is in the scene) or ``unreachable`` (no pose reaches what it names)."""
        del text
        return "unreachable"

    def lacks(self, text: str) -> bool:
        """Whether an object the instruction ``text`` names is nowhere in the scene now (the
        knowledge of a navigator with ground-truth environment information); False: unknown."""
        del text
        return False

    def goal_conditions(self) -> tuple[int, int]:
        """(goal conditions met, goal conditions) now; by default the goal is the one
        condition."""
        return int(self.goal_reached()), 1

    def subgoals_completed(self, pose_free: bool = False) -> int | None:
        """How many subgoals of the episode's expert plan a whole-task run has completed, in
        order (ALFRED's subgoal index; ``pose_free``: where a navigation subgoal also counts
        once the subgoal after it is completed, wherever the agent stood); None when the
        environment does not track them."""
        return None

    def subtask_subgoals(self, episode: Episode) -> list[tuple[int, int]] | None:
        """(first, last) expert-plan subgoal index of each subtask of ``episode`` (None when
        the environment does not track subgoals)."""
        del episode
        return None

    def subgoal_kind(self, index: int) -> str:
        """The kind of the expert plan's subgoal ``index`` ("" when unknown or past the end)."""
        del index
        return ""

    @property
    def steps_taken(self) -> int:
        """Actions executed since the last reset (a subclass counts them in ``_steps``)."""
        return self._steps

    @property
    def failures(self) -> int:
        """Failed actions since the last reset (a subclass counts them in ``_failures``)."""
        return self._failures
