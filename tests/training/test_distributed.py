"""torchrun/DDP: two CPU processes train exactly like one process on the same global batches.

Run alone with ``.venv/bin/pytest -q tests/training/test_distributed.py`` (part of ``make test``;
about 10 s: two gloo processes on CPU). The torchrun command it uses is
``python -m torch.distributed.run --standalone --nproc_per_node=2 -m tests.training.toy_fit_script
RUN_DIR --dropout 0 --examples 41 --log-every 1`` from the repository root.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from slhsp.training import distributed
from slhsp.training.trainer import read_result
from tests.training import toy_problem as toy

REPO = Path(__file__).resolve().parents[2]
# 41 examples in batches of 4: the one-example batch leaves rank 1 idle for a step
TOY_ARGS = {"dropout": 0.0, "n": 41, "log_every": 1, "epochs": 3}
SCRIPT_ARGS = ["--dropout", "0", "--examples", "41", "--log-every", "1", "--epochs", "3"]


def torchrun(run_dir: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    """Two CPU ranks of the toy training under torchrun."""
    command = [
        sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
        "-m", "tests.training.toy_fit_script", str(run_dir), *SCRIPT_ARGS, *extra,
    ]  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k not in ("RANK", "WORLD_SIZE", "LOCAL_RANK")}
    env["OMP_NUM_THREADS"] = "1"
    return subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300, env=env)


def log_rows(run_dir: Path) -> list[dict[str, str]]:
    with (run_dir / "toy" / "log.csv").open(newline="") as handle:
        return list(csv.DictReader(handle))


def assert_close_runs(run_dir: Path, reference_dir: Path, atol: float = 1e-6) -> None:
    rows, expected = log_rows(run_dir), log_rows(reference_dir)
    assert [r["step"] for r in rows] == [r["step"] for r in expected]  # one writer, every step
    for row, ref in zip(rows, expected, strict=True):
        for key in ("loss", "grad_norm", "abs_err", "first_step_err", "lr"):
            assert float(row[key]) == pytest.approx(float(ref[key]), rel=1e-5), (row["step"], key)
    weights = toy.read_weights(run_dir / "toy" / "model.safetensors")
    for name, value in toy.read_weights(reference_dir / "toy" / "model.safetensors").items():
        torch.testing.assert_close(weights[name], value, rtol=0, atol=atol)


@pytest.fixture(scope="module")
def single_process(tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("single")
    toy.run_fit(run_dir, evaluate=toy.evaluate, **TOY_ARGS)
    return run_dir


def test_two_torchrun_processes_match_one_process(tmp_path, single_process):
    process = torchrun(tmp_path)
    assert process.returncode == 0, process.stdout[-2000:] + process.stderr[-6000:]
    assert_close_runs(tmp_path, single_process)
    result = read_result(tmp_path, "toy")
    assert result.steps == read_result(single_process, "toy").steps == 33
    assert "eval/mse" in result.history[-1]  # evaluated on rank 0
    assert not (tmp_path / "toy" / "checkpoint.pt").exists()


@pytest.mark.slow
def test_a_killed_two_process_run_resumes_on_one_process(tmp_path, single_process):
    process = torchrun(tmp_path, "--kill-at-step", "20")
    assert process.returncode != 0
    assert (tmp_path / "toy" / "checkpoint.pt").is_file()
    assert not (tmp_path / "toy" / "done.json").exists()
    toy.run_fit(tmp_path, evaluate=toy.evaluate, **TOY_ARGS)
    assert_close_runs(tmp_path, single_process)


def test_without_torchrun_the_helpers_are_single_process(monkeypatch):
    for name in ("RANK", "WORLD_SIZE", "LOCAL_RANK"):
        monkeypatch.delenv(name, raising=False)
    ctx = distributed.setup("cpu")
    assert (ctx.rank, ctx.world_size, ctx.is_main, ctx.active) == (0, 1, True, False)
    assert not torch.distributed.is_initialized()
    value = torch.tensor([2.0])
    assert distributed.all_reduce_sum(ctx, value) is value and value.item() == 2.0
    assert distributed.broadcast_from_main(ctx, {"a": 1}) == {"a": 1}
    distributed.barrier(ctx)
    distributed.teardown(ctx)
    monkeypatch.setenv("WORLD_SIZE", "3")  # read when asked, not at import
    assert distributed.launched_world_size() == 3


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_cuda_device_without_cuda_is_a_clear_error():
    with pytest.raises(ValueError, match=r"trainer\.device='cuda' but CUDA is not available"):
        distributed.setup("cuda")
