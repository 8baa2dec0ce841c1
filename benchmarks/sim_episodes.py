"""Build an ALFRED split's episode store and measure build time, store size and load time.

.venv/bin/python benchmarks/sim_episodes.py [--alfred-root DIR] [--split train] [--workers 2]
    [--out /tmp/alfred-train.npz]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from slhsp.data.store import load_episodes, save_episodes
from slhsp.envs.alfred.bench import rss_mb
from slhsp.envs.alfred.episodes import build_episodes


def main() -> None:
    """Parse the arguments, build, save, reload, print one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--alfred-root", default=None, help="ALFRED data root ($SLHSP_ALFRED)")
    parser.add_argument("--split", default="train")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("/tmp/alfred-episodes.npz"))
    args = parser.parse_args()
    report = build_episodes(args.split, args.alfred_root, workers=args.workers)
    start = time.perf_counter()
    save_episodes(args.out, report.episodes)
    save_s = time.perf_counter() - start
    summary = report.summary()
    del report.episodes[:]
    rss_before = rss_mb()
    start = time.perf_counter()
    episodes = load_episodes(args.out)
    load_s = time.perf_counter() - start
    result = {
        **summary,
        "build_s": round(report.seconds, 1),
        "save_s": round(save_s, 2),
        "store_mb": round(args.out.stat().st_size / 2**20, 1),
        "load_s": round(load_s, 2),
        "loaded_episodes": len(episodes),
        "rss_mb_load_delta": round(rss_mb() - rss_before, 1),
    }
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
