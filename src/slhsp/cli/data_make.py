"""`slhsp data make`: one split's episode store of any registered environment."""

from __future__ import annotations

from pathlib import Path

import typer

from slhsp.cli.errors import fail, user_errors
from slhsp.cli.options import layout_option, resolve_workers, workers_option, writable_output
from slhsp.log import info as log_info


def register(app: typer.Typer) -> None:
    """Add the `make` command to the `data` group ``app``."""
    app.command("make")(make)


def make(
    settings: list[str] = typer.Argument(
        None,
        help="the environment's settings as key=value (BabyAI: level=BossLevel "
        "episodes=200 seed=1; ALFRED: limit=N skip_bad=true)",
    ),
    env: str = typer.Option(..., "--env", help="a registered environment (babyai, alfred, ...)"),
    split: str = typer.Option(..., "--split", help="one of the environment's splits"),
    out: Path = typer.Option(..., "--out", help="episode store to write (.npz)"),
    root: Path | None = typer.Option(None, "--root", help="the environment's data root"),
    workers: int = workers_option(),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="progress bars"),
    layout: str = layout_option(),
) -> None:
    """Build a split with the environment's own data builder (its ``EnvSpec``)."""
    import yaml

    from slhsp.envs.spec import DataRequest
    from slhsp.registry import find_env

    values = {}
    for item in settings or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            fail(f"setting {item!r}: expected key=value")
        values[key] = yaml.safe_load(value)
    with user_errors(ValueError, OSError):
        writable_output(out)
        spec = find_env(env)
        if split not in spec.splits:
            raise ValueError(f"--split {split!r}: {env} has {', '.join(spec.splits)}")
        request = DataRequest(
            split, out, str(root) if root else None, resolve_workers(workers), progress, values,
            layout,
        )
        lines = spec.build_data(request, log_info)
    for line in lines:
        typer.echo(line)
    typer.echo(f"wrote {out}")
