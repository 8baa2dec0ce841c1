"""`slhsp sim ...` on the toy data root (bad input included)."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from slhsp.cli import app
from tests.envs.alfred.conftest import toy_trial_json, write_toy_root

runner = CliRunner()


def test_replay_json_and_table(tmp_path: Path) -> None:
    root = write_toy_root(tmp_path / "alfred")
    result = runner.invoke(
        app, ["sim", "replay", "--split", "train", "--alfred-root", str(root), "--json"]
    )
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    for key in ("split", "trials", "action_success", "goal_success", "subgoal_success"):
        assert key in summary
    assert summary["goal_success"] == 1.0 and summary["subgoal_success"]["HeatObject"] == 1.0
    table = runner.invoke(app, ["sim", "replay", "--split", "train", "--alfred-root", str(root)])
    assert (
        table.exit_code == 0
        and "goal_success" in table.stdout
        and "0 trial(s) missed" in table.stdout
    )


def test_bad_trials_fail_clearly_or_are_skipped(tmp_path: Path) -> None:
    broken = json.dumps(toy_trial_json())
    missing = toy_trial_json()
    del missing["scene"]["object_poses"]
    unknown = toy_trial_json()
    unknown["scene"]["object_poses"][0]["objectName"] = "Griffin_1"
    root = write_toy_root(
        tmp_path / "alfred",
        {"trial_T1_truncated": broken[: len(broken) // 2], "trial_T2_missing": json.dumps(missing),
         "trial_T3_unknown": json.dumps(unknown)},
    )  # fmt: skip
    args = ["sim", "replay", "--split", "train", "--alfred-root", str(root)]
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    assert "traj_data.json" in result.output and "error:" in result.output
    result = runner.invoke(app, [*args, "--skip-bad", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["trials"] == 1 and summary["skipped"] == 3
    errors = " ".join(s["error"] for s in summary["skipped_trials"])
    assert "not valid JSON" in errors
    assert "scene.object_poses: missing field" in errors
    assert "unknown object type 'Griffin'" in errors


def test_render_and_missing_root(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    root = write_toy_root(tmp_path / "alfred")
    out = tmp_path / "map.png"
    result = runner.invoke(app, ["sim", "render", "--split", "train", "--trial",
                                 "trial_T20990101_000000_000001", "--out", str(out),
                                 "--alfred-root", str(root)])  # fmt: skip
    assert result.exit_code == 0, result.output and out.stat().st_size > 10_000
    monkeypatch.delenv("SLHSP_ALFRED", raising=False)
    result = runner.invoke(app, ["sim", "replay", "--split", "train"])
    assert result.exit_code == 2 and "SLHSP_ALFRED" in result.output
    result = runner.invoke(
        app, ["sim", "replay", "--split", "tests_seen", "--alfred-root", str(root)]
    )
    assert result.exit_code == 2 and "no expert plans" in result.output
