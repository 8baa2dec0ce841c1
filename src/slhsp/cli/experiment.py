"""`slhsp experiment NAME`: one of the paper's tables or figures as a restartable sweep."""

from __future__ import annotations

from pathlib import Path

import typer

from slhsp.cli.errors import user_errors
from slhsp.cli.options import limit_option, resolve_workers, workers_option

ROOT_HELP = "ALFRED data root (holds json_2.1.0/ and layouts/); default: $SLHSP_ALFRED"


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
) -> None:
    """Train the runs an experiment needs, evaluate them and write its CSV, Markdown and PNG.

    Runs live in OUT/ENV-PRESET/runs/<method>-seg<S>-ann<A>-s<seed>/ and are shared by every
    experiment (table2, table3 and fig4 reuse the same runs); each is trained only up to the
    stages its evaluations need. Finished stages and evaluations are reused, an interrupted
    stage resumes from its checkpoint: stop the command at any time and run it again. Files
    go to OUT/ENV-PRESET/NAME/. BabyAI stores are generated on first use (BossLevel, 2000 train
    / 200 valid, dataset seeds 0 and 1), ALFRED stores built into data/alfred/ when missing.
    """
    from slhsp.config import ConfigError
    from slhsp.data.store import EpisodeStoreError
    from slhsp.envs.babyai.spec import BabyAIData
    from slhsp.evaluation.runner import EvaluationError
    from slhsp.experiments.catalog import experiment_named
    from slhsp.experiments.setup import Setup
    from slhsp.experiments.sweep import experiment_evaluations, plan_lines, run_experiment
    from slhsp.training.run import RunError

    def say(line: str) -> None:
        typer.echo(line, err=True)

    errors = (ConfigError, RunError, EpisodeStoreError, EvaluationError, ValueError, OSError)
    with user_errors(*errors):
        chosen = experiment_named(name)
        setup = Setup(
            env=env, preset=preset, seeds=seeds, out=out,
            workers=resolve_workers(workers), limit=limit,
            alfred_root=str(alfred_root) if alfred_root is not None else None, data_dir=data,
            data_settings=BabyAIData(level, train_episodes, valid_episodes).settings()
            if env == "babyai" else None, progress=progress,
            methods=tuple(m.strip() for m in methods.split(",")) if methods else None,
        )  # fmt: skip
        wanted = experiment_evaluations(chosen, setup)
        if not wanted:
            raise ValueError(f"--methods {methods}: {name} has no runs of these methods")
        setup.config(wanted[0].run)  # a bad preset or override fails before any work
        if dry_run:
            for line in plan_lines(chosen, setup):
                typer.echo(line)
            return
        activity = run_experiment(chosen, setup, say, report_only=report_only, train=not no_train)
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
