"""How commands report a user error: one clear line on stderr and exit status 2."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import NoReturn

import typer


@contextmanager
def user_errors(*kinds: type[BaseException]) -> Iterator[None]:
    """Turn the given exception kinds (default: ValueError, OSError, RuntimeError) into exit 2."""
    caught = kinds or (ValueError, OSError, RuntimeError)
    try:
        yield
    except caught as error:
        typer.secho(f"error: {error}", fg=typer.colors.RED, err=True)
        raise typer.Exit(code=2) from error


def fail(message: str, code: int = 2) -> NoReturn:
    """Print ``message`` as an error and exit with status ``code`` (2: a user error)."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code=code)
