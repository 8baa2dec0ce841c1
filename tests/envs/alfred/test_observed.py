"""The symbolic ALFRED observation read: in words (a grounded describer's summary), and the
classes it shows (what an interaction may act on)."""

from __future__ import annotations

import numpy as np
import torch

from slhsp.envs.alfred.actions import MOVE_AHEAD, PICKUP, ROTATE_LEFT, execute
from slhsp.envs.alfred.objects import CLASS_ID, CLASSES, NUM_CLASSES, human_name
from slhsp.envs.alfred.observed import read_observation, seen_arguments
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.spec import ALFRED, ALFRED_FEATURES
from tests.envs.alfred.test_view import start


def test_seen_objects_held_object_and_failed_actions_in_words(toy_library: SceneLibrary) -> None:
    env = start(toy_library)
    execute(env.state, MOVE_AHEAD)
    seen = read_observation(env.observation())
    counter = human_name("CounterTop")
    assert f"{human_name('Apple')} on {counter}" in seen.objects and counter not in seen.objects
    assert seen.holding is None and not seen.failed
    assert env.step(PICKUP, CLASS_ID["Apple"]).success
    held = read_observation(env.observation())
    assert held.holding == human_name("Apple") and not held.failed
    failed = read_observation(env.step(PICKUP, CLASS_ID["Mug"]).observation)
    assert failed.failed and failed.holding == human_name("Apple")
    execute(env.state, ROTATE_LEFT)
    assert all(" on " in w for w in read_observation(env.observation()).objects)


def test_only_the_symbolic_env_reads_observations_in_words() -> None:
    assert ALFRED.read_observation is read_observation
    assert ALFRED_FEATURES.read_observation is None


def test_the_classes_an_observation_shows_are_its_object_rows_not_the_held_object() -> None:
    observation = np.zeros((2, 32, 14), dtype=np.uint8)
    observation[0, 0, 0] = CLASS_ID["Mug"] + 1  # held: not something to point at
    observation[0, 1, 0] = CLASS_ID["FloorLamp"] + 1
    observation[0, 2, 0] = CLASS_ID["Apple"] + 1
    seen = seen_arguments(torch.as_tensor(observation.astype(np.int64)))
    assert seen.shape == (2, NUM_CLASSES)
    assert {CLASSES[i] for i in np.flatnonzero(seen[0].numpy())} == {"FloorLamp", "Apple"}
    assert not seen[1].any()
    assert ALFRED.seen_arguments is seen_arguments and ALFRED_FEATURES.seen_arguments is None


def test_the_agent_reads_alfreds_argument_rules_as_configured() -> None:
    from types import SimpleNamespace

    from slhsp.agent.parts import argument_rules
    from slhsp.config import AgentConfig
    from slhsp.envs.alfred.actions import AFFORDANCES

    models = SimpleNamespace(
        config=SimpleNamespace(data=SimpleNamespace(env="alfred")),
        spaces=SimpleNamespace(observation=ALFRED.observation),
    )
    rules = argument_rules(models, AgentConfig())  # type: ignore[arg-type]
    assert rules.seen is seen_arguments and rules.affordances is None
    rules = argument_rules(models, AgentConfig(arguments_afford=True, arguments_in_view=False))  # type: ignore[arg-type]
    assert rules.seen is None and rules.affordances is not None
    assert np.array_equal(rules.affordances.numpy(), AFFORDANCES)
    # a Pickup among what is seen and movable: the apple, not the lamp the logits prefer
    observation = np.zeros((1, 32, 14), dtype=np.int64)
    observation[0, 1, 0] = CLASS_ID["FloorLamp"] + 1
    observation[0, 2, 0] = CLASS_ID["Apple"] + 1
    scores = torch.zeros(1, NUM_CLASSES)
    scores[0, CLASS_ID["FloorLamp"]] = 5.0
    rules = argument_rules(models, AgentConfig(arguments_afford=True))  # type: ignore[arg-type]
    picked = rules.greedy(scores, torch.as_tensor(observation), torch.tensor([PICKUP]))
    assert CLASSES[int(picked[0])] == "Apple"


def test_an_interaction_names_a_class_its_instruction_names() -> None:
    from types import SimpleNamespace

    from slhsp.agent.parts import argument_rules
    from slhsp.config import AgentConfig
    from slhsp.envs.alfred.actions import PUT
    from slhsp.envs.alfred.mentions import named_class_ids

    assert {CLASSES[i] for i in named_class_ids("Put the apple in the fridge.")} == {
        "Apple", "Fridge",
    }  # fmt: skip
    assert {CLASSES[i] for i in named_class_ids("Turn on the lamp")} == {"DeskLamp", "FloorLamp"}
    assert named_class_ids("Grab the canteen") == ()
    models = SimpleNamespace(
        config=SimpleNamespace(data=SimpleNamespace(env="alfred")),
        spaces=SimpleNamespace(observation=ALFRED.observation),
    )
    config = AgentConfig(arguments_afford=True, arguments_named=True)
    rules = argument_rules(models, config)  # type: ignore[arg-type]
    assert rules.named is named_class_ids
    assert argument_rules(models, AgentConfig()).named is None  # type: ignore[arg-type]
    flat = argument_rules(models, config, steps=False)  # type: ignore[arg-type]
    assert flat.named is None and flat.affordances is not None  # a goal is no step instruction
    observation = np.zeros((3, 32, 14), dtype=np.int64)
    for row in range(3):  # an apple, a tomato and a fridge in view; the logits prefer the tomato
        for k, name in enumerate(("Tomato", "Apple", "Fridge"), 1):
            observation[row, k, 0] = CLASS_ID[name] + 1
    scores = torch.zeros(3, NUM_CLASSES)
    scores[:, CLASS_ID["Tomato"]] = 5.0
    texts = ["Pick up the apple.", "Put the apple in the fridge.", "Pick up the canteen."]
    actions = torch.tensor([PICKUP, PUT, PICKUP])
    picked = rules.greedy(scores, torch.as_tensor(observation), actions, texts)
    # the named movable; the named receptacle; nothing named: the decoder's choice
    assert [CLASSES[int(i)] for i in picked] == ["Apple", "Fridge", "Tomato"]


def test_a_go_to_has_arrived_when_what_the_next_step_acts_on_is_in_reach() -> None:
    from types import SimpleNamespace

    from slhsp.agent.parts import ArrivalRule, arrival_rule
    from slhsp.config import AgentConfig
    from slhsp.envs.alfred.observed import hides_in_reach, shows_in_reach

    observation = np.zeros((32, 14), dtype=np.uint8)
    observation[1, 0], observation[1, 13] = CLASS_ID["Desk"] + 1, 1  # in reach
    observation[2, 0] = CLASS_ID["AlarmClock"] + 1  # seen, out of reach
    go, pick, put = (
        "Go to the desk",
        "Pick up the clock from the desk.",
        "Put the clock on the desk.",
    )
    assert shows_in_reach(observation, go, pick) is False  # the clock, not the desk, is picked
    observation[2, 13] = 1
    assert shows_in_reach(observation, go, pick) is True
    observation[2, 13] = 0
    assert shows_in_reach(observation, go, put) is False  # hands empty: the clock is acted on
    observation[0, 0] = CLASS_ID["AlarmClock"] + 1  # held: the desk it goes on
    assert shows_in_reach(observation, go, put) is True
    assert shows_in_reach(observation, pick, put) is None  # only a Go to arrives
    assert shows_in_reach(observation, go, "") is None  # nothing planned after it
    assert shows_in_reach(observation, go, "Grab the canteen") is None  # nothing it names
    assert not hides_in_reach(observation)
    observation[3, 0] = CLASS_ID["Fridge"] + 1  # a closed fridge, out of reach
    assert not hides_in_reach(observation)
    observation[3, 13] = 1  # in reach: the clock may be inside, unseen
    assert hides_in_reach(observation)
    observation[3, 4] = 1  # open: what is inside is seen
    assert not hides_in_reach(observation)
    models = SimpleNamespace(config=SimpleNamespace(data=SimpleNamespace(env="alfred")))
    assert arrival_rule(models, AgentConfig()) is None  # type: ignore[arg-type]
    for arrival, only in (("in_reach", False), ("in_reach_only", True)):
        rule = arrival_rule(models, AgentConfig(arrival=arrival))  # type: ignore[arg-type]
        assert rule == ArrivalRule(shows_in_reach, only, hides=hides_in_reach)
    rule = arrival_rule(models, AgentConfig(replan_unreached=2))  # type: ignore[arg-type]
    assert rule == ArrivalRule(shows_in_reach, False, False, 2, hides_in_reach)
    assert ALFRED.shows_in_reach is shows_in_reach and ALFRED_FEATURES.shows_in_reach is None


def test_the_movements_an_observation_shows_possible_are_those_that_succeed(
    toy_library: SceneLibrary,
) -> None:
    from slhsp.envs.alfred.actions import LOOK_DOWN, LOOK_UP, ROTATE_RIGHT
    from slhsp.envs.alfred.observed import possible_actions

    env, rng = start(toy_library), np.random.default_rng(0)
    checked = {MOVE_AHEAD: [0, 0], LOOK_UP: [0, 0], LOOK_DOWN: [0, 0]}  # [possible, not]
    for _ in range(300):
        observation = torch.as_tensor(env.observation().astype(np.int64))[None]
        possible = possible_actions(observation)[0]
        action = int(rng.choice([MOVE_AHEAD, LOOK_UP, LOOK_DOWN, ROTATE_LEFT, ROTATE_RIGHT]))
        succeeded = execute(env.state, action) == ""  # no episode limits
        if action in checked:
            assert bool(possible[action]) == succeeded, (action, observation[0, 0])
            checked[action][0 if succeeded else 1] += 1
        assert possible[PICKUP]  # an interaction is never ruled out
    assert all(both > 0 for counts in checked.values() for both in counts)  # both outcomes seen
    assert ALFRED.possible_actions is possible_actions
    assert ALFRED_FEATURES.possible_actions is None


def test_a_movement_the_observation_shows_would_fail_is_not_chosen() -> None:
    from types import SimpleNamespace

    from slhsp.agent.parts import action_rule
    from slhsp.config import AgentConfig
    from slhsp.envs.alfred.actions import ACTIONS, LOOK_DOWN, ROTATE_RIGHT
    from slhsp.envs.alfred.observed import LOWEST_PITCH, possible_actions

    models = SimpleNamespace(config=SimpleNamespace(data=SimpleNamespace(env="alfred")))
    observation = np.zeros((2, 32, 14), dtype=np.int64)
    observation[:, 0, 1] = LOWEST_PITCH  # the camera as low as it goes
    observation[1, 0, 2] = 3  # free floor ahead in row 1 only
    scores = torch.zeros(2, len(ACTIONS))
    scores[:, LOOK_DOWN], scores[:, MOVE_AHEAD], scores[:, ROTATE_RIGHT] = 3.0, 2.0, 1.0
    off = action_rule(models, AgentConfig())  # type: ignore[arg-type]
    assert off.possible is None
    assert off.greedy(scores, torch.as_tensor(observation)).tolist() == [LOOK_DOWN, LOOK_DOWN]
    rule = action_rule(models, AgentConfig(feasible_moves=True))  # type: ignore[arg-type]
    assert rule.possible is possible_actions
    chosen = rule.greedy(scores, torch.as_tensor(observation)).tolist()
    assert chosen == [ROTATE_RIGHT, MOVE_AHEAD]  # walled in: it turns; free floor: it walks
