"""How far from the object each interaction starts: at the expert's pose, and where the ``scene``
navigator stops.

For every "Go to" subtask of a split's expert plans that is followed by an interaction (pick up,
put, slice, switch, heat, cool, clean), the distance from the agent to the object that
interaction acts on (the put's receptacle, else its object), measured twice: after the expert's
own Go to actions, and after the ``scene`` navigator's path from the same start (given the plan
texts of the Go to and the step after). A learned low level is trained on the expert's poses; the
further the navigator's poses are from them, the less its training data look like what it sees.

    python benchmarks/interaction_distance.py --split valid_unseen --alfred-root ../shared/alfred

prints one JSON object: per group (``movable``, ``static``) the pairs measured and the mean,
median and 90th percentile distance (metres) for ``expert`` and ``scene``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from slhsp.data.episode import Episode
from slhsp.envs.alfred.env import AlfredEnv
from slhsp.envs.alfred.episodes import build_episodes
from slhsp.envs.alfred.geometry import relative
from slhsp.envs.alfred.objects import IS_MOVABLE
from slhsp.envs.alfred.state import State
from slhsp.envs.alfred.subgoals import instances

INTERACTIONS = ("PickupObject", "PutObject", "SliceObject", "ToggleObject", "HeatObject",
                "CoolObject", "CleanObject")  # fmt: skip


def distance_to(state: State, index: int) -> float:
    """Metres from the agent to object ``index``."""
    x, z = state.agent_xz
    return float(relative(x, z, state.rotation, state.camera_y, state.positions[[index]])[0][0])


def _acted_on(env: AlfredEnv, episode: Episode, j: int) -> np.ndarray:
    """Slots of the object subtask ``j``'s first interaction acts on (empty: none)."""
    subtask = episode.subtasks[j]
    inside = env.trial.subgoals_within(subtask.start, subtask.end)
    first = next((s for s in inside if s.kind in INTERACTIONS), None)
    if first is None:
        return np.zeros(0, dtype=np.int64)
    return instances(
        env.state, first.receptacle_id if first.kind == "PutObject" else first.target_id
    )


def measure(episodes: list[Episode], env: AlfredEnv) -> dict[str, dict[str, list[float]]]:
    """Distances per group (movable, static) and pose (expert, scene)."""
    found: dict[str, dict[str, list[float]]] = {
        group: {"expert": [], "scene": []} for group in ("movable", "static")
    }
    for episode in episodes:
        subtasks = episode.subtasks
        for j in range(len(subtasks) - 1):
            goto, after = subtasks[j].plan_text or "", subtasks[j + 1].plan_text or ""
            if subtasks[j].kind != "GotoLocation":
                continue
            env.replay(episode, subtasks[j].end + 1)
            targets = _acted_on(env, episode, j + 1)
            if targets.size == 0:
                continue
            index = int(targets[0])
            expert = distance_to(env.state, index)
            env.replay(episode, subtasks[j].start)
            path = env.navigate(goto, after)
            if path is None:
                continue
            for action, argument in path:
                env.step(action, argument)
            state = env.state
            chosen = [int(i) for i in state.preferred if state.classes[i] == state.classes[index]]
            group = "movable" if IS_MOVABLE[state.classes[index]] else "static"
            found[group]["expert"].append(expert)
            found[group]["scene"].append(distance_to(state, chosen[0] if chosen else index))
    return found


def summary(found: dict[str, dict[str, list[float]]]) -> dict[str, Any]:
    """Count, mean, median and 90th percentile of each group's distances."""
    out: dict[str, Any] = {}
    for group, poses in found.items():
        out[group] = {"pairs": len(poses["expert"])}
        for pose, values in poses.items():
            if values:
                v = np.asarray(values)
                out[group][pose] = {"mean": round(float(v.mean()), 3),
                                    "median": round(float(np.median(v)), 3),
                                    "p90": round(float(np.percentile(v, 90)), 3)}  # fmt: skip
    return out


def main() -> None:
    """Measure one split and print the JSON summary."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--split", default="valid_unseen")
    parser.add_argument("--limit", type=int, default=None, help="only the first N trials")
    parser.add_argument("--alfred-root", type=Path, default=None)
    args = parser.parse_args()
    built = build_episodes(args.split, args.alfred_root, limit=args.limit, progress=False)
    env = AlfredEnv(alfred_root=args.alfred_root, navigator="scene")
    print(json.dumps({"split": args.split, **summary(measure(list(built.episodes), env))}))


if __name__ == "__main__":
    main()
