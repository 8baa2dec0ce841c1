"""Leaf completion order (Before/After/And), merging of same-step leaves, leaf groups as text."""

from __future__ import annotations

import pytest
from minigrid.core.world_object import Ball
from minigrid.envs.babyai.core.roomgrid_level import RoomGridLevel
from minigrid.envs.babyai.core.verifier import (
    AfterInstr,
    AndInstr,
    BeforeInstr,
    GoToInstr,
    Instr,
    ObjDesc,
)

from slhsp.envs.babyai.mission import (
    format_groups,
    group_completions,
    leaf_texts,
    mission_leaves,
    parse_groups,
    record_completions,
    subtask_spec,
)

LEFT, RIGHT = 0, 1


class _TwoBalls(RoomGridLevel):
    """One room, agent at (3, 3) facing east, red ball north of it, blue ball south of it."""

    def __init__(self, mission: Instr) -> None:
        self._mission = mission
        super().__init__(room_size=7, num_rows=1, num_cols=1, max_steps=50)

    def gen_mission(self) -> None:
        self.grid.set(3, 2, Ball("red"))
        self.grid.set(3, 4, Ball("blue"))
        self.agent_pos = (3, 3)
        self.agent_dir = 0
        self.instrs = self._mission


def _red() -> GoToInstr:
    return GoToInstr(ObjDesc("ball", "red"))


def _blue() -> GoToInstr:
    return GoToInstr(ObjDesc("ball", "blue"))


def _completions(
    mission: Instr, actions: list[int]
) -> tuple[list[tuple[int, tuple[int, ...]]], str]:
    """Run scripted actions; return (end step, leaves) groups and the mission text."""
    env = _TwoBalls(mission)
    env.reset(seed=0)
    texts = leaf_texts(env)
    assert len(texts) == len(mission_leaves(mission))
    sink: list[int] = []
    steps: dict[int, int] = {}
    record_completions(mission_leaves(mission), sink)
    terminated = False
    for step, action in enumerate(actions):
        _, _, terminated, _, _ = env.step(action)
        for leaf in sink:
            steps.setdefault(leaf, step)
        sink.clear()
    assert terminated, "the scripted actions should achieve the mission"
    return group_completions([steps[i] for i in range(len(texts))]), env.mission


def test_and_is_ordered_by_completion_not_by_text() -> None:
    # right faces the blue ball (step 0), two lefts face the red one (step 2)
    groups, mission = _completions(AndInstr(_red(), _blue()), [RIGHT, LEFT, LEFT])
    assert mission == "go to the red ball and go to the blue ball"
    assert groups == [(0, (1,)), (2, (0,))]


def test_before_ignores_the_second_leaf_until_the_first_is_done() -> None:
    # facing blue at step 0 does not count: "then" only starts after the red ball (step 2)
    groups, mission = _completions(BeforeInstr(_red(), _blue()), [RIGHT, LEFT, LEFT, RIGHT, RIGHT])
    assert mission == "go to the red ball, then go to the blue ball"
    assert groups == [(2, (0,)), (4, (1,))]


def test_after_does_its_second_leaf_first() -> None:
    groups, mission = _completions(AfterInstr(_red(), _blue()), [RIGHT, LEFT, LEFT])
    assert mission == "go to the red ball after you go to the blue ball"
    assert groups == [(0, (1,)), (2, (0,))]


def test_leaves_completed_on_one_step_merge() -> None:
    mission = AndInstr(_red(), GoToInstr(ObjDesc("ball")))
    groups, text = _completions(mission, [LEFT])
    assert text == "go to the red ball and go to a ball"
    assert groups == [(0, (0, 1))]
    spec = subtask_spec(mission_leaves(mission), ["go to the red ball", "go to a ball"], (0, 1))
    assert spec.kind == "goto+goto"
    assert spec.instruction == "go to the red ball and go to a ball"


def test_group_completions_sorts_by_step_and_keeps_text_order_within_a_step() -> None:
    assert group_completions([5, 2, 9]) == [(2, (1,)), (5, (0,)), (9, (2,))]
    assert group_completions([7, 3, 3]) == [(3, (1, 2)), (7, (0,))]
    assert group_completions([4]) == [(4, (0,))]


def test_groups_round_trip_as_text() -> None:
    groups = [(2,), (0, 1), (3,)]
    assert format_groups(groups) == "2;0+1;3"
    assert parse_groups("2;0+1;3", 4) == groups


@pytest.mark.parametrize("text", ["0;0", "0", "a;1", "0;;1", "0;1;2"])
def test_bad_groups_are_rejected(text: str) -> None:
    with pytest.raises(ValueError, match="subtask_leaves"):
        parse_groups(text, 2)
