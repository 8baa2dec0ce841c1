"""Batch order and padding: which examples form each batch of an epoch, and how to pad them.

The batch order of an epoch is a pure function of ``(seed, epoch)``: the same seed gives the same
global batches on one process or on many (each rank then takes its share with
:func:`shard_batch`), and a run resumed mid-epoch finds the batches it has not done yet.

With per-example lengths the order is *length-bucketed*: shuffle, sort by length inside chunks of
``bucket_batches`` batches, cut into batches, shuffle the batches. Batches then hold examples of
similar length (little padding) while the epoch stays random.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch.nn.utils.rnn import pad_sequence

BUCKET_BATCHES = 50  # batches per sorting chunk in length bucketing


def epoch_batches(
    n_examples: int,
    batch_size: int,
    seed: int,
    epoch: int,
    lengths: Sequence[int] | None = None,
    bucket_batches: int = BUCKET_BATCHES,
) -> list[np.ndarray]:
    """The epoch's batches of example indices (the last may be short); pure in (seed, epoch)."""
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    if lengths is not None and len(lengths) != n_examples:
        raise ValueError(f"lengths has {len(lengths)} entries for {n_examples} examples")
    rng = np.random.default_rng([seed, epoch])
    order = rng.permutation(n_examples)
    if lengths is None:
        return [order[i : i + batch_size] for i in range(0, n_examples, batch_size)]
    length_of = np.asarray(lengths, dtype=np.int64)
    chunk = batch_size * max(1, bucket_batches)
    for start in range(0, n_examples, chunk):
        part = order[start : start + chunk]
        order[start : start + chunk] = part[np.argsort(length_of[part], kind="stable")]
    batches = [order[i : i + batch_size] for i in range(0, n_examples, batch_size)]
    return [batches[j] for j in rng.permutation(len(batches))]


def shard_batch(batch: np.ndarray, rank: int, world_size: int) -> np.ndarray:
    """The examples of a global batch that ``rank`` of ``world_size`` processes (strided split)."""
    return batch[rank::world_size]


def pad_sequences(
    sequences: Sequence[torch.Tensor], pad_value: float = 0, max_len: int | None = None
) -> torch.Tensor:
    """Stack tensors of shape ``[T_i, *rest]`` into ``[B, T, *rest]``, padding the time axis."""
    if not sequences:
        raise ValueError("pad_sequences needs at least one sequence")
    padded = pad_sequence(list(sequences), batch_first=True, padding_value=pad_value)
    if max_len is None or max_len == padded.shape[1]:
        return padded
    if max_len < padded.shape[1]:
        raise ValueError(f"a sequence has {padded.shape[1]} steps, more than max_len={max_len}")
    out = padded.new_full((padded.shape[0], max_len, *padded.shape[2:]), pad_value)
    out[:, : padded.shape[1]] = padded
    return out


def padding_mask(lengths: torch.Tensor | Sequence[int], max_len: int | None = None) -> torch.Tensor:
    """Boolean ``[B, T]`` mask, True on the real (unpadded) steps of each sequence."""
    length_t = torch.as_tensor(lengths, dtype=torch.long)
    width = int(length_t.max()) if max_len is None else max_len
    return torch.arange(width, device=length_t.device)[None, :] < length_t[:, None]
