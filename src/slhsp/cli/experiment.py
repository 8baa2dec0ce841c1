"""`slhsp experiment NAME`: one of the paper's tables or figures as a restartable sweep."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from slhsp.cli.errors import user_errors
from slhsp.cli.options import limit_option, resolve_workers, workers_option
from slhsp.log import info as say

if TYPE_CHECKING:
    from slhsp.experiments.launchers import RayLauncher, SubmititLauncher

ROOT_HELP = "ALFRED data root (holds json_2.1.0/ and layouts/); default: $SLHSP_ALFRED"
LAUNCHER_HELP = (
    "where the runs are done: local (here, one after another), ray (one Ray task each) or "
    "slurm (one SLURM job each, through submitit)"
)
SLURM_MINUTES = 1440
OBS_HELP = (
    "symbolic, or features: ALFRED's ResNet-18 feature stores (env alfred-features, stores in "
    "data/alfred-features/; table4 and fig4 only, see docs/alfred-features.md)"
)


def register(app: typer.Typer) -> None:
    """Add the `experiment` command to ``app``."""
    app.command("experiment")(experiment)


def experiment(
    name: str = typer.Argument(
        ..., help="table2, table3, table4, ladder, compare, fig4, fig5 or fig6"
    ),
    env: str = typer.Option(..., "--env", help="an environment: alfred, babyai or a plugin's"),
    preset: str = typer.Option(..., "--preset", help="config preset (cpu, babyai, ...) or YAML"),
    seeds: int = typer.Option(1, "--seeds", min=1, help="run seeds 0 .. K-1"),
    out: Path = typer.Option(Path("results"), "--out", help="results folder"),
    workers: int = workers_option("evaluation processes"),
    alfred_root: Path | None = typer.Option(None, "--alfred-root", help=ROOT_HELP),
    data: Path | None = typer.Option(None, "--data", help="episode stores (default data/ENV)"),
    obs: str = typer.Option("symbolic", "--obs", help=OBS_HELP),
    limit: int | None = limit_option("episodes of each split"),
    level: str = typer.Option("BossLevel", "--babyai-level", help="BabyAI level"),
    train_episodes: int = typer.Option(2000, "--babyai-train", min=1, help="BabyAI train demos"),
    valid_episodes: int = typer.Option(200, "--babyai-valid", min=1, help="BabyAI valid demos"),
    dry_run: bool = typer.Option(False, "--dry-run", help="list what is done and what is to do"),
    report_only: bool = typer.Option(
        False, "--report-only", help="write the tables/figures from finished results only"
    ),
    no_train: bool = typer.Option(
        False, "--no-train", help="train nothing: evaluate only the runs already trained"
    ),
    methods: str | None = typer.Option(
        None, "--methods", help="only these methods' runs, e.g. slhsp,pseudo_label"
    ),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="progress bars"),
    launcher: str = typer.Option("local", "--launcher", help=LAUNCHER_HELP),
    ray_address: str | None = typer.Option(
        None, "--ray-address", help="ray: the cluster (auto, HOST:6379); default: a local Ray"
    ),
    cpus_per_run: int = typer.Option(
        1, "--cpus-per-run", min=1, help="ray/slurm: CPUs (and evaluation processes) of each run"
    ),
    gpus_per_run: int = typer.Option(0, "--gpus-per-run", min=0, help="ray/slurm: GPUs per run"),
    slurm_partition: str | None = typer.Option(None, "--slurm-partition", help="slurm: partition"),
    slurm_time: int = typer.Option(
        SLURM_MINUTES, "--slurm-time", min=1, help="slurm: job time limit, minutes (then requeued)"
    ),
    slurm_folder: Path | None = typer.Option(
        None, "--slurm-folder", help="slurm: job files and logs (default OUT/ENV-PRESET/NAME/slurm)"
    ),
    slurm_option: list[str] | None = typer.Option(
        None, "--slurm-option", help="slurm: another sbatch option, key=value (repeatable)"
    ),
) -> None:
    """Train the runs an experiment needs, evaluate them and write its CSV, Markdown and PNG.

    Runs live in OUT/ENV-PRESET/runs/<method>-seg<S>-ann<A>-s<seed>/ and are shared by every
    experiment (table2, table3 and fig4 reuse the same runs); each is trained only up to the
    stages its evaluations need. Finished stages and evaluations are reused, an interrupted
    stage resumes from its checkpoint: stop the command at any time and run it again. Files
    go to OUT/ENV-PRESET/NAME/. BabyAI stores are generated on first use (BossLevel, 2000 train
    / 200 valid, dataset seeds 0 and 1), ALFRED stores built into data/alfred/ when missing.

    --launcher ray or slurm does each run (its training and evaluations) as a Ray task or a
    SLURM job and writes the files when all have ended; a failed run is named and the command
    exits with status 1. Several sweeps sharing the results folder split the runs between them
    (docs/cluster.md).
    """
    from slhsp.config import ConfigError
    from slhsp.data.store import EpisodeStoreError
    from slhsp.envs.babyai.spec import BabyAIData
    from slhsp.evaluation.runner import EvaluationError
    from slhsp.experiments.catalog import experiment_named
    from slhsp.experiments.launchers import LauncherError
    from slhsp.experiments.setup import Setup, check_obs
    from slhsp.experiments.sweep import (
        experiment_evaluations,
        output_folder,
        plan_lines,
        run_experiment,
    )
    from slhsp.training.run import RunError

    errors = (ConfigError, RunError, EpisodeStoreError, EvaluationError, LauncherError)
    with user_errors(*errors, ValueError, OSError):
        chosen = experiment_named(name)
        setup = Setup(
            env=env, preset=preset, seeds=seeds, out=out,
            workers=resolve_workers(workers), limit=limit,
            alfred_root=str(alfred_root) if alfred_root is not None else None, data_dir=data,
            data_settings=BabyAIData(level, train_episodes, valid_episodes).settings()
            if env == "babyai" else None, progress=progress,
            methods=tuple(m.strip() for m in methods.split(",")) if methods else None, obs=obs,
        )  # fmt: skip
        wanted = experiment_evaluations(chosen, setup)
        if not wanted:
            raise ValueError(f"--methods {methods}: {name} has no runs of these methods")
        check_obs(setup, name, wanted)
        setup.config(wanted[0].run)  # a bad preset or override fails before any work
        slurm = SlurmChoices(slurm_partition, slurm_time, slurm_folder, slurm_option or [])
        folder = slurm_folder or output_folder(chosen, setup) / "slurm"
        dispatcher = make_launcher(
            launcher, ray_address, setup.workers, cpus_per_run, gpus_per_run, slurm, folder
        )
        if dry_run:
            for line in plan_lines(chosen, setup):
                typer.echo(line)
            if dispatcher is not None:
                typer.echo(f"launcher {launcher}: {dispatcher.describe()}")
            return
        if dispatcher is not None and not report_only:
            dispatcher.check()  # a missing extra fails before any work
        activity = run_experiment(
            chosen, setup, say, report_only=report_only, train=not no_train, launcher=dispatcher
        )
    trained = sum(len(stages) for _, stages in activity.trained)
    typer.echo(
        f"{name}: trained {trained} stage(s) in {len(activity.trained)} run(s), computed "
        f"{len(activity.evaluated)} evaluation(s) in {activity.seconds:.0f} s"
    )
    if activity.busy:
        typer.echo(
            f"{name}: skipped {len(activity.busy)} run(s) that another process was using "
            f"({', '.join(activity.busy)}); run the command again when it is done to fill them in"
        )
    for path in activity.outputs:
        typer.echo(f"  {path}")
    markdown = [p for p in activity.outputs if p.suffix == ".md"]
    if markdown:
        typer.echo("")
        typer.echo(markdown[0].read_text())
    if activity.failed:
        for run, error in activity.failed:
            typer.secho(f"error: run {run} failed: {error}", fg=typer.colors.RED, err=True)
        typer.secho(
            f"{name}: {len(activity.failed)} run(s) failed; the files show what finished. Fix "
            "the cause and run the command again: finished work is reused",
            fg=typer.colors.RED, err=True,
        )  # fmt: skip
        raise typer.Exit(code=1)


@dataclass(frozen=True)
class SlurmChoices:
    """The ``--slurm-*`` options."""

    partition: str | None
    minutes: int
    folder: Path | None
    options: list[str]


def make_launcher(
    name: str,
    address: str | None,
    workers: int,
    cpus: int,
    gpus: int,
    slurm: SlurmChoices,
    folder: Path,
) -> RayLauncher | SubmititLauncher | None:
    """The launcher ``--launcher NAME`` asks for (None: local), its options checked."""
    from slhsp.experiments.launchers import LAUNCHERS, RayLauncher, SubmititLauncher

    hidden = "submitit-local"  # submitit's local executor: subprocesses of this machine (tests)
    if name not in (*LAUNCHERS, hidden):
        raise ValueError(f"--launcher {name!r}: choose from {', '.join(LAUNCHERS)}")
    given = [
        option
        for option, value in (
            ("--ray-address", address is not None),
            ("--cpus-per-run", cpus != 1),
            ("--gpus-per-run", gpus != 0),
            ("--slurm-partition", slurm.partition is not None),
            ("--slurm-time", slurm.minutes != SLURM_MINUTES),
            ("--slurm-folder", slurm.folder is not None),
            ("--slurm-option", bool(slurm.options)),
        )
        if value
    ]
    prefixes = {"local": (), "ray": ("--ray-", "--cpus-", "--gpus-")}
    allowed = prefixes.get(name, ("--slurm-", "--cpus-", "--gpus-"))
    stray = [option for option in given if not option.startswith(allowed)]
    if stray:
        raise ValueError(f"{', '.join(stray)}: not an option of --launcher {name}")
    if name == "local":
        return None
    if name == "ray":
        return RayLauncher(address, workers, cpus, gpus)
    options = dict(slurm_pair(text) for text in slurm.options)
    cluster = "local" if name == hidden else "slurm"
    return SubmititLauncher(folder, cluster, slurm.partition, slurm.minutes, cpus, gpus, options)


def slurm_pair(text: str) -> tuple[str, str]:
    """``--slurm-option key=value`` as (key, value)."""
    key, sign, value = text.partition("=")
    if not sign or not key.strip():
        raise ValueError(f"--slurm-option {text!r}: write key=value, e.g. account=ml")
    return key.strip().removeprefix("--"), value.strip()
