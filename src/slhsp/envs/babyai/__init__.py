"""BabyAI (minigrid): bot demonstrations with the mission's leaves as subtasks, and an online env.

- ``levels``: level names, the stable per-level env-seed ranges, level creation;
- ``mission``: leaf instructions, their completion order and merging, fresh leaf checks;
- ``observation``: the categorical [50, 3] observation and its spec;
- ``demos``: the bot's demonstrations as Episodes, generated on all cores;
- ``env``: ``BabyAIEnv``, the ``Environment`` that replays and checks those tasks.
"""

from slhsp.envs.babyai.demos import DemoFailure, DemoSet, generate_demos, write_demo_store
from slhsp.envs.babyai.env import ACTION_SPACE, BabyAIEnv
from slhsp.envs.babyai.levels import env_seed, level_ids, resolve_level
from slhsp.envs.babyai.observation import OBSERVATION_SPEC

__all__ = [
    "ACTION_SPACE",
    "OBSERVATION_SPEC",
    "BabyAIEnv",
    "DemoFailure",
    "DemoSet",
    "env_seed",
    "generate_demos",
    "level_ids",
    "resolve_level",
    "write_demo_store",
]
