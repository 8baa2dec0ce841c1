"""Level names and the per-level env-seed ranges."""

from __future__ import annotations

import itertools

import pytest

from slhsp.envs.babyai.levels import (
    env_seed,
    level_block,
    level_ids,
    make_level,
    quiet,
    resolve_level,
    short_name,
)
from tests.envs.babyai.conftest import BOSS, SYNTH_SEQ


def test_resolve_level_accepts_short_and_full_names() -> None:
    assert resolve_level("BossLevel") == BOSS
    assert resolve_level(BOSS) == BOSS
    assert resolve_level("synthseq") == SYNTH_SEQ
    assert short_name(BOSS) == "BossLevel"


def test_unknown_level_lists_the_known_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown BabyAI level 'Bos'; known levels: ") as error:
        resolve_level("Bos")
    assert "BossLevel" in str(error.value) and "SynthSeq" in str(error.value)


def test_short_names_and_seed_blocks_are_unique_over_all_levels() -> None:
    ids = level_ids()
    assert len(ids) > 50
    assert len({short_name(i) for i in ids}) == len(ids)
    assert len({level_block(i) for i in ids}) == len(ids)


def test_seed_map_is_pinned() -> None:
    """The map is part of the data format: these values must never change."""
    assert env_seed(BOSS, 0, 0) == 5761951102941528064
    assert env_seed(BOSS, 3, 7) == 5761951102941528064 + 3 * 2**24 + 7
    assert env_seed(SYNTH_SEQ, 0, 0) == level_block(SYNTH_SEQ) * 2**44


def test_levels_and_seeds_never_share_env_seeds() -> None:
    seeds = {}
    for level, user_seed, index in itertools.product((BOSS, SYNTH_SEQ), range(3), range(200)):
        seeds.setdefault(env_seed(level, user_seed, index), []).append((level, user_seed, index))
    assert len(seeds) == 2 * 3 * 200
    assert all(0 <= seed < 2**63 for seed in seeds)


def test_seed_ranges_are_bounded() -> None:
    with pytest.raises(ValueError, match="seed"):
        env_seed(BOSS, 2**20, 0)
    with pytest.raises(ValueError, match="index"):
        env_seed(BOSS, 0, 2**24)
    with pytest.raises(ValueError, match="seed"):
        env_seed(BOSS, -1, 0)


def test_quiet_swallows_the_generators_prints(capfd: pytest.CaptureFixture[str]) -> None:
    env = make_level(BOSS)
    env.reset(seed=env_seed(BOSS, 0, 3))  # this seed rejects a sample and says so
    assert "Sampling rejected" in capfd.readouterr().out
    with quiet():
        env.reset(seed=env_seed(BOSS, 0, 3))
    assert capfd.readouterr().out == ""
