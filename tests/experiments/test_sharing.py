"""Sharing stages between sibling runs: only on equal inputs, and equal to training anew."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from safetensors.torch import load_file

from slhsp.config import Config, load_config
from slhsp.experiments.sharing import share_stages
from slhsp.training.reuse import donor_stages, stage_key
from slhsp.training.run import Spaces
from slhsp.training.stages import run_stages
from slhsp.training.synthetic import SPACE, SPEC, synthetic_episodes

TRAIN = synthetic_episodes(24, seed=0)
VALID = {"valid": synthetic_episodes(6, seed=1)}
SPACES = Spaces(SPEC, SPACE)
SHAREABLE = ("separator", "segment", "skills")  # the stages that read no instruction


def config_for(ann: int, *extra: str) -> Config:
    return load_config("tiny", ["data.seg_percent=50", f"data.ann_percent={ann}", *extra])


def train(config: Config, folder: Path, stages: tuple[str, ...] = SHAREABLE) -> None:
    run_stages(config, folder, stages, train=TRAIN, valid=VALID, spaces=SPACES, log=lambda _: None)


def weights(folder: Path, stage: str) -> dict:
    return load_file(str(folder / stage / "model.safetensors"))


def test_stage_keys_ignore_ann_but_not_what_a_stage_reads() -> None:
    for stage in SHAREABLE:
        assert stage_key(config_for(10), stage) == stage_key(config_for(100), stage)
        assert stage_key(config_for(10), stage) != stage_key(config_for(10, "seed=1"), stage)
    assert stage_key(config_for(10), "separator") == stage_key(
        config_for(10, "skills.epochs=3"), "separator"
    )
    assert stage_key(config_for(10), "skills") != stage_key(
        config_for(10, "skills.epochs=3"), "skills"
    )
    for stage in ("prior", "describer"):  # they read the ann subset's instructions
        assert stage_key(config_for(10), stage) != stage_key(config_for(100), stage)
    assert stage_key(config_for(10), "describer") == stage_key(
        config_for(10, "prior.lr=0.1"), "describer"
    )
    # the baselines' separator is SLHSP's; seq2seq2seq's describer too, the pseudo-label one not
    baseline = {m: config_for(10, f"method={m}") for m in ("seq2seq2seq", "pseudo_label")}
    assert stage_key(baseline["pseudo_label"], "separator") == stage_key(
        config_for(10), "separator"
    )
    assert stage_key(baseline["seq2seq2seq"], "describer") == stage_key(config_for(10), "describer")
    assert stage_key(baseline["pseudo_label"], "describer") != stage_key(
        config_for(10), "describer"
    )


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """runs/a (ann 10) and runs/b (ann 100), each trained anew up to the skills."""
    root = tmp_path_factory.mktemp("sharing") / "runs"
    train(config_for(10), root / "a")
    train(config_for(100), root / "b")
    return root


def test_a_copied_stage_equals_one_trained_anew(runs: Path, tmp_path: Path) -> None:
    target = runs / "c"
    copied = share_stages(config_for(100), target, SHAREABLE, runs, lambda _: None)
    assert copied == SHAREABLE
    for stage in ("separator", "skills"):
        mine, fresh = weights(target, stage), weights(runs / "b", stage)
        assert mine.keys() == fresh.keys()
        assert all((mine[k] == fresh[k]).all() for k in mine), stage
    assert json.loads((target / "segments.json").read_text()) == json.loads(
        (runs / "b" / "segments.json").read_text()
    )
    metrics = json.loads((target / "metrics.json").read_text())
    assert set(metrics) == set(SHAREABLE) and "copied_from" in metrics["skills"]
    train(config_for(100), target, ("prior",))  # the run goes on from the copied stages
    assert "prior" in json.loads((target / "metrics.json").read_text())
    (target / "metrics.json").unlink()


def test_nothing_is_taken_on_other_inputs_or_into_a_started_run(runs: Path, tmp_path: Path) -> None:
    other = config_for(10, "seed=1")
    assert donor_stages(other, SHAREABLE, runs / "a") == ()
    assert share_stages(other, tmp_path / "x", SHAREABLE, runs, lambda _: None) == ()
    assert donor_stages(config_for(10, "skills.epochs=3"), SHAREABLE, runs / "a") == (
        "separator", "segment",
    )  # fmt: skip
    started = tmp_path / "started"
    started.mkdir()
    (started / "metrics.json").write_text("{}")
    assert share_stages(config_for(10), started, SHAREABLE, runs, lambda _: None) == ()
    assert donor_stages(config_for(10), ("separator",), runs / "a") == ("separator",)
