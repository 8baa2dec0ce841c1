"""Run the toy training in its own process, optionally killing itself (SIGKILL) at a chosen point.

Used by the resume tests (one process) and the torchrun test (``-m`` under
``python -m torch.distributed.run``). Run from the repository root:
``python -m tests.training.toy_fit_script RUN_DIR [--kill-at-step N] [--kill-in-write NAME K] ...``
"""

from __future__ import annotations

import argparse
import os
import signal
import time
from pathlib import Path
from typing import Any

import torch

from slhsp.models.loss import LossOutput
from slhsp.training import checkpoint
from tests.training import toy_problem


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def _kill_in_write(name: str, nth: int, torn: bool) -> None:
    """SIGKILL on the nth atomic write of ``name``: after the temp file is complete (or torn)."""
    original = checkpoint._fsync_file
    calls = {"n": 0}

    def fsync_then_maybe_die(path: Path) -> None:
        original(path)
        if path.name.startswith(f"{name}.tmp-"):
            calls["n"] += 1
            if calls["n"] == nth:
                if torn:
                    with open(path, "r+b") as handle:
                        handle.truncate(path.stat().st_size // 2)
                _die()

    checkpoint._fsync_file = fsync_then_maybe_die  # type: ignore[assignment]


def main() -> None:
    """Parse the arguments, install the requested kill, run the toy training."""
    parser = argparse.ArgumentParser()
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--dropout", type=float, default=0.3)
    parser.add_argument("--examples", type=int, default=40)
    parser.add_argument("--epochs", type=int, default=3)
    parser.add_argument("--log-every", type=int, default=3)
    parser.add_argument("--checkpoint-every", type=int, default=4)
    parser.add_argument("--threads", type=int, default=0)
    parser.add_argument("--kill-at-step", type=int, default=0, help="die in the nth loss call")
    parser.add_argument("--kill-in-write", nargs=2, metavar=("FILE", "NTH"), default=None)
    parser.add_argument("--torn", action="store_true", help="truncate the temp file first")
    parser.add_argument("--kill-in-evaluate", type=int, default=0, help="die in the nth evaluate")
    parser.add_argument("--step-sleep", type=float, default=0.0, help="seconds added to each step")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.kill_in_write:
        _kill_in_write(args.kill_in_write[0], int(args.kill_in_write[1]), args.torn)
    calls = {"loss": 0, "evaluate": 0}

    def loss(model: torch.nn.Module, batch: Any) -> LossOutput:
        calls["loss"] += 1
        if calls["loss"] == args.kill_at_step:
            _die()
        time.sleep(args.step_sleep)
        return toy_problem.loss_fn(model, batch)

    def evaluate(model: torch.nn.Module) -> dict[str, float]:
        calls["evaluate"] += 1
        if calls["evaluate"] == args.kill_in_evaluate:
            _die()
        return toy_problem.evaluate(model)

    toy_problem.run_fit(
        args.run_dir,
        dropout=args.dropout,
        n=args.examples,
        loss=loss,
        evaluate=evaluate,
        epochs=args.epochs,
        log_every=args.log_every,
        checkpoint_every=args.checkpoint_every,
    )


if __name__ == "__main__":
    main()
