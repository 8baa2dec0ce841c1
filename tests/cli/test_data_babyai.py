"""`slhsp data babyai`: output, files, errors."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from slhsp.cli import app
from slhsp.data.store import load_episodes

runner = CliRunner()


def test_data_babyai_writes_a_store_and_prints_a_summary(tmp_path: Path) -> None:
    out = tmp_path / "boss.npz"
    args = ["data", "babyai", "--level", "BossLevel", "--episodes", "3", "--seed", "0"]
    result = runner.invoke(app, [*args, "--out", str(out), "--workers", "1", "--no-progress"])
    assert result.exit_code == 0, result.output
    assert "bot success: 3/3 (100.0%)" in result.output
    assert "subtasks per episode:" in result.output
    assert len(load_episodes(out)) == 3
    assert (tmp_path / "boss.report.json").is_file()


def test_data_babyai_rejects_an_unknown_level(tmp_path: Path) -> None:
    out = tmp_path / "x.npz"
    result = runner.invoke(
        app, ["data", "babyai", "--level", "Nope", "--episodes", "1", "--out", str(out)]
    )
    assert result.exit_code == 2
    assert "unknown BabyAI level 'Nope'" in result.output and "BossLevel" in result.output
    assert not out.exists()
