"""The ``cpu`` pipeline's wall time and quality, before and after a change, in one run.

Trains ``slhsp train --config PRESET`` on the given ALFRED stores once per variant, each in a
new folder and a fresh process, one after the other, and prints per variant: the wall time,
each stage's own time (``metrics.json``; with the describer in a second process the stages
overlap, so they need not add up), peak RSS, and the quality figures the change must keep:
the prior's offline exact match with plan texts (``v_exact`` at training time) and the
describer's exact match, on each validation split. The last column is the wall time's ratio to
the first variant's. Variants are ``name=override,override``; the default compares every stage
in float32 (``fp32``, as the ``paper`` preset trains) with the preset as it is (``preset``: the
``cpu`` preset trains its describer and its skill prior with ``precision: auto``, bfloat16
mixed precision where the CPU computes it natively, and the other stages in float32). A variant
named ``name@SRC`` runs the ``slhsp`` package found in SRC (the ``src`` folder of another
checkout, e.g. ``git worktree add ../before <commit>``), so one run can time two commits.

Other work on the machine moves every figure: say what else was running. Before each training
the benchmark waits (``--quiet-wait`` seconds at most) until other processes keep less than half
a core busy (a training started beside other work gives its describer fewer threads, and is no
reference), and records in ``busy_cores`` what they kept busy when it started. This shared
machine's speed also drifts by a quarter within an hour, so ``--rounds N`` trains the variants
N times in turn (A B, then B A, ...): each variant's ``wall_s`` is then its median, ``walls`` lists
every round, and ``ratio`` is the median over rounds of the wall time against the first
variant's in the same round (a pair taken minutes apart, not half an hour).

    .venv/bin/python benchmarks/cpu_pipeline.py --train data/alfred/train.npz \\
        --valid-seen data/alfred/valid_seen.npz --valid-unseen data/alfred/valid_unseen.npz
    .venv/bin/python benchmarks/cpu_pipeline.py ... --json --seed 1 \\
        --variant fp32=describer.precision=fp32 --variant bf16=trainer.precision=bf16
    .venv/bin/python benchmarks/cpu_pipeline.py ... --json \\
        --variant sequential=trainer.parallel_describer=false --variant after=
    .venv/bin/python benchmarks/cpu_pipeline.py ... --variant before@../before/src= --variant after=
    .venv/bin/python benchmarks/cpu_pipeline.py ... --rounds 2 --variant before@../before/src= \\
        --variant after=
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from slhsp.machine import busy_cores

SLHSP = [sys.executable, "-c", "from slhsp.cli import main; main()"]
STAGES = ("separator", "segment", "skills", "prior", "describer")
DEFAULT_VARIANTS = (
    "fp32=trainer.precision=fp32,describer.precision=fp32,labeler.precision=fp32,prior.precision=fp32",
    "preset=",
)


def parse_variant(text: str) -> tuple[str, list[str]]:
    """``name=override,override`` -> (name, overrides); ``name@SRC=...`` keeps ``@SRC``."""
    name, sep, rest = text.partition("=")
    if not sep or not name or name.startswith("@"):
        raise argparse.ArgumentTypeError(f"{text!r}: expected name[@SRC]=override,override")
    source = name.partition("@")[2]
    if source and not (Path(source) / "slhsp").is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: {source} holds no slhsp package")
    return name, [o for o in rest.split(",") if o]


def source_env(name: str) -> dict[str, str] | None:
    """The environment of a ``name@SRC`` variant: SRC first on the import path (None: as is)."""
    source = name.partition("@")[2]
    if not source:
        return None
    return {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(
            filter(None, (str(Path(source).resolve()), os.environ.get("PYTHONPATH")))
        ),
    }


def train_once(
    args: argparse.Namespace, overrides: list[str], folder: Path, env: dict[str, str] | None
) -> dict[str, Any]:
    """One training in a fresh process (``env``: its environment): wall seconds and the
    metrics it wrote."""
    command = [
        *SLHSP, "-q", "train", "--config", args.preset, "--out", str(folder),
        f"data.train={args.train}", f"data.valid.valid_seen={args.valid_seen}",
        f"data.valid.valid_unseen={args.valid_unseen}", "trainer.progress=false",
        f"seed={args.seed}", *args.override, *overrides,
    ]  # fmt: skip
    started = time.perf_counter()
    subprocess.run(
        command, check=True, stdout=subprocess.DEVNULL, env=env
    )  # (its metrics: read below)
    seconds = time.perf_counter() - started
    metrics = json.loads((folder / "metrics.json").read_text())
    return {"wall_s": round(seconds, 1), "metrics": metrics}


def wait_for_quiet(limit_s: float, poll_s: float = 5.0) -> float:
    """Wait until other processes keep under half a core busy, at most ``limit_s`` seconds;
    the cores they keep busy at the end (said on stderr when the wait ran out)."""
    deadline = time.perf_counter() + limit_s
    busy = busy_cores(1.0)
    while busy >= 0.5 and time.perf_counter() < deadline:
        time.sleep(poll_s)
        busy = busy_cores(1.0)
    if busy >= 0.5:
        print(f"warning: {busy:.1f} core(s) busy with other work at the start", file=sys.stderr)
    return round(busy, 2)


def summary(result: dict[str, Any]) -> dict[str, Any]:
    """The figures one variant is judged by."""
    metrics = result["metrics"]
    row: dict[str, Any] = {"wall_s": result["wall_s"], "busy_cores": result["busy_cores"]}
    for stage in STAGES:
        row[f"{stage}_s"] = metrics.get(stage, {}).get("time_s")
    row["peak_rss_mb"] = max(m.get("peak_rss_mb", 0) for m in metrics.values())
    for split in ("valid_seen", "valid_unseen"):
        prior = metrics["prior"][split]["z_from_prior_plan"]
        row[f"v_exact_{split}"] = round(100 * prior["exact_accuracy"], 2)
        row[f"describer_em_{split}"] = round(100 * metrics["describer"][split]["exact_match"], 2)
    return row


def combined(results: dict[str, list[dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """One row per variant from its rounds (in the order run): the first round's figures, the
    median wall time, every round's wall time, and the median over rounds of the wall time's
    ratio to the first variant's in the same round."""
    first = next(iter(results.values()))
    rows = {}
    for name, rounds in results.items():
        walls = [r["wall_s"] for r in rounds]
        ratios = [r["wall_s"] / f["wall_s"] for r, f in zip(rounds, first, strict=True)]
        rows[name] = {**rounds[0], "wall_s": round(statistics.median(walls), 1)}
        rows[name]["ratio"] = round(statistics.median(ratios), 3)
        if len(rounds) > 1:
            rows[name]["walls"] = walls
            rows[name]["same_quality"] = all(
                {k: v for k, v in r.items() if "_em_" in k or "v_exact" in k}
                == {k: v for k, v in rounds[0].items() if "_em_" in k or "v_exact" in k}
                for r in rounds
            )
    return rows


def main() -> None:
    """Train each variant, then print the table (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--train", type=Path, required=True)
    parser.add_argument("--valid-seen", type=Path, required=True)
    parser.add_argument("--valid-unseen", type=Path, required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--variant",
        action="append",
        type=parse_variant,
        default=None,
        help="name=override,override (repeatable; default: fp32, preset)",
    )
    parser.add_argument(
        "--override",
        action="append",
        default=[],
        help="an override for every variant, e.g. describer.max_steps=500",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--keep", type=Path, default=None, help="train the runs into this folder and keep them"
    )
    parser.add_argument(
        "--rounds", type=int, default=1, help="train the variants this many times in turn"
    )
    parser.add_argument(
        "--quiet-wait",
        type=float,
        default=600.0,
        help="seconds to wait before each training for other work to end (0: start at once)",
    )
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error("--rounds must be at least 1")
    variants = args.variant or [parse_variant(v) for v in DEFAULT_VARIANTS]
    results: dict[str, list[dict[str, Any]]] = {name: [] for name, _ in variants}
    with tempfile.TemporaryDirectory(prefix="slhsp-pipeline-") as temporary:
        scratch = args.keep or temporary
        for round_ in range(args.rounds):
            order = list(enumerate(variants))  # every other round backwards: A B, B A, ...
            for index, (name, overrides) in order if round_ % 2 == 0 else order[::-1]:
                print(f"{name}: training ({' '.join(overrides) or 'the preset'})", file=sys.stderr)
                folder = Path(scratch) / f"{round_}-{index}-{name.partition('@')[0]}"
                busy = wait_for_quiet(args.quiet_wait)
                trained = train_once(args, overrides, folder, source_env(name))
                results[name].append(summary({**trained, "busy_cores": busy}))
                print(f"{name}: {results[name][-1]['wall_s']} s", file=sys.stderr)
    rows = combined(results)
    if args.json:
        print(json.dumps({"preset": args.preset, "seed": args.seed, "variants": rows}))
        return
    columns = list(next(iter(rows.values())))
    print("| variant | " + " | ".join(columns) + " |")
    print("|---" * (len(columns) + 1) + "|")
    for name, row in rows.items():
        print(f"| {name} | " + " | ".join(str(row[c]) for c in columns) + " |")


if __name__ == "__main__":
    main()
