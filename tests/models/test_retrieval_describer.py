"""The retrieval describer: the next instruction of the nearest annotated plans that agree with
the plan so far, with the goal's objects as placeholders (ALFRED's lexicon)."""

from __future__ import annotations

from pathlib import Path

import pytest

from slhsp.config import DescriberConfig
from slhsp.envs.alfred.lexicon import LEXICON
from slhsp.models.retrieval_describer import RetrievalDescriber, RetrievalError
from slhsp.training.checkpoint import load_weights, save_weights

PLANS = [
    ("Put a heated apple in the fridge.", ["pick up the apple", "heat the apple",
                                           "put the apple in the fridge"]),
    ("Put a heated mug in the cabinet.", ["pick up the mug", "heat the mug",
                                          "put the mug in the cabinet"]),
    ("Put a chilled apple in the bin.", ["pick up the apple", "cool the apple",
                                         "put the apple in the garbage can"]),
    ("Put a clean mug in the cabinet.", ["pick up the mug", "clean the mug",
                                         "put the mug in the cabinet"]),
]  # fmt: skip


def _plan(describer: RetrievalDescriber, goal: str) -> list[str]:
    plan: list[str] = []
    for _ in range(8):
        (text,) = describer.next_instructions([goal], [plan])
        if text is None:
            return plan
        plan.append(text)
    raise AssertionError(f"no end of plan: {plan}")


def _describer(neighbours: int = 1, delexicalize: bool = True) -> RetrievalDescriber:
    describer = RetrievalDescriber(PLANS, neighbours, delexicalize)
    describer.lexicon = LEXICON
    describer.names_objects = True
    return describer


def test_a_goal_gets_the_plan_of_the_nearest_goal_with_its_own_objects() -> None:
    describer = _describer()
    # never seen with an egg or a bin: the heated goal's plan, filled with the goal's objects
    assert _plan(describer, "Put a heated egg in the trash can.") == [
        "pick up the egg", "heat the egg", "put the egg in the garbage can",
    ]  # fmt: skip
    assert _plan(describer, "Put a chilled tomato in the fridge.")[1] == "cool the tomato"
    # without placeholders the words of the plans stay as they were written
    plain = _describer(delexicalize=False)
    assert _plan(plain, "Put a heated egg in the trash can.")[0] in ("pick up the apple",
                                                                      "pick up the mug")


def test_the_nearest_plans_that_agree_with_the_plan_so_far_vote() -> None:
    describer = _describer(neighbours=3)
    # a plan forced elsewhere: only the plans that begin so continue it
    done = ["pick up the apple", "clean the apple"]
    assert describer.next_instructions(["Put a heated apple in the fridge."], [done]) == [
        "put the apple in the fridge"
    ]
    # none begins so: what follows its last instruction in the nearest plans that have it
    strange = ["turn on the lamp", "heat the apple"]
    (after,) = describer.next_instructions(["Put a heated apple in the fridge."], [strange])
    assert after == "put the apple in the fridge"
    # nothing to follow: the end of the plan
    assert describer.next_instructions(["Heat an apple."], [["turn on the lamp"]]) == [None]


def test_a_text_to_avoid_is_never_written() -> None:
    describer = _describer(neighbours=4)
    goal = "Put a heated apple in the fridge."
    first = describer.next_instructions([goal], [["pick up the apple"]])[0]
    other = describer.next_instructions([goal], [["pick up the apple"]], avoid=[first])[0]
    assert first == "heat the apple" and other not in (first, None)
    # the one nearest neighbour that agrees writes it: the nearest that goes on otherwise does
    nearest = _describer(neighbours=1)
    (instead,) = nearest.next_instructions([goal], [["pick up the apple"]], avoid=[first])
    assert instead not in (first, None)


def test_a_plan_whose_objects_the_goal_does_not_name_is_not_used() -> None:
    describer = RetrievalDescriber(
        [("Put the apple in the fridge.", ["pick up the apple", "put the apple in the fridge"])],
        1, True,
    )  # fmt: skip
    describer.lexicon = LEXICON
    # the only plan names two objects; this goal names one: nothing can be filled in
    assert describer.next_instructions(["Pick up the apple."], [[]]) == [None]


def test_weights_round_trip_through_the_spec(tmp_path: Path) -> None:
    describer = _describer()
    describer.save_spec(tmp_path / "spec")
    save_weights(describer, tmp_path / "model.safetensors")
    config = DescriberConfig(kind="retrieval", neighbours=1, delexicalize=True)
    again = RetrievalDescriber.from_spec(tmp_path / "spec", config)
    load_weights(again, tmp_path / "model.safetensors")
    assert again.plans() == [(goal, list(steps)) for goal, steps in PLANS]
    again.lexicon, again.names_objects = LEXICON, True
    goal = "Put a heated egg in the trash can."
    assert _plan(again, goal) == _plan(describer, goal)


def test_bad_inputs_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(RetrievalError, match="at least one"):
        RetrievalDescriber([], 1, False)
    with pytest.raises(RetrievalError, match="neighbours"):
        RetrievalDescriber(PLANS, 0, False)
    with pytest.raises(FileNotFoundError, match="retrieval"):
        RetrievalDescriber.from_spec(tmp_path, DescriberConfig(kind="retrieval"))
    (tmp_path / "retrieval.json").write_text("{}")
    with pytest.raises(RetrievalError, match="not a retrieval describer spec"):
        RetrievalDescriber.from_spec(tmp_path, DescriberConfig(kind="retrieval"))
    with pytest.raises(ValueError, match="grounded=false"):
        DescriberConfig(kind="retrieval", grounded=True)


def test_with_affordances_a_plan_its_objects_cannot_do_takes_no_part() -> None:
    # the nearest goal's plan, filled with this goal's objects, picks up the cabinet
    plans = [
        ("Take the mug out of the cabinet.", ["pick up the cabinet", "put the cabinet in the mug"]),
        ("Take the mug from the cabinet.", ["pick up the mug", "put the mug in the cabinet"]),
    ]  # fmt: skip
    goal = "Take the mug out of the cabinet."
    for affordances, first in ((False, "pick up the cabinet"), (True, "pick up the mug")):
        describer = RetrievalDescriber(plans, 1, False, affordances=affordances)
        describer.lexicon = LEXICON
        assert describer.next_instructions([goal], [[]]) == [first]
    # when no agreeing plan is plausible, the implausible ones vote as before
    only = RetrievalDescriber(plans[:1], 1, False, affordances=True)
    only.lexicon = LEXICON
    assert only.next_instructions([goal], [[]]) == ["pick up the cabinet"]


def test_affordances_are_built_from_the_config_and_only_for_retrieval() -> None:
    config = DescriberConfig(kind="retrieval", affordances=True)
    assert RetrievalDescriber.build(config, PLANS).affordances
    with pytest.raises(ValueError, match=r"describer\.affordances is read by the retrieval"):
        DescriberConfig(kind="t5", affordances=True)
