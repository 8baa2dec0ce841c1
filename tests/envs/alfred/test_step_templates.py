"""ALFRED's step templates (``data.step_texts=templates``): every annotated step planned in the
words of a template read from the expert's actions."""

from __future__ import annotations

import numpy as np
import pytest

from slhsp.config import DataConfig, load_config
from slhsp.data.episode import NO_ARGUMENT, Episode, Subtask
from slhsp.envs.alfred.actions import (
    CLOSE_OBJECT,
    MOVE_AHEAD,
    OPEN_OBJECT,
    PICKUP,
    PUT,
    SLICE,
    TOGGLE_ON,
)
from slhsp.envs.alfred.objects import CLASS_ID
from slhsp.envs.alfred.spec import ALFRED
from slhsp.envs.alfred.step_templates import step_templates
from slhsp.training.reuse import stage_key
from slhsp.training.run import RunError, with_step_texts

STEPS = [
    (MOVE_AHEAD, None, 0),
    (PICKUP, "Apple", 1),
    (MOVE_AHEAD, None, 2),
    (OPEN_OBJECT, "Microwave", 3),
    (PUT, "Microwave", 3),
    (CLOSE_OBJECT, "Microwave", 3),
    (TOGGLE_ON, "Microwave", 3),
    (OPEN_OBJECT, "Microwave", 3),
    (PICKUP, "Apple", 3),
    (PUT, "Fridge", 4),
    (SLICE, "Bread", 5),
    (TOGGLE_ON, "DeskLamp", 6),
]
KINDS = ["GotoLocation", "PickupObject", "GotoLocation", "HeatObject", "PutObject",
         "SliceObject", "ToggleObject"]  # fmt: skip


def _episode(annotated: bool = True) -> Episode:
    spans = [[t for t, (_, _, j) in enumerate(STEPS) if j == k] for k in range(len(KINDS))]
    subtasks = tuple(
        Subtask(
            span[0], span[-1], kind,
            f"human words {k}" if annotated else None,
            ("Go to the counter" if k == 0 else "Go to the microwave") if annotated
            and kind == "GotoLocation" else None,
        )
        for k, (span, kind) in enumerate(zip(spans, KINDS, strict=True))
    )  # fmt: skip
    return Episode(
        env="alfred", episode_id="e/0", trajectory_id="e", goal="Put a heated apple in the fridge",
        observations=np.zeros((len(STEPS), 32, 14), dtype=np.uint8),
        actions=np.array([a for a, _, _ in STEPS], dtype=np.int64),
        action_args=np.array(
            [CLASS_ID[o] if o else NO_ARGUMENT for _, o, _ in STEPS], dtype=np.int64
        ),
        subtasks=subtasks,
    )  # fmt: skip


def test_every_annotated_step_gets_the_template_of_the_expert_actions_in_it() -> None:
    planned = [s.plan_text for s in step_templates(_episode()).subtasks]
    assert planned == [
        "Go to the counter",
        "Pick up the apple",
        "Go to the microwave",
        "Heat the apple",
        "Put the apple in the fridge",
        "Slice the bread",
        "Turn on the desk lamp",
    ]
    kept = step_templates(_episode()).subtasks
    assert [s.instruction for s in kept] == [f"human words {k}" for k in range(len(KINDS))]


def test_an_unannotated_episode_gets_no_templates() -> None:
    assert all(s.plan_text is None for s in step_templates(_episode(False)).subtasks)


def test_the_run_setting_chooses_the_texts_and_the_stages_that_read_them() -> None:
    episode = _episode()
    stored = with_step_texts([episode], DataConfig(env="alfred"))
    assert stored[0] is episode
    templated = with_step_texts([episode], DataConfig(env="alfred", step_texts="templates"))
    assert templated[0].subtasks[3].plan_text == "Heat the apple"
    assert ALFRED.step_templates is step_templates
    with pytest.raises(RunError, match="no step templates"):
        with_step_texts([episode], DataConfig(env="babyai", step_texts="templates"))
    paper = load_config("cpu")
    templates = load_config("cpu", ["data.step_texts=templates"])
    for stage, changes in [("skills", False), ("prior", True), ("describer", True)]:
        assert (stage_key(paper, stage) != stage_key(templates, stage)) is changes
