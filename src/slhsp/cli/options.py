"""The count and size options every command shares: one type, one default per meaning."""

from __future__ import annotations

from typing import Any

import typer

from slhsp.machine import cores


def workers_option(what: str = "worker processes") -> Any:
    """``--workers N``: N >= 0, 0 (the default) = one per core."""
    return typer.Option(0, "--workers", min=0, help=f"{what} (0: one per core)")


def limit_option(what: str = "episodes") -> Any:
    """``--limit N``: only the first N >= 1 (unset: all)."""
    return typer.Option(None, "--limit", min=1, help=f"only the first N {what} (N >= 1)")


def batch_size_option(default: int = 64, what: str = "episodes stepped in lockstep") -> Any:
    """``--batch-size N``: N >= 1."""
    return typer.Option(default, "--batch-size", min=1, help=f"{what} per batch (N >= 1)")


def resolve_workers(workers: int) -> int:
    """``--workers`` as a count of processes (0: one per core)."""
    return workers if workers > 0 else cores()
