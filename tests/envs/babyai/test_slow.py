"""200 BossLevel demonstrations on every core: full bot success, invariants, exact replays."""

from __future__ import annotations

import pytest

from slhsp.envs.babyai.demos import generate_demos
from slhsp.envs.babyai.env import BabyAIEnv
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
