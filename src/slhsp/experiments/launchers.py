"""Where a sweep's runs are done: here one after another, as Ray tasks, or as SLURM jobs.

:func:`~slhsp.experiments.sweep.run_experiment` hands its runs to a launcher, each as a
:class:`~slhsp.experiments.sweep.RunJob` (one run's training and evaluations, done by
:func:`~slhsp.experiments.sweep.run_job` under the run's lock):

- :class:`LocalLauncher`: in this process, one after another (the default; an error stops the
  sweep, as it always did);
- :class:`RayLauncher`: one Ray task per run, on the cluster at ``address`` or on a Ray started
  here with ``num_cpus`` CPUs;
- :class:`SubmititLauncher`: one SLURM job per run through submitit (``cluster="local"``:
  subprocesses of this machine, for tests); a job stopped at its time limit or preempted is
  requeued, and its training resumes from the last checkpoint.

The job launchers log each job's submission and end, go on when a job fails (its error is in its
:class:`Outcome`, and the sweep lists it) and cancel the jobs still pending or running on
Ctrl-C. Each job reserves ``cpus_per_run`` CPUs (and ``gpus_per_run`` GPUs) and evaluates with
that many processes (the results do not depend on the number). The lock and the registry are
the ones of a local sweep, so a run held by another process (a sweep on another machine sharing
the results folder) is skipped as busy and finished work is reused: sweeps started on several
machines split the work. Ray and submitit are optional (``slhsp[ray]``, ``slhsp[slurm]``),
imported only when a job launcher starts.
"""

from __future__ import annotations

import importlib
import logging
import pickle
import shutil
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

from slhsp.experiments.sweep import Activity, Log, RunJob, run_job, untrained
from slhsp.machine import cores

LAUNCHERS = ("local", "ray", "slurm")
"""The launchers ``slhsp experiment --launcher`` offers."""


class LauncherError(RuntimeError):
    """A launcher cannot start: its optional dependency is missing, or a setting is wrong."""


@dataclass(frozen=True)
class Outcome:
    """What one job gave back: what it did, or the error it failed with."""

    job: RunJob
    activity: Activity | None = None
    error: str | None = None


class Launcher(Protocol):
    """Does a sweep's runs, each one's training and evaluations under its run lock."""

    def launch(self, jobs: Sequence[RunJob], log: Log) -> list[Outcome]:
        """Do ``jobs``; their outcomes, in the order of ``jobs``."""
        ...


class LocalLauncher:
    """Each run in this process, one after another (an error stops the sweep)."""

    def launch(self, jobs: Sequence[RunJob], log: Log) -> list[Outcome]:
        """Do ``jobs`` here, in order."""
        return [Outcome(job, run_job(job, log)) for job in jobs]


def require(module: str, extra: str, launcher: str) -> Any:
    """The optional ``module``, or a :class:`LauncherError` naming the extra that installs it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise LauncherError(
            f"--launcher {launcher} needs the optional package {module}: "
            f"pip install 'slhsp[{extra}]'"
        ) from None


def portable(job: RunJob, workers: int) -> RunJob:
    """``job`` as another process or machine does it: absolute folders, ``workers`` evaluation
    processes, checked to pickle."""
    setup = job.setup
    preset = Path(setup.preset)
    moved = replace(
        setup,
        out=setup.out.resolve(),
        root_dir=setup.root.resolve(),
        data_dir=setup.data.resolve(),
        alfred_root=str(Path(setup.alfred_root).resolve()) if setup.alfred_root else None,
        preset=str(preset.resolve()) if preset.suffix in (".yaml", ".yml") else setup.preset,
        workers=workers,
    )
    sent = replace(job, setup=moved, log_level=logging.getLogger("slhsp").getEffectiveLevel())
    try:
        pickle.dumps(sent)
    except (pickle.PicklingError, TypeError, AttributeError) as error:
        raise LauncherError(f"{job.run.name}: cannot be sent to a worker: {error}") from None
    return sent


def to_dispatch(jobs: Sequence[RunJob], log: Log) -> list[tuple[int, RunJob]]:
    """The jobs worth sending, with their index: not those ``--no-train`` skips (logged here)."""
    return [(index, job) for index, job in enumerate(jobs) if not untrained(job, log)]


def execute_job(job: RunJob) -> Activity:
    """Do ``job`` in a worker process (a Ray task, a SLURM job); its lines go to stderr, at the
    verbosity of the command that sent it (``job.log_level``)."""
    logger = logging.getLogger("slhsp")
    if not logger.handlers:  # the library's own messages (training), as the command shows them
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(message)s"))
        logger.addHandler(handler)
    logger.setLevel(job.log_level)
    return run_job(job, logger.info)


def finished_line(outcome: Outcome) -> str:
    """The progress line of a job that ended."""
    prefix = outcome.job.prefix
    if outcome.error is not None:
        return f"{prefix}: FAILED: {outcome.error}"
    activity = outcome.activity or Activity()
    if activity.busy:
        return f"{prefix}: finished: in use by another process, skipped"
    stages = sum(len(stages) for _, stages in activity.trained)
    return f"{prefix}: finished: {stages} stage(s) trained, {len(activity.evaluated)} evaluated"


def ordered(outcomes: Mapping[int, Outcome]) -> list[Outcome]:
    """Outcomes by job index."""
    return [outcomes[index] for index in sorted(outcomes)]


def error_text(error: BaseException) -> str:
    """One line for an exception: its type and message."""
    message = str(error).strip().splitlines()
    return f"{type(error).__name__}: {message[0]}" if message else type(error).__name__


@dataclass
class RayLauncher:
    """Each run as one Ray task (``ray.init(address=...)``, or a local Ray with ``num_cpus``).

    A Ray that is already initialised in this process is used as it is (and left running).
    """

    address: str | None = None
    num_cpus: int | None = None
    cpus_per_run: int = 1
    gpus_per_run: float = 0

    def describe(self) -> str:
        """Where the runs go, for the dry run."""
        where = self.address or f"a local Ray with {self.num_cpus or 'all'} CPU(s)"
        return f"one Ray task per run on {where}, {self.cpus_per_run} CPU(s) each"

    def check(self) -> Any:
        """The ``ray`` module (a :class:`LauncherError` when it is not installed)."""
        return require("ray", "ray", "ray")

    def launch(self, jobs: Sequence[RunJob], log: Log) -> list[Outcome]:
        """Submit one task per job, wait for them all; cancelled on Ctrl-C."""
        ray = self.check()
        started = not ray.is_initialized()
        if started:
            self._start(ray, log)
        try:
            return self._run(ray, jobs, log)
        finally:
            if started:
                ray.shutdown()

    def _start(self, ray: Any, log: Log) -> None:
        if self.address:
            log(f"ray: connecting to {self.address}")
            ray.init(address=self.address)
            return
        cpus = max(self.num_cpus or cores(), self.cpus_per_run)
        log(f"ray: starting a local Ray with {cpus} CPU(s)")
        ray.init(num_cpus=cpus, include_dashboard=False)

    def _run(self, ray: Any, jobs: Sequence[RunJob], log: Log) -> list[Outcome]:
        task = ray.remote(num_cpus=self.cpus_per_run, num_gpus=self.gpus_per_run)(execute_job)
        pending: dict[Any, tuple[int, RunJob]] = {}
        outcomes: dict[int, Outcome] = {}
        try:
            for index, job in to_dispatch(jobs, log):
                sent = portable(job, self.cpus_per_run)
                pending[task.options(name=job.run.name).remote(sent)] = (index, job)
                log(f"{job.prefix}: submitted as a Ray task")
            while pending:
                [ready], _ = ray.wait(list(pending), num_returns=1)
                index, job = pending.pop(ready)
                try:
                    outcome = Outcome(job, ray.get(ready))
                except ray.exceptions.RayError as error:
                    cause = getattr(error, "cause", None)
                    text = error_text(cause if isinstance(cause, BaseException) else error)
                    outcome = Outcome(job, error=text)
                outcomes[index] = outcome
                log(finished_line(outcome))
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            log(f"ray: interrupted, {len(pending)} task(s) cancelled")
            raise
        return ordered(outcomes)


class JobFailed(RuntimeError):
    """A SLURM job's error as one line: what the launcher reads back from the job's trace."""


class RunTask:
    """A SLURM job's callable: one run's job, requeued (submitit's ``checkpoint``) when the job
    reaches its time limit or is preempted; the training resumes from its last checkpoint."""

    def __call__(self, job: RunJob) -> Activity:
        """Do ``job``; an error is raised again as :class:`JobFailed` (its cause chained)."""
        try:
            return execute_job(job)
        except Exception as error:
            raise JobFailed(error_text(error)) from error

    def checkpoint(self, job: RunJob) -> Any:
        """The same job, submitted again."""
        from submitit.helpers import DelayedSubmission

        return DelayedSubmission(self, job)


@dataclass
class SubmititLauncher:
    """Each run as one job of ``submitit.AutoExecutor(folder, cluster)``.

    ``cluster``: "slurm" (sbatch), "local" (subprocesses here) or None (SLURM when there is
    one); ``options``: more sbatch options (``{"account": "ml", "gres": "gpu:1"}``).
    """

    folder: Path
    cluster: str | None = "slurm"
    partition: str | None = None
    minutes: int = 1440
    cpus_per_run: int = 1
    gpus_per_run: int = 0
    options: Mapping[str, str] = field(default_factory=dict)
    poll_seconds: float | None = None  # default: 1 s locally, 15 s on SLURM

    def describe(self) -> str:
        """Where the runs go, for the dry run."""
        where = f"partition {self.partition}" if self.partition else "the default partition"
        return (
            f"one SLURM job per run on {where}, {self.cpus_per_run} CPU(s) and "
            f"{self.minutes} min each, scripts and logs in {self.folder}"
        )

    def check(self) -> Any:
        """The ``submitit`` module (a :class:`LauncherError` when it or SLURM is missing)."""
        submitit = require("submitit", "slurm", "slurm")
        if self.cluster == "slurm" and shutil.which("sbatch") is None:
            raise LauncherError(
                "--launcher slurm: no sbatch here; start the sweep on a SLURM login node"
            )
        return submitit

    def launch(self, jobs: Sequence[RunJob], log: Log) -> list[Outcome]:
        """Submit one job per run, wait for them all; cancelled on Ctrl-C (and when a
        submission fails, the ones submitted before it)."""
        submitit = self.check()
        executor = self._executor(submitit)
        submitted: list[tuple[int, RunJob, Any]] = []
        try:
            for index, job in to_dispatch(jobs, log):
                sent = portable(job, self.cpus_per_run)
                executor.update_parameters(name=f"slhsp-{job.run.name}")
                try:
                    handle = executor.submit(RunTask(), sent)
                except Exception as error:
                    raise LauncherError(f"{job.prefix}: not submitted: {error}") from error
                submitted.append((index, job, handle))
                log(f"{job.prefix}: submitted as job {handle.job_id} (log {handle.paths.stderr})")
            return self._wait(submitit, submitted, log)
        except (KeyboardInterrupt, LauncherError):
            running = [handle for _, _, handle in submitted if not handle.done()]
            for handle in running:
                handle.cancel(check=False)
            log(f"slurm: stopped, {len(running)} job(s) cancelled")
            raise

    def _executor(self, submitit: Any) -> Any:
        executor = submitit.AutoExecutor(folder=Path(self.folder).resolve(), cluster=self.cluster)
        parameters: dict[str, Any] = {
            "timeout_min": self.minutes, "cpus_per_task": self.cpus_per_run,
            "slurm_additional_parameters": dict(self.options),
        }  # fmt: skip
        if self.gpus_per_run:
            parameters["gpus_per_node"] = self.gpus_per_run
        if self.partition:
            parameters["slurm_partition"] = self.partition
        executor.update_parameters(**parameters)
        return executor

    def _wait(
        self, submitit: Any, submitted: Sequence[tuple[int, RunJob, Any]], log: Log
    ) -> list[Outcome]:
        by_id = {handle.job_id: (index, job) for index, job, handle in submitted}
        poll = self.poll_seconds or (15.0 if self.cluster == "slurm" else 1.0)
        outcomes: dict[int, Outcome] = {}
        handles = [handle for _, _, handle in submitted]
        for handle in submitit.helpers.as_completed(handles, poll_frequency=poll):
            index, job = by_id[handle.job_id]
            outcomes[index] = job_outcome(job, handle)
            log(finished_line(outcomes[index]))
        return ordered(outcomes)


def job_outcome(job: RunJob, handle: Any) -> Outcome:
    """A finished submitit job's outcome: its result, or the last line of its error's trace."""
    error = handle.exception()
    if error is None:
        return Outcome(job, handle.result())
    return Outcome(job, error=f"{trace_line(str(error))} (log {handle.paths.stderr})")


def trace_line(text: str) -> str:
    """The error line of a failed job's text: what :class:`JobFailed` says, else the first
    line (a job killed, cancelled or timed out)."""
    marker = f"{JobFailed.__name__}: "
    found = [line.split(marker, 1)[1] for line in text.splitlines() if marker in line]
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return found[-1].strip() if found else lines[0] if lines else "the job failed"
