"""Where an experiment's data, runs and results live, and the configuration of each run.

``Setup`` holds the command's choices (environment, preset, seeds, workers, folders). Its
results folder is ``<out>/<env>-<preset>/``: the runs of every experiment under ``runs/``
(shared, see :mod:`slhsp.experiments.registry`) and each experiment's tables and figures under
``<name>/``.

Data. Each split's store is built on first use by the environment's data builder
(``EnvSpec.build_data``) with its settings (the environment's defaults, or ``data_settings``:
BabyAI's level, sizes and dataset seeds, distinct per split, from
:class:`~slhsp.envs.babyai.spec.BabyAIData`), into ``<data>/<EnvSpec.store_name>``: BabyAI's
``<level>-<episodes>-seed<seed>.npz`` says what it holds, ALFRED's is ``<split>.npz``.

Observations (``obs``). ``symbolic``: the environment's own; ``features``: its ``<env>-features``
record (ALFRED's ResNet-18 frame features, ``alfred-features``): the stores, the runs' data
environment and the folders (``data/<env>-features``, ``<out>/<env>-features-<preset>``) are
that record's, while ``env`` (tables, splits, the paper's numbers) stays the benchmark's. Only
offline evaluations run on features (:func:`check_obs`: Table 4 and Figure 4).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slhsp.config import Config, load_config
from slhsp.envs.spec import DataRequest, EnvSpec
from slhsp.experiments.registry import EvalSpec, RunSpec
from slhsp.log import Log
from slhsp.machine import cores
from slhsp.registry import env_names, find_env, method_names

OBSERVATIONS = ("symbolic", "features")
"""What ``--obs`` chooses: the environment's own observations, or its ``<env>-features`` record."""
RENAVIGATED_STORES = {"scene": "train-scene.npz", "perturbed": "train-perturbed.npz"}
"""The renavigated train store under an experiment's data folder (``data.renavigated``), by
``data.renavigation`` (the data builder's ``renavigation`` setting that makes it)."""


@dataclass(frozen=True)
class Setup:
    """What an experiment command was asked for, and the folders it uses."""

    env: str
    preset: str
    seeds: int = 1
    out: Path = Path("results")
    workers: int = field(default_factory=cores)
    limit: int | None = None  # evaluate only the first N episodes of each split
    alfred_root: str | None = None
    data_dir: Path | None = None  # default: data/<env>
    data_settings: Mapping[str, Mapping[str, Any]] | None = None  # split -> builder settings
    progress: bool = True
    root_dir: Path | None = None  # default: <out>/<env>-<preset name>
    methods: tuple[str, ...] | None = None  # train and evaluate only these methods' runs
    obs: str = "symbolic"  # see OBSERVATIONS

    def __post_init__(self) -> None:
        if self.env not in env_names():
            raise ValueError(f"--env {self.env!r}: choose from {', '.join(env_names())}")
        if self.obs not in OBSERVATIONS:
            raise ValueError(f"--obs {self.obs!r}: choose from {', '.join(OBSERVATIONS)}")
        if self.data_env not in env_names():
            raise ValueError(f"--obs {self.obs}: {self.env} has no {self.data_env} environment "
                             "(ALFRED's ResNet-18 features: --env alfred)")  # fmt: skip
        unknown = [m for m in self.methods or () if m not in method_names()]
        if unknown:
            raise ValueError(
                f"--methods: unknown {', '.join(unknown)}; methods: {', '.join(method_names())}"
            )
        if self.seeds < 1:
            raise ValueError("--seeds must be at least 1")
        if self.workers < 1:
            raise ValueError("--workers must be at least 1")
        if self.limit is not None and self.limit < 1:
            raise ValueError("--limit must be at least 1")

    @property
    def data_env(self) -> str:
        """The environment of the stores and runs: ``env``, or ``<env>-features``."""
        return self.env if self.obs == "symbolic" else f"{self.env}-{self.obs}"

    @property
    def preset_name(self) -> str:
        """The preset's name (a YAML file's stem)."""
        path = Path(self.preset)
        return path.stem if path.suffix in (".yaml", ".yml") else self.preset

    @property
    def root(self) -> Path:
        """The results folder of this environment and preset."""
        return self.root_dir or self.out / f"{self.data_env}-{self.preset_name}"

    @property
    def runs_dir(self) -> Path:
        """Where every run of every experiment lives."""
        return self.root / "runs"

    @property
    def data(self) -> Path:
        """The folder of the episode stores."""
        return self.data_dir or Path("data") / self.data_env

    @property
    def seed_list(self) -> list[int]:
        """The run seeds: 0 .. seeds - 1."""
        return list(range(self.seeds))

    def run_dir(self, run: RunSpec) -> Path:
        """The folder of one run."""
        return self.runs_dir / run.name

    @property
    def spec(self) -> EnvSpec:
        """The record of the stores' environment (``data_env``)."""
        return find_env(self.data_env)

    def settings(self, split: str) -> Mapping[str, Any]:
        """The data builder's settings of ``split``."""
        chosen = self.data_settings if self.data_settings is not None else self.spec.data_settings
        return chosen.get(split, {})

    def stores(self) -> dict[str, Path]:
        """split -> episode store (absolute paths; they may not exist yet)."""
        spec = self.spec
        return {
            split: (self.data / spec.store_name(split, self.settings(split))).resolve()
            for split in spec.splits
        }

    def renavigated_store(self) -> Path | None:
        """The renavigated train store (absolute; it may not exist yet) where the preset
        learns from one (``data.renavigated``), else None."""
        data = load_config(self.preset).data
        if not data.renavigated:
            return None
        return (self.data / RENAVIGATED_STORES[data.renavigation]).resolve()

    def valid_splits(self) -> list[str]:
        """The validation split names of this environment."""
        return [split for split in self.stores() if split != "train"]

    def config(self, run: RunSpec) -> Config:
        """The preset with this run's method, seed, annotation setting and stores."""
        config = load_config(self.preset, run.overrides())
        stores = self.stores()
        config.data.env = self.data_env
        config.data.train = str(stores["train"])
        config.data.valid = {split: str(stores[split]) for split in self.valid_splits()}
        renavigated = self.renavigated_store()
        if renavigated is not None:
            config.data.renavigated = str(renavigated)
        if not self.progress:
            config.trainer.progress = False
        return config


def check_obs(setup: Setup, name: str, evaluations: Sequence[EvalSpec]) -> None:
    """ValueError when ``--obs features`` is asked of an experiment that evaluates online."""
    online = sorted({e.part for e in evaluations if e.part != "offline"})
    if setup.obs != "symbolic" and online:
        raise ValueError(
            f"--obs {setup.obs}: {name} evaluates {', '.join(online)}, which needs a simulator "
            "that renders frames (the symbolic simulator does not); on features run the offline "
            "experiments table4 and fig4"
        )


def missing_stores(setup: Setup) -> list[str]:
    """The splits whose episode store does not exist yet."""
    return [split for split, path in setup.stores().items() if not path.is_file()]


def prepare_stores(setup: Setup, log: Log) -> dict[str, Path]:
    """Make every missing store of the setup with the environment's data builder; the stores."""
    stores = setup.stores()
    for split in missing_stores(setup):
        request = DataRequest(
            split, stores[split], setup.alfred_root, setup.workers, setup.progress,
            setup.settings(split),
        )  # fmt: skip
        for line in setup.spec.build_data(request, log):
            log(f"data:   {line}")
        log(f"data: {stores[split]}")
    renavigated = setup.renavigated_store()
    if renavigated is not None and not renavigated.is_file():
        kind = load_config(setup.preset).data.renavigation
        settings = {**setup.settings("train"), "renavigation": kind}
        request = DataRequest(
            "train", renavigated, setup.alfred_root, setup.workers, setup.progress, settings
        )
        for line in setup.spec.build_data(request, log):
            log(f"data:   {line}")
        log(f"data: {renavigated}")
    return stores
