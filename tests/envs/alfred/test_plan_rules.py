"""ALFRED's object affordances over plans in templates (``describer.affordances``)."""

from __future__ import annotations

import pytest

from slhsp.envs.alfred.plan_rules import plausible_plan

POSSIBLE = [
    ["Go to the counter", "Pick up the apple", "Go to the microwave", "Heat the apple",
     "Go to the fridge", "Put the apple in the fridge"],
    ["pick up the butter knife", "slice the tomato", "put the butter knife in the sink",
     "pick up the tomato slice", "put the tomato slice in the plate"],
    ["pick up the alarm clock", "turn on the desk lamp"],
    ["walk over to the table and grab the watch", "put the watch in the safe"],  # own words
    ["pick up the thingamajig", "put the thingamajig in the box"],  # an unknown object
]  # fmt: skip
IMPOSSIBLE = [
    ["pick up the counter"],  # not movable
    ["pick up the box", "put the box in the key chain"],  # not a receptacle
    ["pick up the mug", "pick up the apple"],  # the hand is full
    ["pick up the mug", "put the apple in the sink"],  # not what is in hand
    ["pick up the apple", "slice the apple"],  # no knife in hand
    ["pick up the knife", "slice the mug"],  # not sliceable
    ["turn on the bowl"],  # does not switch on
    ["pick up the mug", "cool the apple"],  # cools what is in hand
]


@pytest.mark.parametrize("plan", POSSIBLE)
def test_plans_the_affordances_allow_pass(plan: list[str]) -> None:
    assert plausible_plan(plan)


@pytest.mark.parametrize("plan", IMPOSSIBLE)
def test_plans_the_affordances_rule_out_fail(plan: list[str]) -> None:
    assert not plausible_plan(plan)
