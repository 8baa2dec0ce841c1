"""`slhsp experiment`: what its end-of-command summary tells the user."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from slhsp.cli import app
from slhsp.experiments import sweep


def test_the_summary_names_the_runs_another_process_was_using(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    def faked(experiment: Any, setup: Any, log: Any, **kwargs: Any) -> sweep.Activity:
        return sweep.Activity(busy=["slhsp-seg10-ann10-s1"])

    monkeypatch.setattr(sweep, "run_experiment", faked)
    arguments = ["experiment", "table4", "--env", "babyai", "--preset", "tiny", "--seeds", "2"]
    result = CliRunner().invoke(app, [*arguments, "--out", str(tmp_path), "--no-progress"])
    assert result.exit_code == 0, result.output
    assert "skipped 1 run(s) that another process was using" in result.output
    assert "slhsp-seg10-ann10-s1" in result.output


def test_the_summary_is_quiet_about_busy_runs_when_there_were_none(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setattr(sweep, "run_experiment", lambda *args, **kwargs: sweep.Activity())
    arguments = ["experiment", "table4", "--env", "babyai", "--preset", "tiny"]
    result = CliRunner().invoke(app, [*arguments, "--out", str(tmp_path), "--no-progress"])
    assert result.exit_code == 0, result.output
    assert "another process" not in result.output
