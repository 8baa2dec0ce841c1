"""The library speaks through logging: silent unless the application listens."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest

from slhsp import log
from tests.training import fixtures


def test_library_messages_go_to_the_slhsp_logger(
    caplog: pytest.LogCaptureFixture,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(log.LOGGER, "handlers", [])  # as in a library user's process (the
    # command's own handler, attached by earlier CLI calls in this test session, taken off)
    with caplog.at_level(logging.INFO, logger="slhsp"):
        log.info("stages separator done in 1 s")
    assert [r.getMessage() for r in caplog.records] == ["stages separator done in 1 s"]
    assert caplog.records[0].name == "slhsp"
    assert capsys.readouterr().err == ""  # no print of its own


def test_the_long_running_functions_log_through_it_by_default() -> None:
    import inspect

    from slhsp.baselines.stages import train_baseline
    from slhsp.training.stages import prepare_run, run_stages

    for function in (run_stages, prepare_run, train_baseline):
        assert inspect.signature(function).parameters["log"].default is log.info


def test_the_command_sets_the_level_quiet_default_verbose(tmp_path) -> None:
    from typer.testing import CliRunner

    from slhsp.cli import app
    from slhsp.data.store import save_episodes
    from tests.data.factories import make_episode

    store = save_episodes(tmp_path / "s.npz", [make_episode(0)])
    runner = CliRunner()
    levels = {}
    for flags in ([], ["-q"], ["-v"]):
        result = runner.invoke(app, [*flags, "data", "summary", str(store)])
        assert result.exit_code == 0, result.output
        levels[" ".join(flags)] = logging.getLogger("slhsp").level
    assert levels == {"": logging.INFO, "-q": logging.WARNING, "-v": logging.DEBUG}
    assert "exclude each other" in runner.invoke(app, ["-q", "-v", "data", "summary",
                                                       str(store)]).output  # fmt: skip
    handlers = [h for h in logging.getLogger("slhsp").handlers if type(h).__name__ == "_Stderr"]
    assert len(handlers) == 1  # one handler, however often the command ran


babyai_stores = fixtures.babyai_stores


def test_quiet_leaves_only_the_result_on_the_command_line(
    babyai_stores: tuple[Path, Path], tmp_path: Path
) -> None:
    from typer.testing import CliRunner

    from slhsp.cli import app

    train, valid = babyai_stores
    command = ["train", "--config", "tiny", "--out", str(tmp_path / "run"), f"data.train={train}",
               f"data.valid.valid={valid}", "trainer.num_threads=1",
               "trainer.progress=false"]  # fmt: skip
    quiet = CliRunner().invoke(app, ["-q", *command])
    assert quiet.exit_code == 0, quiet.output
    assert quiet.stderr == ""  # the stages' lines are info: -q shows warnings and errors only
    assert json.loads(quiet.stdout)["skills"]  # the metrics, on stdout
    again = CliRunner().invoke(app, command)  # the default level shows them (finished stages)
    assert again.exit_code == 0 and "done in" in again.stderr
