"""`slhsp data babyai`: (to be implemented)."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the `babyai` command to the `data` group ``app``."""
    del app
