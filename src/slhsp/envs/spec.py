"""What the rest of the package needs to know about an environment: one ``EnvSpec`` record.

Each environment package defines one (``slhsp.envs.babyai.spec.BABYAI``,
``slhsp.envs.alfred.spec.ALFRED``); :func:`slhsp.registry.find_env` finds it by name, the
built-in ones and any a plugin declares under the ``slhsp.envs`` entry-point group. Training
reads its spaces, ``slhsp data make`` and the experiments its data builder and store names,
evaluation its ``make`` and navigators, the tables its split names, ``slhsp plot trajectory``
its renderer.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from slhsp.data.episode import Episode, Subtask
from slhsp.envs.base import ActionSpace, Environment, ObservationSpec
from slhsp.envs.grounding import ObservationReader
from slhsp.envs.lexicon import Lexicon
from slhsp.log import Log

if TYPE_CHECKING:
    import numpy as np
    from torch import Tensor


@dataclass(frozen=True)
class DataRequest:
    """One episode store to build: a split into ``out``, with the environment's settings."""

    split: str
    out: Path
    root: str | None = None  # the environment's data root, where it reads one
    workers: int | None = None
    progress: bool = True
    settings: Mapping[str, Any] = field(default_factory=dict)
    layout: str = "auto"  # the store's layout (slhsp.data.store.LAYOUTS)


SeenArguments = Callable[["Tensor"], "Tensor"]
"""Observations [B, *obs] (as the networks read them) -> bool [B, num_arguments]: the object
classes each observation shows, the ones an interaction can point at."""

Renderer = Callable[[Episode, Sequence[tuple[int, int]], Sequence[Subtask], str, Path,
                     str | None], None]  # fmt: skip
"""``(episode, actions taken, instruction spans, title, png path, data root)``: draws one
agent episode into the png path."""


def _no_check(root: str | None) -> None:
    """Nothing to check."""


def _split_file(split: str, settings: Mapping[str, Any]) -> str:
    return f"{split}.npz"


@dataclass(frozen=True)
class EnvSpec:
    """An environment: its spaces, how to make it, its data and what else it offers."""

    name: str
    description: str
    observation: ObservationSpec
    action: ActionSpace
    make: Callable[[int, str | None, str], list[Environment]]
    """``(count, data root, navigator)`` -> independent environments."""
    build_data: Callable[[DataRequest, Log], list[str]]
    """Build one split's episode store; returns summary lines."""
    splits: tuple[str, ...]
    """Its split names, ``train`` first."""
    main_split: str
    """The split of single-split experiments (tables 3 and 4, metrics 4-6)."""
    task_splits: tuple[str, ...]
    """Table 2's splits, in column order."""
    navigators: tuple[str, ...] = ()
    """The "+nav" navigators (the first is the default); none: "+nav" is an error."""
    check: Callable[[str | None], None] = _no_check
    """Fail early, with a clear message, when the environment's data is missing."""
    store_name: Callable[[str, Mapping[str, Any]], str] = _split_file
    """The store file of a split under an experiment's data folder."""
    data_settings: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """Default settings per split for ``build_data`` in experiments."""
    render: Renderer | None = None
    read_observation: ObservationReader | None = None
    """One observation in words, for a grounded describer (None: it reads verdicts only)."""
    lexicon: Lexicon | None = None
    """The objects its goals name, for a delexicalised describer (None: it cannot be)."""
    step_templates: Callable[[Episode], Episode] | None = None
    """An episode with a template plan text for every annotated subtask, for
    ``data.step_texts=templates`` (None: it has no templates)."""
    seen_arguments: SeenArguments | None = None
    """The argument classes an observation shows, for ``agent.arguments_in_view`` (None: it
    has no such reading, and arguments are never restricted)."""
    affordances: np.ndarray | None = None
    """bool [actions, argument classes]: the classes each action can ever act on, for
    ``agent.arguments_afford`` (None: it has no such table, and arguments are never
    restricted by it)."""
    possible_actions: Callable[[Tensor], Tensor] | None = None
    """bool [B, actions]: the actions each observation [B, ...] shows can succeed, for
    ``agent.feasible_moves`` (None: it cannot tell, and actions are never ruled out)."""
    named_arguments: Callable[[str], Sequence[int]] | None = None
    """The argument classes an instruction can name, for ``agent.arguments_named`` (None: it
    cannot read them, and arguments are never restricted by them)."""
    shows_in_reach: Callable[[np.ndarray, str, str], bool | None] | None = None
    """``(observation, instruction, next instruction)``: whether the observation shows in reach
    what the next instruction acts on, where ``instruction`` is a navigation one and the next
    names an object (else None), for ``agent.arrival`` (None: it cannot tell, and only the
    separator ends a Go to)."""
    hides_in_reach: Callable[[np.ndarray], bool] | None = None
    """Whether the observation shows in reach a closed container, which may hold unseen what
    the next instruction acts on: ``agent.replan_unreached`` keeps such a place (None: never)."""

    def __post_init__(self) -> None:
        if not self.splits or self.splits[0] != "train":
            raise ValueError(f"environment {self.name!r}: its splits must start with 'train'")
        unknown = {self.main_split, *self.task_splits} - set(self.splits)
        if unknown:
            raise ValueError(f"environment {self.name!r}: unknown split(s) {sorted(unknown)}")

    @property
    def has_navigator(self) -> bool:
        """Whether "+nav" means anything here."""
        return bool(self.navigators)

    def environments(
        self, count: int, root: str | None = None, navigator: str = ""
    ) -> list[Environment]:
        """``count`` environments navigating with ``navigator`` (default: the first one)."""
        if navigator and navigator not in self.navigators:
            known = ", ".join(self.navigators) or "none"
            raise ValueError(f"unknown navigator {navigator!r} for {self.name}; known: {known}")
        return self.make(count, root, navigator or (self.navigators[0] if self.navigators else ""))
