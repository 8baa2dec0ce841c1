"""The run folder's lock: held, refused to a second holder, released however its holder ends."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from slhsp.training.lock import RunBusy, run_lock


def test_a_second_holder_is_refused_with_the_first_holders_pid(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    with run_lock(run_dir), pytest.raises(RunBusy, match=r"pid \d+ on"), run_lock(run_dir):
        pass  # pragma: no cover - never entered


def test_the_lock_is_released_after_the_block_even_on_error(tmp_path: Path) -> None:
    with pytest.raises(ZeroDivisionError), run_lock(tmp_path):
        _ = 1 / 0
    with run_lock(tmp_path):  # free again
        pass


def test_a_killed_holder_leaves_no_stale_lock(tmp_path: Path) -> None:
    holder = (
        "import os, sys\n"
        "from pathlib import Path\n"
        "from slhsp.training.lock import run_lock\n"
        "with run_lock(Path(sys.argv[1])):\n"
        "    print('held', flush=True)\n"
        "    sys.stdin.readline()\n"
    )
    process = subprocess.Popen(
        [sys.executable, "-c", holder, str(tmp_path)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert process.stdout is not None and process.stdout.readline().strip() == "held"
        with pytest.raises(RunBusy, match=f"pid {process.pid}"), run_lock(tmp_path):
            pass  # pragma: no cover - never entered
    finally:
        process.kill()
        process.wait()
    with run_lock(tmp_path):  # the kernel dropped the dead holder's lock
        pass
