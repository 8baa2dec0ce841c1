"""Running an experiment: data, then each run's stages and evaluations, then its files.

:func:`run_experiment` makes the missing episode stores, then for each run the experiment
needs (in the order its evaluations first use them) trains the stages that are not finished
(:func:`slhsp.methods.train_method`, which resumes an interrupted stage from its checkpoint)
and computes its evaluations that have no current result; stages that read no instruction
are taken from a sibling run that trained them on the same inputs
(:mod:`slhsp.experiments.sharing`). Finished work is neither redone nor
rewritten, so an experiment can be stopped at any point and started again. Each run's share
(:class:`RunJob`, done by :func:`run_job` under the run's lock) is done here one after another,
or as a Ray task or SLURM job by a launcher (:mod:`slhsp.experiments.launchers`). Last, the
experiment's tables and figures are written from whatever results are on disk (missing ones
show as "-"). :func:`plan_lines` lists all of it, done or to do, without doing anything.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from slhsp.experiments.jobs import evaluation_done, missing_stages, run_evaluation
from slhsp.experiments.registry import EvalSpec, RunSpec, stages_to_train
from slhsp.experiments.setup import Setup, missing_stores, prepare_stores
from slhsp.log import Log
from slhsp.training.lock import RunBusy, run_lock

if TYPE_CHECKING:
    from slhsp.config import Config
    from slhsp.experiments.launchers import Launcher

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

    ``busy``: the runs skipped because another process held their lock; ``failed``: the runs
    whose job failed under a launcher, with the error.
    """

    trained: list[tuple[str, tuple[str, ...]]] = field(default_factory=list)
    evaluated: list[str] = field(default_factory=list)
    stores: list[str] = field(default_factory=list)
    outputs: list[Path] = field(default_factory=list)
    busy: list[str] = field(default_factory=list)
    seconds: float = 0.0
    failed: list[tuple[str, str]] = field(default_factory=list)  # (run, error)

    def add(self, other: Activity | None) -> None:
        """Count ``other``'s training, evaluations and busy runs (one run's) as this one's."""
        if other is not None:
            self.trained += other.trained
            self.evaluated += other.evaluated
            self.busy += other.busy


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


@dataclass(frozen=True)
class RunJob:
    """One run's share of a sweep: train its missing ``stages``, then compute ``evaluations``.

    Everything a launcher sends to another process or machine (picklable: the setup and the
    registry's specs); ``prefix`` starts its progress lines.
    """

    setup: Setup
    run: RunSpec
    stages: tuple[str, ...]
    evaluations: tuple[EvalSpec, ...]
    prefix: str
    train: bool = True
    log_level: int = logging.INFO  # of the ``slhsp`` logger in a worker (the command's -q/-v)


def run_jobs(experiment: Experiment, setup: Setup, train: bool = True) -> list[RunJob]:
    """The runs ``experiment`` needs, in the order its evaluations first use them."""
    evaluations = experiment_evaluations(experiment, setup)
    needed = stages_to_train(evaluations)
    jobs = []
    for index, (run, stages) in enumerate(needed.items(), 1):
        own = tuple(e for e in evaluations if e.run == run)
        prefix = f"[run {index}/{len(needed)}] {run.name}"
        jobs.append(RunJob(setup, run, stages, own, prefix, train))
    return jobs


def untrained(job: RunJob, log: Log) -> bool:
    """Whether ``job`` is skipped because it may not train and is not trained (logged so)."""
    if job.train:
        return False
    missing = missing_stages(job.setup.run_dir(job.run), job.run.method, job.stages)
    if missing:
        log(f"{job.prefix}: not trained ({', '.join(missing)} missing), skipped")
    return bool(missing)


def run_job(job: RunJob, log: Log) -> Activity:
    """Do one run's work under its lock (a run another process holds is logged and listed as
    busy); what it did."""
    activity = Activity()
    if untrained(job, log):
        return activity
    try:
        with run_lock(job.setup.run_dir(job.run)):
            _train(job.setup, job.run, job.stages, job.prefix, log, activity)
            _evaluate(job.setup, job.evaluations, job.prefix, log, activity)
    except RunBusy as busy:
        log(f"{job.prefix}: in use by {busy.holder} (another sweep?), skipped")
        activity.busy.append(job.run.name)
    return activity


def run_experiment(
    experiment: Experiment,
    setup: Setup,
    log: Log,
    folder: Path | None = None,
    report_only: bool = False,
    train: bool = True,
    launcher: Launcher | None = None,
) -> Activity:
    """Do what ``experiment`` still needs and write its files (see the module docstring).

    ``train=False`` trains nothing: only the runs already trained are evaluated (the others
    are listed as skipped), e.g. after an evaluation changed or with runs trained elsewhere.
    ``launcher`` does the runs (:mod:`slhsp.experiments.launchers`; default: here, one after
    another); the runs that failed there are listed in ``Activity.failed``, and the files are
    written from what finished.
    """
    from slhsp.experiments.launchers import LocalLauncher

    started = time.perf_counter()
    activity = Activity()
    if not report_only:
        activity.stores = missing_stores(setup)
        prepare_stores(setup, log)
        jobs = run_jobs(experiment, setup, train)
        for outcome in (launcher or LocalLauncher()).launch(jobs, log):
            activity.add(outcome.activity)
            if outcome.error is not None:
                activity.failed.append((outcome.job.run.name, outcome.error))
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
    config = setup.config(run)
    if not missing:
        log(f"{prefix}: trained ({', '.join(stages)}), reused")
        _warn_changed(config, run_dir, prefix, log)
        return
    from slhsp.experiments.sharing import share_stages
    from slhsp.methods import train_method

    share_stages(config, run_dir, missing, setup.runs_dir, lambda line: log(f"{prefix}: {line}"))
    missing = missing_stages(run_dir, run.method, stages)
    log(f"{prefix}: training {', '.join(missing)} into {run_dir}")
    started = time.perf_counter()
    train_method(config, run_dir, stages, log)
    log(f"{prefix}: trained in {time.perf_counter() - started:.0f} s")
    activity.trained.append((run.name, tuple(missing)))


def _warn_changed(config: Config, run_dir: Path, prefix: str, log: Log) -> None:
    """Log the settings by which a reused run's config differs from the experiment's."""
    from slhsp.training.stages import config_changes

    changed = config_changes(config, run_dir)
    if changed:
        log(
            f"{prefix}: warning: made with other settings than the experiment's "
            f"({'; '.join(changed)}); reused as it is"
        )
