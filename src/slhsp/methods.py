"""Training any method into a run folder: SLHSP's stages or one of the baselines'.

``config.method`` picks what ``train_method`` runs; ``method_stages`` lists its stages in
pipeline order (the names ``slhsp train --stage`` accepts for that method).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from slhsp.config import Config


def method_stages(method: str) -> tuple[str, ...]:
    """The stages of ``method`` in the order they run."""
    if method == "slhsp":
        from slhsp.training.stages import STAGES

        return tuple(STAGES)
    from slhsp.baselines import BASELINE_STAGES

    if method not in BASELINE_STAGES:
        known = ", ".join(("slhsp", *BASELINE_STAGES))
        raise ValueError(f"unknown method {method!r}; methods: {known}")
    return tuple(BASELINE_STAGES[method])


def train_method(
    config: Config,
    run_dir: str | Path,
    stages: Sequence[str] | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Train ``config.method`` (all stages, or ``stages``) into ``run_dir``; its metrics.json."""
    wanted = tuple(stages) if stages is not None else method_stages(config.method)
    unknown = [s for s in wanted if s not in method_stages(config.method)]
    if unknown:
        raise ValueError(
            f"{config.method} has no stage(s) {', '.join(unknown)}; "
            f"its stages: {', '.join(method_stages(config.method))}"
        )
    extra = {"log": log} if log is not None else {}
    if config.method == "slhsp":
        from slhsp.training.stages import run_stages

        return run_stages(config, run_dir, wanted, **extra)
    from slhsp.baselines import train_baseline

    return train_baseline(config, run_dir, wanted, **extra)
