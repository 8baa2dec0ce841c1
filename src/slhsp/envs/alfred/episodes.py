"""Training episodes from the ALFRED expert: one :class:`Episode` per human annotation.

Each trial of a split is replayed once in the simulator (recording the observation before
every low action); its annotations (about three per trial, 21,025 in train) become episodes
that share the trial's observations and actions (``trajectory_id`` = ``split/task/trial``, so the
episode store keeps the steps once). Test trials have no plan and give no episodes.

An episode holds:

- ``episode_id`` ``split/task/trial/annotation``; ``goal`` the annotation's ``task_desc``;
- ``observations[t]`` the view before low action t, ``actions``/``action_args`` the expert's
  action ids and object class ids (PutObject: the receptacle's class); no Stop is appended;
- ``subtasks``: one per plan subgoal (``high_pddl`` without its final NoOp), ``kind`` the
  subgoal's action, ``instruction`` the annotation's ``high_descs[j]``, ``template`` "Go to the
  <object>" for GotoLocation (paper section 4.1), else None;
- ``info``: split, task, trial, annotation, task_id, task_type, floor_plan, the pddl parameters
  (object_target, parent_target, toggle_target, mrecep_target, object_sliced), subgoals (the
  plan's count), merged (see below), replay_goal and replay_failures (how the simulator's
  replay of the expert went).

Annotations whose ``high_descs`` count differs from the number of subgoals (27 in the data, all
in trials with two consecutive SliceObject subgoals that annotators described as one step)
get those identical consecutive subgoals merged into one subtask, which aligns them; any other
mismatch keeps the segmentation without instructions (an unannotated episode). Both are
counted in :class:`BuildReport`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from slhsp.data.episode import Episode, Subtask
from slhsp.envs.alfred.batch import Skipped, map_trials, split_refs
from slhsp.envs.alfred.objects import human_name
from slhsp.envs.alfred.paths import resolve_root
from slhsp.envs.alfred.perturb import perturb_trial
from slhsp.envs.alfred.renavigate import Renavigation, renavigate_trial
from slhsp.envs.alfred.replay import expert_actions, replay_trial
from slhsp.envs.alfred.scene import Scene
from slhsp.envs.alfred.trial import Annotation, Trial

ENV_NAME = "alfred"
RENAVIGATED = "+scene"
"""The suffix of a renavigated trajectory's id (``split/task/trial+scene``)."""
PERTURBED = "+perturbed"
"""The suffix of a trajectory with its arrivals knocked off their pose (``trial+perturbed``)."""
RENAVIGATIONS = {"scene": (renavigate_trial, RENAVIGATED), "perturbed": (perturb_trial, PERTURBED)}
"""Each way of replaying a trial other than the expert's own: its replay and id suffix."""


def goto_template(target: str) -> str:
    """The plannable form of a navigation instruction: "Go to the <human object name>"."""
    return f"Go to the {human_name(target)}"


def align_subtasks(
    trial: Trial, annotation: Annotation, spans: list[tuple[int, int]] | None = None
) -> tuple[tuple[Subtask, ...], str]:
    """The subtasks of ``trial`` carrying ``annotation``'s instructions, and how they aligned:
    'exact', 'merged' (identical consecutive subgoals joined) or 'unaligned' (no instructions).
    ``spans``: each subgoal's (first, last) step, where they are not the expert's own (a
    subgoal without steps, (-1, -1), gives no subtask)."""
    spans = spans if spans is not None else trial.subgoal_spans()
    groups = [[j] for j in range(len(trial.subgoals))]
    descs = [d.strip() for d in annotation.high_descs]
    status = "exact"
    if len(descs) != len(groups):
        merged: list[list[int]] = []
        for j in range(len(trial.subgoals)):
            previous = trial.subgoals[merged[-1][-1]] if merged else None
            current = trial.subgoals[j]
            if previous is not None and (previous.kind, previous.args) == (
                current.kind,
                current.args,
            ):
                merged[-1].append(j)
            else:
                merged.append([j])
        if len(merged) == len(descs):
            groups, status = merged, "merged"
        else:
            status = "unaligned"
    subtasks = []
    for k, group in enumerate(groups):
        first = trial.subgoals[group[0]]
        start, end = spans[group[0]][0], spans[group[-1]][1]
        instruction = descs[k] if status != "unaligned" else None
        template = None
        if first.kind == "GotoLocation" and status != "unaligned":
            template = goto_template(first.target)
        if start >= 0:  # a renavigated Go to already in reach has no steps: no subtask
            subtasks.append(Subtask(start, end, first.kind, instruction, template))
    return tuple(subtasks), status


def trial_episodes(
    scene: Scene,
    trial: Trial,
    record: bool = True,
    env: str = ENV_NAME,
    renavigation: str = "",
) -> tuple[list[Episode], dict[str, int]]:
    """The episodes of one trial (its expert replayed once) and alignment counts.

    Without ``record`` the replay keeps no view: the episodes' observations are an empty
    [T, 0] placeholder, for a caller that puts other observations in (ALFRED's ResNet
    features, :mod:`slhsp.envs.alfred.features`); ``env`` names the episodes' environment.
    With ``renavigation="scene"`` the episodes are the trial's expert with the ``scene``
    navigator's paths in place of its GotoLocations (:mod:`slhsp.envs.alfred.renavigate`;
    trajectory id ``split/task/trial+scene``, ``info['source_trajectory']`` the expert's);
    none, and a ``renavigation_failed`` count, where that replay fails. With ``"perturbed"``
    they are the trial's expert with every arrival before an interaction knocked off its pose
    and the way back (:mod:`slhsp.envs.alfred.perturb`; trajectory id
    ``split/task/trial+perturbed``), in the same way.
    """
    if renavigation:
        if renavigation not in RENAVIGATIONS:
            raise ValueError(
                f"renavigation {renavigation!r}: choose from {', '.join(RENAVIGATIONS)}"
            )
        replay_with, suffix = RENAVIGATIONS[renavigation]
        return _renavigated_episodes(trial, env, replay_with(scene, trial), suffix)
    replay = replay_trial(scene, trial, record=record)
    actions, arguments = expert_actions(trial)
    observations = (
        replay.observations
        if replay.observations is not None
        else np.zeros((len(actions), 0), dtype=np.uint8)
    )
    info = {"replay_goal": replay.goal, "replay_failures": len(replay.failed_steps)}
    return _episodes(trial, env, trial.ref.key, observations, actions, arguments, info)


def _renavigated_episodes(
    trial: Trial, env: str, renavigated: Renavigation, suffix: str
) -> tuple[list[Episode], dict[str, int]]:
    if renavigated.failure:
        return [], {"renavigation_failed": 1}
    info = {
        "replay_goal": True,
        "replay_failures": 0,
        "source_trajectory": trial.ref.key,
        "expert_steps": len(trial.low_actions),
    }
    episodes, counts = _episodes(
        trial, env, f"{trial.ref.key}{suffix}", np.stack(renavigated.observations),
        np.asarray(renavigated.actions, dtype=np.int64),
        np.asarray(renavigated.arguments, dtype=np.int64), info,
        renavigated.spans(len(trial.subgoals)),
    )  # fmt: skip
    return episodes, {**counts, "renavigation_failed": 0}


def _episodes(
    trial: Trial,
    env: str,
    trajectory_id: str,
    observations: np.ndarray,
    actions: np.ndarray,
    arguments: np.ndarray,
    extra_info: dict[str, object],
    spans: list[tuple[int, int]] | None = None,
) -> tuple[list[Episode], dict[str, int]]:
    """One episode per annotation of ``trial`` over these steps, and alignment counts."""
    assert trial.pddl is not None
    ref = trial.ref
    base_info = {
        "split": ref.split,
        "task": ref.task,
        "trial": ref.trial,
        "task_id": trial.task_id,
        "task_type": trial.task_type or "",
        "floor_plan": trial.floor_plan,
        "object_target": trial.pddl.object_target,
        "parent_target": trial.pddl.parent_target,
        "toggle_target": trial.pddl.toggle_target,
        "mrecep_target": trial.pddl.mrecep_target,
        "object_sliced": trial.pddl.object_sliced,
        "subgoals": len(trial.subgoals),
        **extra_info,
    }
    counts = {"exact": 0, "merged": 0, "unaligned": 0}
    episodes = []
    for k, annotation in enumerate(trial.annotations):
        subtasks, status = align_subtasks(trial, annotation, spans)
        counts[status] += 1
        episodes.append(
            Episode(
                env=env,
                episode_id=f"{trajectory_id}/{k}",
                trajectory_id=trajectory_id,
                goal=annotation.task_desc.strip(),
                observations=observations,
                actions=actions,
                action_args=arguments,
                subtasks=subtasks,
                info={**base_info, "annotation": k, "merged": int(status == "merged")},
            )
        )
    return episodes, counts


@dataclass
class BuildReport:
    """What building a split's episodes did."""

    split: str
    trials: int
    episodes: list[Episode] = field(repr=False)
    skipped: list[Skipped]
    alignment: dict[str, int]
    seconds: float

    def summary(self) -> dict[str, object]:
        """Counts for printing."""
        steps = sum(len(e) for e in {e.trajectory_id: e for e in self.episodes}.values())
        return {
            "split": self.split,
            "trials": self.trials,
            "episodes": len(self.episodes),
            "steps": steps,
            "skipped": len(self.skipped),
            "annotations_exact": self.alignment.get("exact", 0),
            "annotations_merged": self.alignment.get("merged", 0),
            "annotations_unaligned": self.alignment.get("unaligned", 0),
            "replay_goal_failures": sum(
                1 for e in self.episodes if e.info["annotation"] == 0 and not e.info["replay_goal"]
            ),
            **(
                {"renavigation_failed": self.alignment["renavigation_failed"]}
                if "renavigation_failed" in self.alignment
                else {}
            ),
            "seconds": round(self.seconds, 2),
        }


def build_episodes(
    split: str,
    alfred_root: str | Path | None = None,
    *,
    workers: int = 1,
    limit: int | None = None,
    skip_bad: bool = False,
    progress: bool = True,
    record: bool = True,
    env: str = ENV_NAME,
    renavigation: str = "",
    task: str | None = None,
) -> BuildReport:
    """Replay every trial of ``split`` (those whose task folder contains ``task``, the first
    ``limit``) and make its episodes, sorted by episode id (``record``, ``env`` and
    ``renavigation``: see :func:`trial_episodes`)."""
    root = resolve_root(alfred_root)
    start = time.perf_counter()
    refs = split_refs(root, split, limit, task)
    job = partial(trial_episodes, record=record, env=env, renavigation=renavigation)
    results, skipped = map_trials(
        root, refs, job, workers=workers, skip_bad=skip_bad, progress=progress,
        description=f"episodes {split}",
    )  # fmt: skip
    episodes = [episode for trial_result, _ in results for episode in trial_result]
    episodes.sort(key=lambda e: (e.trajectory_id, e.info["annotation"]))
    alignment: dict[str, int] = {}
    for _, counts in results:
        for key, value in counts.items():
            alignment[key] = alignment.get(key, 0) + value
    return BuildReport(
        split=split,
        trials=len(results),
        episodes=episodes,
        skipped=skipped,
        alignment=alignment,
        seconds=time.perf_counter() - start,
    )
