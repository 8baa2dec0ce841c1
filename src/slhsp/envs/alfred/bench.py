"""Speed and memory of the symbolic ALFRED simulator (``slhsp sim bench``).

Measures, in this process unless said otherwise:

- ``scene_load_s`` and ``rss_mb_*``: building every floor plan's scene (all splits with a plan)
  and the resident memory before and after (Linux ``/proc/self/status``);
- ``steps_per_s``: random actions (uniform over the 13 actions, object class uniform over the
  116 classes) through ``AlfredEnv.step`` with ALFRED's limits, one trial of every floor plan,
  resets after Stop or a limit included in the time;
- ``uncached_steps_per_s``: the same with the per-pose view cache emptied before every step
  (the worst case: no pose ever revisited);
- ``cold_view_us``: one view computed from scratch (the per-pose view cache bypassed), median;
- ``lockstep_steps_per_s``: ``lockstep_envs`` environments sharing one library, stepped in
  lockstep (as online evaluation does);
- ``replay_s``: replaying every trial of ``replay_split`` with ``replay_workers`` processes.
"""

from __future__ import annotations

import resource
import time
from pathlib import Path
from typing import Any

import numpy as np

from slhsp.envs.alfred.actions import ACTIONS
from slhsp.envs.alfred.env import AlfredEnv
from slhsp.envs.alfred.objects import NUM_CLASSES
from slhsp.envs.alfred.paths import PLAN_SPLITS, TrialRef
from slhsp.envs.alfred.replay import replay_split
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.view import compute_view


def rss_mb() -> float:
    """Resident memory of this process in MiB (peak RSS where /proc is unavailable)."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def one_trial_per_floor_plan(library: SceneLibrary) -> list[TrialRef]:
    """The first trial (in sorted order, over the splits with a plan) of every floor plan."""
    chosen: dict[int, TrialRef] = {}
    for split in PLAN_SPLITS:
        for ref in library.refs(split):
            chosen.setdefault(ref.scene_number or -1, ref)
    return [chosen[n] for n in sorted(chosen)]


def random_steps(
    env: AlfredEnv, refs: list[TrialRef], steps: int, seed: int, cached: bool = True
) -> dict[str, float]:
    """Time ``steps`` uniform random actions spread over ``refs`` (with ``cached=False`` every
    step computes its view from scratch, as if no pose were ever revisited)."""
    rng = np.random.default_rng(seed)
    actions = rng.integers(len(ACTIONS), size=steps)
    arguments = rng.integers(NUM_CLASSES, size=steps)
    per_trial = max(1, steps // len(refs))
    resets = 0
    start = time.perf_counter()
    for t in range(steps):
        if t % per_trial == 0:
            env.reset_trial(refs[(t // per_trial) % len(refs)])
            resets += 1
        if not cached:
            env.state.forget_views()
        if env.step(int(actions[t]), int(arguments[t])).done:
            env.reset_trial(env.trial.ref)
            resets += 1
    seconds = time.perf_counter() - start
    return {"steps": steps, "seconds": round(seconds, 3), "steps_per_s": round(steps / seconds),
            "resets": resets}  # fmt: skip


def cold_view_us(env: AlfredEnv, refs: list[TrialRef], samples: int, seed: int) -> float:
    """Median microseconds of one uncached view at random poses."""
    rng = np.random.default_rng(seed)
    times = []
    for i in range(samples):
        env.reset_trial(refs[i % len(refs)])
        state = env.state
        state.cell = int(rng.integers(state.scene.num_cells))
        state.rotation = int(rng.integers(4))
        start = time.perf_counter()
        compute_view(state)
        times.append(time.perf_counter() - start)
    return round(float(np.median(times)) * 1e6, 1)


def lockstep(
    library: SceneLibrary, refs: list[TrialRef], envs: int, steps: int, seed: int
) -> dict[str, float]:
    """``envs`` environments on different trials, each taking ``steps`` random actions in
    lockstep."""
    rng = np.random.default_rng(seed)
    pool = AlfredEnv.many(envs, library)
    start = time.perf_counter()
    for i, env in enumerate(pool):
        env.reset_trial(refs[i % len(refs)])
    for _ in range(steps):
        actions = rng.integers(len(ACTIONS), size=envs)
        arguments = rng.integers(NUM_CLASSES, size=envs)
        for env, action, argument in zip(pool, actions, arguments, strict=True):
            if env.step(int(action), int(argument)).done:
                env.reset_trial(env.trial.ref)
    seconds = time.perf_counter() - start
    return {
        "envs": envs,
        "steps_per_s": round(envs * steps / seconds),
        "seconds": round(seconds, 2),
    }


def bench(
    alfred_root: str | Path | None = None,
    *,
    steps: int = 200_000,
    seed: int = 0,
    lockstep_envs: int = 256,
    replay: str | None = "train",
    replay_workers: int = 2,
) -> dict[str, Any]:
    """Run every measurement and return them as one dictionary."""
    result: dict[str, Any] = {"rss_mb_start": round(rss_mb(), 1)}
    library = SceneLibrary(alfred_root)
    refs = one_trial_per_floor_plan(library)
    start = time.perf_counter()
    for ref in refs:
        library.scene(f"FloorPlan{ref.scene_number}")
    result["floor_plans"] = len(refs)
    result["scene_load_s"] = round(time.perf_counter() - start, 2)
    result["rss_mb_scenes_loaded"] = round(rss_mb(), 1)
    env = AlfredEnv(library)
    result.update(random_steps(env, refs, steps, seed))
    uncached = random_steps(env, refs, max(1, steps // 4), seed + 1, cached=False)
    result["uncached_steps_per_s"] = uncached["steps_per_s"]
    result["cold_view_us"] = cold_view_us(env, refs, 2000, seed)
    result["lockstep"] = lockstep(
        library, refs, lockstep_envs, max(1, 20_000 // lockstep_envs), seed
    )
    result["rss_mb_after_stepping"] = round(rss_mb(), 1)
    result["scene_cache_mb"] = round(sum(s.nbytes() for s in library.loaded_scenes()) / 2**20, 1)
    if replay:
        report = replay_split(
            replay, library.root, workers=replay_workers, progress=False
        ).to_dict()
        result["replay"] = {
            key: report[key] for key in ("split", "trials", "goal_success", "seconds", "workers")
        }
        result["replay_s"] = report["seconds"]
    return result
