"""The ceiling the scaffolding leaves to the learned parts: every task of a split run with the
ground-truth plan texts, the expert's own actions inside every non-navigation subtask and a
navigator for every "Go to the X" (``slhsp sim ceiling``).

No network acts: the policy is :class:`~slhsp.evaluation.scripted.NoPolicy` under the plan
and manipulation oracles and "+nav" (:mod:`slhsp.evaluation.supervision`), through the same
lockstep code as every learned agent. With the ``expert`` navigator (the expert's own
navigation actions) the expert's whole trajectory is replayed, so every goal must be reached;
``pose`` and ``scene`` show what the navigator alone costs.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from slhsp.evaluation.environments import EnvironmentSpec
from slhsp.evaluation.metrics import TaskOutcome, end_reasons, failure_summary, task_metrics
from slhsp.evaluation.parallel import EpisodeSource, OnlineJob, run_online

CEILING_ORACLES = ("plan", "manipulation")


def _no_policy() -> Any:
    from slhsp.envs.alfred.env import ACTION_SPACE
    from slhsp.evaluation.scripted import NoPolicy

    return NoPolicy(ACTION_SPACE)


def ceiling(
    split: str,
    navigator: str,
    alfred_root: str | Path | None = None,
    *,
    workers: int = 1,
    limit: int | None = None,
    batch_size: int = 64,
    progress: bool = True,
    task: str | None = None,
) -> tuple[dict[str, Any], list[TaskOutcome]]:
    """Run every episode (annotation) of ``split`` (of the trials whose task folder contains
    ``task``) under the ceiling's oracles with ``navigator``; the summary and the outcomes."""
    from slhsp.envs.alfred.episodes import build_episodes

    started = time.perf_counter()
    root = str(alfred_root) if alfred_root is not None else None
    built = build_episodes(split, root, workers=workers, limit=limit, progress=progress, task=task)
    episodes = tuple(built.episodes)
    if not episodes:
        raise ValueError(f"split {split!r}: no episodes (test splits have no expert plan)")
    environment = EnvironmentSpec("alfred", root, navigator)
    job = OnlineJob("tasks", navigate=True, batch_size=batch_size, oracles=CEILING_ORACLES)
    outcomes: list[TaskOutcome] = run_online(  # type: ignore[assignment]
        _no_policy, environment.make, EpisodeSource(episodes=episodes), job,
        workers, progress,
    )  # fmt: skip
    metrics = task_metrics(outcomes)
    summary: dict[str, Any] = {
        "split": split,
        "nav": navigator,
        **({"task": task} if task is not None else {}),
        "oracles": list(CEILING_ORACLES),
        "tasks": len(outcomes),
        "trials": built.trials,
        "goal_success": round(metrics["successes"] / len(outcomes), 5),
        "gc": round(metrics["gc"] / 100, 5),
        "plw": round(metrics["v_task_plw"] / 100, 5),
        "end_reasons": end_reasons(outcomes),
        **failure_summary(outcomes),
        "seconds": round(time.perf_counter() - started, 2),
        "workers": workers,
    }
    return summary, outcomes
