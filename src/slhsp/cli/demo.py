"""`slhsp demo`: (to be implemented)."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the `demo` commands to ``app``."""
    del app
