"""Where the walked Go tos of an online evaluation end, replayed from its records.

For each task of an ``slhsp evaluate --online`` records file (``RUN/eval/*.jsonl``) whose
expert plan starts with a GotoLocation followed by an interaction, and whose first instruction
is a "Go to" the policy walked, the instruction's actions are replayed in the simulator. After
every action it measures whether the object of the interaction after the expert's Go to is in
reach (the instance ALFRED checks), and the shortest path from the agent's pose to the expert's
GotoLocation pose (ALFRED's check holds below 3 actions).

    python benchmarks/go_to_arrivals.py --records RUN/eval/valid_unseen-oracle-plan-tasks.jsonl \
        --alfred-root ../shared/alfred

prints one JSON object: ``episodes`` measured, the share whose object was ``in_reach_at_some_step``
and ``in_reach_at_the_end``, the share whose closest pose was the expert's
(``closest_on_pose``) or under 3 actions away (``closest_within_check``), the same at the end,
and the median path length at the end (``median_actions_at_the_end``).
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from slhsp.data.episode import NO_ARGUMENT
from slhsp.envs.alfred.actions import ACTIONS
from slhsp.envs.alfred.env import AlfredEnv
from slhsp.envs.alfred.navigator import path_to_pose
from slhsp.envs.alfred.objects import CLASS_ID
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.scene import SceneLibrary

_ACTION = re.compile(r"(\w+)(?:\((\w+)\))?!?")  # "PickupObject(Apple)", "MoveAhead!" (failed)
UNREACHABLE = 10**6


def parse_action(text: str) -> tuple[int, int]:
    """(action id, argument class id) of a record's action text."""
    match = _ACTION.fullmatch(text)
    if match is None:
        raise ValueError(f"not an action: {text!r}")
    name, argument = match.groups()
    return ACTIONS.index(name), CLASS_ID[argument] if argument else NO_ARGUMENT


def first_go_to(env: AlfredEnv, record: dict[str, Any]) -> dict[str, Any] | None:
    """The measures of one task's first walked Go to (None: it has none to measure)."""
    episode = record["episode_id"].split("/")
    env.reset_trial(TrialRef(*episode[:3]))
    subgoals = env.trial.subgoals
    steps = record.get("records") or []
    if len(subgoals) < 2 or subgoals[0].kind != "GotoLocation" or not steps:
        return None
    go_to, following = subgoals[0], subgoals[1]
    if steps[0].get("executor") != "policy" or not env.is_navigation(steps[0]["text"]):
        return None
    assert go_to.location is not None

    def measures() -> tuple[bool, int]:
        state = env.state
        target = state.index_of.get(following.target_id or "")
        reach = target is not None and target in set(state.view().reach.tolist())
        path = path_to_pose(state, go_to.location)  # type: ignore[arg-type]
        return reach, len(path) if path is not None else UNREACHABLE

    seen = [measures()]
    for text in steps[0]["actions"]:
        env.step(*parse_action(text))
        seen.append(measures())
    return {
        "in_reach_some": any(r for r, _ in seen), "in_reach_end": seen[-1][0],
        "closest": min(d for _, d in seen), "end": seen[-1][1],
    }  # fmt: skip


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The shares and the median of the measured Go tos."""
    if not rows:
        return {"episodes": 0}
    closest = np.array([r["closest"] for r in rows])
    end = np.array([r["end"] for r in rows])
    return {
        "episodes": len(rows),
        "in_reach_at_some_step": float(np.mean([r["in_reach_some"] for r in rows])),
        "in_reach_at_the_end": float(np.mean([r["in_reach_end"] for r in rows])),
        "closest_on_pose": float(np.mean(closest == 0)),
        "closest_within_check": float(np.mean(closest < 3)),
        "end_on_pose": float(np.mean(end == 0)),
        "end_within_check": float(np.mean(end < 3)),
        "median_actions_at_the_end": float(np.median(end)),
    }


def main() -> None:
    """Print the JSON summary of a records file's first walked Go tos."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", required=True, help="an online evaluation's .jsonl")
    parser.add_argument("--alfred-root", required=True, help="ALFRED's data folder")
    args = parser.parse_args()
    env = AlfredEnv(SceneLibrary(args.alfred_root), max_steps=10**6, max_failures=10**6)
    rows = []
    for line in Path(args.records).read_text().splitlines():
        record = json.loads(line)
        if record.get("section") != "tasks":
            continue
        measured = first_go_to(env, record)
        if measured is not None:
            rows.append(measured)
    print(json.dumps({"records": args.records, **summarise(rows)}))


if __name__ == "__main__":
    main()
