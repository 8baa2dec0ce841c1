"""A method and an environment added from outside the package, through entry points only.

This file is the plugin: ``TOY_METHOD`` (a "most frequent expert action" policy built from the
agent's parts) and ``TOY_ENV`` (the synthetic environment) are registered under the
``slhsp.methods`` and ``slhsp.envs`` entry-point groups by a ``*.dist-info`` folder the test
writes into a temporary ``sys.path`` entry, as ``pip install`` of a plugin would. Nothing in
``slhsp`` names them; they go through ``slhsp data make``, ``slhsp train``, ``slhsp
evaluate`` and ``slhsp experiment compare``.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from slhsp.agent.lockstep import LockstepAgent
from slhsp.agent.parts import ControllerRows, NoTerminator, PrefixBatch
from slhsp.agent.planners import GoalPlanner
from slhsp.agent.policy import Predictions
from slhsp.cli import app
from slhsp.config import AgentConfig, Config, save_config
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.data.store import load_episodes, save_episodes
from slhsp.envs.base import Environment
from slhsp.envs.spec import DataRequest, EnvSpec, Log
from slhsp.methods import Method
from slhsp.training.run import update_metrics
from slhsp.training.synthetic import SPACE, SPEC, SyntheticEnv, synthetic_episodes

FREQUENCIES = "frequencies.json"


# ---- the toy environment ---------------------------------------------------------------------


def _make(count: int, root: str | None, navigator: str) -> list[Environment]:
    return [SyntheticEnv() for _ in range(count)]


def _build(request: DataRequest, log: Log) -> list[str]:
    count, seed = int(request.settings["episodes"]), int(request.settings["seed"])
    episodes = synthetic_episodes(count, seed, env="toy_env")
    save_episodes(request.out, episodes)
    return [f"{len(episodes)} synthetic episodes"]


TOY_ENV = EnvSpec(
    name="toy_env",
    description="the synthetic test environment, as a plugin",
    observation=SPEC,
    action=SPACE,
    make=_make,
    build_data=_build,
    splits=("train", "valid"),
    main_split="valid",
    task_splits=("valid",),
    data_settings={"train": {"episodes": 24, "seed": 0}, "valid": {"episodes": 6, "seed": 1}},
)


# ---- the toy method ----------------------------------------------------------------------------


def _train(config: Config, run_dir: Path, stages: tuple[str, ...], log: Log) -> dict[str, Any]:
    episodes = load_episodes(config.data.train)
    counts = Counter(int(a) for e in episodes for a in e.actions)
    run_dir.mkdir(parents=True, exist_ok=True)
    save_config(config, run_dir / "config.yaml")
    (run_dir / FREQUENCIES).write_text(json.dumps(dict(counts)))
    return update_metrics(run_dir, "count", {"actions": sum(counts.values())})


class FrequencyController:
    """Scores the most frequent expert action highest, whatever it sees."""

    stop_action = None
    start_token = -1

    def __init__(self, run_dir: Path) -> None:
        counts = json.loads((run_dir / FREQUENCIES).read_text())
        self.logits = torch.zeros(SPACE.num_actions)
        for action, count in counts.items():
            self.logits[int(action)] = float(count)
        self.argument = 0

    def start(self, goals: Sequence[str]) -> ControllerRows:
        count = len(goals)
        return ControllerRows(
            previous_action=torch.zeros(count, dtype=torch.long),
            previous_argument=torch.full((count,), NO_ARGUMENT),
        )

    def feed(self, rows: ControllerRows, goals: Sequence[str], prefix: PrefixBatch) -> None:
        """Reads nothing."""

    def condition(self, rows: ControllerRows, which: torch.Tensor, goals: list[str],
                  instructions: list[str], observations: torch.Tensor) -> None:  # fmt: skip
        """Reads no text."""

    def step(
        self, rows: ControllerRows, observations: torch.Tensor, positions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        count = positions.shape[0]
        arguments = torch.zeros(count, 1, SPACE.num_arguments)
        arguments[..., self.argument] = 1.0
        return self.logits.expand(count, 1, -1), arguments

    def teacher_forced(self, episodes: Sequence[Episode], instructions: str) -> Predictions:
        best = int(self.logits.argmax())
        argument = self.argument if best in SPACE.interactions else NO_ARGUMENT
        return [
            (np.full(len(e), best, dtype=np.int64), np.full(len(e), argument, dtype=np.int64))
            for e in episodes
        ]


def _load(run_dir: Path, device: str, config: Any, with_planner: bool) -> LockstepAgent:
    return LockstepAgent(
        GoalPlanner(), FrequencyController(run_dir), NoTerminator(), SPACE, SPEC,
        config or AgentConfig(max_subtask_steps=10), 0.5, device,
    )  # fmt: skip


TOY_METHOD = Method(
    name="toy",
    display_name="most frequent action",
    stages=("count",),
    train=_train,
    load_policy=_load,
    offline_predictor=lambda run_dir, sources: FrequencyController(run_dir).teacher_forced,
    training_stages={"offline": ("count",), "subtasks": ("count",), "tasks": ("count",)},
    inference_stages={"offline": (), "subtasks": (), "tasks": ()},
    output_files={"count": FREQUENCIES},
)


# ---- the test ----------------------------------------------------------------------------------


@pytest.fixture
def plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Register this module's method and environment the way an installed plugin does."""
    site = tmp_path / "site"
    info = site / "toy_plugin-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[slhsp.methods]\ntoy = tests.test_plugins:TOY_METHOD\n\n"
        "[slhsp.envs]\ntoy_env = tests.test_plugins:TOY_ENV\n"
    )
    monkeypatch.syspath_prepend(str(site))
    return tmp_path


def _cli(*args: str) -> str:
    result = CliRunner().invoke(app, list(args))
    assert result.exit_code == 0, result.output
    return result.output


def test_a_plugin_environment_goes_through_data_train_and_evaluate(plugin: Path) -> None:
    from slhsp.registry import env_names

    assert "toy_env" in env_names()
    stores = {}
    for split, count, seed in (("train", 24, 0), ("valid", 6, 1)):
        stores[split] = plugin / f"{split}.npz"
        _cli("data", "make", "--env", "toy_env", "--split", split, "--out", str(stores[split]),
             f"episodes={count}", f"seed={seed}")  # fmt: skip
    run = plugin / "run"
    _cli("train", "--config", "tiny", "--out", str(run), "data.env=toy_env",
         f"data.train={stores['train']}", f"data.valid.valid={stores['valid']}",
         "trainer.num_threads=1")  # fmt: skip
    _cli("evaluate", "--run", str(run), "--split", "valid", "--workers", "1", "--no-progress")
    report = json.loads((run / "eval" / "valid.json").read_text())
    assert report["env"] == "toy_env" and report["tasks"]["count"] == 6
    assert 0 <= report["offline"]["sources"]["plan"]["v_exact"] <= 100


def test_a_plugin_method_goes_through_train_evaluate_and_an_experiment(plugin: Path) -> None:
    from slhsp.registry import method_names

    assert "toy" in method_names()
    store = plugin / "train.npz"
    _cli("data", "make", "--env", "toy_env", "--split", "train", "--out", str(store),
         "episodes=12", "seed=0")  # fmt: skip
    run = plugin / "toy-run"
    _cli("train", "--config", "tiny", "--out", str(run), "method=toy", "data.env=toy_env",
         f"data.train={store}", f"data.valid.valid={store}")  # fmt: skip
    _cli("evaluate", "--run", str(run), "--split", "valid", "--workers", "1", "--no-progress")
    report = json.loads((run / "eval" / "valid.json").read_text())
    expert = load_episodes(store)
    commonest = Counter(int(a) for e in expert for a in e.actions).most_common(1)[0][0]
    share = 100 * sum(int((e.actions == commonest).sum()) for e in expert) / sum(map(len, expert))
    offline = report["offline"]["sources"]["plan"]["v_exact"]
    assert offline <= share + 1e-9  # an interaction also needs its object class
    out = plugin / "results"
    _cli("experiment", "compare", "--env", "toy_env", "--preset", "tiny", "--methods", "toy",
         "--out", str(out), "--workers", "1", "--data", str(plugin / "data"),
         "--no-progress")  # fmt: skip
    table = (out / "toy_env-tiny" / "compare" / "compare.md").read_text()
    row = next(line for line in table.splitlines() if "most frequent action (10 %)" in line)
    assert "n/a" not in row and row.count("|") == 6, table
