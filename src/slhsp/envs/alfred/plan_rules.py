"""Whether a plan in templates can be done, by ALFRED's object affordances alone.

A describer that fills a neighbour's plan with the goal's objects can write steps no scene
allows: "pick up the counter", "put the box in the key chain", "turn on the bowl". Each step
of the plan templates (:mod:`slhsp.envs.alfred.step_templates`) asks something of its objects
(a Pick up a movable object and an empty hand, a Put a receptacle and the object in hand, a
Slice a sliceable object and a knife in hand, a Turn on a switchable object, a Heat, Cool or
Clean the object in hand). :func:`plausible_plan` checks them in order, from the texts only:
nothing of any scene is read. A step in other words, or an object it cannot name, is taken as
possible and leaves what is in hand unknown.
"""

from __future__ import annotations

from collections.abc import Sequence

from slhsp.envs.alfred.objects import KNIVES, MOVABLE, RECEPTACLES, SLICES, TOGGLEABLE, lookup_class

_UNKNOWN = "?"
"""What is in hand after a step the rules cannot read."""
_IN_HAND = ("heat the ", "cool the ", "clean the ")


def plausible_plan(plan: Sequence[str]) -> bool:
    """Whether every step of ``plan`` (template texts, any case) is possible after the ones
    before it, by the object affordances (module docstring)."""
    held: str | None = None
    for step in plan:
        possible, held = _step(" ".join(step.lower().rstrip(".").split()), held)
        if not possible:
            return False
    return True


def _step(text: str, held: str | None) -> tuple[bool, str | None]:
    """(whether ``text`` is possible with ``held`` in hand, what is in hand after it)."""
    if text.startswith("go to "):
        return True, held
    if text.startswith("pick up the "):
        name = lookup_class(text.removeprefix("pick up the "))
        if name is None:
            return True, _UNKNOWN
        return name in MOVABLE and held in (None, _UNKNOWN), name
    if text.startswith("put the ") and " in the " in text:
        thing, _, place = text.removeprefix("put the ").partition(" in the ")
        name, receptacle = lookup_class(thing), lookup_class(place)
        if name is None or receptacle is None:
            return True, None
        receptacles = {receptacle, f"{receptacle}Basin"} & RECEPTACLES
        return bool(receptacles) and held in (name, _UNKNOWN), None
    if text.startswith(_IN_HAND):
        name = lookup_class(text.split(" the ", 1)[1])
        return name is None or held in (name, _UNKNOWN), held
    if text.startswith("slice the "):
        name = lookup_class(text.removeprefix("slice the "))
        if name is None:
            return True, held
        return name in SLICES and (held in KNIVES or held == _UNKNOWN), held
    if text.startswith("turn on the "):
        name = lookup_class(text.removeprefix("turn on the "))
        return name is None or name in TOGGLEABLE, held
    return True, _UNKNOWN
