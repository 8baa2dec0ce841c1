"""`slhsp demo`: the main job. For now: build a small BabyAI dataset and print its summary."""

from __future__ import annotations

from pathlib import Path

import typer

from slhsp.cli.errors import user_errors


def register(app: typer.Typer) -> None:
    """Add the `demo` command to ``app``."""
    app.command("demo")(demo)


def demo(
    out: Path = typer.Option(Path("runs/demo"), "--out", help="folder for the demo's files"),
    level: str = typer.Option("BossLevel", "--level", help="BabyAI level"),
    episodes: int = typer.Option(200, "--episodes", min=1, help="demonstrations to generate"),
    seed: int = typer.Option(0, "--seed", min=0, help="dataset seed"),
    workers: int | None = typer.Option(
        None, "--workers", min=1, help="processes (default: all cores)"
    ),
) -> None:
    """Generate BabyAI bot demonstrations into OUT and print the dataset summary.

    Interim main command until the full pipeline (train, evaluate, report) exists.
    """
    from slhsp.envs.babyai.demos import report_path, write_demo_store
    from slhsp.envs.babyai.levels import resolve_level, short_name

    with user_errors():
        level_id = resolve_level(level)
        store = out / f"babyai-{short_name(level_id)}-seed{seed}.npz"
        demos = write_demo_store(level_id, episodes, seed, store, workers=workers)
    typer.echo(f"BabyAI demonstrations -> {store}")
    for line in demos.summary_lines():
        typer.echo(f"  {line}")
    typer.echo(f"  report: {report_path(store)}")
