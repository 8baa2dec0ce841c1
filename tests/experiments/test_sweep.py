"""The sweep's control flow: what it trains and evaluates, with training and evaluation faked."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pytest

from slhsp.experiments import sweep
from slhsp.experiments.registry import EvalSpec, RunSpec
from slhsp.experiments.setup import Setup

TRAINED = RunSpec("slhsp", 10, 10, 0)
UNTRAINED = RunSpec("slhsp", 10, 10, 1)


def two_runs(env: str, seeds: Sequence[int]) -> list[EvalSpec]:
    return [EvalSpec(TRAINED, "valid", "offline"), EvalSpec(UNTRAINED, "valid", "offline")]


@pytest.fixture
def faked(monkeypatch: pytest.MonkeyPatch) -> dict[str, list[str]]:
    """Seed 0's run is trained, seed 1's is not; records what would be trained / evaluated."""
    done: dict[str, list[str]] = {"trained": [], "evaluated": []}
    monkeypatch.setattr(sweep, "prepare_stores", lambda setup, log: {})
    monkeypatch.setattr(sweep, "missing_stores", lambda setup: [])
    monkeypatch.setattr(
        sweep, "missing_stages",
        lambda run_dir, method, stages: [] if run_dir.name == TRAINED.name else list(stages),
    )  # fmt: skip
    monkeypatch.setattr(
        sweep, "_train",
        lambda setup, run, stages, prefix, log, activity: done["trained"].append(run.name),
    )  # fmt: skip
    monkeypatch.setattr(sweep, "evaluation_done", lambda setup, evaluation: False)
    monkeypatch.setattr(
        sweep, "run_evaluation",
        lambda setup, evaluation, log: done["evaluated"].append(evaluation.run.name),
    )  # fmt: skip
    return done


def experiment() -> sweep.Experiment:
    return sweep.Experiment("toy", "two runs", two_runs, lambda setup, folder, log: [])


def test_a_sweep_trains_what_is_missing_then_evaluates(
    faked: dict[str, list[str]], tmp_path: Path
) -> None:
    setup = Setup(env="babyai", preset="tiny", seeds=2, out=tmp_path, workers=1)
    sweep.run_experiment(experiment(), setup, print)
    assert faked["trained"] == [TRAINED.name, UNTRAINED.name]
    assert faked["evaluated"] == [TRAINED.name, UNTRAINED.name]


def test_no_train_evaluates_only_trained_runs(faked: dict[str, list[str]], tmp_path: Path) -> None:
    setup = Setup(env="babyai", preset="tiny", seeds=2, out=tmp_path, workers=1)
    lines: list[str] = []
    sweep.run_experiment(experiment(), setup, lines.append, train=False)
    assert faked["evaluated"] == [TRAINED.name]
    assert faked["trained"] == [TRAINED.name]  # _train only reuses it: nothing missing
    assert any("not trained" in line and UNTRAINED.name in line for line in lines)


def test_report_only_does_nothing_but_write(faked: dict[str, list[str]], tmp_path: Path) -> None:
    setup = Setup(env="babyai", preset="tiny", seeds=2, out=tmp_path, workers=1)
    sweep.run_experiment(experiment(), setup, print, report_only=True)
    assert faked == {"trained": [], "evaluated": []}


def test_a_run_locked_by_another_sweep_is_skipped(
    faked: dict[str, list[str]], tmp_path: Path
) -> None:
    from slhsp.training.lock import run_lock

    setup = Setup(env="babyai", preset="tiny", seeds=2, out=tmp_path, workers=1)
    lines: list[str] = []
    with run_lock(setup.run_dir(UNTRAINED)):  # as another sweep training seed 1 would
        activity = sweep.run_experiment(experiment(), setup, lines.append)
    assert faked["trained"] == [TRAINED.name]
    assert faked["evaluated"] == [TRAINED.name]
    assert activity.busy == [UNTRAINED.name]
    assert any("in use by pid" in line and UNTRAINED.name in line for line in lines)


def test_a_reused_run_made_with_other_settings_is_named(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from slhsp.config import save_config

    setup = Setup(env="babyai", preset="tiny", seeds=1, out=tmp_path, workers=1)
    run_dir = setup.run_dir(TRAINED)
    run_dir.mkdir(parents=True)
    changed = setup.config(TRAINED).model_copy(deep=True)
    changed.skills.beta = 0.5
    save_config(changed, run_dir / "config.yaml")
    monkeypatch.setattr(sweep, "missing_stages", lambda run_dir, method, stages: [])
    lines: list[str] = []
    sweep._train(setup, TRAINED, ("skills",), "[run 1/1]", lines.append, sweep.Activity())
    assert any("reused" in line for line in lines)
    assert any("warning" in line and "skills.beta: 0.5 -> 0.01" in line for line in lines)
    save_config(setup.config(TRAINED), run_dir / "config.yaml")
    lines.clear()
    sweep._train(setup, TRAINED, ("skills",), "[run 1/1]", lines.append, sweep.Activity())
    assert not any("warning" in line for line in lines)
