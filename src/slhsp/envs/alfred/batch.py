"""Run a job on every trial of a split, one floor plan at a time, in worker processes.

Each task reads all trials of one floor plan (every split with a plan, for the scene
reconstruction), builds its scene, and applies the job to the trials of the requested split.
Bad trials raise :class:`~slhsp.envs.alfred.trial.TrialError` (file and field named) unless
``skip_bad`` is set, in which case they are reported in the returned ``skipped`` list.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from tqdm import tqdm

from slhsp.envs.alfred.paths import PLAN_SPLITS, AlfredDataError, TrialRef, list_trials
from slhsp.envs.alfred.scene import Scene, build_scene
from slhsp.envs.alfred.trial import Trial, TrialError, read_trial

R = TypeVar("R")
Job = Callable[[Scene, Trial], R]


@dataclass(frozen=True)
class Skipped:
    """A trial left out, and why."""

    trial: str
    error: str


def split_refs(
    root: Path, split: str, limit: int | None = None, task: str | None = None
) -> list[TrialRef]:
    """The trials of ``split`` (only those whose task folder contains ``task``; the first
    ``limit`` in sorted order)."""
    if split not in PLAN_SPLITS:
        why = (
            "has no expert plans (test trials hold only scene and annotations)"
            if split.startswith("test")
            else "is not an ALFRED split"
        )
        raise AlfredDataError(f"split {split!r} {why}; choose one of {', '.join(PLAN_SPLITS)}")
    refs = list_trials(root, split)
    if task is not None:
        refs = [ref for ref in refs if task in ref.task]
        if not refs:
            raise AlfredDataError(f"split {split!r} has no trial whose task contains {task!r}")
    return refs[:limit] if limit is not None else refs


def _floor_plan(ref: TrialRef) -> str:
    return f"FloorPlan{ref.scene_number}"


def _task(
    arguments: tuple[Path, str, list[TrialRef], list[TrialRef], Job, bool],
) -> tuple[list, list[Skipped], int]:
    root, floor_plan, scene_refs, refs, job, skip_bad = arguments
    wanted = set(refs)
    trials: dict[TrialRef, Trial] = {}
    skipped: list[Skipped] = []
    for ref in scene_refs:
        try:
            trial = read_trial(ref.path(root), ref)
            if trial.floor_plan != floor_plan:
                raise TrialError(
                    f"{trial.path}: scene.floor_plan: {trial.floor_plan!r}, but its folder "
                    f"{ref.task!r} names {floor_plan}"
                )
            trials[ref] = trial
        except TrialError as error:
            if not skip_bad:
                raise
            if ref in wanted:
                skipped.append(Skipped(ref.key, str(error)))
    scene = build_scene(root, floor_plan, trials.values())
    results = []
    for ref in refs:
        trial = trials.get(ref)
        if trial is None:
            continue
        try:
            results.append(job(scene, trial))
        except (TrialError, ValueError) as error:
            if not skip_bad:
                raise TrialError(f"{ref.path(root)}: {error}") from error
            skipped.append(Skipped(ref.key, str(error)))
    return results, skipped, len(refs)


def map_trials(
    root: Path,
    refs: list[TrialRef],
    job: Job,
    *,
    workers: int = 1,
    skip_bad: bool = False,
    progress: bool = True,
    description: str = "trials",
) -> tuple[list, list[Skipped]]:
    """``job(scene, trial)`` for every trial in ``refs`` (order not kept), and the skipped."""
    by_plan: dict[str, list[TrialRef]] = {}
    for ref in refs:
        by_plan.setdefault(_floor_plan(ref), []).append(ref)
    everything: dict[str, list[TrialRef]] = {}
    for split in PLAN_SPLITS:
        for ref in list_trials(root, split):
            if _floor_plan(ref) in by_plan:
                everything.setdefault(_floor_plan(ref), []).append(ref)
    tasks = [
        (root, plan, everything[plan], plan_refs, job, skip_bad)
        for plan, plan_refs in sorted(by_plan.items(), key=lambda item: -len(everything[item[0]]))
    ]
    results: list = []
    skipped: list[Skipped] = []
    with tqdm(total=len(refs), desc=description, unit="trial", disable=not progress) as bar:
        for task_results, task_skipped, count in _run(tasks, workers):
            results.extend(task_results)
            skipped.extend(task_skipped)
            bar.update(count)
    return results, skipped


def _run(tasks: list, workers: int) -> Iterator[tuple[list, list[Skipped], int]]:
    if workers <= 1 or len(tasks) <= 1:
        for task in tasks:
            yield _task(task)
        return
    with multiprocessing.get_context().Pool(processes=workers) as pool:
        yield from pool.imap_unordered(_task, tasks)
