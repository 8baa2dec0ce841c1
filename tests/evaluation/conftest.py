"""Fixtures of the evaluation tests: the tiny BabyAI run (built once for this folder)."""

from __future__ import annotations

from pathlib import Path

import pytest

from slhsp.data.episode import Episode
from slhsp.data.store import load_episodes
from tests.training import fixtures

babyai_stores = fixtures.babyai_stores
babyai_run = fixtures.babyai_run


@pytest.fixture(scope="session")
def babyai_valid(babyai_stores: tuple[Path, Path]) -> list[Episode]:
    """The BossLevel validation episodes the tiny run names as its ``valid`` split."""
    return load_episodes(babyai_stores[1])
