"""`slhsp data alfred`: (to be implemented)."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the `alfred` command to the `data` group ``app``."""
    del app
