"""Fuzz the symbolic ALFRED simulator: random actions on every floor plan, invariants checked.

Default: 1,000,000 actions over 2 trials of each of the 112 floor plans with a plan (exit
status 1 on any violation or exception). Same as ``slhsp sim fuzz --json``.

    .venv/bin/python benchmarks/sim_fuzz.py [--alfred-root DIR] [--steps 1000000] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import sys

from slhsp.envs.alfred.fuzz import fuzz


def main() -> None:
    """Parse the arguments, fuzz, print one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--alfred-root", default=None, help="ALFRED data root ($SLHSP_ALFRED)")
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--trials-per-floor-plan", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    report = fuzz(
        args.alfred_root,
        steps=args.steps,
        trials_per_floor_plan=args.trials_per_floor_plan,
        seed=args.seed,
    )
    print(json.dumps(report.to_dict(), indent=1))
    sys.exit(1 if report.violations or report.exceptions else 0)


if __name__ == "__main__":
    main()
