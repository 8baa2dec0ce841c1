"""Running an experiment: data, then each run's stages and evaluations, then its files.

:func:`run_experiment` makes the missing episode stores, then for each run the experiment
needs (in the order its evaluations first use them) trains the stages that are not finished
(:func:`slhsp.methods.train_method`, which resumes an interrupted stage from its checkpoint)
and computes its evaluations that have no current result; stages that read no instruction
are taken from a sibling run that trained them on the same inputs
(:mod:`slhsp.experiments.sharing`). Finished work is neither redone nor
rewritten, so an experiment can be stopped at any point and started again. Last, the
experiment's tables and figures are written from whatever results are on disk (missing ones
show as "-"). :func:`plan_lines` lists all of it, done or to do, without doing anything.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from slhsp.experiments.jobs import evaluation_done, missing_stages, run_evaluation
from slhsp.experiments.registry import EvalSpec, RunSpec, stages_to_train
from slhsp.experiments.setup import Setup, missing_stores, prepare_stores
from slhsp.training.lock import RunBusy, run_lock

Log = Callable[[str], None]
Writer = Callable[[Setup, Path, Log], list[Path]]


@dataclass(frozen=True)
class Experiment:
    """A named experiment: the evaluations it needs and the files it writes from them."""

    name: str
    summary: str
    evaluations: Callable[[str, Sequence[int]], list[EvalSpec]]
    write: Writer


@dataclass
class Activity:
    """What one invocation actually did (empty lists: everything was reused).

    ``busy``: the runs skipped because another process held their lock.
    """

    trained: list[tuple[str, tuple[str, ...]]] = field(default_factory=list)
    evaluated: list[str] = field(default_factory=list)
    stores: list[str] = field(default_factory=list)
    outputs: list[Path] = field(default_factory=list)
    busy: list[str] = field(default_factory=list)
    seconds: float = 0.0


def experiment_evaluations(experiment: Experiment, setup: Setup) -> list[EvalSpec]:
    """The evaluations ``experiment`` needs; only those of ``setup.methods`` when it is set."""
    evaluations = experiment.evaluations(setup.env, setup.seed_list)
    if setup.methods is None:
        return evaluations
    return [e for e in evaluations if e.run.method in setup.methods]


def output_folder(experiment: Experiment, setup: Setup) -> Path:
    """Where an experiment's tables and figures go: ``<root>/<name>/``."""
    return setup.root / experiment.name


def plan_lines(experiment: Experiment, setup: Setup) -> list[str]:
    """The dry run: every store, run (stages) and evaluation, each marked done or to do."""
    evaluations = experiment_evaluations(experiment, setup)
    needed = stages_to_train(evaluations)
    absent = set(missing_stores(setup))
    lines = [
        f"experiment {experiment.name}: {experiment.summary}",
        f"env {setup.env}, preset {setup.preset}, {setup.seeds} seed(s), "
        f"results in {output_folder(experiment, setup)}, runs in {setup.runs_dir}",
        "data:",
    ]
    for split, path in setup.stores().items():
        lines.append(f"  [{'todo' if split in absent else 'done'}] {split}: {path}")
    todo_stages = 0
    lines.append(f"runs ({len(needed)}):")
    for run, stages in needed.items():
        missing = missing_stages(setup.run_dir(run), run.method, stages)
        todo_stages += len(missing)
        state = "done" if not missing else "todo"
        detail = ", ".join(stages) if not missing else "to train: " + ", ".join(missing)
        lines.append(f"  [{state}] {run.name}: {detail}")
    pending = 0
    lines.append(f"evaluations ({len(evaluations)}):")
    for evaluation in evaluations:
        done = not absent and evaluation_done(setup, evaluation)
        pending += not done
        lines.append(f"  [{'done' if done else 'todo'}] {evaluation.name}")
    untrained = sum(bool(missing_stages(setup.run_dir(r), r.method, s)) for r, s in needed.items())
    lines.append(
        f"to do: {len(absent)} store(s), {todo_stages} stage(s) in {untrained} run(s), "
        f"{pending} evaluation(s)"
    )
    return lines


def run_experiment(
    experiment: Experiment,
    setup: Setup,
    log: Log,
    folder: Path | None = None,
    report_only: bool = False,
    train: bool = True,
) -> Activity:
    """Do what ``experiment`` still needs and write its files (see the module docstring).

    ``train=False`` trains nothing: only the runs already trained are evaluated (the others
    are listed as skipped), e.g. after an evaluation changed or with runs trained elsewhere.
    """
    started = time.perf_counter()
    activity = Activity()
    evaluations = experiment_evaluations(experiment, setup)
    if not report_only:
        activity.stores = missing_stores(setup)
        prepare_stores(setup, log)
        needed = stages_to_train(evaluations)
        for index, (run, stages) in enumerate(needed.items(), 1):
            prefix = f"[run {index}/{len(needed)}] {run.name}"
            if not train:
                missing = missing_stages(setup.run_dir(run), run.method, stages)
                if missing:
                    log(f"{prefix}: not trained ({', '.join(missing)} missing), skipped")
                    continue
            try:
                with run_lock(setup.run_dir(run)):
                    _train(setup, run, stages, prefix, log, activity)
                    _evaluate(setup, [e for e in evaluations if e.run == run], prefix, log,
                              activity)  # fmt: skip
            except RunBusy as busy:
                log(f"{prefix}: in use by {busy.holder} (another sweep?), skipped")
                activity.busy.append(run.name)
    out = folder or output_folder(experiment, setup)
    log(f"{experiment.name}: writing tables and figures into {out}")
    activity.outputs = experiment.write(setup, out, log)
    activity.seconds = time.perf_counter() - started
    return activity


def _evaluate(
    setup: Setup, evaluations: Sequence[EvalSpec], prefix: str, log: Log, activity: Activity
) -> None:
    for evaluation in evaluations:
        what = evaluation.name.split(" ", 1)[1]
        if evaluation_done(setup, evaluation):
            log(f"{prefix}: {what}: done (reused)")
            continue
        log(f"{prefix}: evaluating {what}")
        run_evaluation(setup, evaluation, log)
        activity.evaluated.append(evaluation.name)


def _train(
    setup: Setup, run: RunSpec, stages: tuple[str, ...], prefix: str, log: Log, activity: Activity
) -> None:
    run_dir = setup.run_dir(run)
    missing = missing_stages(run_dir, run.method, stages)
    if not missing:
        log(f"{prefix}: trained ({', '.join(stages)}), reused")
        return
    from slhsp.experiments.sharing import share_stages
    from slhsp.methods import train_method

    config = setup.config(run)
    share_stages(config, run_dir, missing, setup.runs_dir, lambda line: log(f"{prefix}: {line}"))
    missing = missing_stages(run_dir, run.method, stages)
    log(f"{prefix}: training {', '.join(missing)} into {run_dir}")
    started = time.perf_counter()
    train_method(config, run_dir, stages, log)
    log(f"{prefix}: trained in {time.perf_counter() - started:.0f} s")
    activity.trained.append((run.name, tuple(missing)))
