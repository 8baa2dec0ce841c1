"""BabyAI's ``EnvSpec``: bot demonstrations of one level, the online env, its pictures."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from slhsp.envs.base import Environment
from slhsp.envs.spec import DataRequest, EnvSpec, Log

SPLITS = ("train", "valid")


@dataclass(frozen=True)
class BabyAIData:
    """The BabyAI demonstrations of an experiment (minigrid's bot, one level)."""

    level: str = "BossLevel"  # BabyAI level (compositional missions: 1-4 subtasks each)
    train_episodes: int = 2000  # bot demonstrations attempted for the train split
    valid_episodes: int = 200  # ... and for the valid split
    train_seed: int = 0  # dataset seed of the train split (selects its env seeds)
    valid_seed: int = 1  # dataset seed of the valid split (distinct: no shared env seeds)

    def __post_init__(self) -> None:
        if self.train_seed == self.valid_seed:
            raise ValueError("the train and valid splits need distinct dataset seeds")
        if self.train_episodes < 1 or self.valid_episodes < 1:
            raise ValueError("each split needs at least one episode")

    def settings(self) -> dict[str, dict[str, Any]]:
        """split -> the data builder's settings (level, episodes, dataset seed)."""
        return {
            "train": {"level": self.level, "episodes": self.train_episodes,
                      "seed": self.train_seed},
            "valid": {"level": self.level, "episodes": self.valid_episodes,
                      "seed": self.valid_seed},
        }  # fmt: skip


def _make(count: int, root: str | None, navigator: str) -> list[Environment]:
    from slhsp.envs.babyai.env import BabyAIEnv

    return [BabyAIEnv() for _ in range(count)]


def _build(request: DataRequest, log: Log) -> list[str]:
    """Bot demonstrations: settings ``level``, ``episodes`` and ``seed`` (the dataset seed)."""
    from slhsp.envs.babyai.demos import write_demo_store
    from slhsp.envs.babyai.levels import resolve_level

    settings = dict(request.settings)
    unknown = set(settings) - {"level", "episodes", "seed"}
    if unknown or "level" not in settings or "episodes" not in settings:
        raise ValueError(
            "BabyAI data takes the settings level=NAME episodes=N [seed=S]"
            + (f" (unknown: {', '.join(sorted(unknown))})" if unknown else "")
        )
    level, count = resolve_level(str(settings["level"])), int(settings["episodes"])
    seed = int(settings.get("seed", 0))
    if count < 1 or seed < 0:
        raise ValueError("BabyAI data needs episodes >= 1 and seed >= 0")
    log(f"data: generating {count} {settings['level']} demonstrations ({request.split}, seed "
        f"{seed})")  # fmt: skip
    request.out.parent.mkdir(parents=True, exist_ok=True)
    demos = write_demo_store(
        level, count, seed, request.out, workers=request.workers, progress=request.progress,
        layout=request.layout,
    )
    return demos.summary_lines()


def _store_name(split: str, settings: Mapping[str, Any]) -> str:
    return f"{settings['level']}-{settings['episodes']}-seed{settings['seed']}.npz"


def _render(*args: Any) -> None:
    from slhsp.envs.babyai.picture import render_episode

    render_episode(*args)


def _spec() -> EnvSpec:
    from slhsp.envs.babyai.env import ACTION_SPACE
    from slhsp.envs.babyai.lexicon import LEXICON
    from slhsp.envs.babyai.observation import OBSERVATION_SPEC, read_observation

    return EnvSpec(
        name="babyai",
        description="BabyAI (minigrid) with its bot's demonstrations; no download",
        observation=OBSERVATION_SPEC,
        action=ACTION_SPACE,
        make=_make,
        build_data=_build,
        splits=SPLITS,
        main_split="valid",
        task_splits=("valid",),
        store_name=_store_name,
        data_settings=BabyAIData().settings(),
        render=_render,
        read_observation=read_observation,
        lexicon=LEXICON,
    )


BABYAI = _spec()
