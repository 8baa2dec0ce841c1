"""A busy machine: wall time of a pipeline beside a CPU-bound process, against a quiet machine.

Runs a command (default: ``slhsp train --config tiny`` on small BabyAI stores it makes; with
``--demo``: ``slhsp demo`` into a fresh folder) in a subprocess, each time in a new folder, in
these settings, and prints the seconds and the ratio to the first row:

- quiet, threads chosen for the machine (``trainer.num_threads=0``, the default);
- beside one ``python -c "while True: pass"``, threads chosen for the machine;
- quiet and busy again with torch's own default (one thread per core: ``--torch-default``
  adds these rows; the demo has no override for it).

Other work on the machine moves every figure: say what else was running.

    .venv/bin/python benchmarks/busy_machine.py                 # the tiny pipeline
    .venv/bin/python benchmarks/busy_machine.py --torch-default # also torch's own threads
    .venv/bin/python benchmarks/busy_machine.py --demo          # the demo (minutes per row)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from slhsp.machine import cores

SLHSP = [sys.executable, "-c", "from slhsp.cli import main; main()"]
BUSY = [sys.executable, "-c", "while True: pass"]


def make_stores(folder: Path) -> tuple[Path, Path]:
    """Small BabyAI train and valid stores (MiniBossLevel, 200 and 40 demonstrations)."""
    stores = []
    for name, count, seed in (("train", 200, 0), ("valid", 40, 1)):
        store = folder / f"{name}.npz"
        subprocess.run(
            [*SLHSP, "data", "babyai", "--level", "MiniBossLevel", "--episodes", str(count),
             "--seed", str(seed), "--out", str(store), "--no-progress"],
            check=True, capture_output=True,
        )  # fmt: skip
        stores.append(store)
    return stores[0], stores[1]


def timed(command: list[str], busy: bool) -> float:
    """Wall seconds of ``command``, with a CPU-bound process beside it when ``busy``."""
    spinner = subprocess.Popen(BUSY) if busy else None
    try:
        if spinner is not None:
            time.sleep(2.0)  # let it be seen as busy
        started = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        return time.perf_counter() - started
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()


def main() -> None:
    """Print one row per setting: seconds and the ratio to the quiet machine (and --json)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demo", action="store_true", help="time `slhsp demo` instead")
    parser.add_argument("--torch-default", action="store_true", help="also torch's threads")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON too")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)

        def command(index: int, threads: int) -> list[str]:
            out = folder / f"out-{index}"
            if args.demo:
                return [*SLHSP, "demo", "--out", str(out), "--no-progress"]
            return [*SLHSP, "train", "--config", "tiny", "--out", str(out),
                    f"data.train={train}", f"data.valid.valid={valid}",
                    "trainer.progress=false", f"trainer.num_threads={threads}"]  # fmt: skip

        train, valid = make_stores(folder) if not args.demo else (None, None)
        settings = [("quiet, threads for the machine", False, 0),
                    ("busy, threads for the machine", True, 0)]  # fmt: skip
        if args.torch_default and not args.demo:
            settings += [("quiet, torch default", False, cores()),
                         ("busy, torch default", True, cores())]  # fmt: skip
        for index, (name, busy, threads) in enumerate(settings):
            seconds = timed(command(index, threads), busy)
            rows.append({"setting": name, "seconds": round(seconds, 1)})
    base = rows[0]["seconds"]
    what = "slhsp demo" if args.demo else "slhsp train --config tiny (200 MiniBossLevel demos)"
    print(f"{what}, {cores()} cores")
    for row in rows:
        row["ratio"] = round(row["seconds"] / base, 2)
        print(f"{row['setting']:>34}: {row['seconds']:7.1f} s  x{row['ratio']:.2f}")
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
