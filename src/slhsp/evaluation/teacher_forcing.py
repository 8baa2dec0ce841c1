"""SLHSP's teacher-forced predictions on expert episodes (the input of offline ``v_exact``).

Every ground-truth subtask of an episode gets one skill z: the skill prior's mean for the
subtask's text, chosen by ``instructions``:

- ``"plan"``: ``Subtask.plan_text`` (the template "Go to the X" for ALFRED navigation, the human
  sentence otherwise), what the describer is trained to write;
- ``"human"``: the human step instruction (the plan text where there is none), as in the
  prior stage's ``z_from_prior_human`` figure;
- ``"describer"``: the describer's greedy next instruction given the goal and the
  ground-truth plan texts of the subtasks before it (Eq. 9 with a teacher-forced context).
  Where the describer ends the plan before a subtask, the agent would not act: that subtask's
  steps are predicted as action -1 (no match).

Two more sources are SLHSP diagnostics that read no instruction (:data:`SKILL_SOURCES`):
``"posterior"``, z = the skill encoder's mean for the true segment (an oracle: q sees the
segment's future), and ``"zero"``, z = 0 (the mean of the VAE's unit Gaussian prior: no
language at all). Between them and ``"plan"`` they split SLHSP's error into what the decoder
loses with the best z it knows and what grounding the instruction loses.

The skill decoder then reads the expert's whole history (observations and previous actions)
in one batched pass per batch of episodes, every step attending to the z of its own subtask,
and predicts the greedy action and, for interactions, the greedy object class; other actions
get ``NO_ARGUMENT``. This is the decoder's training-time view, so ``"plan"`` reproduces the
prior stage's ``z_from_prior_plan`` exact accuracy in ``metrics.json``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch

from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.data.text import encode_texts
from slhsp.models.describer import Describer
from slhsp.training.examples import SkillExample, ends_of, steps_of
from slhsp.training.run import RunModels, load_models
from slhsp.training.validation import greedy_actions, posterior_parameters, prior_means

INSTRUCTION_SOURCES = ("plan", "human", "describer")
"""What conditions each ground-truth subtask under teacher forcing."""
SKILL_SOURCES = ("posterior", "zero")
"""SLHSP's diagnostic skill sources (no instruction read; see the module docstring)."""

Predictions = list[tuple[np.ndarray, np.ndarray]]
"""Per episode: predicted actions [T] and object arguments [T] (int64)."""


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
    describer: Describer | None = None,
    batch_size: int = 256,
) -> list[list[str | None]]:
    """The text conditioning each ground-truth subtask (None: the describer ended the plan)."""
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
    written: list[str | None] = [None] * len(queries)
    describer.eval()
    # batches of similar input length pad little
    order = sorted(
        range(len(queries)), key=lambda q: len(queries[q][0]) + sum(map(len, queries[q][1]))
    )
    for start in range(0, len(order), batch_size):
        chunk = order[start : start + batch_size]
        texts = describer.next_instructions(
            [queries[q][0] for q in chunk], [queries[q][1] for q in chunk]
        )
        for q, text in zip(chunk, texts, strict=True):
            written[q] = text
    texts: list[list[str | None]] = []
    offset = 0
    for episode in episodes:
        texts.append(written[offset : offset + len(episode.subtasks)])
        offset += len(episode.subtasks)
    return texts


def _prior_skills(
    models: RunModels, texts: Sequence[Sequence[str | None]], device: torch.device | str
) -> list[np.ndarray]:
    assert models.prior is not None
    flat = [text or "" for row in texts for text in row]
    unique = sorted(set(flat))
    limit = models.config.model.max_text_tokens
    ids = [tuple(row) for row in encode_texts(models.tokenizer, unique, limit)]
    mean_of = dict(zip(unique, prior_means(models.prior, ids, 256, device), strict=True))
    return [np.stack([mean_of[text or ""] for text in row]) for row in texts]


def _diagnostic_skills(
    models: RunModels,
    episodes: Sequence[Episode],
    source: str,
    batch_size: int,
    device: torch.device | str,
) -> list[np.ndarray]:
    assert models.skills is not None
    examples = [SkillExample(**steps_of(e), ends=ends_of(e)) for e in episodes]
    if source == "zero":
        return [np.zeros((len(e.ends), models.config.model.z_dim), np.float32) for e in examples]
    return [mean for mean, _ in posterior_parameters(models.skills, examples, batch_size, device)]


def slhsp_teacher_forced(
    models: RunModels,
    episodes: Sequence[Episode],
    instructions: str = "plan",
    batch_size: int = 32,
    device: torch.device | str = "cpu",
) -> Predictions:
    """Greedy (action, argument) at every step of each episode, the expert history given."""
    if models.skills is None or models.prior is None:
        raise ValueError("teacher-forced evaluation needs the run's trained skills and prior")
    skills = models.skills.eval()
    models.prior.eval()
    texts: list[list[str | None]]
    if instructions in SKILL_SOURCES:
        texts = [[""] * len(e.subtasks) for e in episodes]
        skill_means = _diagnostic_skills(models, episodes, instructions, batch_size, device)
    else:
        texts = subtask_texts(episodes, instructions, models.describer)
        skill_means = _prior_skills(models, texts, device)
    action_space = models.spaces.action
    takes = [a in action_space.interactions for a in range(action_space.num_actions)]
    predictions = greedy_actions(skills, episodes, skill_means, batch_size, device, takes)
    for (actions, arguments), episode, row in zip(predictions, episodes, texts, strict=True):
        for subtask, text in zip(episode.subtasks, row, strict=True):
            if text is None:  # the describer ended the plan: the agent would not act here
                actions[subtask.start : subtask.end + 1] = -1
                arguments[subtask.start : subtask.end + 1] = NO_ARGUMENT
    return [(a.astype(np.int64), g.astype(np.int64)) for a, g in predictions]


def slhsp_run_predictor(
    run_dir: Path, with_describer: bool = False
) -> Callable[[Sequence[Episode], str], Predictions]:
    """:func:`slhsp_teacher_forced` of an SLHSP run folder's networks, on the CPU (the describer
    is loaded only when ``with_describer``: the ``"describer"`` source needs it)."""
    stages = ("skills", "prior") + (("describer",) if with_describer else ())
    models = load_models(run_dir, "cpu", stages)
    return lambda episodes, source: slhsp_teacher_forced(models, episodes, source)
