"""Which describer errors cost whole tasks: the describer's plans against the true plans.

Reads two online evaluations of one run on one split, made with the same navigator: the full
agent (its describer's plans) and ``--oracle plan`` (the true plan texts), e.g.

    python benchmarks/plan_errors.py --agent runs/R/eval/valid_unseen-nav-scene.jsonl \
        --true-plan runs/R/eval/valid_unseen-nav-scene-oracle-plan.jsonl

For each task it compares the plan the agent followed with the true plan. A plan's
*interactions* are its steps other than "Go to ...", in order; under a navigator that reads the
next step (``scene``), the Go to texts matter less than what comes after them. Prints one JSON
object: the tasks compared, how many plans have the true interactions (and the whole true plan),
v_task of the full agent and of the true plan within each group, and the kind of the first
interaction step where the other plans part from the truth (``wrong:<true kind>`` for a
different step, ``missing`` when the plan ends early, ``extra`` when it goes on).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

NAVIGATION_PREFIX = "go to"
GROUPS = ("right_interactions", "wrong_interactions")


def read_tasks(path: Path) -> dict[str, dict[str, Any]]:
    """The task rows of an evaluation's JSONL, by episode id."""
    rows: dict[str, dict[str, Any]] = {}
    with path.open() as handle:
        for line in handle:
            if line.strip():
                row = json.loads(line)
                if row.get("section") == "tasks":
                    rows[row["episode_id"]] = row
    if not rows:
        raise SystemExit(f"{path} holds no task rows (section 'tasks'): is it an --online run?")
    return rows


def normalised(plan: Sequence[str]) -> list[str]:
    """The plan's steps in lower case with single spaces."""
    return [" ".join(text.lower().split()) for text in plan]


def interactions(plan: Sequence[str]) -> list[str]:
    """The plan's steps other than navigation, normalised."""
    return [s for s in normalised(plan) if s and not s.startswith(NAVIGATION_PREFIX)]


def first_divergence(planned: Sequence[str], true: Sequence[str]) -> str:
    """Where ``planned`` first parts from ``true``: ``wrong:<kind>``, ``missing`` or ``extra``."""
    for got, want in zip(planned, true, strict=False):
        if got != want:
            return f"wrong:{_kind(want)}"
    return "missing" if len(planned) < len(true) else "extra"


def _kind(step: str) -> str:
    words = step.split()
    return " ".join(words[:2]) if words[0] in ("pick", "turn") else words[0]


def compare(agent: dict[str, dict[str, Any]], truth: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The comparison's counts (see the module's docstring)."""
    shared = sorted(agent.keys() & truth.keys())
    if not shared:
        raise SystemExit("the two evaluations share no episode id: same run and split?")
    groups: dict[str, list[tuple[bool, bool]]] = {name: [] for name in GROUPS}
    whole_plan_right = 0
    divergences: Counter[str] = Counter()
    for episode_id in shared:
        planned, true = agent[episode_id]["instructions"], truth[episode_id]["instructions"]
        got, want = interactions(planned), interactions(true)
        outcome = (bool(agent[episode_id]["success"]), bool(truth[episode_id]["success"]))
        whole_plan_right += normalised(planned) == normalised(true)
        groups[GROUPS[got != want]].append(outcome)
        if got != want:
            divergences[first_divergence(got, want)] += 1
    report: dict[str, Any] = {"tasks": len(shared), "whole_plan_right": whole_plan_right}
    for name, outcomes in groups.items():
        n = len(outcomes)
        report[name] = {
            "tasks": n,
            "v_task_agent": _percent(sum(a for a, _ in outcomes), n),
            "v_task_true_plan": _percent(sum(t for _, t in outcomes), n),
        }
    report["first_divergence"] = dict(divergences.most_common())
    return report


def _percent(count: int, total: int) -> float:
    return round(100.0 * count / total, 2) if total else 0.0


def main(argv: Sequence[str] | None = None) -> None:
    """Print the comparison of two evaluations' plans as one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agent", type=Path, required=True, help="the full agent's eval JSONL")
    parser.add_argument("--true-plan", type=Path, required=True, help="the --oracle plan JSONL")
    args = parser.parse_args(argv)
    print(json.dumps(compare(read_tasks(args.agent), read_tasks(args.true_plan))))


if __name__ == "__main__":
    main()
