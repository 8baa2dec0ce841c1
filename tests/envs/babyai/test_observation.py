"""The categorical [50, 3] observation: layout, spec, and the carried object in view."""

from __future__ import annotations

import numpy as np
from minigrid.core.constants import OBJECT_TO_IDX

from slhsp.envs.babyai.demos import DemoSet
from slhsp.envs.babyai.levels import make_level
from slhsp.envs.babyai.observation import OBSERVATION_SPEC, encode_observation
from tests.envs.babyai.conftest import BOSS

AGENT_CELL = 6 * 7 + 3  # view row 6 (the agent's), column 3


def test_layout_matches_minigrids_view() -> None:
    env = make_level(BOSS)
    observation, _ = env.reset(seed=1)
    encoded = encode_observation(observation)
    assert encoded.shape == OBSERVATION_SPEC.shape and encoded.dtype == np.uint8
    image = observation["image"]
    for row in range(7):
        for col in range(7):
            assert tuple(encoded[row * 7 + col]) == tuple(image[col, row])
    assert tuple(encoded[49]) == (OBJECT_TO_IDX["agent"], 0, observation["direction"])


def test_values_fit_the_declared_vocabularies(boss_demos: DemoSet) -> None:
    observations = np.concatenate([e.observations for e in boss_demos.episodes])
    assert observations.shape[1:] == OBSERVATION_SPEC.shape
    assert (observations.max(axis=(0, 1)) < np.array(OBSERVATION_SPEC.vocab_sizes)).all()


def test_carried_object_shows_under_the_agent(boss_demos: DemoSet) -> None:
    pickup = 3
    seen = 0
    for episode in boss_demos.episodes:
        for t in np.flatnonzero(episode.actions[:-1] == pickup):
            before, after = episode.observations[t], episode.observations[t + 1]
            if after[AGENT_CELL, 0] in (
                OBJECT_TO_IDX["key"],
                OBJECT_TO_IDX["ball"],
                OBJECT_TO_IDX["box"],
            ):
                assert tuple(after[AGENT_CELL]) == tuple(before[AGENT_CELL - 7])
                seen += 1
    assert seen > 0
