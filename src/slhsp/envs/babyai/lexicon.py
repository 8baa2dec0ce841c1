"""BabyAI's object descriptions in missions and instructions (:class:`slhsp.envs.lexicon.Lexicon`).

A BabyAI mission names its objects with minigrid's ``ObjDesc.surface`` grammar: an article
("the" for a unique object, "a" for any of several), an optional colour, a type ("ball", "box",
"key", "door", or "object" without one) and an optional location ("in front of you", "behind
you", "on your left", "on your right"), e.g. "the red ball", "a door on your left". A slot is
one such description, whole: the instructions of a mission are cut from its text, so they
name each object with exactly the mission's words, and a placeholder is filled back with them.
Two equal descriptions are one slot (the text cannot tell them apart either).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from slhsp.envs.lexicon import PLACEHOLDERS, Slot, fill_placeholders

COLOURS = ("red", "green", "blue", "purple", "yellow", "grey")
TYPES = ("ball", "box", "key", "door", "object")
LOCATIONS = ("in front of you", "behind you", "on your left", "on your right")

_DESCRIPTION = re.compile(
    r"\b(?:the|a)\s+"
    rf"(?:(?:{'|'.join(COLOURS)})\s+)?"
    rf"(?:{'|'.join(TYPES)})\b"
    rf"(?:\s+(?:{'|'.join(re.escape(loc) for loc in LOCATIONS)})\b)?",
    re.IGNORECASE,
)


def _key(description: str) -> str:
    """A description in lower case with single spaces (the slot's identity)."""
    return " ".join(description.lower().split())


class BabyAILexicon:
    """Object descriptions in BabyAI's texts, by minigrid's grammar of them."""

    def slots(self, goal: str) -> tuple[Slot, ...]:
        """The descriptions ``goal`` uses, in order of first use, at most four."""
        slots: list[Slot] = []
        for match in _DESCRIPTION.finditer(goal):
            key = _key(match.group())
            if len(slots) == len(PLACEHOLDERS):
                break
            if all(s.key != key for s in slots):
                slots.append(Slot(PLACEHOLDERS[len(slots)], key, match.group(), key))
        return tuple(slots)

    def delexicalize(self, text: str, slots: tuple[Slot, ...]) -> str:
        """``text`` with each description of a slot replaced by the slot's placeholder."""
        by_key = {s.key: s.placeholder for s in slots}
        return _DESCRIPTION.sub(lambda m: by_key.get(_key(m.group()), m.group()), text)

    def relexicalize(self, text: str, slots: tuple[Slot, ...], names: bool = False) -> str:
        """``text`` with its placeholders filled with the goal's descriptions (a placeholder
        without a slot is left out; ``names`` changes nothing: a description is its name)."""
        by_placeholder = {s.placeholder: s.words for s in slots}
        return fill_placeholders(text, lambda placeholder: by_placeholder.get(placeholder, ""))

    def named(self, text: str) -> tuple[str, ...]:
        """The descriptions ``text`` uses, in order."""
        return tuple(_key(m.group()) for m in _DESCRIPTION.finditer(text))

    def plausible(self, plan: Sequence[str]) -> bool:
        """True: no rules of BabyAI's objects are kept here."""
        del plan
        return True


LEXICON = BabyAILexicon()
