"""Where an experiment's data, runs and results live, and the configuration of each run.

``Setup`` holds the command's choices (environment, preset, seeds, workers, folders). Its
results folder is ``<out>/<env>-<preset>/``: the runs of every experiment under ``runs/``
(shared, see :mod:`slhsp.experiments.registry`) and each experiment's tables and figures under
``<name>/``.

Data. BabyAI stores are generated on first use from :class:`BabyAIData` (level, sizes and
dataset seeds, distinct per split) into ``<data>/<level>-<episodes>-seed<seed>.npz``, so a
store's name says what it holds; ALFRED stores (train, valid_seen, valid_unseen) are built by
the ALFRED episodes builder into ``<data>/<split>.npz`` when missing.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from slhsp.config import Config, load_config
from slhsp.experiments.registry import RunSpec

Log = Callable[[str], None]
ALFRED_SPLITS = ("train", "valid_seen", "valid_unseen")
BABYAI_SPLITS = ("train", "valid")


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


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

    def sizes(self) -> dict[str, tuple[int, int]]:
        """split -> (episodes, dataset seed)."""
        return {
            "train": (self.train_episodes, self.train_seed),
            "valid": (self.valid_episodes, self.valid_seed),
        }


@dataclass(frozen=True)
class Setup:
    """What an experiment command was asked for, and the folders it uses."""

    env: str
    preset: str
    seeds: int = 1
    out: Path = Path("results")
    workers: int = field(default_factory=default_workers)
    limit: int | None = None  # evaluate only the first N episodes of each split
    alfred_root: str | None = None
    data_dir: Path | None = None  # default: data/<env>
    babyai: BabyAIData = field(default_factory=BabyAIData)
    progress: bool = True
    root_dir: Path | None = None  # default: <out>/<env>-<preset name>
    methods: tuple[str, ...] | None = None  # train and evaluate only these methods' runs

    def __post_init__(self) -> None:
        if self.env not in ("alfred", "babyai"):
            raise ValueError(f"--env {self.env!r}: choose alfred or babyai")
        from slhsp.experiments.registry import METHOD_NAMES

        unknown = [m for m in self.methods or () if m not in METHOD_NAMES]
        if unknown:
            raise ValueError(
                f"--methods: unknown {', '.join(unknown)}; methods: {', '.join(METHOD_NAMES)}"
            )
        if self.seeds < 1:
            raise ValueError("--seeds must be at least 1")
        if self.workers < 1:
            raise ValueError("--workers must be at least 1")
        if self.limit is not None and self.limit < 1:
            raise ValueError("--limit must be at least 1")

    @property
    def preset_name(self) -> str:
        """The preset's name (a YAML file's stem)."""
        path = Path(self.preset)
        return path.stem if path.suffix in (".yaml", ".yml") else self.preset

    @property
    def root(self) -> Path:
        """The results folder of this environment and preset."""
        return self.root_dir or self.out / f"{self.env}-{self.preset_name}"

    @property
    def runs_dir(self) -> Path:
        """Where every run of every experiment lives."""
        return self.root / "runs"

    @property
    def data(self) -> Path:
        """The folder of the episode stores."""
        return self.data_dir or Path("data") / self.env

    @property
    def seed_list(self) -> list[int]:
        """The run seeds: 0 .. seeds - 1."""
        return list(range(self.seeds))

    def run_dir(self, run: RunSpec) -> Path:
        """The folder of one run."""
        return self.runs_dir / run.name

    def stores(self) -> dict[str, Path]:
        """split -> episode store (absolute paths; they may not exist yet)."""
        if self.env == "alfred":
            return {split: (self.data / f"{split}.npz").resolve() for split in ALFRED_SPLITS}
        spec = self.babyai
        return {
            split: (self.data / f"{spec.level}-{count}-seed{seed}.npz").resolve()
            for split, (count, seed) in spec.sizes().items()
        }

    def valid_splits(self) -> list[str]:
        """The validation split names of this environment."""
        return [split for split in self.stores() if split != "train"]

    def config(self, run: RunSpec) -> Config:
        """The preset with this run's method, seed, annotation setting and stores."""
        config = load_config(self.preset, run.overrides())
        stores = self.stores()
        config.data.env = self.env  # type: ignore[assignment]
        config.data.train = str(stores["train"])
        config.data.valid = {split: str(stores[split]) for split in self.valid_splits()}
        if not self.progress:
            config.trainer.progress = False
        return config


def missing_stores(setup: Setup) -> list[str]:
    """The splits whose episode store does not exist yet."""
    return [split for split, path in setup.stores().items() if not path.is_file()]


def prepare_stores(setup: Setup, log: Log) -> dict[str, Path]:
    """Make every missing store of the setup (BabyAI: generate; ALFRED: build); the stores."""
    stores = setup.stores()
    for split in missing_stores(setup):
        path = stores[split]
        if setup.env == "babyai":
            _generate_babyai(setup, split, path, log)
        else:
            _build_alfred(setup, split, path, log)
    return stores


def _generate_babyai(setup: Setup, split: str, path: Path, log: Log) -> None:
    from slhsp.envs.babyai.demos import write_demo_store
    from slhsp.envs.babyai.levels import resolve_level

    count, seed = setup.babyai.sizes()[split]
    level = resolve_level(setup.babyai.level)
    log(f"data: generating {count} {setup.babyai.level} demonstrations ({split}, seed {seed})")
    path.parent.mkdir(parents=True, exist_ok=True)
    demos = write_demo_store(
        level, count, seed, path, workers=setup.workers, progress=setup.progress
    )
    log(f"data: {path} ({len(demos.episodes)} stored of {count} attempted)")
    for line in demos.summary_lines():
        log(f"data:   {line}")


def _build_alfred(setup: Setup, split: str, path: Path, log: Log) -> None:
    from slhsp.data.store import save_episodes
    from slhsp.envs.alfred.episodes import build_episodes

    log(f"data: building ALFRED {split} episodes into {path}")
    report = build_episodes(
        split, setup.alfred_root, workers=setup.workers, skip_bad=True, progress=setup.progress
    )
    if not report.episodes:
        raise ValueError(f"no episodes built for ALFRED split {split}")
    save_episodes(path, report.episodes)
    log(f"data: {path} ({len(report.episodes)} episodes, {len(report.skipped)} trials skipped)")
