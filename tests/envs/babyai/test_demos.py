"""Bot demonstrations: subtask invariants, seeds, determinism, stdout silence, failures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.data.store import load_episodes
from slhsp.envs.babyai import demos as demos_module
from slhsp.envs.babyai.demos import (
    DemoFailure,
    DemoSet,
    demonstrate,
    generate_demos,
    report_path,
    write_demo_store,
)
from slhsp.envs.babyai.levels import env_seed, make_level
from slhsp.envs.babyai.mission import LEAF_KINDS, parse_groups
from slhsp.envs.babyai.observation import encode_observation
from tests.envs.babyai.conftest import BOSS, SYNTH_SEQ

KINDS = set(LEAF_KINDS.values())


def leaf_groups(episode: Episode) -> list[tuple[int, ...]]:
    """The episode's subtask -> leaves groups (a merged subtask has one kind per leaf)."""
    num_leaves = sum(len(s.kind.split("+")) for s in episode.subtasks)
    return parse_groups(str(episode.info["subtask_leaves"]), num_leaves)


def assert_demo_invariants(demos: DemoSet) -> None:
    """Subtasks ordered, contiguous, non-empty, ending at the last step; ids and info right."""
    assert demos.episodes
    for episode in demos.episodes:
        assert episode.env == "babyai"
        assert episode.info["level"] == demos.level_id
        assert episode.episode_id == episode.trajectory_id
        assert episode.episode_id.endswith(f"/{episode.info['seed']}")
        assert (episode.action_args == NO_ARGUMENT).all()
        assert ((episode.actions >= 0) & (episode.actions < 6)).all()  # never `done`
        starts = [s.start for s in episode.subtasks]
        ends = [s.end for s in episode.subtasks]
        assert starts[0] == 0 and ends[-1] == len(episode) - 1
        assert all(end >= start for start, end in zip(starts, ends, strict=True))
        assert starts[1:] == [end + 1 for end in ends[:-1]]
        groups = leaf_groups(episode)
        assert len(groups) == len(episode.subtasks)
        for subtask, group in zip(episode.subtasks, groups, strict=True):
            kinds = subtask.kind.split("+")
            assert set(kinds) <= KINDS and len(kinds) == len(group)
            assert subtask.instruction is not None
            for part in subtask.instruction.split(" and "):
                assert part in episode.goal  # leaf texts are those the mission was built from


def test_demos_keep_the_subtask_invariants(boss_demos: DemoSet) -> None:
    assert boss_demos.failures == []
    assert len(boss_demos.episodes) == 12
    assert_demo_invariants(boss_demos)
    seeds = [episode.info["seed"] for episode in boss_demos.episodes]
    assert seeds == [env_seed(BOSS, 0, i) for i in range(12)]


def test_some_and_mission_is_done_out_of_text_order(boss_demos: DemoSet) -> None:

    def first_leaves(episode: Episode) -> list[int]:
        return [group[0] for group in leaf_groups(episode)]

    reordered = [e for e in boss_demos.episodes if first_leaves(e) != sorted(first_leaves(e))]
    assert reordered, "expected an And/After mission completed out of text order"
    assert all(" and " in e.goal or " after you " in e.goal for e in reordered)


def test_same_seed_gives_identical_files(tmp_path: Path) -> None:
    first = write_demo_store(SYNTH_SEQ, 6, 0, tmp_path / "a.npz", workers=1, progress=False)
    write_demo_store(SYNTH_SEQ, 6, 0, tmp_path / "b.npz", workers=1, progress=False)
    write_demo_store(SYNTH_SEQ, 6, 1, tmp_path / "c.npz", workers=1, progress=False)
    a, b, c = ((tmp_path / f"{n}.npz").read_bytes() for n in "abc")
    assert a == b and a != c
    assert (
        report_path(tmp_path / "a.npz").read_bytes() == report_path(tmp_path / "b.npz").read_bytes()
    )
    stored = load_episodes(tmp_path / "a.npz")
    assert [e.episode_id for e in stored] == [e.episode_id for e in first.episodes]


def test_worker_count_does_not_change_the_file(tmp_path: Path) -> None:
    write_demo_store(BOSS, 4, 2, tmp_path / "one.npz", workers=1, progress=False)
    write_demo_store(BOSS, 4, 2, tmp_path / "two.npz", workers=2, progress=False)
    assert (tmp_path / "one.npz").read_bytes() == (tmp_path / "two.npz").read_bytes()


def test_levels_do_not_share_tasks() -> None:
    boss = generate_demos(BOSS, 3, seed=0, workers=1, progress=False)
    synth = generate_demos(SYNTH_SEQ, 3, seed=0, workers=1, progress=False)
    assert not {e.info["seed"] for e in boss.episodes} & {e.info["seed"] for e in synth.episodes}
    assert not {e.goal for e in boss.episodes} & {e.goal for e in synth.episodes}


def test_generation_prints_nothing_to_stdout(capfd: pytest.CaptureFixture[str]) -> None:
    # index 3 of seed 0 makes BossLevel's generator print "Sampling rejected" (see test_levels)
    generate_demos(BOSS, 4, seed=0, workers=1, progress=True)
    captured = capfd.readouterr()
    assert captured.out == ""
    assert "demo" in captured.err  # the progress bar goes to stderr


class _StopsAtOnce:
    def __init__(self, env: object) -> None:
        self.env = env

    def replan(self) -> int:
        return 6  # done


class _Raises(_StopsAtOnce):
    def replan(self) -> int:
        raise AssertionError("lost")


class _Spins(_StopsAtOnce):
    def replan(self) -> int:
        return 0  # left, forever


@pytest.mark.parametrize(
    ("bot", "reason"),
    [
        (_StopsAtOnce, "bot stopped before the mission was achieved"),
        (_Raises, "bot error: AssertionError: lost"),
        (_Spins, "step limit"),
    ],
)
def test_bot_failures_are_reported(monkeypatch: pytest.MonkeyPatch, bot: type, reason: str) -> None:
    monkeypatch.setattr(demos_module, "BabyAIBot", bot)
    outcome = demonstrate(make_level(BOSS), BOSS, 5, env_seed(BOSS, 0, 5))
    assert isinstance(outcome, DemoFailure)
    assert outcome.index == 5 and outcome.seed == env_seed(BOSS, 0, 5)
    assert reason in outcome.reason


def test_failed_seeds_are_counted_and_left_out(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real_bot = demos_module.BabyAIBot
    failing_seed = env_seed(BOSS, 0, 1)

    def bot_failing_on_one_seed(env: object) -> object:
        if env.unwrapped.np_random_seed == failing_seed:  # type: ignore[attr-defined]
            return _Raises(env)
        return real_bot(env)

    monkeypatch.setattr(demos_module, "BabyAIBot", bot_failing_on_one_seed)
    demos = write_demo_store(BOSS, 3, 0, tmp_path / "d.npz", workers=1, progress=False)
    assert demos.attempted == 3 and len(demos.episodes) == 2
    assert [f.index for f in demos.failures] == [1]
    assert demos.success_rate == pytest.approx(2 / 3)
    assert len(load_episodes(tmp_path / "d.npz")) == 2
    assert "bot success: 2/3" in "\n".join(demos.summary_lines())
    report = demos.report()
    assert report["stored"] == 2 and report["failures"][0]["seed"] == failing_seed


def test_all_failed_writes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(demos_module, "BabyAIBot", _StopsAtOnce)
    with pytest.raises(RuntimeError, match="failed on all 2 seeds"):
        write_demo_store(BOSS, 2, 0, tmp_path / "none.npz", workers=1, progress=False)
    assert not (tmp_path / "none.npz").exists()


def test_episode_observations_are_those_before_each_action(boss_demos: DemoSet) -> None:
    episode = boss_demos.episodes[0]
    env = make_level(BOSS)
    observation, _ = env.reset(seed=int(episode.info["seed"]))
    for t, action in enumerate(episode.actions):
        assert np.array_equal(encode_observation(observation), episode.observations[t])
        observation, *_ = env.step(int(action))
