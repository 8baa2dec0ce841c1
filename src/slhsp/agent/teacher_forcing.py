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

import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from slhsp.agent.instructions import SKILL_SOURCES, mask_unplanned, subtask_texts
from slhsp.agent.policy import Predictions, TeacherForced
from slhsp.data.episode import Episode
from slhsp.data.text import encode_texts
from slhsp.models.prior import prior_inputs
from slhsp.training.examples import SkillExample, ends_of, start_observations, steps_of
from slhsp.training.run import RunModels, load_models
from slhsp.training.validation import greedy_actions, posterior_parameters, prior_means


def _prior_skills(
    models: RunModels,
    episodes: Sequence[Episode],
    texts: Sequence[Sequence[str | None]],
    device: torch.device | str,
) -> list[np.ndarray]:
    """The prior's mean of each subtask's text (at the subtask's start observation when the
    prior reads one; and the next subtask's text when it reads that)."""
    assert models.prior is not None
    limit = models.config.model.max_text_tokens
    reads = models.prior.reads_following
    inputs = [prior_inputs([text or "" for text in row], reads) for row in texts]
    if models.prior.reads_observation:
        flat = [text for row in inputs for text in row]
        ids = [tuple(row) for row in encode_texts(models.tokenizer, flat, limit)]
        starts = [o for e in episodes for o in start_observations(e)]
        means = prior_means(models.prior, ids, 256, device, starts)
        offsets = np.cumsum([0, *(len(row) for row in inputs)])
        return [np.stack(means[a:b]) for a, b in itertools.pairwise(offsets)]
    unique = sorted({text for row in inputs for text in row})
    ids = [tuple(row) for row in encode_texts(models.tokenizer, unique, limit)]
    mean_of = dict(zip(unique, prior_means(models.prior, ids, 256, device), strict=True))
    return [np.stack([mean_of[text] for text in row]) for row in inputs]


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
        skill_means = _prior_skills(models, episodes, texts, device)
    takes = models.spaces.action.interaction_mask()
    predictions = greedy_actions(skills, episodes, skill_means, batch_size, device, takes)
    predictions = mask_unplanned(predictions, episodes, texts)
    return [(a.astype(np.int64), g.astype(np.int64)) for a, g in predictions]


def slhsp_run_predictor(run_dir: Path, with_describer: bool = False) -> TeacherForced:
    """:func:`slhsp_teacher_forced` of an SLHSP run folder's networks, on the CPU (the describer
    is loaded only when ``with_describer``: the ``"describer"`` source needs it)."""
    stages = ("skills", "prior") + (("describer",) if with_describer else ())
    models = load_models(run_dir, "cpu", stages)
    return lambda episodes, source: slhsp_teacher_forced(models, episodes, source)
