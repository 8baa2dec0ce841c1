"""Worker processes: the same outcomes for any worker count, errors reported, stores as sources."""

from __future__ import annotations

from pathlib import Path

import pytest

from slhsp.data.episode import Episode
from slhsp.envs.babyai import ACTION_SPACE
from slhsp.evaluation.environments import EnvironmentSpec
from slhsp.evaluation.parallel import EpisodeSource, OnlineJob, RunPolicy, run_online
from slhsp.evaluation.scripted import RandomPolicy
from tests.training.fixtures import TrainedRun


def test_worker_count_does_not_change_the_outcomes(
    babyai_run: TrainedRun, babyai_stores: tuple[Path, Path]
) -> None:
    source = EpisodeSource(store=babyai_stores[1], limit=4)
    job = OnlineJob("subtasks", batch_size=3)
    policy = RunPolicy(str(babyai_run.folder), with_planner=False)
    envs = EnvironmentSpec("babyai").make
    alone = run_online(policy, envs, source, job, workers=1, progress=False)
    shared = run_online(policy, envs, source, job, workers=2, progress=False)
    order = [(e.episode_id, j) for e in source.load() for j in range(len(e.subtasks))]
    assert [(o.episode_id, o.index) for o in alone] == order and len(order) > 3  # 2+ chunks
    assert shared == alone


def test_the_batch_size_only_changes_how_episodes_are_grouped(
    babyai_valid: list[Episode],
) -> None:
    source = EpisodeSource(episodes=tuple(babyai_valid))
    envs = EnvironmentSpec("babyai").make

    def policy() -> RandomPolicy:
        return RandomPolicy(ACTION_SPACE, seed=3, max_steps=12)

    grouped = run_online(policy, envs, source, OnlineJob("tasks", batch_size=6), progress=False)
    assert [o.episode_id for o in grouped] == [e.episode_id for e in babyai_valid]
    assert all(o.steps == 12 or o.end_reason == "env_done" for o in grouped)


class _Broken:
    """A policy factory that fails in the worker."""

    def __call__(self) -> None:
        raise RuntimeError("no weights here")


@pytest.mark.slow
def test_a_failing_worker_is_reported(babyai_valid: list[Episode]) -> None:
    source = EpisodeSource(episodes=tuple(babyai_valid[:2]))
    with pytest.raises(RuntimeError, match="no weights here"):
        run_online(
            _Broken(), EnvironmentSpec("babyai").make, source, OnlineJob("tasks", batch_size=1),
            workers=2, progress=False,
        )  # fmt: skip


def test_bad_jobs_and_sources_fail_clearly() -> None:
    with pytest.raises(ValueError, match="tasks or subtasks"):
        OnlineJob("episodes")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="at least 1"):
        OnlineJob("tasks", batch_size=0)
    with pytest.raises(ValueError, match="store or episodes"):
        EpisodeSource().load()
    with pytest.raises(ValueError, match="unknown environment"):
        EnvironmentSpec("atari")
