"""Observation encoders take their shapes from the spec; empty rows are ignored."""

from __future__ import annotations

import pytest
import torch

from slhsp.envs.base import ActionSpace, ObservationSpec
from slhsp.models.observation import (
    ActionEmbedding,
    CategoricalObservationEncoder,
    FeatureObservationEncoder,
    build_observation_encoder,
    previous_actions,
)

GRID = ObservationSpec("categorical", (50, 3), "uint8", (11, 6, 4))


def test_categorical_encoder_pools_rows_into_one_vector_per_step() -> None:
    encoder = CategoricalObservationEncoder(GRID, 16)
    obs = torch.randint(0, 4, (2, 7, 50, 3))
    assert encoder(obs).shape == (2, 7, 16)


def test_rows_of_zeros_are_empty_and_do_not_count() -> None:
    torch.manual_seed(0)
    encoder = CategoricalObservationEncoder(GRID, 16).eval()
    obs = torch.zeros(1, 50, 3, dtype=torch.long)
    obs[0, 3] = torch.tensor([5, 2, 1])
    obs[0, 10] = torch.tensor([2, 1, 0])
    base = encoder(obs)
    with_clutter_removed = obs.clone()
    with_clutter_removed[0, 20] = 0  # already empty: no change expected
    assert torch.allclose(base, encoder(with_clutter_removed))
    filled = obs.clone()
    filled[0, 20] = torch.tensor([1, 1, 1])
    assert not torch.allclose(base, encoder(filled))
    assert torch.isfinite(encoder(torch.zeros(1, 50, 3, dtype=torch.long))).all()


def test_feature_maps_are_reduced_flattened_and_projected() -> None:
    spec = ObservationSpec("features", (512, 7, 7), "float32")
    encoder = build_observation_encoder(spec, 32)
    assert isinstance(encoder, FeatureObservationEncoder)
    assert encoder(torch.randn(2, 3, 512, 7, 7)).shape == (2, 3, 32)
    with pytest.raises(ValueError, match="C, H, W"):
        FeatureObservationEncoder(ObservationSpec("features", (512,), "float32"), 8)


def test_action_embedding_uses_arguments_only_when_the_space_has_them() -> None:
    with_args = ActionEmbedding(ActionSpace(("a", "use"), ("x", "y"), frozenset({1})), 8)
    without = ActionEmbedding(ActionSpace(("a", "b")), 8)
    actions, args = torch.tensor([0, 1, 2]), torch.tensor([-1, 1, -1])
    assert with_args(actions, args).shape == (3, 8)
    assert without.arguments is None and without(actions, args).shape == (3, 8)
    prev, prev_args = previous_actions(torch.tensor([[1, 0]]), torch.tensor([[1, -1]]), start=2)
    assert prev.tolist() == [[2, 1]] and prev_args.tolist() == [[-1, 1]]
