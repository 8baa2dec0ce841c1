"""Session-wide baseline run folders, built once and shared by every baseline test.

``synthetic_baselines``: each baseline trained on synthetic episodes (no environment), enough
for its policy to fit them. ``babyai_baselines``: each baseline trained with the tiny preset on
the BabyAI BossLevel demonstrations of ``tests/training/fixtures.babyai_stores``.
``stop_run``: seq2seq on synthetic episodes whose action space also has a Stop action.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from slhsp.baselines.methods import STAGES as BASELINE_STAGES
from slhsp.training.run import Spaces
from slhsp.training.synthetic import SPACE, SPEC
from tests.baselines.helpers import (
    STOP_SPACE,
    SYNTHETIC_OVERRIDES,
    SYNTHETIC_TRAIN,
    SYNTHETIC_VALID,
    baseline_config,
    train_quietly,
)
from tests.training import fixtures

babyai_stores = fixtures.babyai_stores


@pytest.fixture(scope="session")
def synthetic_baselines(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A run folder per baseline, trained on 48 synthetic episodes."""
    root = tmp_path_factory.mktemp("synthetic-baselines")
    data = {
        "train": SYNTHETIC_TRAIN,
        "valid": {"valid": SYNTHETIC_VALID},
        "spaces": Spaces(SPEC, SPACE),
    }
    return {
        method: train_quietly(baseline_config(method, SYNTHETIC_OVERRIDES), root / method, **data)
        for method in BASELINE_STAGES
    }


@pytest.fixture(scope="session")
def babyai_baselines(
    babyai_stores: tuple[Path, Path], tmp_path_factory: pytest.TempPathFactory
) -> dict[str, Path]:
    """A run folder per baseline, trained with the tiny preset on BabyAI demonstrations."""
    train, valid = babyai_stores
    root = tmp_path_factory.mktemp("babyai-baselines")
    overrides = [f"data.train={train}", f"data.valid={{valid: {valid}}}"]
    return {
        method: train_quietly(baseline_config(method, overrides), root / method)
        for method in BASELINE_STAGES
    }


@pytest.fixture(scope="session")
def stop_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """seq2seq on synthetic episodes in an action space with a Stop action (never taken)."""
    out = tmp_path_factory.mktemp("stop-run") / "run"
    data = {
        "train": SYNTHETIC_TRAIN,
        "valid": {"valid": SYNTHETIC_VALID},
        "spaces": Spaces(SPEC, STOP_SPACE),
    }
    return train_quietly(baseline_config("seq2seq", SYNTHETIC_OVERRIDES), out, **data)
