"""What a grounded describer knows besides the goal and its plan: how each instruction ended as
far as the agent can tell, and a text summary of what the agent has observed so far.

An environment reads one observation into an :class:`Observed` (the object words it shows, what
the agent holds, whether the last action failed; ``EnvSpec.read_observation``). A
:class:`GroundingMemory` gathers these over an episode, online; :func:`expert_groundings` gives
the same for an expert trajectory up to each subtask's start (the training data of the
grounded describer). Nothing here reads the simulator's hidden state: only observations.

Verdicts: ``ok`` (the subtask ended without a failed action), ``failed`` (an action failed
during it), ``timeout`` (the step limit ended it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from slhsp.data.episode import Episode

OK, FAILED, TIMEOUT = "ok", "failed", "timeout"
VERDICTS = (OK, FAILED, TIMEOUT)
MAX_SEEN = 12
"""Object words kept in the summary (the most recently seen): most of the describer's input."""


@dataclass(frozen=True)
class Observed:
    """What one observation shows, in words."""

    objects: tuple[str, ...]  # e.g. "apple on countertop", "fridge"
    holding: str | None  # the held object's word, None when the hands are empty
    failed: bool  # the last action failed


ObservationReader = Callable[[np.ndarray], Observed]
"""One observation of an environment -> :class:`Observed` (``EnvSpec.read_observation``)."""


@dataclass(frozen=True)
class Grounding:
    """The describer's context beside the goal and the instructions so far."""

    verdicts: tuple[str, ...] = ()  # one per instruction so far
    seen: tuple[str, ...] = ()  # object words, the most recently seen first
    holding: str | None = None


@dataclass
class GroundingMemory:
    """One episode's observations gathered online, and the verdicts of its subtasks."""

    read: ObservationReader | None
    seen: dict[str, None] = field(default_factory=dict)  # ordered set, the latest seen last
    holding: str | None = None
    failed_now: bool = False  # an action failed in the current subtask
    verdicts: list[str] = field(default_factory=list)
    ended: bool | None = None  # a subtask ended (timed out?) and awaits its last observation
    last_step: int = -1  # the step of the last observation read

    def note(self, observation: np.ndarray, step: int | None = None) -> None:
        """Read one observation (the result of the last action; ``step``: its index in the
        episode, read once): a subtask that has just ended gets its verdict here, since this
        observation says whether its last action failed."""
        if step is not None:
            if step == self.last_step:
                return
            self.last_step = step
        observed = self.read(observation) if self.read is not None else None
        failed = bool(observed is not None and observed.failed)
        if self.ended is not None:
            self.failed_now = self.failed_now or failed
            self._close(self.ended)
        elif failed:
            self.failed_now = True
        if observed is None:
            return
        for word in observed.objects:  # seen again: the word moves to the recent end
            self.seen.pop(word, None)
            self.seen[word] = None
        while len(self.seen) > MAX_SEEN:
            del self.seen[next(iter(self.seen))]
        self.holding = observed.holding

    def end_subtask(self, timed_out: bool, observed: bool = False) -> None:
        """The current subtask ended: its verdict comes with the next observation, or now when
        the observation after its last action was ``observed`` already."""
        if observed:
            self._close(timed_out)
        else:
            self.ended = timed_out

    def _close(self, timed_out: bool) -> None:
        """Give the ended subtask its verdict; the next one starts without a failure."""
        self.verdicts.append(FAILED if self.failed_now else TIMEOUT if timed_out else OK)
        self.failed_now, self.ended = False, None

    def current(self, instructions: int) -> Grounding:
        """The grounding after ``instructions`` instructions (a verdict for each)."""
        verdicts = [*self.verdicts, *[OK] * instructions][:instructions]
        return Grounding(tuple(verdicts), tuple(reversed(self.seen)), self.holding)


def expert_groundings(episode: Episode, read: ObservationReader | None) -> list[Grounding]:
    """The grounding before each subtask of an expert episode (observations up to its first
    step; every earlier subtask ``ok``), and after the last (every observation)."""
    memory = GroundingMemory(read)
    out = []
    seen_until = 0
    starts = [s.start for s in episode.subtasks] + [len(episode)]
    for j, start in enumerate(starts):
        for step in range(seen_until, min(start + 1, len(episode))):
            memory.note(np.asarray(episode.observations[step]))
        seen_until = max(seen_until, start + 1)
        memory.failed_now = False
        out.append(replace(memory.current(j), verdicts=(OK,) * j))
    return out


def grounding_text(grounding: Grounding) -> str:
    """The summary the describer reads: what it holds and what it has seen."""
    holding = grounding.holding or "nothing"
    seen = " , ".join(grounding.seen) if grounding.seen else "nothing"
    return f"holding: {holding} seen: {seen}"


def verdict_of(grounding: Grounding | None, index: int) -> str | None:
    """The verdict of instruction ``index`` (None without a grounding)."""
    if grounding is None or index >= len(grounding.verdicts):
        return None
    return grounding.verdicts[index]
