"""An environment's object names in its texts, for a delexicalised describer.

A small describer trained from scratch on a few hundred plans copies the goal's objects
badly: it writes "pick up the alarm clock" for "Look at a mug in lamp light", because mugs are
rare in its examples. Delexicalising (a standard device of data-to-text generation) replaces
each object the goal names by a placeholder in the goal and in every instruction, so that the
describer learns one plan for every object; its output's placeholders are filled back with the
goal's own words.

An environment that supports this gives a :class:`Lexicon` (``EnvSpec.lexicon``).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

PLACEHOLDERS: tuple[str, ...] = ("<o1>", "<o2>", "<o3>", "<o4>")
"""The placeholder tokens, one per object the goal names (in order), at most four."""
_PLACEHOLDER = re.compile("|".join(re.escape(p) for p in PLACEHOLDERS))


def fill_placeholders(text: str, words: Callable[[str], str]) -> str:
    """``text`` with each placeholder replaced by ``words(placeholder)`` ("" leaves it out),
    with single spaces and none before punctuation."""
    filled = _PLACEHOLDER.sub(lambda match: f" {words(match.group())} ", text)
    return re.sub(r"\s+([.,;:!?])", r"\1", re.sub(r"\s+", " ", filled)).strip()


@dataclass(frozen=True)
class Slot:
    """One object a goal names: its ``placeholder``, the ``key`` that identifies it (ALFRED:
    the class), the ``words`` the goal uses for it and its canonical ``name``."""

    placeholder: str
    key: str
    words: str
    name: str


class Lexicon(Protocol):
    """Finds, removes and restores the objects a goal names in an environment's texts."""

    def slots(self, goal: str) -> tuple[Slot, ...]:
        """The objects ``goal`` names unambiguously, in order, at most ``len(PLACEHOLDERS)``."""
        ...

    def delexicalize(self, text: str, slots: tuple[Slot, ...]) -> str:
        """``text`` with every mention of a slot's object replaced by its placeholder."""
        ...

    def relexicalize(self, text: str, slots: tuple[Slot, ...], names: bool = False) -> str:
        """``text`` with each placeholder replaced by words for its object (a placeholder
        without a slot is left out); with ``names``, always by the object's canonical name
        (plans in templates name objects so)."""
        ...

    def named(self, text: str) -> tuple[str, ...]:
        """The keys of the objects ``text`` names, in order (for class-level text metrics)."""
        ...

    def plausible(self, plan: Sequence[str]) -> bool:
        """Whether the steps of ``plan`` ask only what their objects can do, in order, as far
        as the texts tell (no scene is read); True where the environment cannot tell."""
        ...
