"""Episode: one expert demonstration, the single currency of the library.

An episode holds the goal text, the observation before every action, the actions with their
object argument (ALFRED interactions name an object class; BabyAI actions take none), the
segmentation into subtasks, and the environment's own ids (BabyAI level and seed, or ALFRED
split, trial and annotation) so that the task can be set up again for online evaluation.

Several episodes may share one trajectory (ALFRED has about three annotations per trial): they
share ``trajectory_id`` and their observation and action arrays.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

NO_ARGUMENT = -1
"""Value of ``action_args`` for actions that take no object argument."""

InfoValue = str | int | float | bool


@dataclass(frozen=True)
class Subtask:
    """A contiguous span of an episode's steps with one purpose.

    ``start`` and ``end`` are inclusive step indices: the subtask is finished once action
    ``end`` has been executed. ``instruction`` is the step-level instruction (None when the
    episode is not annotated); ``template`` is the plannable form of the instruction where it
    differs (ALFRED navigation: "Go to the microwave"), else None.
    """

    start: int
    end: int
    kind: str
    instruction: str | None = None
    template: str | None = None

    @property
    def length(self) -> int:
        """Number of steps in the subtask."""
        return self.end - self.start + 1

    @property
    def plan_text(self) -> str | None:
        """The text a planner should produce for this subtask (template if any)."""
        return self.template if self.template is not None else self.instruction


@dataclass(frozen=True)
class Episode:
    """One demonstration: goal, per-step observations and actions, subtasks, environment ids."""

    env: str
    episode_id: str
    trajectory_id: str
    goal: str
    observations: np.ndarray  # [T, *obs_shape]: the observation before each action
    actions: np.ndarray  # [T] int64 action ids
    action_args: np.ndarray  # [T] int64 object-class ids, NO_ARGUMENT where none
    subtasks: tuple[Subtask, ...] = ()
    info: Mapping[str, InfoValue] = field(default_factory=dict)

    def __post_init__(self) -> None:
        validate_episode(self)

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    @property
    def is_segmented(self) -> bool:
        """Whether the episode carries its subtask boundaries."""
        return len(self.subtasks) > 0

    @property
    def is_annotated(self) -> bool:
        """Whether every subtask carries its instruction."""
        return self.is_segmented and all(s.instruction is not None for s in self.subtasks)

    def boundaries(self) -> np.ndarray:
        """[T] 0/1 labels: 1 at the last step of each subtask (the separator's target)."""
        labels = np.zeros(len(self), dtype=np.int64)
        for subtask in self.subtasks:
            labels[subtask.end] = 1
        return labels

    def without_instructions(self) -> Episode:
        """This episode keeping its segmentation but not its step instructions."""
        stripped = tuple(replace(s, instruction=None, template=None) for s in self.subtasks)
        return replace(self, subtasks=stripped)

    def without_subtasks(self) -> Episode:
        """This episode keeping only goal, observations and actions (the unannotated set D)."""
        return replace(self, subtasks=())


class EpisodeError(ValueError):
    """An episode breaks one of its invariants."""


def validate_episode(episode: Episode) -> None:
    """Raise EpisodeError unless shapes agree and subtasks are ordered, contiguous and complete."""
    length = episode.actions.shape[0] if episode.actions.ndim == 1 else -1
    where = f"episode {episode.episode_id!r}"
    if length <= 0:
        raise EpisodeError(f"{where}: actions must be a non-empty 1-D array")
    if episode.action_args.shape != (length,):
        raise EpisodeError(f"{where}: action_args shape {episode.action_args.shape} != ({length},)")
    if episode.observations.shape[:1] != (length,):
        raise EpisodeError(
            f"{where}: {episode.observations.shape[0]} observations for {length} actions"
        )
    if not episode.subtasks:
        return
    expected_start = 0
    for index, subtask in enumerate(episode.subtasks):
        if subtask.start != expected_start or subtask.end < subtask.start:
            raise EpisodeError(
                f"{where}: subtask {index} spans [{subtask.start}, {subtask.end}], expected a "
                f"non-empty span starting at {expected_start}"
            )
        expected_start = subtask.end + 1
    if expected_start != length:
        raise EpisodeError(
            f"{where}: last subtask ends at step {expected_start - 1}, episode ends at {length - 1}"
        )


def subtasks_from_ends(
    ends: list[int], kinds: list[str], instructions: list[str | None] | None = None
) -> tuple[Subtask, ...]:
    """Subtasks covering steps 0..ends[-1], the j-th ending at ends[j] (strictly increasing)."""
    texts = instructions if instructions is not None else [None] * len(ends)
    subtasks = []
    start = 0
    for end, kind, text in zip(ends, kinds, texts, strict=True):
        subtasks.append(Subtask(start=start, end=end, kind=kind, instruction=text))
        start = end + 1
    return tuple(subtasks)
