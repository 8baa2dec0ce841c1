"""Reading finished evaluations back: one run's metrics, or a setting's metrics over seeds."""

from __future__ import annotations

from typing import Any

from slhsp.experiments.aggregate import Summary, summarize
from slhsp.experiments.jobs import metrics_of
from slhsp.experiments.registry import EvalSpec, RunSpec
from slhsp.experiments.setup import Setup


class Results:
    """The metrics of a setup's finished evaluations (each file read once)."""

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        self._cache: dict[EvalSpec, dict[str, Any] | None] = {}

    def metrics(self, evaluation: EvalSpec) -> dict[str, Any] | None:
        """The metrics of one evaluation (None when it is not done)."""
        if evaluation not in self._cache:
            self._cache[evaluation] = metrics_of(self.setup, evaluation)
        return self._cache[evaluation]

    def value(self, evaluation: EvalSpec, key: str) -> float | None:
        """One metric of one evaluation (None when missing)."""
        values = self.metrics(evaluation)
        value = values.get(key) if values else None
        return float(value) if isinstance(value, int | float) else None

    def summary(
        self,
        setting: tuple[str, float, float],
        split: str,
        part: str,
        key: str,
        nav: str = "",
        oracles: tuple[str, ...] = (),
    ) -> Summary:
        """One metric of a (method, seg, ann) setting over the setup's seeds."""
        method, seg, ann = setting
        return summarize(
            (
                seed,
                self.value(
                    EvalSpec(RunSpec(method, seg, ann, seed), split, part, nav, oracles), key
                ),
            )
            for seed in self.setup.seed_list
        )
