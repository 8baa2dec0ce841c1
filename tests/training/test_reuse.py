"""Starting a run from another run's finished stages (``slhsp train --reuse-from``): only the
stages whose settings agree are copied, the others train, and settings every stage depends on
must agree."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from slhsp.agent.method import SLHSP
from slhsp.baselines.methods import PSEUDO_LABEL
from slhsp.config import load_config
from slhsp.training.reuse import donor_stages, reuse_stages
from slhsp.training.run import RunError
from tests.training import fixtures
from tests.training.fixtures import SYNTHETIC_OVERRIDES

synthetic_run = fixtures.synthetic_run


def _config(*overrides: str):  # type: ignore[no-untyped-def]
    return load_config("tiny", [*SYNTHETIC_OVERRIDES, *overrides])


def test_a_changed_stage_and_the_stages_built_on_it_are_not_copied(
    synthetic_run: Path, tmp_path: Path
) -> None:
    lines: list[str] = []
    config = _config("skills.beta=0.5")
    reused = reuse_stages(synthetic_run, tmp_path / "beta", config, SLHSP, lines.append)
    assert "skills: trained again (skills.beta: 0.01 -> 0.5)" in lines
    # the prior is trained through the skill encoder; the describer reads only its own section
    assert reused == ["separator", "segment", "describer"]
    out = tmp_path / "beta"
    assert (out / "skills").exists() is False and (out / "prior").exists() is False
    for name in (
        "boundary.json",
        "segments.json",
        "describer_spec",
        "tokenizer.json",
    ):
        assert (out / name).exists(), name
    weights = "separator/model.safetensors"
    assert (out / weights).read_bytes() == (synthetic_run / weights).read_bytes()
    metrics = json.loads((out / "metrics.json").read_text())
    assert sorted(metrics) == ["describer", "segment", "separator"]
    assert not (out / "eval").exists()


def test_nothing_is_copied_again_into_a_run_that_has_the_stage(
    synthetic_run: Path, tmp_path: Path
) -> None:
    config = _config("describer.dropout=0.2")
    assert reuse_stages(synthetic_run, tmp_path / "r", config, SLHSP) == [
        "separator", "segment", "skills", "prior",
    ]  # fmt: skip
    assert reuse_stages(synthetic_run, tmp_path / "r", config, SLHSP) == []


def test_another_ann_fraction_trains_only_the_stages_that_read_instructions(
    synthetic_run: Path, tmp_path: Path
) -> None:
    reused = reuse_stages(synthetic_run, tmp_path / "r", _config("data.ann_percent=50"), SLHSP)
    assert reused == ["separator", "segment", "skills"]
    assert "copied_from" in json.loads((tmp_path / "r" / "metrics.json").read_text())["skills"]


@pytest.mark.parametrize("override", ["seed=3", "data.seg_percent=50", "model.vocab_size=300"])
def test_settings_every_stage_depends_on_must_agree(
    synthetic_run: Path, tmp_path: Path, override: str
) -> None:
    key = override.split("=")[0]
    with pytest.raises(RunError, match=key.replace(".", r"\.")):
        reuse_stages(synthetic_run, tmp_path / "r", _config(override), SLHSP)
    assert not (tmp_path / "r").exists()


def test_only_a_run_folder_of_another_run_can_be_reused(
    synthetic_run: Path, tmp_path: Path
) -> None:
    with pytest.raises(RunError, match="not a run folder"):
        reuse_stages(tmp_path, tmp_path / "r", _config(), SLHSP)
    with pytest.raises(RunError, match="its own stages"):
        reuse_stages(synthetic_run, synthetic_run, _config(), SLHSP)


def test_a_baseline_stage_reads_every_stage_before_it() -> None:
    assert PSEUDO_LABEL.reads["separator"] == ("model", "separator")
    assert PSEUDO_LABEL.reads["describer"] == (
        "method", "data.ann_percent", "data.step_texts", "model", "data.renavigated",
        "separator", "labeler", "policy", "describer",
    )  # fmt: skip
    # the segmentation reads the renavigated trajectories it also segments
    assert PSEUDO_LABEL.reads["segment"] == ("model", "separator", "data.renavigated")


def test_a_method_that_declares_no_reads_takes_no_stages(synthetic_run: Path) -> None:
    silent = replace(SLHSP, reads={})  # e.g. a plugin's method record
    assert donor_stages(_config(), SLHSP.stages, synthetic_run, SLHSP) == SLHSP.stages
    assert donor_stages(_config(), SLHSP.stages, synthetic_run, silent) == ()
