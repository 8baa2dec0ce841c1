"""The ``scene`` navigator: where the next instruction's object is in reach, from the scene and
the planned instructions only (never the expert's trajectory).

For "Go to the X" followed by a planned instruction, it reads what that instruction acts on
(:mod:`slhsp.envs.alfred.mentions`), picks the instances it may mean (not carried, not yet
moved by the agent; in or on an X, or a place the instruction names, where there are such; in
sight rather than shut away; for a put, the receptacle where the agent already placed one of
the same class), and goes by the shortest path to a pose from which one of them can be acted
on: with a sink basin also its faucet, with a word of two meanings ("knife") an instance of
each where some pose has both. The chosen objects (and the containers to open around them)
become ``State.preferred``, so that the interaction that follows acts on them. Without a
following instruction, or when it names nothing usable, it goes to an X with something on or
in it in reach.
"""

from __future__ import annotations

import numpy as np

from slhsp.envs.alfred.mentions import acted_on
from slhsp.envs.alfred.navigator import path_to_each_class, path_to_instances, shortest_path
from slhsp.envs.alfred.objects import CLASS_ID, CLASSES, IS_MOVABLE, SLICED_PARENT, SLICES
from slhsp.envs.alfred.state import State


def target_classes(name: str) -> set[int]:
    """The class ids a navigation target stands for (with the pieces of a sliceable one)."""
    classes = {CLASS_ID[name]}
    if name in SLICES:
        classes.add(CLASS_ID[SLICES[name][0]])
    return classes


def scene_path(state: State, name: str, following: str | None) -> list[int] | None:
    """To where the next instruction's object is in reach (choosing, and marking for the
    interaction, the instance), else to an instance of ``name`` (with something on or in
    it in reach where possible)."""
    classes = target_classes(name)
    present = {CLASSES[c] for c in np.unique(state.classes[state.active])}
    cut = {SLICED_PARENT[p] for p in present if p in SLICED_PARENT} - present
    target = acted_on(following, present | cut, name) if following else None
    candidates: list[int] = []
    near = classes
    if target is not None:
        near = {CLASS_ID[n] for n in target.near} or classes
        # a whole that is sliced already means its pieces
        wanted = {CLASS_ID[SLICES[n][0] if n in cut else n] for n in target.classes}
        candidates = _candidates(state, wanted, near)
    companions = {b: f for b, f in state.faucet_of.items() if b in candidates}
    movable = bool(candidates) and bool(IS_MOVABLE[state.classes[candidates[0]]])
    kinds = sorted({int(state.classes[i]) for i in candidates})
    if len(kinds) > 1:  # an ambiguous word: where an instance of each class is in reach
        groups = [[i for i in candidates if state.classes[i] == k] for k in kinds]
        both = path_to_each_class(state, groups)
        if both is not None:
            path, chosen = both
            state.preferred = tuple(chosen + _containers(state, chosen))
            return path
    if not candidates or (movable and not _any_within(state, candidates, classes | near)):
        candidates = _candidates(state, classes, classes)
        companions = _contents_in_reach(state, candidates)
    found = path_to_instances(state, candidates, companions)
    if found is None:
        return shortest_path(state, classes)
    path, chosen = found
    picked = [chosen] + ([companions[chosen]] if chosen in companions else [])
    state.preferred = tuple(picked + _containers(state, picked))
    return path


def _candidates(state: State, class_ids: set[int], near_classes: set[int]) -> list[int]:
    """Instances of ``class_ids`` the next interaction may act on: not carried, preferring
    those not yet moved by the agent and (for movables) those in or on a ``near_classes``,
    else those not inside a closed container."""
    _, carried = state.masks()
    wanted = np.isin(state.classes, sorted(class_ids)) & state.active
    found = [i for i in np.flatnonzero(wanted) if not carried[i]]
    if found and state.held >= 0 and not IS_MOVABLE[state.classes[found[0]]]:
        # a put: where the agent already placed one of the same class (a second object joins
        # the first)
        same = int(state.classes[state.held])
        placed = {int(state.parent[i]) for i in np.flatnonzero(
            (state.classes == same) & state.moved & state.active) if i != state.held}  # fmt: skip
        found = [i for i in found if i in placed] or found
    if found and IS_MOVABLE[state.classes[found[0]]]:
        fresh = [i for i in found if not state.moved[i]]
        found = fresh or found
        inside = [i for i in found if _within(state, int(i), near_classes)]
        hidden, _ = state.masks()
        # in a place the instruction names; else in sight rather than shut away
        found = inside or [i for i in found if not hidden[i]] or found
    return [int(i) for i in found]


def _any_within(state: State, objects: list[int], classes: set[int]) -> bool:
    return any(_within(state, index, classes) for index in objects)


def _contents_in_reach(state: State, receptacles: list[int]) -> dict[int, int]:
    """A movable object on or in each receptacle that has one (to be in reach together)."""
    found: dict[int, int] = {}
    for index in np.flatnonzero(state.active & np.isin(state.parent, receptacles)):
        if IS_MOVABLE[state.classes[index]]:
            found.setdefault(int(state.parent[index]), int(index))
    return found


def _containers(state: State, objects: list[int]) -> list[int]:
    """The receptacles around ``objects`` (innermost first): the ones to open."""
    found = []
    for index in objects:
        parent = int(state.parent[index])
        while parent >= 0:
            found.append(parent)
            parent = int(state.parent[parent])
    return found


def _within(state: State, index: int, classes: set[int]) -> bool:
    parent = int(state.parent[index])
    while parent >= 0:
        if int(state.classes[parent]) in classes:
            return True
        parent = int(state.parent[parent])
    return False
