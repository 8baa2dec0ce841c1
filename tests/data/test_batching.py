"""Epoch batch order (pure in seed and epoch, length bucketing), sharding and padding."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from slhsp.data.batching import epoch_batches, pad_sequences, padding_mask, shard_batch


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 300),
    batch_size=st.integers(1, 17),
    seed=st.integers(0, 2**31),
    bucketed=st.booleans(),
)
def test_every_example_once_per_epoch_in_full_batches(n, batch_size, seed, bucketed):
    lengths = list(np.random.default_rng(seed).integers(1, 50, size=n)) if bucketed else None
    batches = epoch_batches(n, batch_size, seed, 0, lengths)
    assert sorted(np.concatenate(batches).tolist()) == list(range(n))
    sizes = sorted((len(b) for b in batches), reverse=True)
    assert sizes[:-1] == [batch_size] * (len(batches) - 1)  # at most one short batch
    assert 1 <= sizes[-1] <= batch_size


@pytest.mark.parametrize("bucketed", [False, True])
def test_order_is_a_pure_function_of_seed_and_epoch(bucketed):
    lengths = list(range(100, 0, -1)) if bucketed else None

    def order(seed, epoch):
        return [b.tolist() for b in epoch_batches(100, 8, seed, epoch, lengths)]

    assert order(3, 2) == order(3, 2)
    assert order(3, 2) != order(3, 1)
    assert order(3, 2) != order(4, 2)


def test_bucketing_cuts_padding_and_still_shuffles_batches():
    rng = np.random.default_rng(0)
    lengths = rng.integers(1, 200, size=2000)

    def padded_steps(batches):
        return sum(len(b) * lengths[b].max() for b in batches)

    plain = epoch_batches(2000, 16, 0, 0)
    bucketed = epoch_batches(2000, 16, 0, 0, lengths.tolist(), bucket_batches=10)
    assert padded_steps(bucketed) < 0.7 * padded_steps(plain)
    longest = [int(lengths[b].max()) for b in bucketed]
    assert longest != sorted(longest)  # batches are not in length order
    # inside a batch the lengths are close (one sorted chunk of 160 examples feeds it)
    spread = np.mean([lengths[b].max() - lengths[b].min() for b in bucketed])
    assert spread < 0.25 * (lengths.max() - lengths.min())


def test_shards_of_a_batch_partition_it():
    batch = np.arange(10, 17)
    shards = [shard_batch(batch, rank, 3) for rank in range(3)]
    assert sorted(np.concatenate(shards).tolist()) == batch.tolist()
    assert [len(s) for s in shards] == [3, 2, 2]
    assert len(shard_batch(np.arange(1), 1, 2)) == 0  # a rank can be left without examples


def test_lengths_must_match_the_examples():
    with pytest.raises(ValueError, match="3 entries for 4 examples"):
        epoch_batches(4, 2, 0, 0, [1, 2, 3])
    with pytest.raises(ValueError, match="batch_size"):
        epoch_batches(4, 0, 0, 0)


def test_pad_sequences_and_mask():
    seqs = [torch.ones(2, 3), torch.full((4, 3), 2.0), torch.full((1, 3), 3.0)]
    padded = pad_sequences(seqs, pad_value=-1)
    assert padded.shape == (3, 4, 3)
    assert padded[0, :2].eq(1).all() and padded[0, 2:].eq(-1).all()
    assert padded[1].eq(2).all()
    mask = padding_mask([2, 4, 1])
    assert mask.tolist() == [
        [True, True, False, False],
        [True, True, True, True],
        [True, False, False, False],
    ]
    assert (padded[..., 0] != -1).eq(mask).all()
    assert pad_sequences(seqs, max_len=6).shape == (3, 6, 3)
    assert padding_mask(torch.tensor([1, 2]), max_len=3).shape == (2, 3)
    with pytest.raises(ValueError, match="max_len=3"):
        pad_sequences(seqs, max_len=3)
    assert pad_sequences([torch.tensor([1, 2]), torch.tensor([3])]).dtype == torch.int64
