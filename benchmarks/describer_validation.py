"""The describer's validation decoding: queries batched by input length against batched in
their own order, as a ratio in one run.

The describer stage ends with :func:`slhsp.training.validation.describer_metrics` on each
validation split: one greedy decoding per instruction of every episode (the true instructions
before it as context) and each episode's free-running plan. Until session 24 the queries were
cut into batches in episode order, so each batch was padded to its longest input; now they are
decoded in batches of similar input length (:func:`~slhsp.training.validation.
next_instructions_by_length`) and put back in their order. :func:`in_query_order` is the former
batching, kept as the reference. Both are timed on the describer of a trained run, alternating,
``--repeats`` times (medians), and must give the same metrics.

    .venv/bin/python benchmarks/describer_validation.py --run runs/cpu-s0 \\
        --split data/alfred/valid_unseen.npz --threads 1
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Sequence
from unittest import mock

import torch

from slhsp.data.store import load_episodes
from slhsp.envs.grounding import Grounding
from slhsp.models.planning import InstructionWriter
from slhsp.training import validation
from slhsp.training.run import load_models


def in_query_order(
    describer: InstructionWriter,
    goals: Sequence[str],
    previous: Sequence[Sequence[str]],
    groundings: Sequence[Grounding | None],
    batch_size: int,
) -> list[str | None]:
    """``describer.next_instructions`` of every query, in batches cut in the queries' order."""
    predicted: list[str | None] = []
    for start in range(0, len(goals), batch_size):
        stop = start + batch_size
        predicted += describer.next_instructions(
            goals[start:stop], previous[start:stop], groundings=groundings[start:stop]
        )
    return predicted


def main() -> None:
    """Time both batchings, alternating, and print their medians and the ratio (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True, help="a run folder with a trained T5 describer")
    parser.add_argument("--split", required=True, help="validation episode store")
    parser.add_argument("--episodes", type=int, default=0, help="first N episodes (0: all)")
    parser.add_argument("--batch-size", type=int, default=64, help="as the describer stage")
    parser.add_argument("--repeats", type=int, default=3, help="alternating timings (median)")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    parser.add_argument("--json", action="store_true", help="print one JSON line")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    models = load_models(args.run, stages=("describer",))
    episodes = load_episodes(args.split)
    episodes = episodes[: args.episodes] if args.episodes else episodes
    batchings = {"query_order": in_query_order, "by_length": validation.next_instructions_by_length}
    seconds: dict[str, list[float]] = {kind: [] for kind in batchings}
    metrics: dict[str, dict[str, float]] = {}
    for _ in range(args.repeats):
        for kind, batching in batchings.items():
            with mock.patch.object(validation, "next_instructions_by_length", batching):
                started = time.perf_counter()
                metrics[kind] = validation.describer_metrics(
                    models.describer, episodes, args.batch_size, models.config.agent.max_subtasks
                )
                seconds[kind].append(time.perf_counter() - started)
    before, after = (statistics.median(seconds[k]) for k in batchings)
    row = {"query_order_s": before, "by_length_s": after, "ratio": after / before,
           "same_metrics": metrics["query_order"] == metrics["by_length"],
           "episodes": len(episodes), "threads": torch.get_num_threads(), "seconds": seconds,
           "exact_match": metrics["by_length"]["exact_match"]}  # fmt: skip
    if args.json:
        print(json.dumps(row))
    else:
        print(
            f"describer validation on {len(episodes)} episodes: in query order {before:.1f} s, "
            f"by input length {after:.1f} s: x{after / before:.3f} (same metrics: "
            f"{row['same_metrics']}; {row['threads']} threads)"
        )


if __name__ == "__main__":
    main()
