"""The benchmark scripts that compare kernels run and report what they say they do."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_train_throughput_compares_the_kernels_of_every_stage(tmp_path: Path) -> None:
    out = tmp_path / "kernels.json"
    subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "train_throughput.py"), "--config", "tiny",
         "--synthetic", "12", "--kernels", "--repeats", "1", "--threads", "1", "--json", str(out)],
        check=True, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    rows = json.loads(out.read_text())
    assert [r["stage"] for r in rows] == ["separator", "skills", "prior", "describer"]
    for row in rows:
        assert row["speedup"] == row["trainer_units_per_s"] / row["torch_units_per_s"] > 0
        assert len(row["rates"]["torch"]) == len(row["rates"]["trainer"]) == 1
