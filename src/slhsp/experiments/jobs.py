"""Doing one registry item: training a run's stages, or computing one evaluation, once.

Finished work is recognised without redoing it:

- a stage is finished when :func:`slhsp.training.run.stage_finished` says so (the trainer's
  ``done.json`` and weights, or the output file of a stage without weights, named by the
  method's record, and its entry in ``metrics.json``);
- an evaluation is finished when ``RUN/eval/<split>[-nav]-<part>.json`` holds its section with
  a fingerprint (config, store, limit, settings and the weights of the networks the part
  reads: :func:`~slhsp.experiments.registry.inference_stages`) equal to the current one. A
  stage trained later that the part does not read (the describer, after a subtask
  evaluation) does not make it stale.

Online parts run through :func:`slhsp.evaluation.runner.evaluate_run` (one file per part,
``tag`` = the part's name, so sections of different parts never drop each other). Offline
``v_exact`` with plan texts is computed here with the networks it needs alone (SLHSP: skills
and prior; the baselines: their policy), because the runner's offline part loads the whole
agent and would need the describer (and the separator) trained first. ``tsne`` samples and
embeds skills (:mod:`slhsp.viz.tsne`).
"""

from __future__ import annotations

import json
import shlex
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from slhsp.config import read_run_config
from slhsp.data.episode import Episode
from slhsp.data.store import load_episodes
from slhsp.experiments.registry import EvalSpec, inference_stages, training_stages
from slhsp.experiments.setup import Setup
from slhsp.log import Log
from slhsp.methods import find_method, run_method
from slhsp.provenance import code_version
from slhsp.training.run import stage_finished as training_stage_finished
from slhsp.training.run import with_step_texts

OFFLINE_SOURCES = ("plan", "human")
"""Instructions of offline ``v_exact``: plan texts (the headline figure) and the human ones."""
TSNE_PER_KIND = 100
TSNE_PERPLEXITY = 20.0


def stage_finished(run_dir: Path, method: str, stage: str) -> bool:
    """Whether ``stage`` of ``method`` finished in ``run_dir`` (weights or output file, and
    its metrics)."""
    output = find_method(method).output_files.get(stage)
    return training_stage_finished(run_dir, stage, output)


def missing_stages(run_dir: Path, method: str, stages: Sequence[str]) -> list[str]:
    """The stages of ``stages`` not finished in ``run_dir``."""
    return [stage for stage in stages if not stage_finished(run_dir, method, stage)]


def result_path(run_dir: Path, evaluation: EvalSpec) -> Path:
    """The JSON file of an evaluation's result."""
    return run_dir / "eval" / f"{evaluation.file_stem}.json"


def _options(setup: Setup, evaluation: EvalSpec) -> Any:
    from slhsp.evaluation.runner import EvaluationOptions

    part = evaluation.part
    return EvaluationOptions(
        split=evaluation.split,
        offline=part == "offline",
        tasks=part == "tasks",
        subtasks=part == "subtasks",
        nav=evaluation.nav,
        oracles=evaluation.oracles,
        workers=setup.workers,
        limit=setup.limit,
        alfred_root=setup.alfred_root,
        reuse=True,
        sources=OFFLINE_SOURCES if part == "offline" else ("plan", "human", "describer"),
        tag=part,
        progress=setup.progress,
    )


def current_fingerprint(setup: Setup, evaluation: EvalSpec) -> dict[str, Any]:
    """What the evaluation's results depend on now (the runner's fingerprint of its part)."""
    from slhsp.evaluation.runner import fingerprint, split_store

    run_dir = setup.run_dir(evaluation.run)
    config = read_run_config(run_dir / "config.yaml")
    store = split_store(run_dir, config, evaluation.split)
    part = "offline" if evaluation.part in ("offline", "tsne") else evaluation.part
    record = fingerprint(run_dir, store, _options(setup, evaluation), part)
    if evaluation.part == "tsne":
        record["sources"] = ["tsne", TSNE_PER_KIND, TSNE_PERPLEXITY]
    return record


def same_inputs(stored: Any, current: dict[str, Any], stages: Sequence[str]) -> bool:
    """Whether two fingerprints agree, comparing only the weights of ``stages``."""
    if not isinstance(stored, dict):
        return False

    def relevant(record: dict[str, Any]) -> dict[str, Any]:
        weights = record.get("weights", {})
        return {**record, "weights": {s: weights.get(s) for s in stages}}

    return relevant(stored) == relevant(current)


def read_section(path: Path, part: str) -> dict[str, Any] | None:
    """The ``part`` section of a result file (None when absent or unreadable)."""
    if not path.is_file():
        return None
    try:
        value = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    section = value.get(part) if isinstance(value, dict) else None
    return section if isinstance(section, dict) else None


def evaluation_done(setup: Setup, evaluation: EvalSpec) -> bool:
    """Whether a current result of ``evaluation`` is on disk."""
    run_dir = setup.run_dir(evaluation.run)
    method = evaluation.run.method
    if missing_stages(run_dir, method, training_stages(method, evaluation.part)):
        return False
    section = read_section(result_path(run_dir, evaluation), evaluation.part)
    if section is None:
        return False
    stages = inference_stages(evaluation.run.method, evaluation.part)
    return same_inputs(section.get("fingerprint"), current_fingerprint(setup, evaluation), stages)


def run_evaluation(setup: Setup, evaluation: EvalSpec, log: Log) -> None:
    """Compute ``evaluation`` and write its result file."""
    run_dir = setup.run_dir(evaluation.run)
    if evaluation.part in ("tasks", "subtasks"):
        from slhsp.evaluation.runner import evaluate_run

        words = ["slhsp", "evaluate", "--run", str(run_dir), "--split", evaluation.split]
        words += ["--online" if evaluation.part == "tasks" else "--subtasks", "--reuse"]
        words += ["--nav", evaluation.nav] if evaluation.nav else []
        words += [word for name in evaluation.oracles for word in ("--oracle", name)]
        words += ["--tag", evaluation.part, "--workers", str(setup.workers)]
        words += ["--limit", str(setup.limit)] if setup.limit is not None else []
        evaluate_run(run_dir, _options(setup, evaluation), shlex.join(words), log)
        return
    started = time.perf_counter()
    episodes = split_episodes(setup, evaluation)
    if evaluation.part == "offline":
        section = offline_section(run_dir, episodes, log)
    else:
        from slhsp.viz.tsne import tsne_section

        section = tsne_section(run_dir, episodes, TSNE_PER_KIND, TSNE_PERPLEXITY, seed=0)
    section["seconds"] = round(time.perf_counter() - started, 2)
    section["fingerprint"] = current_fingerprint(setup, evaluation)
    section["code"] = code_version()
    record = {
        "run": str(run_dir),
        "method": evaluation.run.method,
        "split": evaluation.split,
        "episodes": len(episodes),
        "limit": setup.limit,
        "seed": evaluation.run.seed,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        evaluation.part: section,
    }
    from slhsp.evaluation.report import write_json

    write_json(result_path(run_dir, evaluation), record)


def split_episodes(setup: Setup, evaluation: EvalSpec) -> list[Episode]:
    """The episodes of the evaluation's split (the first ``--limit``)."""
    from slhsp.evaluation.runner import split_store

    run_dir = setup.run_dir(evaluation.run)
    config = read_run_config(run_dir / "config.yaml")
    stored = load_episodes(split_store(run_dir, config, evaluation.split))[: setup.limit]
    episodes = with_step_texts(stored, config.data)
    return [e for e in episodes if e.is_segmented]


def offline_section(run_dir: Path, episodes: Sequence[Episode], log: Log) -> dict[str, Any]:
    """Offline ``v_exact`` for each of ``OFFLINE_SOURCES``, in the runner's section layout."""
    from slhsp.evaluation.offline import evaluate_offline

    results = evaluate_offline(offline_predictor(run_dir), episodes, OFFLINE_SOURCES, log)
    return {"sources": {r.source: r.metrics for r in results}}


def offline_predictor(run_dir: Path) -> Callable[[Sequence[Episode], str], Any]:
    """Teacher-forced predictions from the networks offline ``v_exact`` needs, and no others."""
    return run_method(run_dir).offline_predictor(run_dir, OFFLINE_SOURCES)


def metrics_of(setup: Setup, evaluation: EvalSpec) -> dict[str, Any] | None:
    """The metrics of a finished evaluation (None when it is not done)."""
    run_dir = setup.run_dir(evaluation.run)
    section = read_section(result_path(run_dir, evaluation), evaluation.part)
    if section is None or not evaluation_done(setup, evaluation):
        return None
    if evaluation.part == "offline":  # plan-text metrics, then "human/<key>" ones
        sources = section["sources"]
        human = {f"human/{key}": value for key, value in sources.get("human", {}).items()}
        return {**sources["plan"], **human}
    if evaluation.part == "tsne":
        return section
    return section["metrics"]
