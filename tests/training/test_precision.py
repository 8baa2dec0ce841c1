"""bfloat16 mixed precision of training steps (``trainer.precision``)."""

from __future__ import annotations

import json

import pytest
import torch

from slhsp.config import TrainerConfig
from slhsp.models.blocks import GaussianHead
from slhsp.training.checkpoint import CheckpointError
from slhsp.training.precision import (
    native_bf16,
    resolve_precision,
    stage_precision,
    training_precision,
)
from tests.training import toy_problem as toy

CPU = torch.device("cpu")


def test_auto_resolves_by_the_devices_bf16_support_and_bad_values_are_errors():
    assert resolve_precision("auto", CPU) == ("bf16" if native_bf16(CPU) else "fp32")
    assert resolve_precision("fp32", CPU) == "fp32"
    assert resolve_precision("bf16", CPU) == "bf16"
    assert not native_bf16(torch.device("meta"))
    with pytest.raises(ValueError, match="fp16"):
        resolve_precision("fp16", CPU)
    with pytest.raises(ValueError, match="precision"):
        TrainerConfig(precision="fp16")


def test_training_precision_autocasts_products_only_for_bf16():
    layer = torch.nn.Linear(3, 2)
    with training_precision("bf16", CPU):
        assert layer(torch.randn(1, 3)).dtype == torch.bfloat16
    with training_precision("fp32", CPU):
        assert layer(torch.randn(1, 3)).dtype == torch.float32


def test_gaussian_head_stays_float32_under_autocast():
    head = GaussianHead(8, 4)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        normal = head(torch.randn(2, 8))
    assert normal.mean.dtype == normal.stddev.dtype == torch.float32


def test_bf16_stage_trains_under_autocast_keeps_float32_weights_and_records_it(tmp_path):
    seen = []

    def loss(model, batch):
        seen.append(model(batch["x"]).dtype)
        return toy.loss_fn(model, batch)

    result, model = toy.run_fit(tmp_path, loss=loss, precision="bf16")
    assert set(seen) == {torch.bfloat16}
    assert all(p.dtype == torch.float32 for p in model.parameters())
    weights = toy.read_weights(result.weights_path)
    assert all(w.dtype == torch.float32 for w in weights.values())
    assert json.loads((tmp_path / "toy" / "done.json").read_text())["precision"] == "bf16"
    fp32_run = tmp_path / "fp32"
    reference, _ = toy.run_fit(fp32_run)
    assert json.loads((fp32_run / "toy" / "done.json").read_text())["precision"] == "fp32"
    # the same data and seed, another arithmetic: close, not equal
    assert result.final_loss != reference.final_loss
    assert result.final_loss == pytest.approx(reference.final_loss, rel=0.2)


def test_checkpoint_of_another_precision_is_refused(tmp_path):
    with pytest.raises(RuntimeError, match="injected"):
        toy.run_fit(tmp_path, loss=toy.crash_at(5))
    with pytest.raises(CheckpointError, match=r"precision: None -> 'bf16'"):
        toy.run_fit(tmp_path, precision="bf16")


def _tiny_run(folder, *overrides: str) -> None:
    from slhsp.config import load_config
    from slhsp.training.run import Spaces
    from slhsp.training.stages import run_stages
    from slhsp.training.synthetic import SPACE, SPEC, synthetic_episodes

    config = load_config("tiny", [*overrides, "data.seg_percent=50", "data.ann_percent=50"])
    run_stages(
        config, folder, train=synthetic_episodes(16, seed=0),
        valid={"valid": synthetic_episodes(4, seed=1)}, spaces=Spaces(SPEC, SPACE),
    )  # fmt: skip


def test_a_stages_own_precision_takes_the_place_of_the_trainers(tmp_path):
    assert stage_precision(None, "auto") == "auto"
    assert stage_precision("fp32", "bf16") == "fp32"
    _tiny_run(tmp_path, "trainer.precision=fp32", "describer.precision=bf16")
    for stage, expected in (("separator", "fp32"), ("skills", "fp32"), ("describer", "bf16")):
        done = json.loads((tmp_path / stage / "done.json").read_text())
        assert done["precision"] == expected, stage
        assert done["optim"]["precision"] == ("bf16" if stage == "describer" else None), stage
    with pytest.raises(ValueError, match="precision"):
        load_config_with("describer.precision=fp16")


def load_config_with(*overrides: str):
    from slhsp.config import load_config

    return load_config("tiny", list(overrides))


def test_every_stage_trains_in_bf16_and_records_it(tmp_path):
    _tiny_run(tmp_path, "trainer.precision=bf16")
    for stage in ("separator", "skills", "prior", "describer"):
        done = json.loads((tmp_path / stage / "done.json").read_text())
        assert done["precision"] == "bf16", stage
        assert done["final_loss"] == done["final_loss"] and done["final_loss"] > 0, stage
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert 0.0 <= metrics["prior"]["valid"]["z_from_prior_plan"]["exact_accuracy"] <= 1.0
