"""`slhsp train` from the command line: one process per run folder."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from slhsp.cli import app
from slhsp.training.lock import run_lock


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
