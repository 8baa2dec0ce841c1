"""`slhsp train` from the command line: one process per run folder."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from slhsp.cli import app
from slhsp.training.lock import run_lock
from tests.training import fixtures


def test_a_second_train_on_a_busy_run_folder_says_who_holds_it(tmp_path: Path) -> None:
    run = tmp_path / "run"
    with run_lock(run):  # as another `slhsp train` or a sweep would
        result = CliRunner().invoke(
            app, ["train", "--config", "tiny", "--out", str(run), "data.train=missing.npz"]
        )
    assert result.exit_code == 2
    assert "is in use by pid" in result.output and "run this command again" in result.output
    assert not (run / "metrics.json").exists()


def test_data_commands_check_their_output_before_generating(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("in the way")
    for command in (
        ["data", "babyai", "--level", "BossLevel", "--episodes", "2"],
        ["data", "make", "--env", "babyai", "--split", "train", "level=BossLevel", "episodes=2"],
    ):
        result = CliRunner().invoke(app, [*command, "--out", str(blocker / "x.npz")])
        assert result.exit_code == 2 and "is a file, not a folder" in result.output
        assert "demonstrations" not in result.output  # nothing was generated


babyai_stores = fixtures.babyai_stores


def test_damaged_weights_are_named_and_exactly_those_stages_retrain(
    babyai_stores: tuple[Path, Path], tmp_path: Path
) -> None:
    train, valid = babyai_stores
    run = tmp_path / "run"
    command = ["train", "--config", "tiny", "--out", str(run), f"data.train={train}",
               f"data.valid.valid={valid}", "trainer.num_threads=1"]  # fmt: skip
    assert CliRunner().invoke(app, command).exit_code == 0
    before = {p.parent.name: p.read_bytes() for p in run.glob("*/model.safetensors")}
    weights = run / "skills" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:1000])  # truncated
    result = CliRunner().invoke(
        app, ["evaluate", "--run", str(run), "--split", "valid", "--workers", "1", "--online"]
    )
    assert result.exit_code == 2 and "skills stage's weights are damaged" in result.output
    assert f"slhsp train --config {run / 'config.yaml'} --out {run}" in result.output
    assert "Traceback" not in result.output
    result = CliRunner().invoke(app, ["train", "--config", str(run / "config.yaml"), "--out",
                                      str(run), "trainer.num_threads=1"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "damaged weights: retraining skills, prior, describer" in result.output
    after = {p.parent.name: p.read_bytes() for p in run.glob("*/model.safetensors")}
    assert after["skills"] == before["skills"] and after["separator"] == before["separator"]


def test_stores_are_checked_before_any_training(
    babyai_stores: tuple[Path, Path], tmp_path: Path
) -> None:
    train, _ = babyai_stores
    junk = tmp_path / "junk.npz"
    junk.write_bytes(bytes(range(256)) * 8)
    for valid, message in ((tmp_path / "none.npz", "no such episode store"),
                           (junk, "not a readable episode store")):  # fmt: skip
        run = tmp_path / f"run-{valid.stem}"
        result = CliRunner().invoke(
            app,
            [
                "train",
                "--config",
                "tiny",
                "--out",
                str(run),
                f"data.train={train}",
                f"data.valid.valid={valid}",
            ],
        )
        assert result.exit_code == 2 and message in result.output, result.output
        assert "allow_pickle" not in result.output and not (run / "separator").exists()


def test_a_run_folder_records_absolute_store_paths(
    babyai_stores: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import shutil

    import yaml

    train, valid = babyai_stores
    shutil.copy(train, tmp_path / "train.npz")
    shutil.copy(valid, tmp_path / "valid.npz")
    monkeypatch.chdir(tmp_path)
    command = [
        "train",
        "--config",
        "tiny",
        "--out",
        "run",
        "data.train=train.npz",
        "data.valid.valid=valid.npz",
        "--stage",
        "separator",
        "trainer.num_threads=1",
    ]
    assert CliRunner().invoke(app, command).exit_code == 0
    data = yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())["data"]
    assert data["train"] == str(tmp_path / "train.npz")
    assert data["valid"] == {"valid": str(tmp_path / "valid.npz")}
    monkeypatch.chdir(tmp_path.parent)  # elsewhere: the run still finds its stores
    result = CliRunner().invoke(
        app,
        [
            "evaluate",
            "--run",
            str(tmp_path / "run"),
            "--split",
            "valid",
            "--offline",
            "--instructions",
            "plan",
        ],
    )
    assert "not found" not in result.output  # it got past the stores, to the missing stage
    assert "needs the trained 'skills' network" in result.output
