"""Atomic files of a stage: a failed write keeps the old file; corrupt files give clear errors."""

from __future__ import annotations

import pytest
import torch

from slhsp.training.checkpoint import (
    CheckpointError,
    atomic_write,
    load_checkpoint,
    remove_stale_temporaries,
    save_checkpoint,
)


def test_a_failed_write_keeps_the_previous_file_and_no_temporary(tmp_path):
    path = tmp_path / "state.json"
    atomic_write(path, lambda temporary: temporary.write_text("old"))

    def half_then_fail(temporary):
        temporary.write_text("new but torn")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(path, half_then_fail)
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["state.json"]


def test_stale_temporaries_are_removed_and_nothing_else(tmp_path):
    for name in ("checkpoint.pt", "checkpoint.pt.tmp-123", "model.safetensors.tmp-9", "a.tmp-x"):
        (tmp_path / name).write_text("x")
    remove_stale_temporaries(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.tmp-x", "checkpoint.pt"]


def test_checkpoint_round_trip_and_corrupt_file(tmp_path):
    path = tmp_path / "checkpoint.pt"
    state = {"step": 3, "weights": torch.arange(4.0), "history": [{"loss": 0.5}], "note": None}
    save_checkpoint(path, state)
    loaded = load_checkpoint(path)
    assert loaded["step"] == 3 and torch.equal(loaded["weights"], state["weights"])
    assert loaded["history"] == [{"loss": 0.5}] and loaded["note"] is None
    path.write_bytes(path.read_bytes()[:20])
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt: cannot read checkpoint"):
        load_checkpoint(path)
    torch.save([1, 2], path)
    with pytest.raises(CheckpointError, match="not a training checkpoint"):
        load_checkpoint(path)
