"""Data and helpers shared by the baseline tests (the fixtures are in ``conftest.py``)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import torch

from slhsp.baselines.stages import train_baseline
from slhsp.config import Config, load_config
from slhsp.training.synthetic import SPACE, synthetic_episodes

SYNTHETIC_TRAIN = synthetic_episodes(48, seed=0)
SYNTHETIC_VALID = synthetic_episodes(12, seed=1)
SYNTHETIC_OVERRIDES = [
    "policy.epochs=15",
    "separator.epochs=10",
    "describer.epochs=8",
    "describer.lr=0.005",
    "describer.lr_final=0.005",
]
STOP_SPACE = replace(SPACE, actions=(*SPACE.actions, "Stop"))


def baseline_config(method: str, overrides: list[str]) -> Config:
    """The tiny preset for ``method``, on one torch thread (far faster beside other work)."""
    return load_config("tiny", [f"method={method}", "trainer.num_threads=1", *overrides])


def train_quietly(config: Config, out: Path, **data: object) -> Path:
    """``train_baseline`` without log lines, restoring torch's thread count afterwards."""
    threads = torch.get_num_threads()
    try:
        train_baseline(config, out, log=lambda line: None, **data)  # type: ignore[arg-type]
    finally:
        torch.set_num_threads(threads)
    return out
