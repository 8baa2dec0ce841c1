"""`slhsp plot`: pictures of a run (training curves, t-SNE of its skills)."""

from __future__ import annotations

from pathlib import Path

import typer

from slhsp.cli.errors import user_errors
from slhsp.cli.options import limit_option, writable_output

plot_app = typer.Typer(
    help="Pictures of a run: training curves, t-SNE of its skills.", rich_markup_mode="markdown"
)


def register(app: typer.Typer) -> None:
    """Add the `plot` commands to ``app``."""
    app.add_typer(plot_app, name="plot")


@plot_app.command("curves")
def curves(
    run: Path = typer.Option(..., "--run", help="run folder"),
    out: Path | None = typer.Option(None, "--out", help="PNG to write (default RUN/curves.png)"),
) -> None:
    """Training curves of every stage of RUN (log.csv and history.csv) in one PNG."""
    from slhsp.viz.curves import plot_curves

    with user_errors(FileNotFoundError, ValueError, OSError):
        path = plot_curves(run, writable_output(out or run / "curves.png"))
    typer.echo(f"wrote {path}")


@plot_app.command("tsne")
def tsne(
    run: Path = typer.Option(..., "--run", help="SLHSP run folder (skills and prior trained)"),
    split: str = typer.Option(..., "--split", help="split: a key of the run's data.valid"),
    out: Path | None = typer.Option(
        None, "--out", help="PNG to write (default RUN/plots/tsne-SPLIT.png; .csv/.md beside)"
    ),
    per_kind: int = typer.Option(100, "--per-type", min=1, help="subtasks per subtask type"),
    perplexity: float = typer.Option(20.0, "--perplexity", help="t-SNE perplexity"),
    limit: int | None = limit_option(),
    seed: int = typer.Option(0, "--seed", help="seed of the subtask choice and the samples"),
) -> None:
    """Figure 5 for one run: t-SNE of skill-prior and skill-posterior samples per subtask type."""
    from slhsp.config import read_run_config
    from slhsp.data.store import load_episodes
    from slhsp.evaluation.runner import EvaluationError, split_store
    from slhsp.experiments.figures import write_tsne_files
    from slhsp.training.run import RunError
    from slhsp.viz.tsne import tsne_section

    with user_errors(EvaluationError, RunError, FileNotFoundError, ValueError, OSError):
        if not (run / "config.yaml").is_file():
            raise FileNotFoundError(f"{run}: not a run folder (no config.yaml)")
        target = writable_output(out or run / "plots" / f"tsne-{split}.png")
        store = split_store(run, read_run_config(run / "config.yaml"), split)
        episodes = [e for e in load_episodes(store)[:limit] if e.is_segmented]
        section = tsne_section(run, episodes, per_kind, perplexity, seed)
        title = f"t-SNE of skills: {run.name} on {split}"
        files = write_tsne_files(section, target.parent, target.stem, title)
    for path in files:
        typer.echo(f"wrote {path}")
