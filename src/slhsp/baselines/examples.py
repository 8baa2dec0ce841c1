"""Training examples of the baselines' policy, and their collation into padded batches.

A ``PolicyExample`` is one trajectory's steps, its segments (inclusive ends) and the token ids
of each segment's text. A trajectory annotated several times (ALFRED: about three goals and
instruction sets per trial) is one example with several *alternatives*: each batch reads one
of them, drawn by ``collate_policy`` from numpy's generator, which the trainer reseeds before
every step (so a resumed run draws the same). Each trajectory is thus seen once per epoch, as
the skill decoder sees it (``skills.one_per_trajectory``), and every annotation is used over
the epochs.

``stop``: the action id of the environment's Stop action, appended after the last expert step
so that a flat policy learns to end its episode (ALFRED; BabyAI has no Stop: its episode ends
when the mission succeeds). Expert episodes hold no observation after their last action, so
the appended step repeats the last observation (its input differs from the last step's by the
previous action, the last expert action).

Batch tensors: those of ``training/examples.collate_steps`` plus ``segments`` [B, T] (-1 on
padding), ``text`` and ``text_mask`` [B, J, L] (token ids of each segment's text, pad id 0).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from slhsp.data.batching import pad_sequences
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.envs.base import ActionSpace
from slhsp.training.examples import StepsExample, collate_steps, ends_of, segment_ids, steps_of

TextIds = Callable[[str], tuple[int, ...]]
SegmentTexts = tuple[tuple[int, ...], ...]  # token ids of each segment's text


@dataclass(frozen=True)
class PolicyExample(StepsExample):
    """Steps, inclusive segment ends, and alternative token ids of the segments' texts."""

    ends: tuple[int, ...] = ()
    texts: tuple[SegmentTexts, ...] = ()
    stop: int | None = None

    def __post_init__(self) -> None:
        if not self.texts or any(len(t) != len(self.ends) for t in self.texts):
            raise ValueError(f"{len(self.ends)} segments need one text each in every alternative")

    def __len__(self) -> int:
        return int(self.actions.shape[0]) + (self.stop is not None)


def stop_action(space: ActionSpace) -> int | None:
    """The id of the action named "Stop" (None when the environment has none)."""
    return space.actions.index("Stop") if "Stop" in space.actions else None


def _with_stop(example: PolicyExample) -> tuple[StepsExample, np.ndarray]:
    """The example's steps (with the Stop step appended) and its segment id per step."""
    steps = int(example.actions.shape[0])
    segments = segment_ids(example.ends, steps)
    if example.stop is None:
        return example, segments
    return (
        StepsExample(
            np.concatenate([example.observations, example.observations[-1:]]),
            np.append(example.actions, example.stop),
            np.append(example.arguments, NO_ARGUMENT),
        ),
        np.append(segments, segments[-1]),
    )


def collate_policy(examples: Sequence[PolicyExample], draw: bool = True) -> dict[str, Tensor]:
    """Padded steps, segment ids and segment texts (one alternative each; the first if not
    ``draw``)."""
    steps, segments, texts = [], [], []
    for example in examples:
        extended, ids = _with_stop(example)
        steps.append(extended)
        segments.append(torch.from_numpy(ids))
        pick = int(np.random.randint(len(example.texts))) if draw and len(example.texts) > 1 else 0
        texts.append(example.texts[pick])
    batch = collate_steps(steps)
    batch["segments"] = pad_sequences(segments, -1)
    count = max(len(t) for t in texts)
    length = max(len(ids) for row in texts for ids in row)
    text = torch.zeros(len(examples), count, length, dtype=torch.long)
    for b, row in enumerate(texts):
        for j, ids in enumerate(row):
            text[b, j, : len(ids)] = torch.as_tensor(ids, dtype=torch.long)
    batch["text"], batch["text_mask"] = text, text != 0
    return batch


def _grouped(
    episodes: Sequence[Episode],
    ends_of_episode: Callable[[Episode], tuple[int, ...]],
    texts_of: Callable[[Episode], SegmentTexts],
    one_per_trajectory: bool,
    stop: int | None,
) -> list[PolicyExample]:
    """One example per episode, or per (trajectory, segmentation) with its texts as
    alternatives."""
    groups: dict[tuple[str, tuple[int, ...]], tuple[Episode, list[SegmentTexts]]] = {}
    examples = []
    for episode in episodes:
        ends = ends_of_episode(episode)
        if not one_per_trajectory:
            examples.append(
                PolicyExample(**steps_of(episode), ends=ends, texts=(texts_of(episode),), stop=stop)
            )
            continue
        key = (episode.trajectory_id, ends)
        if key not in groups:
            groups[key] = (episode, [])
        alternatives = groups[key][1]
        texts = texts_of(episode)
        if texts not in alternatives:
            alternatives.append(texts)
    for (_, ends), (first, alternatives) in groups.items():
        examples.append(
            PolicyExample(**steps_of(first), ends=ends, texts=tuple(alternatives), stop=stop)
        )
    return examples


def goal_examples(
    episodes: Sequence[Episode], text_ids: TextIds, one_per_trajectory: bool, stop: int | None
) -> list[PolicyExample]:
    """seq2seq: the whole episode is one segment conditioned on the goal."""
    return _grouped(
        episodes,
        lambda e: (len(e) - 1,),
        lambda e: (text_ids(e.goal),),
        one_per_trajectory,
        stop,
    )


def instruction_examples(
    episodes: Sequence[Episode], text_ids: TextIds, one_per_trajectory: bool
) -> list[PolicyExample]:
    """seq2seq2seq: each subtask is a segment conditioned on its plan text."""
    for episode in episodes:
        if not episode.is_annotated:
            raise ValueError(f"episode {episode.episode_id!r} lacks subtasks or instructions")
    return _grouped(
        episodes,
        ends_of,
        lambda e: tuple(text_ids(s.plan_text or "") for s in e.subtasks),
        one_per_trajectory,
        None,
    )
