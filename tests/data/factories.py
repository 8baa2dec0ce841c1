"""Small synthetic episodes for tests that need no environment."""

from __future__ import annotations

import numpy as np

from slhsp.data.episode import NO_ARGUMENT, Episode, subtasks_from_ends


def make_episode(
    index: int,
    length: int = 6,
    ends: tuple[int, ...] | None = None,
    trajectory: str | None = None,
    annotated: bool = True,
    seed: int = 0,
) -> Episode:
    """A categorical-observation episode whose subtasks end at ``ends`` (default: two halves)."""
    rng = np.random.default_rng([seed, index])
    ends = ends if ends is not None else (length // 2 - 1, length - 1)
    kinds = [f"kind{j % 3}" for j in range(len(ends))]
    texts = [f"do step {j} of {index}" for j in range(len(ends))] if annotated else None
    return Episode(
        env="synthetic",
        episode_id=f"ep{index}",
        trajectory_id=trajectory or f"traj{index}",
        goal=f"reach goal {index}",
        observations=rng.integers(0, 5, size=(length, 4, 3), dtype=np.uint8),
        actions=rng.integers(0, 3, size=length).astype(np.int64),
        action_args=np.full(length, NO_ARGUMENT, dtype=np.int64),
        subtasks=subtasks_from_ends(list(ends), kinds, texts),
        info={"index": index},
    )
