"""The sparse split: nesting, determinism, independence and grouping of shared trajectories."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slhsp.data.episode import Episode
from slhsp.data.sparse import sparse_split
from tests.data.factories import make_episode

PAPER_PERCENTS = (1, 5, 10, 20, 40, 100)


def _episodes(trajectories: int = 200, per_trajectory: int = 3) -> list[Episode]:
    episodes = []
    for t in range(trajectories):
        base = make_episode(t)
        for k in range(per_trajectory):
            episodes.append(
                Episode(
                    env=base.env,
                    episode_id=f"t{t}/a{k}",
                    trajectory_id=base.trajectory_id,
                    goal=f"goal {t} {k}",
                    observations=base.observations,
                    actions=base.actions,
                    action_args=base.action_args,
                    subtasks=base.subtasks,
                )
            )
    return episodes


EPISODES = _episodes()


def test_paper_fractions_are_nested() -> None:
    splits = [sparse_split(EPISODES, p, p, seed=3) for p in PAPER_PERCENTS]
    for smaller, larger in itertools.pairwise(splits):
        assert smaller.seg <= larger.seg and smaller.ann <= larger.ann
        assert len(smaller.seg) < len(larger.seg)
    assert [len(s.seg) for s in splits] == [2, 10, 20, 40, 80, 200]
    assert len(splits[-1].seg) == 200


@settings(max_examples=40, deadline=None)
@given(
    a=st.floats(0, 100),
    b=st.floats(0, 100),
    seed=st.integers(0, 2**31 - 1),
)
def test_any_two_fractions_are_nested(a: float, b: float, seed: int) -> None:
    low, high = sorted((a, b))
    small = sparse_split(EPISODES, low, high, seed)
    large = sparse_split(EPISODES, high, high, seed)
    assert small.seg <= large.seg
    assert small.ann == large.ann


def test_deterministic_and_order_independent() -> None:
    first = sparse_split(EPISODES, 10, 5, seed=7)
    again = sparse_split(list(reversed(EPISODES)), 10, 5, seed=7)
    assert first.seg == again.seg and first.ann == again.ann
    other = sparse_split(EPISODES, 10, 5, seed=8)
    assert other.seg != first.seg


def test_seg_and_ann_are_drawn_independently() -> None:
    split = sparse_split(EPISODES, 50, 50, seed=0)
    assert split.seg != split.ann
    overlap = len(split.seg & split.ann)
    # independent 50 % draws of 200 overlap in about 50 trajectories
    assert 30 < overlap < 70
    # Table 4's grid: the ann subset does not depend on the seg percentage
    assert sparse_split(EPISODES, 10, 100, 0).ann == sparse_split(EPISODES, 100, 100, 0).ann
    assert sparse_split(EPISODES, 10, 10, 0).seg == sparse_split(EPISODES, 10, 100, 0).seg


def test_shared_trajectories_stay_together() -> None:
    split = sparse_split(EPISODES, 10, 10, seed=1)
    annotated = split.annotated(EPISODES)
    segmented = split.segmented(EPISODES)
    assert len(annotated) == 3 * len(split.ann)
    assert len(segmented) == 3 * len(split.seg)
    for subset in (annotated, segmented):
        ids = {e.trajectory_id for e in subset}
        assert all(sum(e.trajectory_id == t for e in subset) == 3 for t in ids)


def test_views_keep_what_they_promise() -> None:
    split = sparse_split(EPISODES, 10, 10, seed=1)
    unannotated = split.unannotated(EPISODES)
    assert len(unannotated) == len(EPISODES)
    assert all(not e.is_segmented and e.goal for e in unannotated)
    assert all(e.is_segmented and not e.is_annotated for e in split.segmented(EPISODES))
    assert all(e.is_annotated for e in split.annotated(EPISODES))
    summary = split.summary(EPISODES)
    assert summary["ann_episodes"] == 3 * summary["ann_trajectories"]


def test_zero_percent_is_empty_and_bad_values_fail() -> None:
    split = sparse_split(EPISODES, 0, 0, seed=0)
    assert not split.seg and not split.ann
    for bad in (-1, 100.5, float("nan")):
        with pytest.raises(ValueError, match="percent"):
            sparse_split(EPISODES, bad, 10, seed=0)


def test_needs_annotated_input() -> None:
    with pytest.raises(ValueError, match="annotated"):
        sparse_split([make_episode(0, annotated=False)], 10, 10, seed=0)
