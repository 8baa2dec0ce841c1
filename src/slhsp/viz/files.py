"""Writing pictures atomically: a PNG appears whole or not at all."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def png_target(out: str | Path) -> Iterator[Path]:
    """Yield a temporary ``.png`` path beside ``out``; it is renamed to ``out`` on success."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    temporary = out.with_name(f".{out.stem}.{os.getpid()}.tmp.png")
    try:
        yield temporary
        os.replace(temporary, out)
    finally:
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()


def save_figure(figure: Any, out: str | Path) -> Path:
    """Save a matplotlib figure as the PNG ``out`` (atomically)."""
    with png_target(out) as temporary:
        figure.savefig(temporary, format="png")
    return Path(out)
