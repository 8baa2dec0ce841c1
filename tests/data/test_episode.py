"""Episode invariants."""

from __future__ import annotations

import numpy as np
import pytest

from slhsp.data.episode import Episode, EpisodeError, Subtask
from tests.data.factories import make_episode


def test_boundaries_mark_subtask_ends() -> None:
    episode = make_episode(0, length=8, ends=(2, 5, 7))
    assert episode.boundaries().tolist() == [0, 0, 1, 0, 0, 1, 0, 1]
    assert [s.length for s in episode.subtasks] == [3, 3, 2]


@pytest.mark.parametrize(
    "spans",
    [
        [(0, 2), (4, 5)],  # gap
        [(0, 3), (3, 5)],  # overlap
        [(0, 2), (3, 4)],  # does not reach the last step
        [(1, 5)],  # does not start at 0
        [(0, 3), (4, 3)],  # empty span
    ],
)
def test_bad_subtasks_are_rejected(spans: list[tuple[int, int]]) -> None:
    good = make_episode(0, length=6)
    with pytest.raises(EpisodeError, match=r"subtask|ends"):
        Episode(
            env=good.env,
            episode_id="bad",
            trajectory_id="bad",
            goal="g",
            observations=good.observations,
            actions=good.actions,
            action_args=good.action_args,
            subtasks=tuple(Subtask(a, b, "k") for a, b in spans),
        )


def test_shape_mismatch_is_rejected() -> None:
    good = make_episode(0, length=6)
    with pytest.raises(EpisodeError, match="observations"):
        Episode("x", "e", "t", "g", good.observations[:5], good.actions, good.action_args)
    with pytest.raises(EpisodeError, match="action_args"):
        Episode("x", "e", "t", "g", good.observations, good.actions, np.zeros(3, np.int64))


def test_stripping_keeps_steps() -> None:
    episode = make_episode(1)
    segmented = episode.without_instructions()
    assert segmented.is_segmented and not segmented.is_annotated
    bare = episode.without_subtasks()
    assert not bare.is_segmented
    assert np.array_equal(bare.actions, episode.actions) and bare.goal == episode.goal
