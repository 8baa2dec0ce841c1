"""Invariants under random actions: a hypothesis property test and a small fuzz run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from slhsp.envs.alfred.actions import PICKUP
from slhsp.envs.alfred.env import AlfredEnv
from slhsp.envs.alfred.fuzz import Fuzzer, FuzzReport, check_invariants, fuzz, moved_inside
from slhsp.envs.alfred.objects import CLASS_ID, NUM_CLASSES
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.view import VOCAB_SIZES
from tests.envs.alfred.conftest import TOY_TASK, TOY_TRIAL, write_toy_root

TOY = TrialRef("train", TOY_TASK, TOY_TRIAL)
# classes of the toy scene, so that random interactions often act on something
TOY_CLASSES = [CLASS_ID[n] for n in ("Apple", "Mug", "Knife", "Bowl", "Tomato", "Potato",
               "PotatoSliced", "CounterTop", "Microwave", "Fridge", "SinkBasin", "Faucet",
               "Cabinet")]  # fmt: skip


@pytest.fixture(scope="module")
def toy_module_library(tmp_path_factory: pytest.TempPathFactory) -> SceneLibrary:
    return SceneLibrary(write_toy_root(tmp_path_factory.mktemp("toy")))


def test_invariants_catch_corruption(toy_library: SceneLibrary) -> None:
    env = AlfredEnv(toy_library)
    env.reset_trial(TOY)
    state = env.state
    assert check_invariants(state) == []
    bad = state.copy()
    bad.parent[state.index_of["Mug|+00.25|+00.95|+00.95"]] = state.index_of[
        "Knife|-00.25|+00.95|+00.90"
    ]
    bad.changed()
    assert any("not a receptacle" in p for p in check_invariants(bad))
    bad = state.copy()
    bowl = state.index_of["Bowl|-00.30|+00.95|+00.70"]
    bad.parent[bowl] = bowl  # inside itself
    assert any("bad receptacle index" in p for p in check_invariants(bad))
    bad = state.copy()
    bad.held = state.index_of["Mug|+00.25|+00.95|+00.95"]
    bad.changed()
    assert any("is also in" in p for p in check_invariants(bad))
    moved = state.copy()
    moved.positions[state.index_of["Tomato|-00.30|+01.00|+00.72"]] += 0.1
    assert moved_inside(state, moved)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.lists(
        st.tuples(
            st.integers(min_value=-1, max_value=14),
            st.one_of(st.sampled_from(TOY_CLASSES), st.integers(-3, NUM_CLASSES + 3)),
        ),
        max_size=80,
    )
)
def test_random_action_sequences_keep_the_invariants(
    toy_module_library: SceneLibrary, actions: list[tuple[int, int]]
) -> None:
    env = AlfredEnv(toy_module_library, max_failures=10_000)
    env.reset_trial(TOY)
    before = env.state.copy()
    for action, argument in actions:
        result = env.step(action, argument)  # never raises
        assert result.observation.shape == (32, 14)
        assert (result.observation < np.array(VOCAB_SIZES)).all()
        assert check_invariants(env.state) == []
        assert moved_inside(before, env.state) == []
        before = env.state.copy()


def test_small_fuzz_run(toy_library: SceneLibrary) -> None:
    env = AlfredEnv(toy_library, max_failures=100)
    report = FuzzReport()
    Fuzzer(env, seed=1).run(TOY, 3000, report)
    assert report.steps == 3000 and not report.violations and not report.exceptions
    assert report.success_counts.get("PickupObject", 0) > 10
    assert report.success_counts.get("PutObject", 0) > 5


@pytest.mark.alfred
def test_fuzz_across_real_floor_plans(alfred_root: Path) -> None:
    report = fuzz(alfred_root, steps=6000, floor_plans=4, trials_per_floor_plan=1, progress=False)
    assert report.steps == 6000 and report.violations == [] and report.exceptions == []


@pytest.mark.slow
@pytest.mark.alfred
def test_fuzz_one_million_steps_on_every_floor_plan(alfred_root: Path) -> None:
    report = fuzz(alfred_root, steps=1_000_000, progress=False)
    assert report.floor_plans == 112 and report.violations == [] and report.exceptions == []


def test_pickup_argument_out_of_range_is_a_failure(toy_library: SceneLibrary) -> None:
    env = AlfredEnv(toy_library)
    env.reset_trial(TOY)
    for argument in (-5, NUM_CLASSES, 10**9):
        result = env.step(PICKUP, argument)
        assert not result.success and "needs an object class" in result.reason
    assert env.step(np.int64(3), np.int64(-1)).success  # numpy integers are fine (LookUp)
