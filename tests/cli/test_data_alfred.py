"""`slhsp data alfred` writes an episode store (toy data root)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from slhsp.cli import app
from slhsp.data.store import load_episodes
from tests.envs.alfred.conftest import write_toy_root

runner = CliRunner()


def test_builds_a_store(tmp_path: Path) -> None:
    root = write_toy_root(tmp_path / "alfred", {"trial_T9_bad": "{"})
    out = tmp_path / "train.npz"
    args = ["data", "alfred", "--split", "train", "--out", str(out), "--alfred-root", str(root),
            "--workers", "1"]  # fmt: skip
    failed = runner.invoke(app, args)
    assert failed.exit_code == 2 and "trial_T9_bad" in failed.output and not out.exists()
    result = runner.invoke(app, [*args, "--skip-bad", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["episodes"] == 2 and summary["trials"] == 1 and summary["skipped"] == 1
    assert summary["annotations_unaligned"] == 1
    episodes = load_episodes(out)
    assert len(episodes) == 2 and episodes[0].env == "alfred"


@pytest.mark.parametrize(
    "flag, suffix", [("--renavigate", "+scene"), ("--perturb-arrivals", "+perturbed")]
)
def test_a_renavigation_flag_writes_its_store(flag: str, suffix: str, tmp_path: Path) -> None:
    root = write_toy_root(tmp_path / "alfred")
    out = tmp_path / "renavigated.npz"
    args = ["data", "alfred", "--split", "train", "--out", str(out), "--alfred-root", str(root),
            "--workers", "1", flag, "--json"]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["episodes"] == 2 and summary["renavigation_failed"] == 0
    episodes = load_episodes(out)
    assert all(e.info["source_trajectory"] + suffix == e.trajectory_id for e in episodes)
    refused = runner.invoke(app, [*args, "--features", str(tmp_path)])
    assert refused.exit_code == 2 and "--renavigate and --perturb-arrivals have no frames" in (
        refused.output
    )
    both = runner.invoke(app, [*args, "--renavigate", "--perturb-arrivals"])
    assert both.exit_code == 2 and "exclude each other" in both.output
