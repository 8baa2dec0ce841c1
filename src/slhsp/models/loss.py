"""What every network's ``loss`` returns, for the training loop to sum, log and step on."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

Number = torch.Tensor | float | int
MetricValue = Number | tuple[Number, Number]


@dataclass
class LossOutput:
    """What a stage's loss function returns for one batch (or one rank's share of it)."""

    total: torch.Tensor  # SUM of the loss over the batch's units, scalar with grad
    count: torch.Tensor | float  # number of units summed; the trainer divides by the global count
    # extra metrics: sums over the units (logged divided by the unit count), or (sum, denominator)
    metrics: dict[str, MetricValue] = field(default_factory=dict)
