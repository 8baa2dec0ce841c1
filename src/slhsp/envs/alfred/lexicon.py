"""ALFRED's object names in goals and instructions (:class:`slhsp.envs.lexicon.Lexicon`).

A slot is an object the goal names: the classes its words can mean ("tomato": Tomato; "lamp":
DeskLamp or FloorLamp), its key those classes joined by ``|``. In an instruction, any words
that can mean one of a slot's classes are its mention ("the trash can" for the goal's "bin",
"the desk lamp" for its "lamp"). Filling a placeholder back uses the goal's words, except in a
navigation instruction ("Go to the X") of a one-class slot, which gets the class's own name as
the plan templates have it (the navigators read other words against the scene's classes: "Go to
the lamp" goes to the lamp the scene has).
"""

from __future__ import annotations

import re

from slhsp.envs.alfred.mentions import mention_spans, mentioned_classes
from slhsp.envs.alfred.objects import HUMAN_NAMES
from slhsp.envs.lexicon import PLACEHOLDERS, Slot

_PLACEHOLDER = re.compile("|".join(re.escape(p) for p in PLACEHOLDERS))
_NAVIGATION = re.compile(r"\s*go to\b", re.IGNORECASE)


class AlfredLexicon:
    """Object classes in ALFRED's texts, read by :mod:`slhsp.envs.alfred.mentions`."""

    def slots(self, goal: str) -> tuple[Slot, ...]:
        """The classes ``goal`` names unambiguously, in order of first mention."""
        slots: list[Slot] = []
        for _, _, phrase, names in mention_spans(goal):
            if len(slots) == len(PLACEHOLDERS) or any(_classes(s) & names for s in slots):
                continue
            key = "|".join(sorted(names))
            name = HUMAN_NAMES[min(names)] if len(names) == 1 else phrase
            slots.append(Slot(PLACEHOLDERS[len(slots)], key, phrase, name))
        return tuple(slots)

    def delexicalize(self, text: str, slots: tuple[Slot, ...]) -> str:
        """``text`` with each mention of a slot's class replaced by the slot's placeholder."""
        if not slots:
            return text
        pieces: list[str] = []
        last = 0
        for start, end, _, names in mention_spans(text):
            slot = next((s for s in slots if _classes(s) & names), None)
            if slot is not None:
                pieces += [text[last:start], slot.placeholder]
                last = end
        return "".join([*pieces, text[last:]])

    def relexicalize(self, text: str, slots: tuple[Slot, ...]) -> str:
        """``text`` with its placeholders filled: the goal's words, or in a navigation
        instruction the class's name."""
        by_placeholder = {s.placeholder: s for s in slots}
        navigation = _NAVIGATION.match(text) is not None

        def fill(match: re.Match[str]) -> str:
            slot = by_placeholder.get(match.group())
            if slot is None:
                return " "
            return f" {slot.name if navigation and '|' not in slot.key else slot.words} "

        filled = _PLACEHOLDER.sub(fill, text)
        return re.sub(r"\s+([.,;:!?])", r"\1", re.sub(r"\s+", " ", filled)).strip()

    def named(self, text: str) -> tuple[str, ...]:
        """The classes ``text`` names, in order."""
        return tuple(mentioned_classes(text))


def _classes(slot: Slot) -> frozenset[str]:
    return frozenset(slot.key.split("|"))


LEXICON = AlfredLexicon()
