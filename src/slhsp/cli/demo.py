"""`slhsp demo`: the whole method end to end on BabyAI (the README's main command)."""

from __future__ import annotations

from pathlib import Path

import typer

from slhsp.cli.errors import user_errors
from slhsp.cli.options import resolve_workers, workers_option
from slhsp.log import info as say


def register(app: typer.Typer) -> None:
    """Add the `demo` command to ``app``."""
    app.command("demo")(demo)


def demo(
    out: Path = typer.Option(Path("runs/demo"), "--out", help="folder for the demo's files"),
    workers: int = workers_option("processes"),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="progress bars"),
) -> None:
    """BabyAI end to end: demonstrations, SLHSP (10 % and 100 %), pseudo-label (10 %).

    Generates MiniBossLevel bot demonstrations (no download), trains the three runs and SLHSP
    (10 %) with the retrieval describer on the 10 % run's low level, evaluates
    each offline (v_exact) and online (v_subtask, v_task with PLW) on the valid split, prints
    the comparison table and writes it with the plots (training curves, v_exact against
    annotation, t-SNE of skills) into OUT. Running it again reuses what is done.
    """
    from slhsp.config import ConfigError
    from slhsp.data.store import EpisodeStoreError
    from slhsp.evaluation.runner import EvaluationError
    from slhsp.experiments.demo import DEMO, demo_setup
    from slhsp.experiments.sweep import run_experiment
    from slhsp.training.run import RunError

    errors = (ConfigError, RunError, EpisodeStoreError, EvaluationError, ValueError, OSError)
    with user_errors(*errors):
        setup = demo_setup(out, resolve_workers(workers), progress)
        activity = run_experiment(DEMO, setup, say, folder=out)
    typer.echo((out / "demo.md").read_text())
    typer.echo(
        f"demo: {sum(len(s) for _, s in activity.trained)} stage(s) trained, "
        f"{len(activity.evaluated)} evaluation(s) computed, {activity.seconds:.0f} s; "
        f"files in {out}:"
    )
    for path in activity.outputs:
        typer.echo(f"  {path}")
