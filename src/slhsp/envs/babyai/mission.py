"""A BabyAI mission's leaf instructions: texts, completion steps, subtask groups, fresh checks.

A mission is a tree of ``Before``/``After``/``And`` nodes over leaf instructions (GoTo, Pickup,
Open, PutNext). Leaves are numbered in the order they appear in the mission text (pre-order:
``a`` before ``b``, also for ``After``, whose text reads "a after you b").

Subtasks are the leaves in the order the bot completes them. A leaf is complete at the step at
which the mission's own verifier first sees it succeed (so ``Before``/``After``/``And``
semantics decide, not a re-check of the leaf alone). Two leaves that complete on the same step
are merged into one subtask (Episode subtasks must be non-empty and contiguous): its kinds and
texts are joined ("goto+pickup", "go to the red ball and pick up the red ball") and its check
holds once every one of its leaves has succeeded.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

from minigrid.envs.babyai.core.verifier import (
    ActionInstr,
    AfterInstr,
    AndInstr,
    BeforeInstr,
    GoToInstr,
    Instr,
    OpenInstr,
    PickupInstr,
    PutNextInstr,
    SeqInstr,
)
from minigrid.minigrid_env import MiniGridEnv

LEAF_KINDS: dict[type, str] = {
    GoToInstr: "goto",
    PickupInstr: "pickup",
    OpenInstr: "open",
    PutNextInstr: "putnext",
}
_DESCRIPTIONS = ("desc", "desc_move", "desc_fixed")


def mission_leaves(instr: Instr) -> list[ActionInstr]:
    """The leaf instructions of ``instr`` in the order of the mission text."""
    if isinstance(instr, SeqInstr):
        return mission_leaves(instr.instr_a) + mission_leaves(instr.instr_b)
    if isinstance(instr, ActionInstr):
        return [instr]
    raise TypeError(f"unknown BabyAI instruction {type(instr).__name__}")


def leaf_kind(leaf: ActionInstr) -> str:
    """``"goto"``, ``"pickup"``, ``"open"`` or ``"putnext"``."""
    for cls, kind in LEAF_KINDS.items():
        if isinstance(leaf, cls):
            return kind
    raise TypeError(f"unknown BabyAI leaf instruction {type(leaf).__name__}")


def leaf_texts(env: MiniGridEnv) -> list[str]:
    """Each leaf's text, computed at mission build time (call right after reset, before a step).

    ``surface`` describes objects relative to the agent's current pose, so it is only right
    (and only safe) while the agent stands where the mission was built. The texts are checked
    to compose back into the mission string.
    """
    instr = env.instrs
    texts = [leaf.surface(env) for leaf in mission_leaves(instr)]
    composed = _compose(instr, iter(texts))
    if composed != env.mission:
        raise RuntimeError(f"leaf texts compose to {composed!r}, mission is {env.mission!r}")
    return texts


def _compose(instr: Instr, texts: Iterator[str]) -> str:
    if isinstance(instr, BeforeInstr):
        return f"{_compose(instr.instr_a, texts)}, then {_compose(instr.instr_b, texts)}"
    if isinstance(instr, AfterInstr):
        return f"{_compose(instr.instr_a, texts)} after you {_compose(instr.instr_b, texts)}"
    if isinstance(instr, AndInstr):
        return f"{_compose(instr.instr_a, texts)} and {_compose(instr.instr_b, texts)}"
    return next(texts)


def record_completions(leaves: Sequence[ActionInstr], sink: list[int]) -> None:
    """Make every leaf append its index to ``sink`` whenever the mission sees it succeed.

    The wrapper sits on each leaf's ``verify``, which only the mission verifier calls, so it
    reports exactly what the mission's Before/After/And logic accepts.
    """
    for index, leaf in enumerate(leaves):
        leaf.verify = _recording(leaf.verify, index, sink)  # type: ignore[method-assign]


def _recording(verify: Callable[[int], str], index: int, sink: list[int]) -> Callable[[int], str]:
    def recorded(action: int) -> str:
        status = verify(action)
        if status == "success":
            sink.append(index)
        return status

    return recorded


def group_completions(completion_steps: Sequence[int]) -> list[tuple[int, tuple[int, ...]]]:
    """(end step, leaf indices) per subtask: leaves by completion step, same-step leaves merged.

    ``completion_steps[i]`` is the step at which leaf ``i`` completed. Subtasks come in order of
    their end step; the leaves of a merged subtask keep mission-text order.
    """
    by_step: dict[int, list[int]] = {}
    for leaf, step in enumerate(completion_steps):
        by_step.setdefault(step, []).append(leaf)
    return [(step, tuple(by_step[step])) for step in sorted(by_step)]


def format_groups(groups: Sequence[Sequence[int]]) -> str:
    """Leaf groups as text for ``Episode.info``: ``[[2], [0, 1]]`` -> ``"2;0+1"``."""
    return ";".join("+".join(str(leaf) for leaf in group) for group in groups)


def parse_groups(text: str, num_leaves: int) -> list[tuple[int, ...]]:
    """Inverse of ``format_groups``; every leaf must appear exactly once."""
    try:
        groups = [tuple(int(leaf) for leaf in part.split("+")) for part in text.split(";")]
    except ValueError as error:
        raise ValueError(f"malformed subtask_leaves {text!r}") from error
    if sorted(leaf for group in groups for leaf in group) != list(range(num_leaves)):
        raise ValueError(f"subtask_leaves {text!r} does not cover the {num_leaves} leaves once")
    return groups


@dataclass(frozen=True)
class SubtaskSpec:
    """Kind and instruction of one subtask made of one or more (merged) leaves."""

    kind: str
    instruction: str


def subtask_spec(
    leaves: Sequence[ActionInstr], texts: Sequence[str], group: Sequence[int]
) -> SubtaskSpec:
    """The merged kind ("goto+pickup") and text ("... and ...") of a group of leaves."""
    return SubtaskSpec(
        kind="+".join(leaf_kind(leaves[i]) for i in group),
        instruction=" and ".join(texts[i] for i in group),
    )


class LeafCheck:
    """Checks one leaf from the current state onward, independent of the mission's verifier.

    It copies the leaf with the object sets the mission resolved at build time (``reset_verifier``
    would re-resolve "on your left" against the agent's current pose) and the object positions
    the mission's verifier tracks now, and forgets what was carried before.
    """

    def __init__(self, leaf: ActionInstr, env: MiniGridEnv) -> None:
        check = copy.copy(leaf)
        vars(check).pop("verify", None)  # drop a recording wrapper, if any
        for name in _DESCRIPTIONS:
            if hasattr(leaf, name):
                desc = copy.copy(getattr(leaf, name))
                desc.obj_set = list(desc.obj_set)
                desc.obj_poss = list(desc.obj_poss)
                setattr(check, name, desc)
        check.env = env
        check.lastStepMatch = False
        if hasattr(check, "preCarrying"):
            check.preCarrying = env.carrying
        self._check = check
        self.done = False
        self.failed = False

    def after_step(self, action: int) -> bool:
        """Verify the action just executed; True once the leaf has succeeded since creation.

        A strict leaf (BabyAI's debug levels) that reports failure stays failed.
        """
        if action == self._check.env.actions.drop:
            self._check.update_objs_poss()
        if not (self.done or self.failed):
            status = self._check.verify(action)
            self.done = status == "success"
            self.failed = status == "failure"
        return self.done
