"""``trainer.parallel_describer``: the describer trained in a second process gives the weights
and metrics a sequential run gives, and its failures reach the parent."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from slhsp.config import Config, load_config
from slhsp.training import concurrent
from slhsp.training.concurrent import ParallelStageError, split_threads
from slhsp.training.stages import run_stages
from tests.training import fixtures

babyai_stores = fixtures.babyai_stores


def _config(train: Path, valid: Path, threads: int, parallel: bool) -> Config:
    return load_config("tiny", [
        f"data.train={train}", f"data.valid.valid={valid}", f"trainer.num_threads={threads}",
        f"trainer.parallel_describer={str(parallel).lower()}", "trainer.progress=false",
    ])  # fmt: skip


def test_the_describer_trained_beside_equals_the_one_trained_after(
    babyai_stores: tuple[Path, Path], tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    train, valid = babyai_stores
    lines: list[str] = []
    parallel = run_stages(_config(train, valid, 2, True), tmp_path / "p", log=lines.append)
    sequential = run_stages(_config(train, valid, 1, False), tmp_path / "s", log=lambda _: None)
    assert any("second process (1 thread(s))" in line for line in lines)
    assert set(parallel) == set(sequential) == {
        "separator", "segment", "skills", "prior", "describer"
    }
    for stage in ("describer", "skills"):  # one thread in each process: the same numbers
        a = load_file(tmp_path / "p" / stage / "model.safetensors")
        b = load_file(tmp_path / "s" / stage / "model.safetensors")
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), stage
    drop = {"time_s", "peak_rss_mb", "rss_anon_mb"}
    same = {k: v for k, v in parallel["describer"].items() if k not in drop}
    assert same == {k: v for k, v in sequential["describer"].items() if k not in drop}
    assert "parallel_describer: true" in (tmp_path / "p" / "config.yaml").read_text()


def test_a_failing_describer_process_fails_the_run(
    babyai_stores: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    train, valid = babyai_stores
    config = _config(train, valid, 2, True)
    config = config.model_copy(update={"describer": config.describer.model_copy(
        update={"pretrained": str(tmp_path / "no-such-t5")})})  # fmt: skip
    with pytest.raises(ParallelStageError, match=r"describer process failed: .*no-such-t5"):
        run_stages(config, tmp_path / "run", log=lambda _: None)
    metrics = (tmp_path / "run" / "metrics.json").read_text()
    assert '"prior"' in metrics and '"describer"' not in metrics  # the others finished


def test_threads_are_split_between_the_two_processes() -> None:
    assert split_threads(2) == (1, 1)
    assert split_threads(3) == (2, 1)
    assert split_threads(8) == (4, 4)
    assert concurrent.STAGE == "describer"
