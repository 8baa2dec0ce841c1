"""Small shapes and random batches shared by the model tests."""

from __future__ import annotations

import torch

from slhsp.config import ModelConfig
from slhsp.envs.base import ActionSpace, ObservationSpec

SPEC = ObservationSpec("categorical", (5, 3), "int16", (4, 6, 3))
SPACE = ActionSpace(("a", "b", "c", "use"), ("x", "y"), frozenset({3}))
CONFIG = ModelConfig(d_model=32, n_layers=2, n_heads=4, d_ff=64, dropout=0.0, z_dim=8)
VOCAB = 30
LENGTHS = (7, 5, 3)


def step_batch(seed: int = 0) -> dict[str, torch.Tensor]:
    """Three padded episodes of 7, 5 and 3 steps with goals and segment ids."""
    gen = torch.Generator().manual_seed(seed)
    batch, steps = len(LENGTHS), max(LENGTHS)
    actions = torch.randint(0, 4, (batch, steps), generator=gen)
    arguments = torch.where(actions == 3, torch.randint(0, 2, (batch, steps), generator=gen), -1)
    valid = torch.arange(steps)[None] < torch.tensor(LENGTHS)[:, None]
    goal_lengths = torch.tensor([6, 4, 2])
    return {
        "observations": torch.randint(0, 3, (batch, steps, 5, 3), generator=gen),
        "actions": actions,
        "arguments": arguments,
        "step_valid": valid,
        "goal": torch.randint(4, VOCAB, (batch, 6), generator=gen),
        "goal_mask": torch.arange(6)[None] < goal_lengths[:, None],
        "segments": torch.tensor(
            [[0, 0, 1, 1, 1, 2, 2], [0, 1, 1, 1, 1, -1, -1], [0, 0, 0, -1, -1, -1, -1]]
        ),
        "num_segments": torch.tensor([3, 2, 1]),
        "labels": torch.tensor(
            [[0, 1, 0, 0, 1, 0, 1], [1, 0, 0, 0, 1, 0, 0], [0, 0, 1, 0, 0, 0, 0]]
        ),
    }
