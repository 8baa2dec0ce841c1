"""The library's messages go through :mod:`logging` (logger ``slhsp``): silenced, redirected or
formatted by the application; ``slhsp`` (the command) shows them on stderr."""

from __future__ import annotations

import logging
from collections.abc import Callable

LOGGER = logging.getLogger("slhsp")

Log = Callable[[str], None]
"""Where a long-running function sends its progress lines (:func:`info` by default)."""


def info(message: str) -> None:
    """Progress and summaries (the default ``log`` of the library's long-running functions)."""
    LOGGER.info(message)
