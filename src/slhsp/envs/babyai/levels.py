"""BabyAI levels: name resolution, the stable (level, seed, index) -> env seed map, creation.

Every BabyAI level of ``minigrid`` draws its task from the env seed alone, and different levels
that share a generator (SynthSeq and BossLevel are both ``LevelGen``) build the same grid from
the same seed. To keep the demonstrations of different levels apart, each level owns its own
range of env seeds::

    env_seed = level_block(level_id) * 2**44 + user_seed * 2**24 + index

where ``level_block`` is ``zlib.crc32(level_id) mod 2**19`` (a fixed function of the gymnasium id,
e.g. ``"BabyAI-BossLevel-v0"``, checked collision-free over every registered level by the tests),
``0 <= user_seed < 2**20`` and ``0 <= index < 2**24``. Distinct (level, user seed, index) triples
therefore give distinct env seeds, all below 2**63. The map is part of the data format: changing
it changes every dataset, so it never changes.
"""

from __future__ import annotations

import contextlib
import io
import zlib
from collections.abc import Iterator

import gymnasium
import minigrid  # noqa: F401  (registers the BabyAI levels with gymnasium)
from minigrid.envs.babyai.core.roomgrid_level import RoomGridLevel

LEVEL_PREFIX = "BabyAI-"
BLOCK_BITS = 19
USER_SEED_BITS = 20
INDEX_BITS = 24


UNSOLVED = {
    "BabyAI-KeyInBox-v0": "minigrid's bot asserts on every seed",
    "BabyAI-PutNextS5N2Carrying-v1": "minigrid's bot finds no matching object on every seed",
    "BabyAI-PutNextS6N3Carrying-v1": "minigrid's bot finds no matching object on every seed",
    "BabyAI-PutNextS7N4Carrying-v1": "minigrid's bot finds no matching object on every seed",
}
"""Levels minigrid registers whose bot gives no demonstration (slow test: every other level
gives some), left out of the known levels."""


def level_ids() -> list[str]:
    """Gymnasium ids of the BabyAI levels the bot demonstrates, in registration order."""
    return [
        env_id
        for env_id in gymnasium.registry
        if env_id.startswith(LEVEL_PREFIX) and env_id not in UNSOLVED
    ]


def short_name(level_id: str) -> str:
    """``"BabyAI-BossLevel-v0"`` -> ``"BossLevel"``."""
    return level_id.removeprefix(LEVEL_PREFIX).rsplit("-v", 1)[0]


def resolve_level(name: str) -> str:
    """The gymnasium id of the level called ``name`` ("BossLevel" or "BabyAI-BossLevel-v0")."""
    ids = level_ids()
    if name in ids:
        return name
    by_short = {short_name(env_id).lower(): env_id for env_id in ids}
    by_id = {env_id.lower(): env_id for env_id in ids}
    found = by_short.get(name.lower()) or by_id.get(name.lower())
    if found is None:
        for unsolved, why in UNSOLVED.items():
            if name.lower() in (unsolved.lower(), short_name(unsolved).lower()):
                raise ValueError(f"BabyAI level {name!r} has no demonstrations: {why}")
        known = ", ".join(short_name(env_id) for env_id in ids)
        raise ValueError(f"unknown BabyAI level {name!r}; known levels: {known}")
    return found


def level_block(level_id: str) -> int:
    """The level's block of env seeds (a fixed hash of its gymnasium id)."""
    return zlib.crc32(level_id.encode("utf-8")) % (1 << BLOCK_BITS)


def env_seed(level_id: str, user_seed: int, index: int) -> int:
    """The env seed of demonstration ``index`` of ``level_id`` generated with ``user_seed``."""
    if not 0 <= user_seed < (1 << USER_SEED_BITS):
        raise ValueError(f"seed {user_seed} out of range: use 0 <= seed < {1 << USER_SEED_BITS}")
    if not 0 <= index < (1 << INDEX_BITS):
        raise ValueError(f"episode index {index} out of range: at most {1 << INDEX_BITS} episodes")
    block = level_block(level_id)
    return (block << (USER_SEED_BITS + INDEX_BITS)) | (user_seed << INDEX_BITS) | index


def make_level(level_id: str) -> RoomGridLevel:
    """A fresh, unwrapped instance of the level (no gymnasium wrappers or checker)."""
    env = gymnasium.make(level_id, disable_env_checker=True).unwrapped
    if not isinstance(env, RoomGridLevel):
        raise ValueError(f"{level_id} is not a BabyAI room-grid level")
    return env


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Swallow what the level generator prints ("Sampling rejected: ...") to stdout."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield
