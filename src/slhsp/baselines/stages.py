"""Training the baselines of paper 4.2 into a run folder, with SLHSP's trainer and shared stages.

A baseline run folder is laid out as SLHSP's (``training/run.py``): ``config.yaml`` (with
``method``), ``split.json``, ``tokenizer.json``, ``spaces.json``, one folder per trained stage
and ``metrics.json``. The data preparation (sparse split, tokenizer on train text only) and
the stages the methods share are SLHSP's own functions (``training/stages.py``); every stage
is trained by ``training.trainer.fit``, so it resumes from its checkpoint and is skipped once
finished. Stages, in order:

- ``seq2seq``: ``policy`` -- the flat policy p(a_t | I, o_1:t, a_1:t-1) on every train episode
  (goal and actions only; the environment's Stop appended after the last step, when it has one).
- ``seq2seq2seq``: ``separator`` (SLHSP's, on the seg subset) -> ``policy``, the
  instruction-conditioned p(a_t | g_j, o_1:t, a_1:t-1) on the ann subset's subtasks (plan
  texts) -> ``describer`` (SLHSP's, on the ann subset). The separator ends subtasks at
  inference as it does for SLHSP, so the one difference to SLHSP is that instructions are
  grounded directly in actions rather than through the skill space. The paper's seq2seq2seq
  uses every annotation: ``data.seg_percent=100 data.ann_percent=100``.
- ``pseudo_label`` ((SL)^3-style): ``separator`` -> ``segment`` (SLHSP's: the separator cuts
  every train trajectory, ``segments.json``) -> ``labeler`` (``labeler.py``, on the ann
  subset's true segments) -> ``labels`` (the labeler names each predicted segment of the
  trajectories outside the ann subset, ``pseudo_labels.json``; the ann subset keeps its real
  segments and instructions) -> ``policy`` and ``describer`` on real + pseudo labels.

Sizes and optimisation: the policy is sized by ``model`` (the skill decoder's sizes) and
optimised by its own ``policy`` section (the presets give it the ``skills`` settings: it plays
the skill decoder's part; with ``policy.one_per_trajectory`` each trajectory is one example per
epoch whose annotations are drawn in turn, see ``examples.py``); the labeler is a T5 sized and
optimised by the ``labeler`` section (the presets: the describer's).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from slhsp.agent.instructions import subtask_texts
from slhsp.baselines.examples import (
    PolicyExample,
    collate_policy,
    goal_examples,
    instruction_examples,
    stop_action,
)
from slhsp.baselines.labeler import Labeler, LabelExample, collate_labels, segment_example
from slhsp.baselines.methods import LABELER, LABELS, POLICY, STAGES
from slhsp.baselines.network import TextConditionedPolicy, build_policy
from slhsp.baselines.teacher_forcing import (
    exact_metrics,
    stop_accuracy,
    teacher_forced_predictions,
)
from slhsp.config import Config
from slhsp.data.episode import Episode, subtasks_from_ends
from slhsp.data.text import normalize_text
from slhsp.log import Log
from slhsp.log import info as log_info
from slhsp.training import distributed
from slhsp.training.examples import map_batches, step_units
from slhsp.training.run import (
    METRICS,
    SEGMENTS,
    RunError,
    Spaces,
    read_json,
    require_stage,
    write_json,
)
from slhsp.training.stages import (
    Run,
    StageJob,
    describer_stage,
    finished,
    in_ann_subset,
    prepare_run,
    record_stage,
    renavigated_annotated,
    seed_initialisation,
    segment_stage,
    separator_stage,
    unannotated_set,
)
from slhsp.training.trainer import load_weights

PSEUDO_LABELS = "pseudo_labels.json"
PSEUDO_KIND = "pseudo"
EVAL_BATCH = 32
LABEL_BATCH = 64


def train_baseline(
    config: Config,
    run_dir: str | Path,
    stages: Sequence[str] | None = None,
    train: Sequence[Episode] | None = None,
    valid: dict[str, str | list[Episode]] | None = None,
    spaces: Spaces | None = None,
    log: Log = log_info,
) -> dict[str, Any]:
    """Train ``config.method``'s stages (all, or ``stages``) into ``run_dir``; returns
    ``metrics.json``.

    ``train``/``valid``/``spaces`` replace ``data.train``, ``data.valid`` and the environment's
    spaces (tests pass episodes directly), as for ``training.stages.run_stages``.
    """
    order = STAGES.get(config.method)
    if order is None:
        raise ValueError(
            f"method {config.method!r} is not a baseline; baselines: {', '.join(STAGES)}"
        )
    wanted = order if stages is None else tuple(stages)
    unknown = [s for s in wanted if s not in order]
    if unknown:
        raise ValueError(
            f"{config.method} has no stage(s) {unknown}; its stages: {', '.join(order)}"
        )
    started = time.perf_counter()
    run = prepare_run(config, run_dir, train, valid, spaces, log)
    functions = _stage_functions(config.method)
    try:
        for stage in order:
            if stage in wanted:
                functions[stage](run)
    finally:
        distributed.teardown(run.ctx)
    log(f"{config.method}: stages {', '.join(s for s in order if s in wanted)} done in "
        f"{time.perf_counter() - started:.0f} s")  # fmt: skip
    path = run.folder / METRICS
    return read_json(path) if path.is_file() else {}


def _stage_functions(method: str) -> dict[str, Callable[[Run], None]]:
    describer = pseudo_describer_stage if method == "pseudo_label" else describer_stage
    return {
        "separator": separator_stage,
        "segment": segment_stage,
        LABELER: labeler_stage,
        LABELS: labels_stage,
        POLICY: policy_stage,
        "describer": describer,
    }


# ---- helpers --------------------------------------------------------------------------------


def _train_stage(
    run: Run,
    stage: str,
    job_of: Callable[[Run], StageJob],
    metrics_of: Callable[[Any, list[Episode]], dict[str, Any]],
    extra: Callable[[list[Any]], dict[str, Any]],
) -> None:
    """Fit a stage (unless finished), then store its metrics on each validation split."""
    if finished(run, stage):
        return
    started = time.perf_counter()
    job = job_of(run)
    job.fit(run)
    model = job.model.to(run.device).eval()
    metrics: dict[str, Any] = {}
    if run.ctx.is_main:
        metrics = {name: metrics_of(model, eps) for name, eps in run.valid().items() if eps}
    metrics.update(extra(job.dataset))
    record_stage(run, stage, started, metrics)


def _own_loss(model: Any, batch: dict[str, torch.Tensor]) -> Any:
    return model.loss(batch)


# ---- policy ----------------------------------------------------------------------------------


def policy_examples(run: Run) -> list[PolicyExample]:
    """The policy's training data for the run's method (see the module docstring)."""
    cfg = run.config
    one = cfg.policy.one_per_trajectory
    if cfg.method == "seq2seq":
        everything = [*run.train, *run.renavigated]
        return goal_examples(everything, run.text_ids, one, stop_action(run.spaces.action))
    episodes = run.split.annotated(run.train)
    if not episodes:
        raise RunError("the ann subset is empty: raise data.ann_percent")
    episodes += renavigated_annotated(run)
    if cfg.method == "pseudo_label":
        episodes = [*episodes, *pseudo_episodes(run)]
    return instruction_examples(episodes, run.text_ids, one)


def policy_job(run: Run) -> StageJob:
    """The policy, its cross-entropy and its examples (optimised by the ``skills`` section)."""
    cfg = run.config
    examples = policy_examples(run)
    seed_initialisation(run, POLICY)
    model = build_policy(run.spaces.observation, run.spaces.action, run.vocab_size, cfg.model)
    return StageJob(POLICY, model, _own_loss, examples, collate_policy, cfg.policy, step_units)


def policy_stage(run: Run) -> None:
    """Train the policy; teacher-forced ``v_exact`` on the validation splits."""
    flat = run.config.method == "seq2seq"
    _train_stage(
        run,
        POLICY,
        policy_job,
        lambda policy, eps: policy_metrics(run, policy, eps, flat),
        lambda examples: {
            "train_examples": len(examples),
            "train_segments": int(sum(len(e.ends) for e in examples)),
            "train_steps": int(sum(len(e) for e in examples)),
        },
    )


def policy_metrics(
    run: Run, policy: TextConditionedPolicy, episodes: list[Episode], flat: bool
) -> dict[str, Any]:
    """``v_exact`` conditioned on the goal (flat) or on each subtask's plan / human text."""
    space = run.spaces.action

    def exact(texts: list[list[str | None]] | None) -> dict[str, float]:
        predictions = teacher_forced_predictions(
            policy, episodes, run.text_ids, texts, space, run.device, EVAL_BATCH
        )
        return exact_metrics(episodes, predictions)

    if not flat:
        return {source: exact(subtask_texts(episodes, source)) for source in ("plan", "human")}
    metrics: dict[str, Any] = {"goal": exact(None)}
    stop = stop_action(space)
    if stop is not None:
        metrics.update(stop_accuracy(policy, episodes, run.text_ids, stop, space, run.device))
    return metrics


# ---- labeler ---------------------------------------------------------------------------------


def label_examples(run: Run, labeler: Labeler, episodes: Sequence[Episode]) -> list[LabelExample]:
    """One example per true subtask: its steps and goal -> its plan text."""
    return [
        segment_example(
            e, s.start, s.end, run.text_ids(e.goal), labeler.target_ids(s.plan_text or "")
        )
        for e in episodes
        for s in e.subtasks
    ]


def labeler_job(run: Run) -> StageJob:
    """The labeler, its token cross-entropy and the ann subset's true segments."""
    annotated = run.split.annotated(run.train)
    if not annotated:
        raise RunError("the ann subset is empty: raise data.ann_percent")
    seed_initialisation(run, LABELER)
    labeler = Labeler.for_run(run.config, run.spaces, run.tokenizer)
    return StageJob(
        LABELER,
        labeler,
        _own_loss,
        label_examples(run, labeler, annotated),
        collate_labels,
        run.config.labeler,
        _target_tokens,
    )


def _target_tokens(batch: dict[str, torch.Tensor]) -> int:
    return int((batch["labels"] >= 0).sum())


def labeler_stage(run: Run) -> None:
    """Train the labeler; exact match of its labels on the validation splits' true segments."""
    _train_stage(
        run,
        LABELER,
        labeler_job,
        lambda labeler, eps: labeler_metrics(run, labeler, eps),
        lambda examples: {"train_segments": len(examples)},
    )


def labeler_metrics(run: Run, labeler: Labeler, episodes: list[Episode]) -> dict[str, float]:
    """Exact match (normalised text) of greedy labels with the true plan texts, by kind."""
    examples = label_examples(run, labeler, episodes)
    predicted = _label(run, labeler, examples, None)
    truth = [(normalize_text(s.plan_text or ""), s.kind) for e in episodes for s in e.subtasks]
    right = [normalize_text(p) == t for p, (t, _) in zip(predicted, truth, strict=True)]
    metrics = {"exact_match": float(np.mean(right)), "segments": float(len(right))}
    for kind in sorted({k for _, k in truth}):
        hits = [r for r, (_, k) in zip(right, truth, strict=True) if k == kind]
        metrics[f"exact_match/{kind}"] = float(np.mean(hits))
    return metrics


def _label(
    run: Run, labeler: Labeler, examples: Sequence[LabelExample], progress: str | None
) -> list[str]:
    labeler.eval()
    return map_batches(
        examples,
        collate_labels,
        labeler.label,
        LABEL_BATCH,
        run.device,
        [len(e) for e in examples],
        progress,
    )


# ---- labels ----------------------------------------------------------------------------------


def labels_stage(run: Run) -> None:
    """Label every predicted segment of the trajectories outside the ann subset."""
    if finished(run, LABELS, PSEUDO_LABELS):
        return
    started = time.perf_counter()
    metrics: dict[str, Any] = {}
    if run.ctx.is_main:
        labeler = Labeler.for_run(run.config, run.spaces, run.tokenizer)
        load_weights(labeler, require_stage(run.folder, LABELER, "labelling the unannotated set"))
        labeler.to(run.device)
        path = run.folder / SEGMENTS
        if not path.is_file():
            raise RunError(f"{path}: missing; the labels stage needs the segment stage")
        ends = read_json(path)["ends"]
        episodes = [e for e in unannotated_set(run) if not in_ann_subset(run, e)]
        spans = {e.episode_id: _spans(ends, e, path) for e in episodes}
        examples = [
            segment_example(e, start, end, run.text_ids(e.goal))
            for e in episodes
            for start, end in spans[e.episode_id]
        ]
        progress = LABELS if run.config.trainer.progress else None
        labels = iter(_label(run, labeler, examples, progress))
        records = {
            e.episode_id: {
                "ends": [end for _, end in spans[e.episode_id]],
                "labels": [next(labels) for _ in spans[e.episode_id]],
            }
            for e in episodes
        }
        write_json(run.folder / PSEUDO_LABELS, {"episodes": records})
        metrics = pseudo_label_metrics(run, records)
    record_stage(run, LABELS, started, metrics)


def _spans(ends: dict[str, list[int]], episode: Episode, path: Path) -> list[tuple[int, int]]:
    if episode.episode_id not in ends:
        raise RunError(f"{path}: no boundaries for episode {episode.episode_id!r}")
    cut = ends[episode.episode_id]
    return [(0 if j == 0 else cut[j - 1] + 1, end) for j, end in enumerate(cut)]


def pseudo_label_metrics(run: Run, records: dict[str, dict[str, list]]) -> dict[str, Any]:
    """Counts, and (a diagnostic the method never sees) how often a pseudo-labelled segment
    is a true subtask and then carries its true plan text."""
    truth = {e.episode_id: e for e in [*run.train, *run.renavigated]}
    matching = right = segments = 0
    for episode_id, record in records.items():
        true = {(s.start, s.end): s for s in truth[episode_id].subtasks}
        start = 0
        for end, label in zip(record["ends"], record["labels"], strict=True):
            segments += 1
            subtask = true.get((start, end))
            if subtask is not None:
                matching += 1
                right += normalize_text(label) == normalize_text(subtask.plan_text or "")
            start = end + 1
    distinct = {normalize_text(label) for r in records.values() for label in r["labels"]}
    return {
        "episodes": len(records),
        "segments": segments,
        "distinct_labels": len(distinct),
        "segments_that_are_true_subtasks": matching / segments if segments else float("nan"),
        "label_exact_on_those": right / matching if matching else float("nan"),
    }


def pseudo_episodes(run: Run) -> list[Episode]:
    """The pseudo-labelled trajectories: predicted subtasks carrying the labeler's texts."""
    path = run.folder / PSEUDO_LABELS
    if not path.is_file():
        raise RunError(f"{path}: missing; run the labels stage first")
    records = read_json(path)["episodes"]
    episodes = []
    for episode in unannotated_set(run):
        record = records.get(episode.episode_id)
        if record is None or in_ann_subset(run, episode):
            continue
        kinds = [PSEUDO_KIND] * len(record["ends"])
        subtasks = subtasks_from_ends(record["ends"], kinds, record["labels"])
        episodes.append(replace(episode, subtasks=subtasks))
    return episodes


def pseudo_describer_stage(run: Run) -> None:
    """SLHSP's describer stage on the ann subset plus the pseudo-labelled trajectories."""
    if finished(run, "describer"):
        return
    pseudo = pseudo_episodes(run)
    view = replace(
        run,
        train=[*run.split.annotated(run.train), *pseudo],
        split=replace(run.split, ann=run.split.ann | {e.trajectory_id for e in pseudo}),
    )
    describer_stage(view)
