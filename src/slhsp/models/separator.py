"""The separator pi_se(y_t | s_1:t, a_1:t, I): does step t end a subtask?

The multimodal encoder reads the goal I and the step tokens (observation o_t + action a_t);
steps attend causally (step t sees the goal and steps <= t), so the same network segments a
stored trajectory in one pass and runs online one step at a time with cached keys and values.
A linear head gives one end-of-subtask logit per step. End points are rare (about one step in
eight), so the binary cross-entropy is weighted by the inverse class frequency of the training
labels (``class_weights``, stored with the weights).

With ``hindsight`` (not in the paper) a second head reads step t+1 and says whether step t
ended a subtask: it has seen where the action of step t led and what came next, which the
causal end head cannot (a Go to ends when the object is in reach, which shows only in the
view after its last step). Only the offline segmentation of D uses it; online the agent
decides right after each action, with the end head.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from slhsp.config import ModelConfig
from slhsp.envs.base import ActionSpace, ObservationSpec
from slhsp.models.blocks import KVCache, causal_mask
from slhsp.models.language import MultimodalEncoder
from slhsp.models.loss import LossOutput
from slhsp.models.observation import StepEmbedding


class Separator(nn.Module):
    """End-of-subtask logits from the goal, observations and actions (causal over steps)."""

    def __init__(
        self,
        spec: ObservationSpec,
        space: ActionSpace,
        vocab_size: int,
        config: ModelConfig,
        hindsight: bool = False,
    ) -> None:
        super().__init__()
        self.steps = StepEmbedding(spec, space, config.d_model)
        self.encoder = MultimodalEncoder(vocab_size, config, use_language=True)
        self.head = nn.Linear(config.d_model, 1)
        self.hindsight = nn.Linear(config.d_model, 1) if hindsight else None
        self.register_buffer("class_weights", torch.ones(2))  # [weight of y=0, weight of y=1]

    def features(
        self,
        observations: Tensor,
        actions: Tensor,
        arguments: Tensor,
        step_valid: Tensor,
        goal: Tensor,
        goal_mask: Tensor,
    ) -> Tensor:
        """The encoder's state [B, T, D] of every step (step t has seen steps <= t)."""
        # observations: [B, T, *obs]; actions, arguments, step_valid: [B, T]; goal: [B, L]
        steps = self.steps(observations, actions, arguments)  # [B, T, D]
        positions = torch.arange(steps.shape[1], device=steps.device).expand(steps.shape[:2])
        mask = causal_mask(steps.shape[1], steps.device) & step_valid[:, None, :]  # [B, T, T]
        return self.encoder(steps, positions, mask, goal, goal_mask)

    def forward(self, *inputs: Tensor) -> Tensor:
        """End-of-subtask logits of every step [B, T], from the inputs of :meth:`features`
        (observations, actions, arguments, step_valid, goal, goal_mask)."""
        return self.head(self.features(*inputs)).squeeze(-1)

    def hindsight_logits(self, features: Tensor) -> Tensor:
        """[B, T] logits that step t ended a subtask, read at step t+1 (the last step: from
        its own state, where the trajectory ends anyway)."""
        if self.hindsight is None:
            raise ValueError("this separator has no hindsight head (separator.hindsight=false)")
        logits = self.hindsight(features).squeeze(-1)
        return torch.cat([logits[:, 1:], logits[:, -1:]], dim=1)

    def loss(self, logits: Tensor, labels: Tensor, step_valid: Tensor) -> LossOutput:
        """Class-weighted binary cross-entropy summed over real steps (unit: a step)."""
        # logits, labels, step_valid: [B, T]
        targets = labels.to(logits.dtype)
        weights = self.class_weights[labels.long()] * step_valid
        losses = F.binary_cross_entropy_with_logits(logits, targets, reduction="none")
        predicted = logits > 0
        positive = (labels > 0) & step_valid
        return LossOutput(
            total=(losses * weights).sum(),
            count=step_valid.sum(),
            metrics={
                "accuracy": ((predicted == (labels > 0)) & step_valid).sum(),
                "recall": ((predicted & positive).sum(), positive.sum()),
                "precision": ((predicted & positive).sum(), (predicted & step_valid).sum()),
            },
        )

    def training_loss(self, batch: dict[str, Tensor]) -> LossOutput:
        """The end head's loss, plus the hindsight head's (same weighting) where it has one."""
        features = self.features(
            batch["observations"], batch["actions"], batch["arguments"], batch["step_valid"],
            batch["goal"], batch["goal_mask"],
        )  # fmt: skip
        labels, valid = batch["labels"], batch["step_valid"]
        out = self.loss(self.head(features).squeeze(-1), labels, valid)
        if self.hindsight is None:
            return out
        # step t's hindsight is read at step t+1: only where that step is real
        read = valid & torch.cat([valid[:, 1:], torch.zeros_like(valid[:, :1])], dim=1)
        late = self.loss(self.hindsight_logits(features), labels, read)
        metrics = {**out.metrics, **{f"hindsight_{k}": v for k, v in late.metrics.items()}}
        return LossOutput(out.total + late.total, out.count, metrics)

    def start(self, goal: Tensor, goal_mask: Tensor) -> list[KVCache]:
        """Caches for online use, holding the encoded goal [B, L]."""
        return self.encoder.start(goal, goal_mask)

    def extend(
        self,
        observations: Tensor,
        actions: Tensor,
        arguments: Tensor,
        positions: Tensor,
        step_valid: Tensor,
        caches: list[KVCache],
    ) -> Tensor:
        """End-of-subtask logits of new steps (o_t, a_t) after the cached ones."""
        # observations: [B, P, *obs]; actions, arguments, positions, step_valid: [B, P] -> [B, P]
        steps = self.steps(observations, actions, arguments)
        features = self.encoder.extend(steps, positions, step_valid, caches)
        return self.head(features).squeeze(-1)


def inverse_frequency_weights(labels: Iterable[np.ndarray]) -> Tensor:
    """Weights [w0, w1] with w_c = N / (2 N_c) from every training label (balanced classes)."""
    counts = np.zeros(2, dtype=np.float64)
    for row in labels:
        row = np.asarray(row)
        counts += [np.sum(row == 0), np.sum(row > 0)]
    if counts.min() == 0:
        return torch.ones(2)
    return torch.as_tensor(counts.sum() / (2.0 * counts), dtype=torch.float32)
