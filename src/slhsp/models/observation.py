"""Observation and action encoders: one d_model vector per step, shapes from the spec only.

- ``CategoricalObservationEncoder`` for ``ObservationSpec(kind="categorical")``: an int array
  [rows, features] (BabyAI: the 7x7 grid cells and a direction row; ALFRED: the agent row and
  one row per visible object). Each column has its own embedding table; a row is the sum of
  its columns' embeddings plus a learned row embedding; rows whose values are all 0 are empty.
  The filled rows are pooled by a masked mean and a masked max, concatenated and projected.
- ``FeatureObservationEncoder`` for ``kind="features"`` (precomputed ResNet-18 maps, 512x7x7):
  a 1x1 convolution to fewer channels, flattened, then a linear layer.
- ``ActionEmbedding``: an action id (plus a start token) and, when the action space has
  arguments, the object class (``NO_ARGUMENT`` has its own entry).
- ``StepEmbedding``: observation embedding + action embedding, the token of one step.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from slhsp.data.episode import NO_ARGUMENT
from slhsp.envs.base import ActionSpace, ObservationSpec


class CategoricalObservationEncoder(nn.Module):
    """[..., rows, features] int observations -> [..., d_model]."""

    def __init__(self, spec: ObservationSpec, d_model: int) -> None:
        super().__init__()
        rows, _ = spec.shape
        offsets = torch.tensor([0, *spec.vocab_sizes[:-1]]).cumsum(0)
        self.register_buffer("offsets", offsets, persistent=False)
        self.values = nn.Embedding(sum(spec.vocab_sizes), d_model)
        self.rows = nn.Parameter(torch.randn(rows, d_model) * 0.02)
        self.project = nn.Sequential(nn.Linear(2 * d_model, d_model), nn.LayerNorm(d_model))

    def forward(self, observations: Tensor) -> Tensor:
        """Pool the filled rows of each observation into one vector."""
        # observations: [..., R, F] int -> [..., D]
        *lead, count_rows, features = observations.shape
        flat = observations.reshape(-1, features).long()  # [N * R, F]
        filled = (flat != 0).any(-1)  # [N * R]
        index = filled.nonzero().squeeze(-1)
        # only filled rows are embedded: sum of their columns' embeddings + the row's embedding
        picked = F.embedding_bag(flat[index] + self.offsets, self.values.weight, mode="sum")
        picked = picked + self.rows[index % count_rows]  # [P, D]
        # pooled per observation over its filled rows only (an empty one pools to zeros)
        owner = index // count_rows  # [P]
        count, width = flat.shape[0] // count_rows, picked.shape[-1]
        total = picked.new_zeros(count, width).index_add(0, owner, picked)
        mean = total / filled.view(count, count_rows).sum(-1, keepdim=True).clamp(min=1)
        peak = picked.new_zeros(count, width).scatter_reduce(
            0, owner[:, None].expand(-1, width), picked, reduce="amax", include_self=False
        )
        return self.project(torch.cat([mean, peak], dim=-1)).view(*lead, -1)


class FeatureObservationEncoder(nn.Module):
    """[..., C, H, W] float feature maps -> [..., d_model] (1x1 conv, flatten, linear)."""

    def __init__(self, spec: ObservationSpec, d_model: int, channels: int = 64) -> None:
        super().__init__()
        if len(spec.shape) != 3:
            raise ValueError(f"feature observations are [C, H, W] maps, got shape {spec.shape}")
        self.shape = tuple(spec.shape)
        in_channels, height, width = spec.shape
        self.reduce = nn.Conv2d(in_channels, channels, kernel_size=1)
        self.project = nn.Sequential(
            nn.ReLU(),
            nn.Flatten(),
            nn.Linear(channels * height * width, d_model),
            nn.LayerNorm(d_model),
        )

    def forward(self, observations: Tensor) -> Tensor:
        """Encode each feature map."""
        # observations: [..., C, H, W] float -> [..., D]
        lead = observations.shape[:-3]
        maps = observations.reshape(-1, *self.shape).float()
        return self.project(self.reduce(maps)).reshape(*lead, -1)


def build_observation_encoder(spec: ObservationSpec, d_model: int) -> nn.Module:
    """The encoder that fits ``spec.kind``."""
    if spec.kind == "categorical":
        return CategoricalObservationEncoder(spec, d_model)
    return FeatureObservationEncoder(spec, d_model)


class ActionEmbedding(nn.Module):
    """Action ids (``start`` = num_actions is the start token) and object arguments -> [..., D]."""

    def __init__(self, space: ActionSpace, d_model: int) -> None:
        super().__init__()
        self.start = space.num_actions
        self.actions = nn.Embedding(space.num_actions + 1, d_model)
        self.arguments = (
            nn.Embedding(space.num_arguments + 1, d_model) if space.num_arguments else None
        )

    def forward(self, actions: Tensor, arguments: Tensor) -> Tensor:
        """Embed actions [...] and arguments [...] (``NO_ARGUMENT`` = -1 allowed)."""
        # actions, arguments: [...] int -> [..., D]
        embedded = self.actions(actions)
        if self.arguments is not None:
            embedded = embedded + self.arguments(arguments + 1)
        return embedded


class StepEmbedding(nn.Module):
    """The token of a step: observation embedding + action embedding."""

    def __init__(self, spec: ObservationSpec, space: ActionSpace, d_model: int) -> None:
        super().__init__()
        self.observations = build_observation_encoder(spec, d_model)
        self.actions = ActionEmbedding(space, d_model)

    def forward(self, observations: Tensor, actions: Tensor, arguments: Tensor) -> Tensor:
        """Embed aligned observations [B, T, ...] and actions/arguments [B, T]."""
        # observations: [B, T, *obs]; actions, arguments: [B, T] -> [B, T, D]
        return self.observations(observations) + self.actions(actions, arguments)


def previous_actions(actions: Tensor, arguments: Tensor, start: int) -> tuple[Tensor, Tensor]:
    """Shift actions/arguments [B, T] right by one step, the start token at step 0."""
    prev_actions = torch.cat([torch.full_like(actions[:, :1], start), actions[:, :-1]], dim=1)
    no_argument = torch.full_like(arguments[:, :1], NO_ARGUMENT)
    prev_arguments = torch.cat([no_argument, arguments[:, :-1]], dim=1)
    return prev_actions, prev_arguments
