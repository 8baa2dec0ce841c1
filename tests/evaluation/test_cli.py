"""`slhsp evaluate`: the files it writes, reuse of matching results, clear errors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from slhsp.cli import app
from slhsp.provenance import code_version
from tests.training.fixtures import TrainedRun


@pytest.fixture(scope="module")
def run(babyai_run: TrainedRun, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the tiny BabyAI run (the evaluations write into it)."""
    folder = tmp_path_factory.mktemp("eval-run") / "run"
    shutil.copytree(babyai_run.folder, folder)
    return folder


def _evaluate(run: Path, *args: str) -> tuple[int, str]:
    result = CliRunner().invoke(
        app, ["evaluate", "--run", str(run), "--split", "valid", "--limit", "2", "--workers",
              "1", "--no-progress", *args],
    )  # fmt: skip
    return result.exit_code, result.output


def test_evaluate_writes_every_part_and_reuses_only_matching_results(run: Path) -> None:
    code, output = _evaluate(run)
    assert code == 0, output
    folder = run / "eval"
    report = json.loads((folder / "valid.json").read_text())
    assert {"offline", "tasks", "subtasks"} <= set(report) and not report["nav"]
    assert set(report["offline"]["sources"]) == {"plan", "human", "describer"}
    assert report["episodes"] == 2 and report["tasks"]["metrics"]["episodes"] == 2
    assert report["command"].startswith("slhsp evaluate --run") and "seed" in report
    assert report["tasks"]["code"] == code_version()  # which code computed each part
    rows = [json.loads(line) for line in (folder / "valid.jsonl").read_text().splitlines()]
    sections = [row["section"] for row in rows]
    assert sections.count("tasks") == 2 and sections.count("offline") == 3 * 2
    assert sections.count("subtasks") == report["subtasks"]["metrics"]["subtasks"]
    table = (folder / "valid.md").read_text()
    assert "v_exact" in table and "v_task" in table and "v_subtask" in table
    assert table.strip() in output

    code, output = _evaluate(run, "--subtasks", "--reuse")
    assert code == 0 and "subtasks: reused" in output and "tasks: kept" in output
    again = json.loads((folder / "valid.json").read_text())
    assert again["tasks"] == report["tasks"] and again["subtasks"] == report["subtasks"]

    code, output = _evaluate(run, "--online", "agent.max_subtask_steps=5")
    assert code == 0 and "tasks: recomputing" in output and "subtasks: dropped" in output
    changed = json.loads((folder / "valid.json").read_text())
    assert "subtasks" not in changed and changed["offline"] == report["offline"]
    assert changed["agent"]["max_subtask_steps"] == 5


def test_evaluate_checks_the_navigator_and_oracle_options(run: Path) -> None:
    from slhsp.evaluation.runner import EvaluationOptions

    code, output = _evaluate(run, "--nav", "pose", "--subtasks")
    assert code == 2 and "the babyai environment has no navigator" in output
    code, output = _evaluate(run, "--nav", "nowhere", "--subtasks")
    assert code == 2 and "the babyai environment has no navigator" in output
    code, output = _evaluate(run, "--oracle", "plan", "--subtasks")
    assert code == 2 and "whole tasks" in output
    options = EvaluationOptions("valid_unseen", nav="scene", oracles=("manipulation", "plan"))
    assert options.name == "valid_unseen-nav-scene-oracle-plan+manipulation"


def test_evaluate_fails_clearly(run: Path, tmp_path: Path) -> None:
    code, output = _evaluate(run, "--split", "valid_unseen")
    assert code == 2 and "unknown split 'valid_unseen'" in output and "--store" in output
    code, output = _evaluate(run, "--store", str(tmp_path / "none.npz"))
    assert code == 2 and "none.npz: no such episode store" in output
    partial = tmp_path / "partial"
    shutil.copytree(run, partial)
    (partial / "describer" / "done.json").unlink()
    code, output = _evaluate(partial, "--online")
    assert code == 2 and "'describer'" in output
    # the plan oracle needs no describer (BabyAI then refuses oracles: no subgoals tracked)
    code, output = _evaluate(partial, "--online", "--oracle", "plan")
    assert code == 2 and "'describer'" not in output and "subgoals" in output, output
    code, output = _evaluate(partial, "--subtasks", "--offline", "--instructions", "plan")
    assert code == 0, output
    code, output = _evaluate(run, "steps=3")
    assert code == 2 and "agent.KEY=VALUE" in output
    code, output = _evaluate(tmp_path)
    assert code == 2 and "not a run folder" in output


def test_the_readme_python_example_gives_what_evaluate_gives(
    run: Path, babyai_stores: tuple[Path, Path]
) -> None:
    from slhsp.data.store import load_episodes
    from slhsp.envs.babyai import BabyAIEnv
    from slhsp.evaluation.online import run_tasks
    from slhsp.methods import load_policy

    code, output = _evaluate(run, "--online", "--tag", "example")
    assert code == 0, output
    rows = [json.loads(line) for line in (run / "eval" / "valid-example.jsonl").open()]
    agent = load_policy(run)
    episodes = load_episodes(babyai_stores[1])[:2]
    outcomes = run_tasks(agent, [BabyAIEnv() for _ in episodes], episodes)
    assert [(o.episode_id, o.success, o.steps) for o in outcomes] == [
        (r["episode_id"], r["success"], r["steps"]) for r in rows if r["section"] == "tasks"
    ]


def test_results_on_another_store_never_replace_the_split_s_own(
    run: Path, babyai_stores: tuple[Path, Path], tmp_path: Path
) -> None:
    code, output = _evaluate(run)
    assert code == 0, output
    own = json.loads((run / "eval" / "valid.json").read_text())
    other = tmp_path / "other.npz"
    shutil.copy(babyai_stores[1], other)
    code, output = _evaluate(run, "--store", str(other), "--offline")
    assert code == 0, output
    kept = json.loads((run / "eval" / "valid.json").read_text())
    assert kept["tasks"] == own["tasks"] and kept["subtasks"] == own["subtasks"]
    apart = json.loads((run / "eval" / "valid-store-other.json").read_text())
    assert "offline" in apart and "tasks" not in apart


def test_an_unwritable_result_folder_fails_before_any_work(run: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(run, copy)
    shutil.rmtree(copy / "eval", ignore_errors=True)
    (copy / "eval").write_text("a file in the way")  # (permissions do not stop root)
    code, output = _evaluate(copy, "--online")
    assert code == 2 and "cannot write the results there" in output
    assert "tasks:" not in output  # nothing was computed
