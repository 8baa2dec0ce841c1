"""ALFRED's object names in goals and instructions (:class:`slhsp.envs.lexicon.Lexicon`).

A slot is an object class the goal names with words of that class only ("tomato", "bin"; not
"lamp", which may be a desk or a floor lamp: slots of such words, tried in session 13, let the
small describer confuse its two placeholders, "pick up the laptop from the lamp"). In an
instruction, any words that can mean the slot's class are its mention ("the trash can" for the
goal's "bin"). Filling a placeholder back uses the goal's words, except in a navigation
instruction ("Go to the X") and in plans in templates (``data.step_texts=templates``), which
get the class's own name as the plan templates have it.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from slhsp.envs.alfred.mentions import mention_spans, mentioned_classes
from slhsp.envs.alfred.objects import HUMAN_NAMES
from slhsp.envs.alfred.plan_rules import plausible_plan
from slhsp.envs.lexicon import PLACEHOLDERS, Slot, fill_placeholders

_NAVIGATION = re.compile(r"\s*go to\b", re.IGNORECASE)


class AlfredLexicon:
    """Object classes in ALFRED's texts, read by :mod:`slhsp.envs.alfred.mentions`."""

    def slots(self, goal: str) -> tuple[Slot, ...]:
        """The classes ``goal`` names unambiguously, in order of first mention."""
        slots: list[Slot] = []
        for _, _, phrase, names in mention_spans(goal):
            if len(names) != 1 or len(slots) == len(PLACEHOLDERS):
                continue
            (name,) = names
            if all(s.key != name for s in slots):
                slots.append(Slot(PLACEHOLDERS[len(slots)], name, phrase, HUMAN_NAMES[name]))
        return tuple(slots)

    def delexicalize(self, text: str, slots: tuple[Slot, ...]) -> str:
        """``text`` with each mention of a slot's class replaced by the slot's placeholder."""
        if not slots:
            return text
        pieces: list[str] = []
        last = 0
        for start, end, _, names in mention_spans(text):
            slot = next((s for s in slots if s.key in names), None)
            if slot is not None:
                pieces += [text[last:start], slot.placeholder]
                last = end
        return "".join([*pieces, text[last:]])

    def relexicalize(self, text: str, slots: tuple[Slot, ...], names: bool = False) -> str:
        """``text`` with its placeholders filled: the goal's words, or the class's name in a
        navigation instruction and everywhere with ``names`` (plans in templates)."""
        by_placeholder = {s.placeholder: s for s in slots}
        class_names = names or _NAVIGATION.match(text) is not None

        def words(placeholder: str) -> str:
            slot = by_placeholder.get(placeholder)
            if slot is None:
                return ""
            return slot.name if class_names else slot.words

        return fill_placeholders(text, words)

    def named(self, text: str) -> tuple[str, ...]:
        """The classes ``text`` names, in order."""
        return tuple(mentioned_classes(text))

    def plausible(self, plan: Sequence[str]) -> bool:
        """Whether ``plan``'s template steps ask only what ALFRED's object affordances allow
        (:func:`slhsp.envs.alfred.plan_rules.plausible_plan`)."""
        return plausible_plan(plan)


LEXICON = AlfredLexicon()
