"""`slhsp sim`: (to be implemented)."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the `sim` commands to ``app``."""
    del app
