"""What conditions each ground-truth subtask of an expert episode under teacher forcing.

- ``"plan"``: ``Subtask.plan_text`` (the template "Go to the X" for ALFRED navigation, the human
  sentence otherwise), what the describer is trained to write;
- ``"human"``: the human step instruction (the plan text where there is none);
- ``"describer"``: the describer's greedy next instruction given the goal and the
  ground-truth plan texts of the subtasks before it (Eq. 9 with a teacher-forced context).
  Where the describer ends the plan before a subtask, the agent would not act: that subtask's
  steps are predicted as action -1 (no match, :func:`mask_unplanned`).

SLHSP has two more diagnostic sources that read no instruction (:data:`SKILL_SOURCES`, see
:mod:`slhsp.agent.teacher_forcing`).
"""

from __future__ import annotations

from collections.abc import Sequence

from slhsp.agent.policy import Predictions
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.envs.grounding import Grounding, expert_groundings
from slhsp.methods import INSTRUCTION_SOURCES
from slhsp.models.planning import InstructionWriter

SKILL_SOURCES = ("posterior", "zero")
"""SLHSP's diagnostic skill sources (no instruction read; see the module docstring)."""


def check_source(instructions: str, allowed: Sequence[str] = INSTRUCTION_SOURCES) -> str:
    """``instructions`` if it is one of ``allowed``, else a ValueError listing them."""
    if instructions not in allowed:
        only_slhsp = (
            " (posterior and zero are diagnostics of SLHSP runs only)"
            if instructions in SKILL_SOURCES
            else ""
        )
        raise ValueError(
            f"unknown instruction source {instructions!r}; choose from "
            f"{', '.join(allowed)}{only_slhsp}"
        )
    return instructions


def subtask_texts(
    episodes: Sequence[Episode],
    instructions: str = "plan",
    describer: InstructionWriter | None = None,
    batch_size: int = 256,
) -> list[list[str | None]]:
    """The text conditioning each ground-truth subtask (None: the describer ended the plan; a
    grounded describer reads the expert's grounding before the subtask)."""
    check_source(instructions)
    for episode in episodes:
        if not episode.is_segmented:
            raise ValueError(
                f"episode {episode.episode_id!r} has no subtasks: teacher-forced evaluation "
                "needs segmented episodes"
            )
    if instructions == "plan":
        return [[s.plan_text or "" for s in e.subtasks] for e in episodes]
    if instructions == "human":
        return [[s.instruction or s.plan_text or "" for s in e.subtasks] for e in episodes]
    if describer is None:
        raise ValueError("instructions='describer' needs the run's trained describer")
    queries = [
        (e.goal, [s.plan_text or "" for s in e.subtasks[:j]])
        for e in episodes
        for j in range(len(e.subtasks))
    ]
    contexts: list[Grounding | None] = [None] * len(queries)
    grounded = describer.grounded
    if grounded:
        read = describer.observation_reader
        contexts = [g for e in episodes for g in expert_groundings(e, read)[: len(e.subtasks)]]
    written: list[str | None] = [None] * len(queries)
    describer.eval()
    # batches of similar input length pad little
    order = sorted(
        range(len(queries)), key=lambda q: len(queries[q][0]) + sum(map(len, queries[q][1]))
    )
    for start in range(0, len(order), batch_size):
        chunk = order[start : start + batch_size]
        goals, previous = [queries[q][0] for q in chunk], [queries[q][1] for q in chunk]
        texts = (
            describer.next_instructions(goals, previous, groundings=[contexts[q] for q in chunk])
            if grounded
            else describer.next_instructions(goals, previous)
        )
        for q, text in zip(chunk, texts, strict=True):
            written[q] = text
    texts: list[list[str | None]] = []
    offset = 0
    for episode in episodes:
        texts.append(written[offset : offset + len(episode.subtasks)])
        offset += len(episode.subtasks)
    return texts


def mask_unplanned(
    predictions: Predictions,
    episodes: Sequence[Episode],
    texts: Sequence[Sequence[str | None]],
) -> Predictions:
    """``predictions`` with action -1 (and no argument) on the subtasks whose text is None:
    the describer ended the plan before them, so the agent would not act there."""
    for (actions, arguments), episode, row in zip(predictions, episodes, texts, strict=True):
        for subtask, text in zip(episode.subtasks, row, strict=True):
            if text is None:
                actions[subtask.start : subtask.end + 1] = -1
                arguments[subtask.start : subtask.end + 1] = NO_ARGUMENT
    return predictions
