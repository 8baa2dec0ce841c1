"""Per-stage training examples built from episodes, and their collation into padded batches.

Each stage's example is a small frozen record that points at an episode's arrays (no copies);
``collate_*`` turns a list of them into the dict of tensors that the stage's model reads:

- separator: steps + goal tokens + 0/1 end labels;
- skills: steps + subtask ends (ground truth or predicted) -> segment ids; goal tokens only
  when the skill encoder reads the goal;
- prior: instruction tokens + the frozen posterior's mean and standard deviation;
- describer: input and target token ids (the describer pads them itself).

Step tensors: ``observations`` [B, T, *obs] (integer kinds as int32, features as float32,
zero padded), ``actions`` [B, T] (0 padded), ``arguments`` [B, T] (``NO_ARGUMENT`` padded),
``step_valid`` [B, T] bool.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
import torch
from torch import Tensor
from tqdm.auto import tqdm

from slhsp.data.batching import pad_sequences, padding_mask
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.envs.base import ObservationSpec


@dataclass(frozen=True)
class StepsExample:
    """An episode's steps (observation before each action, action, object argument)."""

    observations: np.ndarray
    actions: np.ndarray
    arguments: np.ndarray

    def __len__(self) -> int:
        return int(self.actions.shape[0])


@dataclass(frozen=True)
class SeparatorExample(StepsExample):
    """Steps, goal token ids and end-of-subtask labels [T]."""

    goal: tuple[int, ...] = ()
    labels: np.ndarray | None = None


@dataclass(frozen=True)
class SkillExample(StepsExample):
    """Steps and the inclusive end step of each segment (the last one is the last step)."""

    ends: tuple[int, ...] = ()
    goal: tuple[int, ...] = ()


@dataclass(frozen=True)
class PriorExample:
    """Instruction token ids and the frozen posterior q(z | segment) it should match (and the
    observation at the segment's start, for a prior that reads it)."""

    text: tuple[int, ...]
    mean: np.ndarray
    std: np.ndarray
    observation: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.text)


@dataclass(frozen=True)
class DescriberExample:
    """Describer input ids (goal + previous instructions) and target ids (next instruction)."""

    inputs: tuple[int, ...]
    target: tuple[int, ...]

    def __len__(self) -> int:
        return len(self.inputs) + len(self.target)


def check_env(episodes: Sequence[Episode], env: str, source: str) -> None:
    """ValueError when a store holds another environment's episodes than the run's."""
    other = next((e.env for e in episodes if e.env != env), None)
    if other is not None:
        raise ValueError(f"{source}: the store holds {other} episodes, the run is for {env} "
                         "(data.env)")  # fmt: skip


def check_observations(episodes: Sequence[Episode], spec: ObservationSpec, source: str) -> None:
    """Raise ValueError naming the episode whose observations do not fit ``spec``."""
    for episode in episodes:
        shape = tuple(episode.observations.shape[1:])
        if shape != tuple(spec.shape):
            raise ValueError(
                f"{source}: episode {episode.episode_id!r} has observations of shape {shape}, "
                f"the environment declares {tuple(spec.shape)}"
            )
    if spec.kind != "categorical":
        return
    seen = set()
    for episode in episodes:
        if id(episode.observations) in seen:
            continue
        seen.add(id(episode.observations))
        highest = episode.observations.max(axis=(0, 1))
        lowest = episode.observations.min()
        bad = [f for f, (h, v) in enumerate(zip(highest, spec.vocab_sizes, strict=True)) if h >= v]
        if bad or lowest < 0:
            column = bad[0] if bad else int(np.argmin(episode.observations.min(axis=(0, 1))))
            raise ValueError(
                f"{source}: episode {episode.episode_id!r}, observation column {column} holds "
                f"values outside range({spec.vocab_sizes[column]})"
            )


def steps_of(episode: Episode) -> dict[str, np.ndarray]:
    """The step arrays of an episode, as the keyword arguments of a ``StepsExample``."""
    return {
        "observations": episode.observations,
        "actions": episode.actions,
        "arguments": episode.action_args,
    }


def ends_of(episode: Episode) -> tuple[int, ...]:
    """Inclusive end step of each ground-truth subtask."""
    return tuple(s.end for s in episode.subtasks)


def start_observations(episode: Episode) -> list[np.ndarray]:
    """The observation at the first step of each ground-truth subtask."""
    return [np.asarray(episode.observations[s.start]) for s in episode.subtasks]


def _step_tensor(array: np.ndarray) -> Tensor:
    """A tensor of its own (a memory-mapped store's steps are read here, batch by batch)."""
    dtype = np.int32 if np.issubdtype(array.dtype, np.integer) else np.float32
    return torch.from_numpy(np.array(array, dtype=dtype, order="C", copy=True))


def collate_steps(examples: Sequence[StepsExample]) -> dict[str, Tensor]:
    """Padded observations, actions, arguments and the step mask of a batch."""
    lengths = [len(e) for e in examples]
    return {
        "observations": pad_sequences([_step_tensor(e.observations) for e in examples], 0),
        "actions": pad_sequences(
            [torch.from_numpy(e.actions.astype(np.int64)) for e in examples], 0
        ),
        "arguments": pad_sequences(
            [torch.from_numpy(e.arguments.astype(np.int64)) for e in examples], NO_ARGUMENT
        ),
        "step_valid": padding_mask(lengths),
    }


def collate_text(rows: Sequence[Sequence[int]]) -> tuple[Tensor, Tensor]:
    """Padded token ids [B, L] (pad id 0) and their mask [B, L]."""
    ids = pad_sequences([torch.as_tensor(list(r) or [0], dtype=torch.long) for r in rows], 0)
    return ids, padding_mask([len(r) for r in rows], ids.shape[1])


def collate_separator(examples: Sequence[SeparatorExample]) -> dict[str, Tensor]:
    """Steps, goal tokens and labels [B, T] of separator examples."""
    batch = collate_steps(examples)
    batch["goal"], batch["goal_mask"] = collate_text([e.goal for e in examples])
    labels = [
        torch.from_numpy(
            np.asarray(e.labels if e.labels is not None else np.zeros(len(e)), np.int64)
        )
        for e in examples
    ]
    batch["labels"] = pad_sequences(labels, 0)
    return batch


def segment_ids(ends: Sequence[int], length: int) -> np.ndarray:
    """[T] segment index of every step from the inclusive ends (the last must be T - 1)."""
    if not ends or ends[-1] != length - 1 or any(b <= a for a, b in pairwise(ends)):
        raise ValueError(f"segment ends {list(ends)} do not cover {length} steps in order")
    ids = np.zeros(length, dtype=np.int64)
    for end in ends[:-1]:
        ids[end + 1 :] += 1
    return ids


def collate_skills(examples: Sequence[SkillExample]) -> dict[str, Tensor]:
    """Steps, segment ids [B, T] (-1 on padding), segment counts [B], and goals if present."""
    batch = collate_steps(examples)
    segments = [torch.from_numpy(segment_ids(e.ends, len(e))) for e in examples]
    batch["segments"] = pad_sequences(segments, -1)
    batch["num_segments"] = torch.as_tensor([len(e.ends) for e in examples], dtype=torch.long)
    if any(e.goal for e in examples):
        batch["goal"], batch["goal_mask"] = collate_text([e.goal for e in examples])
    return batch


def collate_prior(examples: Sequence[PriorExample]) -> dict[str, Tensor]:
    """Instruction tokens, the posterior mean/std [B, Z] to match and, where the examples have
    them, the start observations [B, *obs]."""
    text, mask = collate_text([e.text for e in examples])
    batch = {
        "text": text,
        "text_mask": mask,
        "mean": torch.from_numpy(np.stack([e.mean for e in examples])),
        "std": torch.from_numpy(np.stack([e.std for e in examples])),
    }
    observations = [e.observation for e in examples]
    if any(o is not None for o in observations):
        if any(o is None for o in observations):
            raise ValueError("prior examples with and without start observations in one batch")
        batch["observation"] = _step_tensor(np.stack(observations))  # type: ignore[arg-type]
    return batch


def step_units(batch: dict[str, Tensor]) -> int:
    """Real timesteps in a collated step batch (the throughput unit)."""
    return int(batch["step_valid"].sum())


def batches(
    examples: Sequence[object], batch_size: int, lengths: Sequence[int] | None = None
) -> Iterator[list[int]]:
    """Index batches for inference, longest first when ``lengths`` are given (little padding)."""
    order = (
        np.argsort(-np.asarray(lengths), kind="stable")
        if lengths is not None
        else np.arange(len(examples))
    )
    for start in range(0, len(order), batch_size):
        yield [int(i) for i in order[start : start + batch_size]]


def map_batches(
    examples: Sequence[object],
    collate: Callable[[list], dict[str, Tensor]],
    run: Callable[[dict[str, Tensor]], list],
    batch_size: int,
    device: torch.device | str,
    lengths: Sequence[int] | None = None,
    progress: str | None = None,
) -> list:
    """``run`` on collated batches (on ``device``, no grad); per-example results in input order.

    ``progress`` names a progress bar (None: no bar).
    """
    results: list = [None] * len(examples)
    bar = tqdm(total=len(examples), desc=progress, disable=progress is None, dynamic_ncols=True)
    with torch.no_grad(), bar:
        for indices in batches(examples, batch_size, lengths):
            batch = {k: v.to(device) for k, v in collate([examples[i] for i in indices]).items()}
            for index, value in zip(indices, run(batch), strict=True):
                results[index] = value
            bar.update(len(indices))
    return results
