"""A run folder's lock: two processes (sweeps, `slhsp train`) never work on one run at once.

The lock is an advisory ``flock`` on ``<run>/.lock``: the kernel drops it when its process
ends, however it ends, so a crashed sweep leaves no stale lock behind. The file keeps the
holder's pid and host for the message of the process that finds the run busy. Where ``fcntl``
does not exist (Windows) the lock does nothing.
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - not on Linux or macOS
    fcntl = None  # type: ignore[assignment]

LOCK_NAME = ".lock"


class RunBusy(RuntimeError):
    """The run folder is locked by another process."""

    def __init__(self, run_dir: Path, holder: str) -> None:
        super().__init__(f"{run_dir} is in use by {holder}")
        self.run_dir = run_dir
        self.holder = holder


def _holder(path: Path) -> str:
    try:
        owner = json.loads(path.read_text())
        return f"pid {owner['pid']} on {owner['host']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"


@contextmanager
def run_lock(run_dir: Path) -> Iterator[None]:
    """Hold ``run_dir``'s lock for the ``with`` block; :class:`RunBusy` if another holds it."""
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / LOCK_NAME
    if fcntl is None:  # pragma: no cover
        yield
        return
    handle = path.open("a+")
    try:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunBusy(run_dir, _holder(path)) from None
        handle.seek(0)
        handle.truncate()
        owner = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.time()}
        handle.write(json.dumps(owner))
        handle.flush()
        yield
    finally:
        handle.close()  # closing the file releases the lock
