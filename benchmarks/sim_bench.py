"""Speed and memory of the symbolic ALFRED simulator (the numbers of issue 3).

Random-action steps/s in one process, one uncached view, 256 environments in lockstep, RSS with
every floor plan's scene loaded, and the wall time of replaying a whole split with 2 processes.
Same as ``slhsp sim bench --json``.

    .venv/bin/python benchmarks/sim_bench.py [--alfred-root DIR] [--steps N] [--replay-split S]
"""

from __future__ import annotations

import argparse
import json

from slhsp.envs.alfred.bench import bench


def main() -> None:
    """Parse the arguments, run the measurements, print one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--alfred-root", default=None, help="ALFRED data root ($SLHSP_ALFRED)")
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--replay-split", default="train", help="'' to skip the replay timing")
    parser.add_argument("--replay-workers", type=int, default=2)
    args = parser.parse_args()
    result = bench(
        args.alfred_root,
        steps=args.steps,
        seed=args.seed,
        replay=args.replay_split or None,
        replay_workers=args.replay_workers,
    )
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
