"""The sparse split: which training episodes keep their segmentation and their instructions.

From the train episodes, a segmentation percentage and an annotation percentage (each 0-100)
and a seed, this module picks

- the *seg* subset, whose subtask boundaries are kept (the separator's training data), and
- the *ann* subset, whose boundaries and step instructions are kept (skill prior and describer),

while every episode keeps its goal, observations and actions (the unannotated set D).

Choices are made per trajectory, so episodes that share one (ALFRED's ~3 annotations of a
trial) are kept or left out together; percentages count trajectories. Each subset is the prefix
of its own seeded random order of the trajectory ids, so a larger percentage only adds
trajectories (nested), a seed always gives the same subsets, and the two subsets are drawn
independently (Table 4's 10 % seg + 100 % ann is as valid as 100 % seg + 10 % ann).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from slhsp.data.episode import Episode

_SEG_STREAM = 0
_ANN_STREAM = 1


@dataclass(frozen=True)
class SparseSplit:
    """The trajectories whose segmentation (``seg``) and instructions (``ann``) are kept."""

    seg_percent: float
    ann_percent: float
    seed: int
    seg: frozenset[str]
    ann: frozenset[str]
    num_trajectories: int

    def unannotated(self, episodes: Sequence[Episode]) -> list[Episode]:
        """Every episode with goal, observations and actions only (the set D)."""
        return [episode.without_subtasks() for episode in episodes]

    def segmented(self, episodes: Sequence[Episode]) -> list[Episode]:
        """The seg subset, with boundaries but without instructions (separator data)."""
        return [e.without_instructions() for e in episodes if e.trajectory_id in self.seg]

    def annotated(self, episodes: Sequence[Episode]) -> list[Episode]:
        """The ann subset, with boundaries and instructions (skill prior and describer data)."""
        return [e for e in episodes if e.trajectory_id in self.ann]

    def summary(self, episodes: Sequence[Episode]) -> dict[str, float | int]:
        """Counts of trajectories and episodes in each subset."""
        return {
            "seg_percent": self.seg_percent,
            "ann_percent": self.ann_percent,
            "seed": self.seed,
            "trajectories": self.num_trajectories,
            "seg_trajectories": len(self.seg),
            "ann_trajectories": len(self.ann),
            "episodes": len(episodes),
            "seg_episodes": sum(e.trajectory_id in self.seg for e in episodes),
            "ann_episodes": sum(e.trajectory_id in self.ann for e in episodes),
        }


def sparse_split(
    episodes: Sequence[Episode], seg_percent: float, ann_percent: float, seed: int
) -> SparseSplit:
    """Choose the seg and ann subsets of ``episodes`` (percentages of trajectories, 0-100)."""
    for name, value in (("seg_percent", seg_percent), ("ann_percent", ann_percent)):
        if not 0.0 <= value <= 100.0 or math.isnan(value):
            raise ValueError(f"{name} must lie in [0, 100], got {value}")
    missing = [e.episode_id for e in episodes if not e.is_annotated]
    if missing:
        raise ValueError(
            f"the sparse split needs fully annotated episodes; {len(missing)} lack subtasks or "
            f"instructions (first: {missing[0]!r})"
        )
    trajectories = sorted({e.trajectory_id for e in episodes})
    return SparseSplit(
        seg_percent=float(seg_percent),
        ann_percent=float(ann_percent),
        seed=int(seed),
        seg=_prefix(trajectories, seg_percent, seed, _SEG_STREAM),
        ann=_prefix(trajectories, ann_percent, seed, _ANN_STREAM),
        num_trajectories=len(trajectories),
    )


def _prefix(trajectories: list[str], percent: float, seed: int, stream: int) -> frozenset[str]:
    """The first ``percent`` % of a seeded order of ``trajectories`` (rounded up)."""
    count = math.ceil(len(trajectories) * percent / 100.0 - 1e-9)
    order = np.random.default_rng([seed, stream]).permutation(len(trajectories))
    return frozenset(trajectories[i] for i in order[:count])
