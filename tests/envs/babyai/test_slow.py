"""200 BossLevel demonstrations on every core: full bot success, invariants, exact replays."""

from __future__ import annotations

import time

import pytest

from slhsp.envs.babyai.demos import DEMO_SECONDS, generate_demos
from slhsp.envs.babyai.env import BabyAIEnv
from slhsp.envs.babyai.levels import level_ids
from tests.envs.babyai.conftest import BOSS
from tests.envs.babyai.test_demos import assert_demo_invariants
from tests.envs.babyai.test_env import assert_expert_replays


@pytest.mark.slow
def test_200_bosslevel_demos() -> None:
    demos = generate_demos(BOSS, 200, seed=0, progress=False)
    assert demos.failures == [] and demos.success_rate == 1.0
    assert len(demos.episodes) == 200
    assert_demo_invariants(demos)
    assert_expert_replays(BabyAIEnv(), demos.episodes)


@pytest.mark.slow
@pytest.mark.parametrize("level", level_ids())
def test_every_known_level_generates_without_hanging(level: str) -> None:
    started = time.perf_counter()
    demos = generate_demos(level, 3, seed=0, workers=1, progress=False)
    assert len(demos.episodes) + len(demos.failures) == 3
    assert time.perf_counter() - started < 3 * (DEMO_SECONDS + 10)
    assert demos.episodes, [f.reason for f in demos.failures]  # else: list it in UNSOLVED
    assert_demo_invariants(demos)


def test_a_bot_that_never_returns_is_stopped_and_counted(monkeypatch: pytest.MonkeyPatch) -> None:
    from minigrid.utils.baby_ai_bot import BabyAIBot

    def forever(self: BabyAIBot) -> int:
        while True:
            pass

    monkeypatch.setattr(BabyAIBot, "replan", forever)
    demos = generate_demos(BOSS, 1, seed=0, workers=1, progress=False, seconds=0.5)
    assert demos.episodes == [] and "time limit" in demos.failures[0].reason
