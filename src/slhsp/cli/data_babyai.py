"""`slhsp data babyai`: BabyAI bot demonstrations of one level into an episode store."""

from __future__ import annotations

from pathlib import Path

import typer

from slhsp.cli.errors import user_errors
from slhsp.cli.options import resolve_workers, workers_option, writable_output


def register(app: typer.Typer) -> None:
    """Add the `babyai` command to the `data` group ``app``."""
    app.command("babyai")(babyai)


def babyai(
    level: str = typer.Option(
        ..., "--level", help='a BabyAI level: "BossLevel" or "BabyAI-BossLevel-v0"'
    ),
    episodes: int = typer.Option(..., "--episodes", min=1, help="env seeds to attempt"),
    seed: int = typer.Option(0, "--seed", min=0, help="dataset seed (selects the env seed range)"),
    out: Path = typer.Option(
        ..., "--out", help="episode store to write (e.g. data/boss-train.npz)"
    ),
    workers: int = workers_option(),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="show a progress bar"),
) -> None:
    """Generate expert demonstrations with minigrid's bot; subtasks are the mission's leaves.

    Episode i uses env seed (level block) * 2**44 + seed * 2**24 + i. Seeds the bot fails on are
    counted, listed and left out of the store; a report is written beside it (x.report.json).
    """
    from slhsp.envs.babyai.demos import report_path, write_demo_store
    from slhsp.envs.babyai.levels import resolve_level

    with user_errors():
        writable_output(out)
        level_id = resolve_level(level)
        demos = write_demo_store(
            level_id, episodes, seed, out, workers=resolve_workers(workers), progress=progress
        )
    for line in demos.summary_lines():
        typer.echo(line)
    typer.echo(f"wrote {out} and {report_path(out)}")
