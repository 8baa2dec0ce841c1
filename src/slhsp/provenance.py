"""Which code made a result: the package version and, in a git checkout, its commit."""

from __future__ import annotations

import subprocess
from functools import cache
from pathlib import Path
from typing import Any

import slhsp

GIT_TIMEOUT_S = 5.0


@cache
def code_version() -> dict[str, Any]:
    """``{"version": ..., "commit": ..., "dirty": ...}``; commit and dirty are None when the
    package is not in a git checkout (an installed wheel) or git is missing."""
    folder = Path(slhsp.__file__).resolve().parent
    commit = _git(folder, "rev-parse", "HEAD")
    status = _git(folder, "status", "--porcelain", "--untracked-files=no") if commit else None
    return {
        "version": slhsp.__version__,
        "commit": commit,
        "dirty": None if status is None else bool(status),
    }


def _git(folder: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(
            ["git", "-C", str(folder), *args],
            capture_output=True, text=True, timeout=GIT_TIMEOUT_S, check=False,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None
