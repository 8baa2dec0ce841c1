"""`slhsp demo` end to end, scaled down: data, four runs, offline and online figures, files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from slhsp.cli import app
from slhsp.envs.babyai.spec import BabyAIData
from slhsp.experiments import demo
from slhsp.experiments.setup import Setup

SMALL = BabyAIData(level="MiniBossLevel", train_episodes=20, valid_episodes=6)


def small_setup(out: Path, workers: int | None = None, progress: bool = True) -> Setup:
    """The demo's setup with the tiny preset and a few demonstrations."""
    return Setup(
        env="babyai", preset="tiny", seeds=1, out=out, workers=1, data_dir=out / "data",
        data_settings=SMALL.settings(), progress=False, root_dir=out,
    )  # fmt: skip


@pytest.fixture(scope="module")
def demo_output(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("demo")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(demo, "demo_setup", small_setup)
        result = CliRunner().invoke(app, ["demo", "--out", str(out), "--no-progress"])
    assert result.exit_code == 0, result.output
    return out, result.output


def test_the_demo_prints_a_filled_comparison_table(demo_output: tuple[Path, str]) -> None:
    out, output = demo_output
    assert "| SLHSP (10 %) |" in output and "| pseudo-label (10 %) |" in output
    for needle in ("bot success:", "mean length:", "subtasks per episode:"):
        assert needle in output  # the dataset summary of each generated store
    with (out / "demo.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [r["model"] for r in rows] == [
        "SLHSP (10 %)", "SLHSP (100 %)", "pseudo-label (10 %)",
        "SLHSP (10 %), retrieval describer",
    ]  # fmt: skip
    for row in rows:
        for column in ("v_exact", "v_subtask", "v_task", "PLW"):
            assert 0 <= float(row[column]) <= 100, (row["model"], column)


def test_the_demo_writes_its_plots_and_reuses_its_work(demo_output: tuple[Path, str]) -> None:
    out, _ = demo_output
    for name in ("demo-exact.png", "demo-online.png", "demo-tsne.png"):
        assert (out / name).stat().st_size > 1000
    assert len(list(out.glob("curves-*.png"))) == 4
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(demo, "demo_setup", small_setup)
        again = CliRunner().invoke(app, ["demo", "--out", str(out), "--no-progress"])
    assert again.exit_code == 0, again.output
    assert "0 stage(s) trained, 0 evaluation(s) computed" in again.output


def test_the_retrieval_row_keeps_the_10_percent_low_level(demo_output: tuple[Path, str]) -> None:
    out, output = demo_output
    plain, variant = (
        out / "runs" / "slhsp-seg10-ann10-s0",
        out / "runs" / "slhsp-seg10-ann10-s0-retrieval",
    )
    metrics = json.loads((variant / "metrics.json").read_text())
    for stage in ("separator", "segment", "skills", "prior"):
        assert metrics[stage]["copied_from"] == str(plain), stage
        assert (variant / stage).exists() or stage == "segment"
    assert "copied_from" not in metrics["describer"]
    assert json.loads((variant / "describer_spec" / "retrieval.json").read_text())["kind"] == (
        "retrieval"
    )
    assert "taken from slhsp-seg10-ann10-s0" in output
