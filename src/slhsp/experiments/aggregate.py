"""Figures over seeds: the mean, the standard deviation and each seed's value.

The standard deviation is the sample one (``ddof=1``, as "mean +- std over three seeds" is
usually reported) and 0 for a single seed; seeds whose result is missing are left out and
counted as missing, so a partly finished sweep still gives a (marked) table.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Summary:
    """One figure over seeds."""

    values: tuple[float, ...]  # one per seed that has a result, in seed order
    seeds: tuple[int, ...]  # the seeds of ``values``
    missing: tuple[int, ...] = ()  # seeds without a result

    @property
    def n(self) -> int:
        """Number of seeds with a result."""
        return len(self.values)

    @property
    def mean(self) -> float:
        """Mean over seeds (nan when there is none)."""
        return sum(self.values) / self.n if self.n else math.nan

    @property
    def std(self) -> float:
        """Sample standard deviation over seeds (0 for one seed, nan for none)."""
        if self.n == 0:
            return math.nan
        if self.n == 1:
            return 0.0
        mean = self.mean
        return math.sqrt(sum((v - mean) ** 2 for v in self.values) / (self.n - 1))

    def text(self, digits: int = 1) -> str:
        """ "76.7 ± 0.4" (several seeds), "76.7" (one), "-" (none); "(2/3 seeds)" when partial."""
        if self.n == 0:
            return "-"
        body = f"{self.mean:.{digits}f}"
        if self.n > 1:
            body += f" ± {self.std:.{digits}f}"
        if self.missing:
            body += f" ({self.n}/{self.n + len(self.missing)} seeds)"
        return body


def summarize(pairs: Iterable[tuple[int, float | None]]) -> Summary:
    """A Summary of (seed, value or None) pairs."""
    values, seeds, missing = [], [], []
    for seed, value in sorted(pairs, key=lambda pair: pair[0]):
        if value is None or (isinstance(value, float) and math.isnan(value)):
            missing.append(seed)
        else:
            values.append(float(value))
            seeds.append(seed)
    return Summary(tuple(values), tuple(seeds), tuple(missing))


def seed_columns(summaries: Sequence[Summary], seeds: Sequence[int]) -> list[list[str]]:
    """Per summary, its value for each of ``seeds`` as text ("" where missing)."""
    rows = []
    for summary in summaries:
        by_seed = dict(zip(summary.seeds, summary.values, strict=True))
        rows.append([f"{by_seed[s]:.2f}" if s in by_seed else "" for s in seeds])
    return rows
