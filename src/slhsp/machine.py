"""What this machine offers a process: its cores, and how busy it already is."""

from __future__ import annotations

import os


def cores() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
