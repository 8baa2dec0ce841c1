"""Session-wide run folders for the stage and agent tests (built once, reused).

``babyai_run``: `slhsp data babyai` writes a few BossLevel demonstrations, `slhsp train
--config tiny` runs every stage on them. ``synthetic_run``: every stage on synthetic episodes
(no environment), trained enough for the agent to follow plans.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner

from slhsp.cli import app
from slhsp.config import load_config
from slhsp.training.run import Spaces
from slhsp.training.stages import run_stages
from slhsp.training.synthetic import SPACE, SPEC, synthetic_episodes

BABYAI_TRAIN, BABYAI_VALID = 16, 6


@pytest.fixture(scope="session")
def babyai_stores(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Train and valid stores of BossLevel bot demonstrations."""
    folder = tmp_path_factory.mktemp("babyai-data")
    runner = CliRunner()
    stores = []
    for name, count, seed in (("train", BABYAI_TRAIN, 0), ("valid", BABYAI_VALID, 1)):
        store = folder / f"{name}.npz"
        result = runner.invoke(
            app,
            ["data", "babyai", "--level", "BossLevel", "--episodes", str(count),
             "--seed", str(seed), "--out", str(store), "--no-progress"],
        )  # fmt: skip
        assert result.exit_code == 0, result.output
        stores.append(store)
    return stores[0], stores[1]


@dataclass(frozen=True)
class TrainedRun:
    """A run folder and the seconds `slhsp train` took to fill it."""

    folder: Path
    seconds: float


@pytest.fixture(scope="session")
def babyai_run(
    babyai_stores: tuple[Path, Path], tmp_path_factory: pytest.TempPathFactory
) -> TrainedRun:
    """A run folder with every stage trained by `slhsp train --config tiny` on BabyAI."""
    train, valid = babyai_stores
    out = tmp_path_factory.mktemp("babyai-run") / "run"
    started = time.perf_counter()
    result = CliRunner().invoke(
        app,
        ["train", "--config", "tiny", "--out", str(out), f"data.train={train}",
         f"data.valid={{valid: {valid}}}"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    return TrainedRun(out, time.perf_counter() - started)


SYNTHETIC_OVERRIDES = [
    "data.seg_percent=100",
    "data.ann_percent=100",
    "separator.epochs=12",
    "skills.epochs=20",
    "prior.epochs=12",
    "describer.epochs=25",
    "describer.lr=0.005",
    "describer.lr_final=0.005",
]


@pytest.fixture(scope="session")
def synthetic_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run folder with every stage trained on 48 synthetic episodes."""
    out = tmp_path_factory.mktemp("synthetic-run") / "run"
    config = load_config("tiny", SYNTHETIC_OVERRIDES)
    run_stages(
        config, out, train=synthetic_episodes(48, seed=0),
        valid={"valid": synthetic_episodes(12, seed=1)}, spaces=Spaces(SPEC, SPACE),
    )  # fmt: skip
    return out


def renavigated_copies(episodes: list, keep: int) -> list:
    """Stand-ins for renavigated trajectories: the first ``keep`` steps of each subtask."""
    from dataclasses import replace

    from slhsp.data.episode import Subtask

    copies = []
    for episode in episodes:
        rows: list[int] = []
        subtasks = []
        for s in episode.subtasks:
            steps = list(range(s.start, s.end + 1))[-keep:]
            subtasks.append(
                Subtask(len(rows), len(rows) + len(steps) - 1, s.kind, s.instruction, s.template)
            )
            rows += steps
        copies.append(
            replace(
                episode,
                episode_id=episode.episode_id + "+scene",
                trajectory_id=episode.trajectory_id + "+scene",
                observations=episode.observations[rows],
                actions=episode.actions[rows],
                action_args=episode.action_args[rows],
                subtasks=tuple(subtasks),
                info={**episode.info, "source_trajectory": episode.trajectory_id},
            )
        )
    return copies
