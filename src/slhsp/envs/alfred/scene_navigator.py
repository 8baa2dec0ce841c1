"""The ``scene`` navigator: where the next instruction's object is in reach, from the scene and
the planned instructions only (never the expert's trajectory).

For "Go to the X" followed by a planned instruction, it reads what that instruction acts on
and how (:mod:`slhsp.envs.alfred.mentions`: a pickup, put, slice, switch, heat / cool /
clean), picks the instances it may mean and goes by the shortest path to a pose from which
one of them can be acted on:

- the instances: not carried; a cut whole means its pieces for a pickup; for a put, the
  receptacle where the agent already placed one of the same class; movables not yet moved by
  the agent for a pickup, moved ones for a put into them or a slice (the agent put them
  there); in or on an X, else (a word's other meaning: "pan" for a pot) an instance of an
  alternative class in or on an X, else in or on a place the instruction names, else in sight
  rather than shut away; then those with a landmark the instruction names in reach from some
  pose ("the knife next to the apple");
- where the scene has no X, what the next instruction acts on, read without X;
- the pose: with a word of two meanings ("knife") where an instance of each is in reach, where
  some pose has both; else where a companion is in reach too, where some pose allows: a sink
  basin's faucet, a named landmark, and what the step after may act on at the same place (the
  wholes to cut after a knife is picked up, what lies on a receptacle something is put on, the
  objects beside a lamp switched on).

The chosen objects, the containers to open around them and the object in hand (put down and
taken back by a heat, cool or clean) become ``State.preferred``, so that the interactions that
follow act on them. Without a following instruction, or when it names nothing usable, it goes
to an X with something on or in it in reach.
"""

from __future__ import annotations

import numpy as np

from slhsp.envs.alfred.mentions import PICK, PUT, SLICE, SWITCH, Target, acted_on
from slhsp.envs.alfred.navigator import (
    instance_poses,
    path_to_each_class,
    path_to_instances,
    shortest_path,
)
from slhsp.envs.alfred.objects import (
    CLASS_ID,
    CLASSES,
    IS_MOVABLE,
    IS_SLICEABLE,
    KNIVES,
    SLICED_PARENT,
    SLICES,
)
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
    cut = {SLICED_PARENT[p] for p in present if p in SLICED_PARENT}
    held = CLASSES[int(state.classes[state.held])] if state.held >= 0 else None
    # a Go to whose class the scene lacks names no destination: the next instruction alone
    # says what to have in reach ("Go to the desk lamp" before "Turn on the lamp": the floor
    # lamp)
    destination = name if any(CLASSES[c] in present for c in classes) else None
    target = acted_on(following, present | cut, destination, held) if following else None
    candidates: list[int] = []
    if target is not None:
        near = {CLASS_ID[n] for n in target.near}
        # a whole that is cut already (or a piece of it, where the words say so) means a piece
        pieces = target.pieces or target.kind == PICK
        wanted = {_piece_or_whole(n, present, pieces) for n in target.classes}
        also = [_piece_or_whole(n, present, pieces) for n in target.also]
        candidates = _candidates(state, wanted, classes, near, also, target.kind)
    if target is not None and target.beside and len(candidates) > 1:
        # the instances by the landmarks the words name ("the knife next to the apple")
        candidates = _beside_landmarks(state, candidates, target.beside) or candidates
    kinds = sorted({int(state.classes[i]) for i in candidates})
    if len(kinds) > 1:  # an ambiguous word: where an instance of each class is in reach
        groups = [[i for i in candidates if state.classes[i] == k] for k in kinds]
        both = path_to_each_class(state, groups)
        if both is not None:
            path, chosen = both
            _mark(state, chosen)
            return path
    if candidates:
        assert target is not None
        companions = _companions(state, candidates, target)
    else:
        candidates = _candidates(state, classes, classes, classes, [], PICK)
        companions = _contents_in_reach(state, candidates)
    found = path_to_instances(state, candidates, companions)
    if found is None:
        return shortest_path(state, classes)
    path, chosen, companion = found
    _mark(state, [chosen] + ([companion] if companion is not None else []))
    return path


def _companions(state: State, candidates: list[int], target: Target) -> dict[int, list[int]]:
    """What to have in reach with each candidate where a pose allows: a sink basin's faucet;
    the landmarks the instruction names ("the knife next to the apple"); and what the step
    after may act on at the same place (which a navigator told of one step only cannot know):
    the wholes to cut with a knife picked up, the movables in or on a receptacle to put
    something in or on (a container put down is then filled), the objects beside a lamp to
    switch on."""
    hidden, carried = state.masks()
    free = state.active & ~carried
    movable = free & IS_MOVABLE[state.classes]
    landmarks = np.flatnonzero(free & np.isin(state.classes, [CLASS_ID[n] for n in target.beside]))
    kind = target.kind
    found: dict[int, list[int]] = {}
    for index in candidates:
        cls = CLASSES[int(state.classes[index])]
        others: np.ndarray | list[int] = []
        if index in state.faucet_of:
            others = [state.faucet_of[index]]
        elif kind in (PICK, SLICE) and landmarks.size:
            others = [i for i in landmarks if not _encloses(state, int(i), index)]
        elif kind == PICK and cls in KNIVES:
            others = np.flatnonzero(free & IS_SLICEABLE[state.classes])
        elif kind == PUT and state.held >= 0:
            others = np.flatnonzero(movable & (state.parent == index))
        elif kind == SWITCH:
            others = np.flatnonzero(movable & ~hidden)
        others = [int(i) for i in others if i != index and i != state.held]
        if others:
            found[index] = others
    return found


def _beside_landmarks(state: State, candidates: list[int], beside: frozenset[str]) -> list[int]:
    """The candidates that some pose has in reach together with an object of a ``beside``
    class (not one they are in or on)."""
    _, carried = state.masks()
    wanted = np.isin(state.classes, [CLASS_ID[n] for n in beside]) & state.active & ~carried
    landmarks = [int(i) for i in np.flatnonzero(wanted)]
    reach = {i: instance_poses(state, i) for i in landmarks}
    return [
        index
        for index in candidates
        if any((instance_poses(state, index) & reach[i]).any()
               for i in landmarks if not _encloses(state, i, index))
    ]  # fmt: skip


def _encloses(state: State, outer: int, index: int) -> bool:
    """Whether ``index`` is in or on ``outer`` (at any depth)."""
    parent = int(state.parent[index])
    while parent >= 0:
        if parent == outer:
            return True
        parent = int(state.parent[parent])
    return False


def _mark(state: State, picked: list[int]) -> None:
    """Make ``picked``, the containers to open around them and the object in hand (which the
    step puts down and may take back: a heat, cool or clean) the ones the next interactions
    act on."""
    held = [state.held] if state.held >= 0 else []
    state.preferred = tuple(picked + _containers(state, picked) + held)


def _piece_or_whole(name: str, present: set[str], pieces: bool) -> int:
    """The class id meant by ``name``: its pieces where it has been cut and no whole is left,
    or where ``pieces`` and there are pieces; else the class itself."""
    piece = SLICES[name][0] if name in SLICES else None
    if piece is not None and piece in present and (pieces or name not in present):
        return CLASS_ID[piece]
    return CLASS_ID[name]


def _candidates(
    state: State,
    class_ids: set[int],
    destination: set[int],
    near: set[int],
    also: list[int],
    kind: str,
) -> list[int]:
    """Instances of ``class_ids`` the next interaction (of ``kind``) may act on: not carried;
    for a put, the receptacle where the agent already placed one of the same class; for
    movables those the agent moved (for a put into them or a slice: it put them there) or
    not (for a pickup: not one it placed already), in or on a ``destination`` (else an
    instance of the first of ``also`` that is, unless they are pieces), else in or on a
    ``near``, else not inside a closed container."""
    found = _instances(state, class_ids)
    if not found:
        return found
    if state.held >= 0 and not IS_MOVABLE[state.classes[found[0]]]:
        # a put: where the agent already placed one of the same class (a second object joins
        # the first)
        same = int(state.classes[state.held])
        placed = {int(state.parent[i]) for i in np.flatnonzero(
            (state.classes == same) & state.moved & state.active) if i != state.held}  # fmt: skip
        return [i for i in found if i in placed] or found
    if not IS_MOVABLE[state.classes[found[0]]]:
        return found
    moved = kind in (PUT, SLICE) and state.held >= 0
    found = [i for i in found if bool(state.moved[i]) == moved] or found
    at_destination = [i for i in found if _within(state, i, destination)]
    if at_destination:
        return at_destination
    cut_here = any(CLASSES[int(state.classes[i])] in SLICED_PARENT for i in found)
    for other in [] if cut_here else also:  # not for pieces: the agent cut them to take one
        instead = _instances(state, {other})
        instead = [i for i in instead if not state.moved[i]] or instead
        instead = [i for i in instead if _within(state, i, destination)]
        if instead:
            return instead
    hidden, _ = state.masks()
    # in a place the instruction names; else in sight rather than shut away
    return (
        [i for i in found if _within(state, i, near)]
        or [i for i in found if not hidden[i]]
        or found
    )


def _instances(state: State, class_ids: set[int]) -> list[int]:
    """Active, not carried objects of ``class_ids``."""
    _, carried = state.masks()
    wanted = np.isin(state.classes, sorted(class_ids)) & state.active
    return [int(i) for i in np.flatnonzero(wanted) if not carried[i]]


def _contents_in_reach(state: State, receptacles: list[int]) -> dict[int, list[int]]:
    """The movable objects on or in each receptacle that has some (one to be in reach too)."""
    found: dict[int, list[int]] = {}
    for index in np.flatnonzero(state.active & np.isin(state.parent, receptacles)):
        if IS_MOVABLE[state.classes[index]]:
            found.setdefault(int(state.parent[index]), []).append(int(index))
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
