"""The categorical observation encoder's pooling: over filled rows only, against the dense
pooling it replaced in session 15, forward and backward, as a ratio in one run.

The encoder embeds the filled rows of each observation and pools them (mean and max). Until
session 15 it scattered them back into a dense [steps, rows, width] tensor and pooled that;
on ALFRED (32 rows per observation, a few of them filled) that tensor's fills, copies and max
backward were a third of a skill-VAE training step. :func:`dense_pooling` is that former
computation, kept as the reference: ``tests/test_benchmarks.py`` checks that both give the same
output and gradients. Batches are ``--batch`` trajectories of the store's first episodes, as the
skills stage pads them; the medians of ``--repeats`` alternating timings are reported.

    .venv/bin/python benchmarks/observation_pooling.py --train data/alfred/train.npz --threads 1
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from slhsp.data.store import load_episodes
from slhsp.envs.base import ObservationSpec
from slhsp.models.observation import CategoricalObservationEncoder

SYNTHETIC = ObservationSpec("categorical", (32, 6), "uint8", (60, 30, 20, 10, 10, 10))


def dense_pooling(encoder: CategoricalObservationEncoder, observations: Tensor) -> Tensor:
    """The encoder's output computed as before session 15: pooled over a dense row tensor."""
    *lead, count_rows, features = observations.shape
    flat = observations.reshape(-1, features).long()
    filled = (flat != 0).any(-1)
    index = filled.nonzero().squeeze(-1)
    picked = F.embedding_bag(flat[index] + encoder.offsets, encoder.values.weight, mode="sum")
    picked = picked + encoder.rows[index % count_rows]
    rows = picked.new_zeros(flat.shape[0], picked.shape[-1]).index_copy(0, index, picked)
    rows = rows.view(*lead, count_rows, -1)
    filled = filled.view(*lead, count_rows, 1)
    mean = rows.sum(-2) / filled.sum(-2).clamp(min=1)
    peak = rows.masked_fill(~filled, float("-inf")).amax(-2)
    peak = torch.where(filled.any(-2), peak, torch.zeros_like(peak))
    return encoder.project(torch.cat([mean, peak], dim=-1))


def synthetic_observations(trajectories: int, steps: int, fill: float, seed: int = 0) -> Tensor:
    """[trajectories, steps, rows, features] observations with ``fill`` of their rows filled."""
    generator = torch.Generator().manual_seed(seed)
    rows = SYNTHETIC.shape[0]
    values = [
        torch.randint(1, size, (trajectories, steps, rows), generator=generator)
        for size in SYNTHETIC.vocab_sizes
    ]
    filled = torch.rand(trajectories, steps, rows, generator=generator) < fill
    return torch.stack(values, -1) * filled[..., None]


def store_batches(path: str, trajectories: int, batches: int) -> tuple[ObservationSpec, list]:
    """Padded [trajectories, longest, rows, features] batches of the store's first episodes."""
    episodes = load_episodes(path)[: trajectories * batches]
    first = episodes[0].observations
    sizes = tuple(
        max(int(e.observations[..., j].max()) + 1 for e in episodes) for j in range(first.shape[-1])
    )
    spec = ObservationSpec("categorical", first.shape[1:], "uint8", sizes)
    out = []
    for start in range(0, len(episodes), trajectories):
        group = episodes[start : start + trajectories]
        longest = max(len(e.observations) for e in group)
        batch = np.zeros((len(group), longest, *first.shape[1:]), dtype=np.int64)
        for i, e in enumerate(group):
            batch[i, : len(e.observations)] = e.observations
        out.append(torch.from_numpy(batch))
    return spec, out


def seconds_per_batch(
    pool: Callable[[Tensor], Tensor], encoder: torch.nn.Module, batches: list[Tensor]
) -> float:
    """Mean seconds of a forward and backward over ``batches`` (after one untimed batch)."""
    pool(batches[0]).sum().backward()
    started = time.perf_counter()
    for batch in batches:
        pool(batch).sum().backward()
        encoder.zero_grad(set_to_none=True)
    return (time.perf_counter() - started) / len(batches)


def main() -> None:
    """Time both poolings, alternating, and print their medians and the ratio (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", help="an episode store (default: synthetic observations)")
    parser.add_argument("--batch", type=int, default=16, help="trajectories per batch")
    parser.add_argument("--batches", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    parser.add_argument("--json", action="store_true", help="print one JSON line")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.train:
        spec, batches = store_batches(args.train, args.batch, args.batches)
    else:
        spec = SYNTHETIC
        batches = [
            synthetic_observations(args.batch, 60, 0.3, seed) for seed in range(args.batches)
        ]
    encoder = CategoricalObservationEncoder(spec, 128)
    timings: dict[str, list[float]] = {"dense": [], "filled_rows": []}
    for _ in range(args.repeats):
        timings["dense"].append(
            seconds_per_batch(lambda o: dense_pooling(encoder, o), encoder, batches)
        )
        timings["filled_rows"].append(seconds_per_batch(encoder, encoder, batches))
    dense, sparse = (statistics.median(timings[k]) for k in timings)
    filled = float(np.mean([(b != 0).any(-1).float().mean().item() for b in batches]))
    row = {"dense_ms": 1000 * dense, "filled_rows_ms": 1000 * sparse, "speedup": dense / sparse,
           "filled_share": filled, "threads": torch.get_num_threads()}  # fmt: skip
    if args.json:
        print(json.dumps(row))
    else:
        print(
            f"dense {row['dense_ms']:.1f} ms, filled rows {row['filled_rows_ms']:.1f} ms per "
            f"batch: x{row['speedup']:.2f} ({100 * filled:.1f} % of rows filled, "
            f"{row['threads']} threads)"
        )


if __name__ == "__main__":
    main()
