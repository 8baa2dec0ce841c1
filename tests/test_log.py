"""The library speaks through logging: silent unless the application listens."""

from __future__ import annotations

import logging

import pytest

from slhsp import log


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
