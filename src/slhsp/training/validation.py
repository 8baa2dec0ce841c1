"""The validation metrics each training stage writes to ``metrics.json``.

- separator: boundary precision / recall / F1 on the validation episodes, exact and within one
  step (``training/segment.py``), and the F1 at other thresholds (``f1@0.7``, ...);
- skill decoder: teacher-forced accuracy on ground-truth segments, each segment decoded with a
  given z (the posterior mean of q, or the prior mean of the segment's instruction), overall and
  per subtask kind; "exact" also needs the right object class on interaction steps;
- skill prior: KL(q || p) of validation segments;
- describer: exact match of the predicted next instruction (teacher-forced context: the true
  previous instructions), overall and per subtask kind (ALFRED's navigation targets are
  templates, "Go to the X"; the others are free human sentences), of the end-of-plan decision,
  and of whole free-running plans.

Texts are compared after ``normalize_text`` (case and spacing).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
import torch
from torch.distributions import Normal

from slhsp.data.batching import pad_sequences
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.data.text import normalize_text
from slhsp.envs.grounding import Grounding, expert_groundings
from slhsp.models.blocks import gaussian_kl
from slhsp.models.planning import InstructionWriter
from slhsp.models.prior import SkillPrior, prior_of_batch
from slhsp.models.separator import Separator
from slhsp.models.skills import SkillModel
from slhsp.training.examples import (
    PriorExample,
    SeparatorExample,
    SkillExample,
    collate_prior,
    collate_skills,
    ends_of,
    map_batches,
    steps_of,
)
from slhsp.training.segment import boundary_scores, end_probabilities, ends_from_probabilities

GoalIds = Callable[[str], tuple[int, ...]]
SWEEP = (0.3, 0.5, 0.7, 0.8, 0.9, 0.95)


def separator_metrics(
    separator: Separator,
    episodes: Sequence[Episode],
    goal_ids: GoalIds,
    threshold: float,
    batch_size: int,
    device: torch.device | str,
    hindsight_threshold: float | None = None,
) -> dict[str, float]:
    """Boundary scores of the separator on segmented episodes (exact and +/-1 step); with
    ``hindsight_threshold``, its hindsight head's too (``hindsight_precision``, ...)."""
    examples = [
        SeparatorExample(**steps_of(e), goal=goal_ids(e.goal), labels=e.boundaries())
        for e in episodes
    ]
    probabilities = end_probabilities(separator, examples, batch_size, device)
    predicted = [ends_from_probabilities(p, threshold) for p in probabilities]
    truth = [ends_of(e) for e in episodes]
    exact = boundary_scores(predicted, truth)
    near = boundary_scores(predicted, truth, tolerance=1)
    metrics: dict[str, float] = {
        **exact,
        **{f"{k}_tol1": v for k, v in near.items() if k != "boundaries"},
    }
    metrics["segments_per_episode"] = float(np.mean([len(p) for p in predicted]))
    metrics["true_segments_per_episode"] = float(np.mean([len(t) for t in truth]))
    metrics["episodes"] = float(len(episodes))
    for other in SWEEP:  # how the threshold trades precision for recall
        ends = [ends_from_probabilities(p, other) for p in probabilities]
        metrics[f"f1@{other}"] = boundary_scores(ends, truth)["f1"]
    if hindsight_threshold is not None:
        late = end_probabilities(separator, examples, batch_size, device, hindsight=True)
        scores = boundary_scores(
            [ends_from_probabilities(p, hindsight_threshold) for p in late], truth
        )
        metrics.update({f"hindsight_{k}": v for k, v in scores.items() if k != "boundaries"})
    return metrics


def posterior_parameters(
    skills: SkillModel,
    examples: Sequence[SkillExample],
    batch_size: int,
    device: torch.device | str,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """q's mean and standard deviation [J, Z] of every segment of every example."""
    skills.eval()

    def run(batch: dict[str, torch.Tensor]) -> list[tuple[np.ndarray, np.ndarray]]:
        count = int(batch["num_segments"].max())
        q = skills.posterior(
            batch["observations"], batch["actions"], batch["arguments"], batch["segments"],
            count, batch.get("goal"), batch.get("goal_mask"),
        )  # fmt: skip
        mean, std = q.mean.cpu().numpy(), q.stddev.cpu().numpy()
        sizes = batch["num_segments"].tolist()
        return [(mean[i, :n], std[i, :n]) for i, n in enumerate(sizes)]

    lengths = [len(e) for e in examples]
    return map_batches(examples, collate_skills, run, batch_size, device, lengths)


def prior_means(
    prior: SkillPrior,
    texts: Sequence[tuple[int, ...]],
    batch_size: int,
    device: torch.device | str,
    observations: Sequence[np.ndarray] | None = None,
) -> list[np.ndarray]:
    """The prior's mean [Z] of each tokenized instruction (at its start observation, for a
    prior that reads one)."""
    return [m for m, _ in prior_parameters(prior, texts, batch_size, device, observations)]


def prior_parameters(
    prior: SkillPrior,
    texts: Sequence[tuple[int, ...]],
    batch_size: int,
    device: torch.device | str,
    observations: Sequence[np.ndarray] | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The prior's (mean [Z], std [Z]) of each tokenized instruction."""
    prior.eval()
    z_dim = prior.head.linear.out_features // 2
    mean, std = np.zeros(z_dim, np.float32), np.ones(z_dim, np.float32)
    examples = [
        PriorExample(t, mean, std, o)
        for t, o in zip(texts, _starts(prior, observations, len(texts)), strict=True)
    ]

    def run(batch: dict[str, torch.Tensor]) -> list[tuple[np.ndarray, np.ndarray]]:
        distribution = prior_of_batch(prior, batch)
        means, stds = distribution.mean.cpu().numpy(), distribution.stddev.cpu().numpy()
        return list(zip(means, stds, strict=True))

    return map_batches(examples, collate_prior, run, batch_size, device, [len(t) for t in texts])


def _starts(
    prior: SkillPrior, observations: Sequence[np.ndarray] | None, count: int
) -> Sequence[np.ndarray | None]:
    """The start observations the prior reads (None for each text if it reads none)."""
    if not prior.reads_observation:
        return [None] * count
    if observations is None or len(observations) != count:
        raise ValueError("this skill prior reads each subtask's start observation: one per text")
    return observations


def prior_kl(
    prior: SkillPrior,
    texts: Sequence[tuple[int, ...]],
    posteriors: Sequence[tuple[np.ndarray, np.ndarray]],
    batch_size: int,
    device: torch.device | str,
    observations: Sequence[np.ndarray] | None = None,
) -> float:
    """Mean KL(q || p) over segments (texts, posterior parameters and start observations
    aligned)."""
    prior.eval()
    examples = [
        PriorExample(t, m, s, o)
        for t, (m, s), o in zip(
            texts, posteriors, _starts(prior, observations, len(texts)), strict=True
        )
    ]

    def run(batch: dict[str, torch.Tensor]) -> list[float]:
        p = prior_of_batch(prior, batch)
        return gaussian_kl(Normal(batch["mean"], batch["std"]), p).cpu().tolist()

    values = map_batches(examples, collate_prior, run, batch_size, device, [len(t) for t in texts])
    return float(np.mean(values)) if values else float("nan")


def greedy_actions(
    skills: SkillModel,
    episodes: Sequence[Episode],
    skill_means: Sequence[np.ndarray] | None,
    batch_size: int,
    device: torch.device | str,
    takes_argument: Sequence[bool] | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Teacher-forced greedy (action [T], argument [T]) of every episode on its ground-truth
    segments, segment j decoded with z = ``skill_means[episode][j]`` (None: q's mean).

    The argument is the argmax object class for actions in ``takes_argument`` (all actions when
    None and the decoder has an argument head), else ``NO_ARGUMENT``.
    """
    skills.eval()
    examples = [SkillExample(**steps_of(e), ends=ends_of(e)) for e in episodes]
    paired = [
        (ex, None if skill_means is None else skill_means[i]) for i, ex in enumerate(examples)
    ]
    needs = None if takes_argument is None else torch.as_tensor(list(takes_argument), device=device)

    def collate(items: list) -> dict[str, torch.Tensor]:
        batch = collate_skills([ex for ex, _ in items])
        if items[0][1] is not None:
            batch["z"] = pad_sequences([torch.from_numpy(np.asarray(z)) for _, z in items], 0.0)
        return batch

    def run(batch: dict[str, torch.Tensor]) -> list[tuple[np.ndarray, np.ndarray]]:
        obs, actions, args = batch["observations"], batch["actions"], batch["arguments"]
        segments, valid = batch["segments"], batch["step_valid"]
        z = batch.get("z")
        if z is None:
            count = int(batch["num_segments"].max())
            z = skills.posterior(obs, actions, args, segments, count).mean
        action_logits, argument_logits = skills.decode(obs, actions, args, valid, z, segments)
        chosen = action_logits.argmax(-1)
        arguments = torch.full_like(chosen, NO_ARGUMENT)
        if argument_logits is not None:
            takes = (
                needs[chosen] if needs is not None else torch.ones_like(chosen, dtype=torch.bool)
            )
            arguments = torch.where(takes, argument_logits.argmax(-1), arguments)
        lengths = valid.sum(1).tolist()
        return [
            (chosen[i, :n].cpu().numpy(), arguments[i, :n].cpu().numpy())
            for i, n in enumerate(lengths)
        ]

    return map_batches(paired, collate, run, batch_size, device, [len(e) for e in examples])


def decoder_metrics(
    skills: SkillModel,
    episodes: Sequence[Episode],
    skill_means: Sequence[np.ndarray] | None,
    batch_size: int,
    device: torch.device | str,
) -> dict[str, float]:
    """Teacher-forced accuracy on ground-truth segments (z: given means [J, Z], else q's mean).

    "exact" also needs the right object class where the expert's action takes one.
    """
    predictions = greedy_actions(skills, episodes, skill_means, batch_size, device)
    outcomes = []
    for episode, (actions, arguments) in zip(episodes, predictions, strict=True):
        right = actions == episode.actions
        takes = episode.action_args != NO_ARGUMENT
        outcomes.append((right, right & (~takes | (arguments == episode.action_args))))
    return _accuracy_by_kind(episodes, outcomes)


def _accuracy_by_kind(
    episodes: Sequence[Episode], outcomes: Sequence[tuple[np.ndarray, np.ndarray]]
) -> dict[str, float]:
    right_by: dict[str, int] = defaultdict(int)
    exact_by: dict[str, int] = defaultdict(int)
    steps_by: dict[str, int] = defaultdict(int)
    for episode, (right, exact) in zip(episodes, outcomes, strict=True):
        for subtask in episode.subtasks:
            span = slice(subtask.start, subtask.end + 1)
            right_by[subtask.kind] += int(right[span].sum())
            exact_by[subtask.kind] += int(exact[span].sum())
            steps_by[subtask.kind] += subtask.length
    steps = sum(steps_by.values())
    metrics = {
        "action_accuracy": sum(right_by.values()) / steps if steps else float("nan"),
        "exact_accuracy": sum(exact_by.values()) / steps if steps else float("nan"),
        "steps": float(steps),
    }
    for kind in sorted(steps_by):
        metrics[f"exact_accuracy/{kind}"] = exact_by[kind] / steps_by[kind]
    return metrics


def describer_metrics(
    describer: InstructionWriter,
    episodes: Sequence[Episode],
    batch_size: int,
    max_subtasks: int,
) -> dict[str, float]:
    """Exact match of next instructions (teacher-forced context) and of free-running plans.

    A grounded describer reads the expert's grounding before each subtask; its free-running
    plans see the expert's observations
    up to the start of the subtask they plan (after the expert's last subtask, all of them).
    """
    describer.eval()
    queries = [
        (e.goal, [s.plan_text or "" for s in e.subtasks[:j]])
        for e in episodes
        for j in range(len(e.subtasks) + 1)
    ]
    read = describer.observation_reader
    expert = [expert_groundings(e, read) for e in episodes] if describer.grounded else None
    contexts: list[Grounding | None] = (
        [g for row in expert for g in row] if expert is not None else [None] * len(queries)
    )
    targets = [
        normalize_text(e.subtasks[j].plan_text or "") if j < len(e.subtasks) else None
        for e in episodes
        for j in range(len(e.subtasks) + 1)
    ]
    predicted = next_instructions_by_length(
        describer, [g for g, _ in queries], [p for _, p in queries], contexts, batch_size
    )
    kinds = [
        e.subtasks[j].kind if j < len(e.subtasks) else None
        for e in episodes
        for j in range(len(e.subtasks) + 1)
    ]
    matches = [_same(p, t) for p, t in zip(predicted, targets, strict=True)]
    instruction = [m for m, t in zip(matches, targets, strict=True) if t is not None]
    ending = [m for m, t in zip(matches, targets, strict=True) if t is None]
    by_kind: dict[str, list[bool]] = defaultdict(list)
    for match, kind in zip(matches, kinds, strict=True):
        if kind is not None:
            by_kind[kind].append(match)
    plans = free_running_plans(
        describer, [e.goal for e in episodes], batch_size, max_subtasks, expert
    )
    whole = [
        [normalize_text(p) for p in plan] == [normalize_text(s.plan_text or "") for s in e.subtasks]
        for plan, e in zip(plans, episodes, strict=True)
    ]
    named = _class_matches(describer, predicted, targets, kinds)
    return {
        **named,
        "exact_match": float(np.mean(instruction)) if instruction else float("nan"),
        "end_of_plan_accuracy": float(np.mean(ending)) if ending else float("nan"),
        "exact_match_with_end": float(np.mean(matches)) if matches else float("nan"),
        "plan_exact_match": float(np.mean(whole)) if whole else float("nan"),
        "instructions": float(len(instruction)),
        **{f"exact_match/{kind}": float(np.mean(v)) for kind, v in sorted(by_kind.items())},
    }


def _class_matches(
    describer: InstructionWriter,
    predicted: Sequence[str | None],
    targets: Sequence[str | None],
    kinds: Sequence[str | None],
) -> dict[str, float]:
    """Share of instructions whose objects (the environment's lexicon) are the target's, in
    order, overall and per subtask kind; none without a lexicon."""
    lexicon = describer.lexicon
    if lexicon is None:
        return {}
    by_kind: dict[str, list[bool]] = defaultdict(list)
    for p, t, kind in zip(predicted, targets, kinds, strict=True):
        if t is not None and kind is not None:
            by_kind[kind].append(p is not None and lexicon.named(p) == lexicon.named(t))
    every = [m for v in by_kind.values() for m in v]
    if not every:
        return {}
    return {
        "class_match": float(np.mean(every)),
        **{f"class_match/{kind}": float(np.mean(v)) for kind, v in sorted(by_kind.items())},
    }


def free_running_plans(
    describer: InstructionWriter,
    goals: Sequence[str],
    batch_size: int,
    max_subtasks: int,
    groundings: Sequence[Sequence[Grounding] | None] | None = None,
) -> list[list[str]]:
    """The describer's whole plan for each goal (its own instructions as context; for a
    grounded describer, ``groundings[i][j]`` before instruction j, the last one after)."""

    def context(row: int, done: int) -> Grounding | None:
        given = groundings[row] if groundings is not None else None
        if not given:
            return None
        return replace(given[min(done, len(given) - 1)], verdicts=("ok",) * done)

    plans: list[list[str]] = [[] for _ in goals]
    open_rows = list(range(len(goals)))
    for _ in range(max_subtasks):
        if not open_rows:
            break
        texts = next_instructions_by_length(
            describer, [goals[i] for i in open_rows], [plans[i] for i in open_rows],
            [context(i, len(plans[i])) for i in open_rows], batch_size,
        )  # fmt: skip
        still = []
        for row, text in zip(open_rows, texts, strict=True):
            if text is not None:
                plans[row].append(text)
                still.append(row)
        open_rows = still
    return plans


def next_instructions_by_length(
    describer: InstructionWriter,
    goals: Sequence[str],
    previous: Sequence[Sequence[str]],
    groundings: Sequence[Grounding | None],
    batch_size: int,
) -> list[str | None]:
    """``describer.next_instructions`` of every query, in the queries' order, decoded in
    batches of queries of similar input length (less padding for the encoder to read)."""
    size = [len(g) + sum(len(p) + 3 for p in prev) for g, prev in zip(goals, previous, strict=True)]
    order = sorted(range(len(goals)), key=size.__getitem__)
    predicted: list[str | None] = [None] * len(goals)
    for start in range(0, len(order), batch_size):
        rows = order[start : start + batch_size]
        texts = describer.next_instructions(
            [goals[i] for i in rows], [previous[i] for i in rows],
            groundings=[groundings[i] for i in rows],
        )  # fmt: skip
        for row, text in zip(rows, texts, strict=True):
            predicted[row] = text
    return predicted


def _same(predicted: str | None, target: str | None) -> bool:
    if predicted is None or target is None:
        return predicted is None and target is None
    return normalize_text(predicted) == target
