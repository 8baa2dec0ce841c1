"""Shared BabyAI fixtures: a few bot demonstrations generated once per test session."""

from __future__ import annotations

import pytest

from slhsp.envs.babyai.demos import DemoSet, generate_demos

BOSS = "BabyAI-BossLevel-v0"
SYNTH_SEQ = "BabyAI-SynthSeq-v0"


@pytest.fixture(scope="session")
def boss_demos() -> DemoSet:
    """12 BossLevel demonstrations of dataset seed 0, made in this process."""
    return generate_demos(BOSS, 12, seed=0, workers=1, progress=False)
