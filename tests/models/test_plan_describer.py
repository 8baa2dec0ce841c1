"""The describer that writes the whole plan in its decoder (``describer.history=decoder``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from slhsp.agent.planners import DescriberPlanner
from slhsp.config import ConfigError, DescriberConfig, load_config
from slhsp.data.episode import NO_ARGUMENT, Episode, Subtask
from slhsp.data.text import train_tokenizer
from slhsp.models.describer import Describer
from slhsp.models.plan_describer import PlanDescriber, describer_class
from slhsp.training.stages import describer_examples
from tests.models.test_describer import PLAN, SMALL, fit

DECODER = SMALL.model_copy(update={"history": "decoder"})
GOALS = ("heat an apple", "cool a mug")
PLANS = (PLAN, ["go to the fridge", "cool a mug"])


def _describer(config: DescriberConfig = DECODER) -> PlanDescriber:
    torch.manual_seed(0)
    tokenizer = train_tokenizer([*PLAN, *GOALS, "go to the fridge"] * 5, 200)
    describer = describer_class(config.history).build(config, tokenizer)
    assert isinstance(describer, PlanDescriber)
    return describer


def _trained() -> PlanDescriber:
    describer = _describer()
    inputs = [describer.input_ids(g) for g in GOALS]
    fit(
        describer,
        inputs,
        [describer.plan_target_ids(g, p) for g, p in zip(GOALS, PLANS, strict=True)],
        150,
    )
    return describer.eval()


def test_the_target_is_the_whole_plan_then_its_end_and_the_input_the_goal() -> None:
    describer = _describer()
    target = describer.plan_target_ids(GOALS[0], PLAN)
    rows = [describer.target_ids(t) for t in PLAN]
    assert target == [*rows[0], *rows[1], *rows[2], describer.end_id, describer.eos_id]
    assert describer.input_ids(GOALS[0], PLAN) == describer.tokenizer(GOALS[0])["input_ids"]
    assert describer.prefix_ids(GOALS[0], PLAN[:2]) == [*rows[0], *rows[1]]


def test_long_plans_keep_the_latest_instructions_and_lose_the_end_beyond_the_limit() -> None:
    describer = _describer(DECODER.model_copy(update={"max_input_tokens": 16}))
    one = describer.target_ids(PLAN[2])
    assert describer.prefix_ids(GOALS[0], PLAN * 3)[-len(one) :] == one
    assert len(describer.prefix_ids(GOALS[0], PLAN * 3)) <= 16
    target = describer.plan_target_ids(GOALS[0], PLAN * 3)
    assert len(target) <= 16 and describer.end_id not in target


def test_trained_describer_continues_each_plan_so_far_in_batches_of_mixed_lengths() -> None:
    describer = _trained()
    goals = [GOALS[0]] * 4 + [GOALS[1]] * 3
    previous = [PLAN[:j] for j in range(4)] + [PLANS[1][:j] for j in range(3)]
    expected = [*PLAN, None, *PLANS[1], None]
    assert describer.next_instructions(goals, previous) == expected  # one call, all lengths
    one_by_one = [
        describer.next_instructions([g], [p])[0] for g, p in zip(goals, previous, strict=True)
    ]
    assert one_by_one == expected


def test_a_text_to_avoid_gives_another_candidate_after_the_same_plan() -> None:
    describer = _trained()
    other = describer.next_instructions([GOALS[0]] * 2, [PLAN[:1]] * 2, avoid=[PLAN[1], PLAN[2]])
    assert other[0] != PLAN[1] and other[1] == PLAN[1]


def test_whole_plans_are_the_trained_plans_with_any_beam_and_after_any_prefix() -> None:
    describer = _trained()
    for beams in (1, 3):
        assert describer.whole_plans(list(GOALS), [[], []], beams) == [
            [*PLAN, None],
            [*PLANS[1], None],
        ]
    rest = describer.whole_plans([GOALS[0], GOALS[1]], [PLAN[:2], PLANS[1][:1]], 2)
    assert rest == [[PLAN[2], None], [PLANS[1][1], None]]


def test_a_generated_plan_splits_at_its_ends_and_drops_an_unfinished_instruction() -> None:
    describer = _describer()
    go, heat = (describer.target_ids(t)[:-1] for t in PLAN[:2])
    eos, end = describer.eos_id, describer.end_id
    split = describer._split_plan
    assert split([*go, eos, *heat, eos, end, eos], ()) == [PLAN[0], PLAN[1], None]
    assert split([*go, eos, *heat, end], ()) == [PLAN[0], PLAN[1], None]
    assert split([*go, eos, *heat], ()) == [PLAN[0]]
    assert split([end, eos], ()) == [None]


def test_the_planner_writes_whole_plans_with_beams_and_greedy_without() -> None:
    describer = _trained()
    calls: list[str] = []
    original = describer.whole_plans

    def counted(*args: object) -> list[list[str | None]]:
        calls.append("whole")
        return original(*args)  # type: ignore[arg-type]

    describer.whole_plans = counted  # type: ignore[method-assign]
    greedy = DescriberPlanner(describer, 10).plan_ahead(list(GOALS), [[], []])
    assert calls == []
    searched = DescriberPlanner(describer, 10, plan_beams=3).plan_ahead(list(GOALS), [[], []])
    assert calls == ["whole"]
    assert greedy == searched == [[*PLAN, None], [*PLANS[1], None]]


def test_beams_over_whole_plans_are_refused_where_nothing_writes_them() -> None:
    paper = Describer.build(SMALL, _describer().tokenizer)
    with pytest.raises(ValueError, match="writes whole plans"):
        DescriberPlanner(paper, 10, plan_beams=4)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="plan_beams"):
        load_config("paper", ["agent.plan_beams=4"])
    assert load_config("cpu", ["agent.plan_beams=4"]).agent.plan_beams == 4


def test_one_training_example_per_plan() -> None:
    describer = _describer()
    episodes = [
        Episode(
            env="alfred",
            episode_id=f"e{i}",
            trajectory_id=f"e{i}",
            goal=goal,
            observations=np.zeros((len(plan), 1), dtype=np.int64),
            actions=np.zeros(len(plan), dtype=np.int64),
            action_args=np.full(len(plan), NO_ARGUMENT, dtype=np.int64),
            subtasks=tuple(Subtask(j, j, "x", instruction=t) for j, t in enumerate(plan)),
        )
        for i, (goal, plan) in enumerate(zip(GOALS, PLANS, strict=True))
    ]
    examples = describer_examples(describer, episodes)
    assert [e.inputs for e in examples] == [tuple(describer.input_ids(g)) for g in GOALS]
    assert examples[1].target == tuple(describer.plan_target_ids(GOALS[1], PLANS[1]))
    paper = Describer.build(SMALL, describer.tokenizer)
    assert len(describer_examples(paper, episodes)) == sum(len(p) + 1 for p in PLANS)


def test_spec_round_trip_and_what_it_cannot_be(tmp_path: Path) -> None:
    from slhsp.training.run import describer_from_spec

    describer = _describer()
    describer.save_spec(tmp_path / "spec")
    assert isinstance(describer_from_spec(tmp_path / "spec", DECODER), PlanDescriber)
    assert type(describer_from_spec(tmp_path / "spec", SMALL)) is Describer
    with pytest.raises(ValueError, match="history=input for a grounded"):
        DescriberConfig(history="decoder", grounded=True)
    DescriberConfig(history="decoder", kind="retrieval")  # no T5: a preset's choice it ignores
