"""Online evaluation speed: episodes (or subtasks) per second by worker count and batch size.

Runs :func:`slhsp.evaluation.parallel.run_online` on the first ``--episodes`` episodes of a
store with a run's agent, for every combination of ``--workers`` and ``--batch-sizes``, and
reports items/s (items: task episodes, or subtasks with ``--kind subtasks``), wall seconds
(worker start-up included, so the figure is what `slhsp evaluate` costs) and each row's
speed-up over the first row. It also checks that every combination gives the same outcomes.
Other work on the machine moves single runs a lot: say what else was running.

    .venv/bin/python benchmarks/eval_speed.py --run runs/cpu-alfred-s0 \\
        --store data/alfred/valid_unseen.npz --alfred-root ../shared/alfred --episodes 821
    .venv/bin/python benchmarks/eval_speed.py --run RUN --store valid.npz --kind subtasks
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from slhsp.config import read_run_config
from slhsp.evaluation.environments import EnvironmentSpec
from slhsp.evaluation.parallel import EpisodeSource, OnlineJob, RunPolicy, run_online


def main() -> None:
    """Print one row per (workers, batch size): items/s, seconds, speed-up (and --json)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True, help="run folder")
    parser.add_argument("--store", required=True, help="episode store to evaluate")
    parser.add_argument("--alfred-root", help="ALFRED data root (ALFRED runs)")
    parser.add_argument("--episodes", type=int, default=200, help="first N episodes")
    parser.add_argument("--kind", choices=("tasks", "subtasks"), default="tasks")
    parser.add_argument("--nav", action="store_true", help="+nav")
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    parser.add_argument("--batch-sizes", default="16,64", help="comma-separated batch sizes")
    parser.add_argument("--json", help="also write the figures to this JSON file")
    args = parser.parse_args()
    config = read_run_config(Path(args.run) / "config.yaml")
    environment = EnvironmentSpec(config.data.env, args.alfred_root)
    source = EpisodeSource(store=Path(args.store).resolve(), limit=args.episodes)
    policy = RunPolicy(str(args.run), with_planner=args.kind == "tasks")
    rows, reference = [], None
    for workers in (int(w) for w in args.workers.split(",")):
        for batch in (int(b) for b in args.batch_sizes.split(",")):
            job = OnlineJob(args.kind, args.nav, batch_size=batch)
            started = time.perf_counter()
            outcomes = run_online(policy, environment.make, source, job, workers, progress=False)
            seconds = time.perf_counter() - started
            reference = reference if reference is not None else outcomes
            rows.append(
                {
                    "workers": workers,
                    "batch_size": batch,
                    "items": len(outcomes),
                    "seconds": round(seconds, 2),
                    "items_per_s": round(len(outcomes) / seconds, 2),
                    "same_outcomes": outcomes == reference,
                }
            )
            first = rows[0]["items_per_s"]
            rows[-1]["speedup"] = round(rows[-1]["items_per_s"] / first, 2)
            print(
                f"workers {workers}  batch {batch:4d}  {len(outcomes)} {args.kind} in "
                f"{seconds:7.1f} s  {rows[-1]['items_per_s']:7.2f}/s  x{rows[-1]['speedup']:.2f}"
                f"  same outcomes: {rows[-1]['same_outcomes']}",
                flush=True,
            )
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
