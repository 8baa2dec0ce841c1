"""The generic trainer: schedule, logs, exact resume after kills and crashes, NaN stop, reruns."""

from __future__ import annotations

import csv
import math
import random
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from slhsp.config import StageConfig
from slhsp.models.dropout import Dropout
from slhsp.training.checkpoint import CheckpointError, load_checkpoint
from slhsp.training.throughput import bare_step_rate, trainer_batches, trainer_overhead
from slhsp.training.trainer import (
    LossOutput,
    NonFiniteLossError,
    learning_rate,
    load_weights,
    read_result,
    stage_done,
    training_mode,
)
from tests.training import toy_problem as toy

REPO = Path(__file__).resolve().parents[2]
TIMING_KEYS = {"units_per_s", "time_s", "steps_per_s", "eval_time_s"}


def read_log(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def without_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in TIMING_KEYS} for row in rows]


def assert_same_run(run_dir: Path, reference_dir: Path) -> None:
    """Bitwise-equal weights, identical log rows and history (timings aside)."""
    weights, expected = (
        toy.read_weights(d / "toy" / "model.safetensors") for d in (run_dir, reference_dir)
    )
    assert weights.keys() == expected.keys()
    for name in expected:
        assert torch.equal(weights[name], expected[name]), name
    assert without_timing(read_log(run_dir / "toy" / "log.csv")) == without_timing(
        read_log(reference_dir / "toy" / "log.csv")
    )
    result, reference = read_result(run_dir, "toy"), read_result(reference_dir, "toy")
    assert without_timing(result.history) == without_timing(reference.history)
    assert (result.steps, result.final_loss) == (reference.steps, reference.final_loss)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted toy run (3 epochs of 10 steps, dropout, bucketing, evaluation)."""
    run_dir = tmp_path_factory.mktemp("reference")
    toy.run_fit(run_dir, evaluate=toy.evaluate)
    return run_dir


def test_learning_rate_is_step_decayed_by_epoch():
    paper = StageConfig(lr=1e-4, lr_final=1e-5, decay_epoch=10, epochs=20)
    assert [learning_rate(paper, e) for e in range(20)] == [1e-4] * 10 + [1e-5] * 10


def test_stage_folder_logs_and_result(reference):
    folder = reference / "toy"
    assert sorted(p.name for p in folder.iterdir()) == [
        "done.json",
        "history.csv",
        "log.csv",
        "model.safetensors",
    ]  # fmt: skip  (the checkpoint is removed once the stage is done; no tb/ when it is off)
    assert stage_done(reference, "toy") and not stage_done(reference, "other")
    result = read_result(reference, "toy")
    assert (result.steps, result.epochs, len(result.history)) == (30, 3, 3)
    assert [row["lr"] for row in result.history] == [3e-3, 1e-3, 1e-3]
    assert result.history[-1]["train_loss"] == result.final_loss
    assert result.history[-1]["train_loss"] < result.history[0]["train_loss"]  # it learns
    assert all(0 < row["eval/mse"] < 5 for row in result.history)
    log = read_log(folder / "log.csv")
    assert [int(r["step"]) for r in log] == [3, 6, 9, 10, 12, 15, 18, 20, 21, 24, 27, 30]
    assert list(log[0]) == [
        "step", "epoch", "loss", "grad_norm", "abs_err", "first_step_err", "lr", "units_per_s",
    ]  # fmt: skip
    assert {r["lr"] for r in log if r["epoch"] == "1"} == {"0.003"}
    assert {r["lr"] for r in log if r["epoch"] != "1"} == {"0.001"}


def test_logged_figures_are_unit_weighted_sums(tmp_path):
    seen: list[tuple[float, float, float, float, float]] = []

    def probe(model, batch):
        out = toy.loss_fn(model, batch)
        first_sum, first_n = out.metrics["first_step_err"]
        seen.append((out.total.item(), out.count.item(), out.metrics["abs_err"].item(),
                     first_sum.item(), first_n))  # fmt: skip
        return out

    result, _ = toy.run_fit(tmp_path, loss=probe, epochs=1, log_every=1)
    log = read_log(tmp_path / "toy" / "log.csv")
    assert len(log) == len(seen) == 10
    for row, (total, count, _, _, _) in zip(log, seen, strict=True):
        assert float(row["loss"]) == pytest.approx(total / count, rel=1e-6)
    sums = [math.fsum(column) for column in zip(*seen, strict=True)]
    epoch = result.history[0]
    assert epoch["train_loss"] == pytest.approx(sums[0] / sums[1], rel=1e-9)
    assert epoch["train_abs_err"] == pytest.approx(sums[2] / sums[1], rel=1e-9)
    assert epoch["train_first_step_err"] == pytest.approx(sums[3] / sums[4], rel=1e-9)
    assert epoch["units_per_s"] > 0


def test_rerun_of_a_finished_stage_returns_the_stored_result(reference):
    def must_not_train(model, batch):
        raise AssertionError("a finished stage was trained again")

    result, model = toy.run_fit(reference, loss=must_not_train)
    assert result == read_result(reference, "toy")
    stored = toy.read_weights(result.weights_path)
    assert all(torch.equal(model.state_dict()[k], v) for k, v in stored.items())


def test_frozen_parameters_stay_and_checkpoint_holds_full_state(tmp_path):
    initial = toy.ToyModel().state_dict()

    def crash_at_step_7(model, batch, calls=[0]):  # noqa: B006 - a call counter
        calls[0] += 1
        if calls[0] == 7:
            raise RuntimeError("injected")
        return toy.loss_fn(model, batch)

    with pytest.raises(RuntimeError, match="injected"):
        toy.run_fit(tmp_path, loss=crash_at_step_7)
    state = load_checkpoint(tmp_path / "toy" / "checkpoint.pt")  # weights_only=True
    assert (state["step"], state["epoch"], state["position"]) == (4, 0, 4)
    assert set(state["model"]) == set(initial)
    assert len(state["optimizer"]["state"]) == 4  # hidden and head weights and biases only
    _, model = toy.run_fit(tmp_path)
    trained = model.state_dict()
    assert torch.equal(trained["frozen.weight"], initial["frozen.weight"])
    assert not torch.equal(trained["hidden.weight"], initial["hidden.weight"])


@pytest.mark.parametrize("crash_step", [2, 9, 11, 23])  # before any checkpoint, mid-epoch, ...
def test_resume_after_an_injected_exception_matches_uninterrupted(tmp_path, reference, crash_step):
    calls = [0]

    def crashing(model, batch):
        calls[0] += 1
        if calls[0] == crash_step:
            raise KeyboardInterrupt  # as a user's Ctrl-C
        return toy.loss_fn(model, batch)

    with pytest.raises(KeyboardInterrupt):
        toy.run_fit(tmp_path, loss=crashing, evaluate=toy.evaluate)
    assert not stage_done(tmp_path, "toy")
    toy.run_fit(tmp_path, evaluate=toy.evaluate)
    assert_same_run(tmp_path, reference)


def test_resume_after_a_crash_in_evaluation_matches_uninterrupted(tmp_path, reference):
    def failing_evaluation(model):
        raise RuntimeError("evaluation crashed")

    with pytest.raises(RuntimeError, match="evaluation crashed"):
        toy.run_fit(tmp_path, evaluate=failing_evaluation)
    assert load_checkpoint(tmp_path / "toy" / "checkpoint.pt")["step"] == 8
    toy.run_fit(tmp_path, evaluate=toy.evaluate)
    assert_same_run(tmp_path, reference)


KILLS = {
    "mid_epoch": ["--kill-at-step", "14"],
    "torn_checkpoint_write": ["--kill-in-write", "checkpoint.pt", "3", "--torn"],
    "checkpoint_written_not_renamed": ["--kill-in-write", "checkpoint.pt", "4"],
    "torn_final_weights": ["--kill-in-write", "model.safetensors", "1", "--torn"],
    "in_epoch_end_evaluation": ["--kill-in-evaluate", "2"],
}


@pytest.mark.parametrize("kill", list(KILLS))
def test_resume_after_sigkill_matches_uninterrupted(tmp_path, reference, kill):
    command = [sys.executable, "-m", "tests.training.toy_fit_script", str(tmp_path), *KILLS[kill]]
    process = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert process.returncode == -9, process.stderr  # killed by SIGKILL, not finished
    folder = tmp_path / "toy"
    assert not stage_done(tmp_path, "toy")
    if "torn" in kill:
        assert list(folder.glob("*.tmp-*")), "the kill should leave a torn temporary file"
    toy.run_fit(tmp_path, evaluate=toy.evaluate)
    assert not list(folder.glob("*.tmp-*"))
    assert_same_run(tmp_path, reference)


@pytest.mark.slow
def test_resume_after_sigkills_at_random_moments_matches_uninterrupted(tmp_path):
    shape = {"epochs": 3, "n": 120, "checkpoint_every": 7, "log_every": 5}
    args = ["--epochs", "3", "--examples", "120", "--checkpoint-every", "7", "--log-every", "5"]
    reference = tmp_path / "reference"
    toy.run_fit(reference, evaluate=toy.evaluate, **shape)
    run_dir = tmp_path / "killed"
    command = [sys.executable, "-m", "tests.training.toy_fit_script", str(run_dir), *args]
    rng = random.Random(0)
    kills = 0
    for _ in range(30):
        process = subprocess.Popen([*command, "--step-sleep", "0.01"], cwd=REPO)
        try:
            process.wait(timeout=rng.uniform(1.0, 3.5))  # python and torch import take ~2 s
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGKILL)
            process.wait()
            kills += 1
        if stage_done(run_dir, "toy"):
            break
    assert kills >= 3 and stage_done(run_dir, "toy")
    assert_same_run(run_dir, reference)


def test_dropout_masks_differ_by_step_and_repeat_by_seed(tmp_path):
    def run(run_dir, seed):
        masks = []

        def recording(model, batch):
            masks.append(model.dropout(torch.ones(64)).ne(0).tolist())  # draws like the forward
            return toy.loss_fn(model, batch)

        toy.run_fit(run_dir, loss=recording, seed=seed, epochs=1)
        return masks

    first, again, other = run(tmp_path / "a", 0), run(tmp_path / "b", 0), run(tmp_path / "c", 1)
    assert first == again
    assert len({tuple(m) for m in first}) == len(first)  # a fresh mask every step
    assert first != other


def test_an_extra_random_draw_changes_the_weights(tmp_path, reference):
    """The equality checks above would notice a resumed run whose random streams drift."""

    def drifting(model, batch):
        torch.rand(1)
        return toy.loss_fn(model, batch)

    toy.run_fit(tmp_path, loss=drifting, evaluate=toy.evaluate)
    weights = toy.read_weights(tmp_path / "toy" / "model.safetensors")
    expected = toy.read_weights(reference / "toy" / "model.safetensors")
    assert not torch.equal(weights["hidden.weight"], expected["hidden.weight"])


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_loss_stops_naming_stage_step_epoch(tmp_path, reference, bad):
    calls = [0]

    def diverging(model, batch):
        calls[0] += 1
        out = toy.loss_fn(model, batch)
        return LossOutput(out.total * bad, out.count, out.metrics) if calls[0] == 6 else out

    with pytest.raises(NonFiniteLossError, match=r"stage 'toy'.* at step 6 \(epoch 1 of 3\)"):
        toy.run_fit(tmp_path, loss=diverging, log_every=100)  # detected at the step-8 checkpoint
    assert load_checkpoint(tmp_path / "toy" / "checkpoint.pt")["step"] == 4  # not overwritten
    toy.run_fit(tmp_path, log_every=100, evaluate=toy.evaluate)  # resumes from the good one
    weights = toy.read_weights(tmp_path / "toy" / "model.safetensors")
    expected = toy.read_weights(reference / "toy" / "model.safetensors")
    assert all(torch.equal(weights[k], expected[k]) for k in expected)


def test_checkpoint_of_other_settings_is_refused(tmp_path):
    with pytest.raises(RuntimeError, match="injected"):
        toy.run_fit(tmp_path, loss=toy.crash_at(5))
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt.*batch_size: 4 -> 5"):
        toy.run_fit(tmp_path, batch_size=5)


def test_load_weights_errors_name_the_file(reference, tmp_path):
    path = reference / "toy" / "model.safetensors"
    wrong = torch.nn.Linear(3, 3)
    with pytest.raises(CheckpointError, match=r"model\.safetensors: weights do not fit Linear"):
        load_weights(wrong, path)
    with pytest.raises(CheckpointError, match=r"missing\.safetensors: weights file not found"):
        load_weights(wrong, tmp_path / "missing.safetensors")
    model = toy.ToyModel(seed=5)
    load_weights(model, path)
    assert torch.equal(model.head.weight, toy.read_weights(path)["head.weight"])


def test_evaluation_runs_in_eval_mode_without_grad(tmp_path):
    states = []

    def evaluate(model):
        states.append((model.training, torch.is_grad_enabled()))
        return {"one": 1.0}

    _, model = toy.run_fit(tmp_path, evaluate=evaluate, epochs=2)
    assert states == [(False, False), (False, False)]
    assert model.training


def test_tensorboard_events_when_enabled(tmp_path):
    toy.run_fit(tmp_path, epochs=1, tensorboard=True)
    assert list((tmp_path / "toy" / "tb").glob("events.out.tfevents.*"))


def test_empty_dataset_and_loss_without_grad_are_clear_errors(tmp_path):
    optim, trainer = toy.configs()
    from slhsp.training.trainer import fit

    with pytest.raises(ValueError, match="stage 'toy': the dataset is empty"):
        fit("toy", toy.ToyModel(), toy.loss_fn, [], toy.collate, optim, trainer, tmp_path, 0)

    def no_grad_loss(model, batch):
        return LossOutput(torch.tensor(1.0), 1.0)

    with pytest.raises(
        TypeError, match=r"stage 'toy': LossOutput\.total must be a tensor with grad"
    ):
        toy.run_fit(tmp_path, loss=no_grad_loss)


def test_changing_metric_names_is_a_clear_error(tmp_path):
    calls = [0]

    def unstable(model, batch):
        calls[0] += 1
        out = toy.loss_fn(model, batch)
        return LossOutput(out.total, out.count, {} if calls[0] == 2 else out.metrics)

    with pytest.raises(ValueError, match=r"metrics \[\] at step 2 but \['abs_err', 'first_step"):
        toy.run_fit(tmp_path, loss=unstable)


def test_bare_step_rate_and_trainer_overhead():
    data = toy.make_dataset(40)
    optim, trainer = toy.configs(epochs=1)
    model = toy.ToyModel()
    before = {k: v.clone() for k, v in model.state_dict().items()}
    batches = trainer_batches(data, toy.collate, 4, seed=0, lengths=toy.lengths_of(data))
    assert len(batches) == 10 and sum(map(toy.count_units, batches)) == sum(toy.lengths_of(data))
    rate = bare_step_rate(model, toy.loss_fn, batches, optim, trainer, toy.count_units)
    assert math.isfinite(rate) and rate > 0
    assert all(torch.equal(v, model.state_dict()[k]) for k, v in before.items())  # untouched
    lengths = toy.lengths_of(data)
    figures = trainer_overhead(
        model, toy.loss_fn, data, toy.collate, optim, trainer, 0, lengths, toy.count_units
    )
    assert figures["ratio"] == pytest.approx(
        figures["trainer_units_per_s"] / figures["bare_units_per_s"]
    )
    assert figures["ratio"] > 0


def test_step_budget_cuts_whole_epochs_and_scales_the_decay():
    from slhsp.training.trainer import budgeted

    paper = StageConfig(epochs=20, decay_epoch=10, batch_size=8)
    assert budgeted(paper, batches_per_epoch=10) is paper  # no budget
    within = paper.model_copy(update={"max_steps": 500})
    assert budgeted(within, batches_per_epoch=10) is within  # 200 steps fit
    cut = budgeted(paper.model_copy(update={"max_steps": 100}), batches_per_epoch=20)
    assert (cut.epochs, cut.decay_epoch) == (5, 3)
    tiny = budgeted(paper.model_copy(update={"max_steps": 3}), batches_per_epoch=20)
    assert (tiny.epochs, tiny.decay_epoch) == (1, 1)


def test_fit_respects_the_step_budget(tmp_path):
    from slhsp.training.trainer import fit

    data = toy.make_dataset(40)
    optim, trainer = toy.configs(epochs=3, batch_size=4)
    optim = optim.model_copy(update={"max_steps": 15})
    result = fit(
        "toy", toy.ToyModel(0.0), toy.loss_fn, data, toy.collate, optim, trainer, tmp_path, 0
    )
    assert (result.epochs, result.steps) == (1, 10)


def test_training_mode_sets_the_trainers_kernels():
    optim, trainer = toy.configs(epochs=1)
    model = torch.nn.Sequential(torch.nn.Linear(3, 3), torch.nn.Dropout(0.2)).eval()
    optimizer = training_mode(model, optim, trainer)  # the defaults: both on
    assert model.training and type(model[1]) is Dropout and optimizer.defaults["fused"]
    plain = torch.nn.Sequential(torch.nn.Linear(3, 3), torch.nn.Dropout(0.2))
    torch_kernels = trainer.model_copy(update={"fast_dropout": False, "fused_optimizer": False})
    optimizer = training_mode(plain, optim, torch_kernels)
    assert type(plain[1]) is torch.nn.Dropout and not optimizer.defaults["fused"]
