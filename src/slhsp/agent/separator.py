"""The separator as the agent's subtask terminator (paper 3.2: pi_se ends each subtask)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from slhsp.agent.parts import PrefixBatch, Rows
from slhsp.agent.texts import TextIds
from slhsp.models.separator import Separator


@dataclass
class SeparatorRows(Rows):
    """The separator's key/value caches, one row per running episode."""


class SeparatorTerminator:
    """End probabilities from a trained separator that reads the goal and the whole history."""

    def __init__(self, separator: Separator, texts: TextIds) -> None:
        self.separator = separator
        self.texts = texts

    def start(self, goals: Sequence[str]) -> SeparatorRows:
        """Caches started from the goals."""
        return SeparatorRows(caches=self.separator.start(*self.texts.batch(goals)))

    def feed(self, rows: Rows, prefix: PrefixBatch) -> None:
        """The prefix steps into the caches."""
        self.separator.extend(
            prefix.observations, prefix.actions, prefix.arguments, prefix.positions,
            prefix.valid, rows.caches,
        )  # fmt: skip

    def end_probabilities(
        self, rows: Rows, observations: Tensor, actions: Tensor, arguments: Tensor,
        positions: Tensor,
    ) -> np.ndarray:  # fmt: skip
        """Sigmoid of the separator's logit after this step."""
        ones = torch.ones(actions.shape[0], 1, dtype=torch.bool, device=actions.device)
        logits = self.separator.extend(
            observations, actions[:, None], arguments[:, None], positions, ones, rows.caches
        )
        return torch.sigmoid(logits[:, 0]).cpu().numpy()
