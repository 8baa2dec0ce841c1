"""Invariants of the symbolic ALFRED state, and a random-action fuzzer that checks them.

The invariants (``check_invariants``), which every reachable state must keep:

- the agent stands on a reachable cell, faces one of 4 directions, pitch in [-30, 60] by 15;
- every object is in exactly one place: held (no receptacle), in/on one active receptacle, free,
  or gone (a sliced object, an uncut piece); containment has no cycles; static objects never
  move; a sliceable object and its pieces never exist together;
- at most one object is held, and the carried objects are exactly the held one and what is in it;
- contents move with their container (``Fuzzer`` checks across steps that an object's offset
  from the movable receptacle it is in never changes);
- every observation value lies in its column's vocabulary (``Fuzzer``).

``fuzz`` runs random actions on trials of every floor plan and reports any violation or
exception: actions uniform over the 12 non-Stop actions (Stop with probability 0.005), object
arguments mostly (80 %) the class of something in view so that interactions often succeed,
else any id including invalid ones; episodes end at 1000 steps or 100 failed actions.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from slhsp.envs.alfred.actions import ACTIONS, INTERACTIONS, STOP
from slhsp.envs.alfred.env import AlfredEnv
from slhsp.envs.alfred.geometry import HORIZON_MAX, HORIZON_MIN, HORIZON_STEP
from slhsp.envs.alfred.objects import IS_MOVABLE, IS_RECEPTACLE, NUM_CLASSES
from slhsp.envs.alfred.paths import PLAN_SPLITS, TrialRef
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.state import State
from slhsp.envs.alfred.view import VOCAB_SIZES

_VOCAB = np.array(VOCAB_SIZES)


def check_invariants(state: State) -> list[str]:
    """Every broken invariant of ``state`` (empty when it is consistent)."""
    problems = []
    scene = state.scene
    if not 0 <= state.cell < scene.num_cells:
        problems.append(f"agent on cell {state.cell}, not one of the {scene.num_cells} reachable")
    if state.rotation not in (0, 1, 2, 3):
        problems.append(f"rotation {state.rotation}")
    if not (HORIZON_MIN <= state.horizon <= HORIZON_MAX and state.horizon % HORIZON_STEP == 0):
        problems.append(f"horizon {state.horizon}")
    count = state.num_objects
    parent, active, held = state.parent, state.active, state.held
    if held >= 0:
        if not (active[held] and IS_MOVABLE[state.classes[held]]):
            problems.append(f"holds {state.ids[held]}, which is gone or not movable")
        if parent[held] != -1:
            problems.append(f"held {state.ids[held]} is also in {state.ids[parent[held]]}")
    statics = scene.num_static
    if (parent[:statics] != -1).any() or not active[:statics].all() or 0 <= held < statics:
        problems.append("a static object moved into something, vanished or was picked up")
    if not np.array_equal(state.positions[:statics], scene.static_positions):
        problems.append("a static object's position changed")
    inside = np.flatnonzero(parent >= 0)
    if inside.size:
        receptacles = parent[inside]
        bad = (receptacles >= count) | (receptacles == inside)
        if bad.any():
            problems.append(f"{state.ids[inside[bad][0]]} has a bad receptacle index")
        else:
            wrong = (
                ~active[inside] | ~active[receptacles] | ~IS_RECEPTACLE[state.classes[receptacles]]
            )
            for index in inside[wrong][:3]:
                problems.append(
                    f"{state.ids[index]} ({'active' if active[index] else 'gone'}) is in "
                    f"{state.ids[parent[index]]}, which is gone or not a receptacle"
                )
            current = parent.copy()
            for _ in range(count + 1):  # containment must bottom out: no cycles
                valid = current >= 0
                if not valid.any():
                    break
                current = np.where(valid, parent[np.maximum(current, 0)], -1)
            else:
                problems.append("containment has a cycle")
    for whole, pieces in state.pieces.items():
        cut = int(np.count_nonzero(active[list(pieces)]))
        if cut not in (0, len(pieces)):
            problems.append(f"only some pieces of {state.ids[whole]} exist")
        if bool(active[whole]) == (cut == len(pieces)):
            problems.append(f"{state.ids[whole]} and its pieces exist (or vanish) together")
    _, carried = state.masks()
    expected = np.zeros(count, dtype=bool)
    if held >= 0:
        expected[held] = True
        expected[state.contents(held)] = True
    if not np.array_equal(carried, expected):
        problems.append("carried objects are not exactly the held object and its contents")
    return problems


def moved_inside(before: State, after: State) -> list[str]:
    """Objects whose offset from the movable receptacle they stayed in changed between two
    snapshots (``before`` is a ``copy()`` of the earlier state): contents must move with their
    container."""
    parent = after.parent
    stayed = (parent >= 0) & (parent == before.parent) & after.active & before.active
    stayed &= IS_MOVABLE[after.classes[np.maximum(parent, 0)]]
    objects = np.flatnonzero(stayed)
    if objects.size == 0:
        return []
    containers = parent[objects]
    now = after.positions[objects] - after.positions[containers]
    then = before.positions[objects] - before.positions[containers]
    drift = np.abs(now - then).max(axis=1) > 1e-9
    return [
        f"{after.ids[o]} moved inside {after.ids[c]}"
        for o, c in zip(objects[drift], containers[drift], strict=True)
    ]


@dataclass
class FuzzReport:
    """The outcome of a fuzz run."""

    steps: int = 0
    resets: int = 0
    successes: int = 0
    floor_plans: int = 0
    trials: int = 0
    action_counts: dict[str, int] = field(default_factory=dict)
    success_counts: dict[str, int] = field(default_factory=dict)
    violations: list[str] = field(default_factory=list)
    exceptions: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly summary."""
        return {
            "steps": self.steps,
            "resets": self.resets,
            "floor_plans": self.floor_plans,
            "trials": self.trials,
            "successful_actions": self.successes,
            "success_by_action": {
                a: f"{self.success_counts.get(a, 0)}/{self.action_counts.get(a, 0)}"
                for a in ACTIONS
            },
            "violations": len(self.violations),
            "exceptions": len(self.exceptions),
            "first_problems": (self.exceptions + self.violations)[:10],
            "seconds": round(self.seconds, 1),
        }


class Fuzzer:
    """Random actions on one environment, checking the invariants after every step."""

    def __init__(
        self, env: AlfredEnv, seed: int = 0, in_view: float = 0.8, stop_rate: float = 0.005
    ) -> None:
        self.env = env
        self.rng = np.random.default_rng(seed)
        self.in_view = in_view
        self.stop_rate = stop_rate

    def argument(self) -> int:
        """A class id: mostly one in view, sometimes any (or out of range, to test rejection)."""
        rng = self.rng
        if rng.random() < self.in_view:
            state = self.env.state
            view = state.view()
            seen = np.concatenate((view.reach, view.objects))
            if seen.size:
                return int(state.classes[seen[rng.integers(seen.size)]])
        return int(rng.integers(-1, NUM_CLASSES + 1))

    def run(self, ref: TrialRef, steps: int, report: FuzzReport) -> None:
        """``steps`` random actions from trial ``ref`` (reset after Stop or a limit)."""
        env = self.env
        env.reset_trial(ref)
        report.resets += 1
        before = env.state.copy()
        for _ in range(steps):
            action = STOP if self.rng.random() < self.stop_rate else int(self.rng.integers(STOP))
            argument = self.argument() if action in INTERACTIONS else -1
            name = ACTIONS[action]
            report.action_counts[name] = report.action_counts.get(name, 0) + 1
            try:
                result = env.step(action, argument)
            except Exception as error:  # the fuzzer's job is to catch any exception
                report.exceptions.append(f"{ref.key}: {name}({argument}) raised {error!r}")
                env.reset_trial(ref)
                continue
            report.steps += 1
            if result.success:
                report.successes += 1
                report.success_counts[name] = report.success_counts.get(name, 0) + 1
            state = env.state
            if not (result.observation < _VOCAB).all():
                report.violations.append(f"{ref.key} after {name}: observation out of its vocab")
            for problem in check_invariants(state):
                report.violations.append(f"{ref.key} after {name}({argument}): {problem}")
            for problem in moved_inside(before, state):
                report.violations.append(f"{ref.key} after {name}: {problem}")
            if result.done:
                env.reset_trial(ref)
                report.resets += 1
            before = env.state.copy()


def fuzz(
    alfred_root: str | Path | None = None,
    *,
    steps: int = 1_000_000,
    trials_per_floor_plan: int = 2,
    seed: int = 0,
    floor_plans: int | None = None,
    progress: bool = True,
) -> FuzzReport:
    """Run ``steps`` random actions spread over every floor plan (``trials_per_floor_plan``
    trials of each, taken from all splits with a plan)."""
    library = SceneLibrary(alfred_root, trial_cache=8)
    by_plan: dict[int, list[TrialRef]] = {}
    for split in PLAN_SPLITS:
        for ref in library.refs(split):
            by_plan.setdefault(ref.scene_number or -1, []).append(ref)
    plans = sorted(by_plan)[:floor_plans] if floor_plans else sorted(by_plan)
    rng = np.random.default_rng(seed)
    chosen = []
    for plan in plans:
        refs = by_plan[plan]
        picks = rng.choice(len(refs), size=min(trials_per_floor_plan, len(refs)), replace=False)
        chosen.extend(refs[int(i)] for i in sorted(picks))
    report = FuzzReport(floor_plans=len(plans), trials=len(chosen))
    env = AlfredEnv(library, max_steps=1000, max_failures=100)
    fuzzer = Fuzzer(env, seed=seed)
    start = time.perf_counter()
    per_trial, extra = divmod(steps, len(chosen))
    with tqdm(total=steps, desc="fuzz", unit="step", disable=not progress) as bar:
        for i, ref in enumerate(chosen):
            before = report.steps + len(report.exceptions)
            fuzzer.run(ref, per_trial + (1 if i < extra else 0), report)
            bar.update(report.steps + len(report.exceptions) - before)
            library.state_cache.clear()  # keep memory flat across floor plans
    report.seconds = time.perf_counter() - start
    return report
