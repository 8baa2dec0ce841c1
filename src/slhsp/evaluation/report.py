"""The files an evaluation writes into ``RUN/eval/``: JSON of every metric, JSONL, Markdown.

``<name>.json`` holds one section per part that was evaluated (``offline``, ``tasks``,
``subtasks``), each with its metrics, counts, seconds and a fingerprint of what produced it
(run weights, episode store, options), plus the command and seeds. ``<name>.jsonl`` holds one
line per outcome (``{"section": "tasks", ...}``: each task episode, each subtask, each offline
episode and instruction source). ``<name>.md`` is the Markdown table that the command prints.
Every file is written atomically (temporary file + rename); the JSONL is written first, so the
JSON never names outcomes that are not on disk.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from slhsp.envs.alfred.trial import SUBGOAL_KINDS
from slhsp.training.checkpoint import atomic_target

SECTIONS = ("offline", "tasks", "subtasks")


def result_name(split: str, nav: str = "", oracles: Sequence[str] = (), tag: str = "") -> str:
    """Base name of an evaluation's files: ``<split>[-nav-NAV][-oracle-O1+O2][-TAG]`` (the
    oracles in the order of :data:`slhsp.evaluation.supervision.ORACLES`)."""
    from slhsp.evaluation.supervision import Oracles

    name = split + (f"-nav-{nav}" if nav else "")
    if oracles:
        name += f"-oracle-{Oracles.parse(oracles).label}"
    return name + (f"-{tag}" if tag else "")


KIND_ORDER = SUBGOAL_KINDS
"""ALFRED's subtask kinds in the order of the paper's Table 3; other kinds follow, sorted."""


def ordered_kinds(kinds: Iterable[str]) -> list[str]:
    """Subtask kinds in Table 3's order, unknown kinds after them in alphabetical order."""
    present = set(kinds)
    known = [k for k in KIND_ORDER if k in present]
    return known + sorted(present - set(KIND_ORDER))


def kinds_of(metrics: Mapping[str, Any]) -> list[str]:
    """The kinds named by ``kind/<name>`` keys of a metrics dict."""
    return ordered_kinds(k.split("/", 1)[1] for k in metrics if k.startswith("kind/"))


def write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_target(path) as temporary:
        temporary.write_text(text)


def write_json(path: Path, value: Any) -> None:
    """Write JSON (indented, keys in insertion order) atomically."""
    write_text(path, json.dumps(value, indent=2) + "\n")


def write_jsonl(path: Path, rows: Iterable[Mapping[str, Any]]) -> None:
    """Write one JSON object per line atomically."""
    write_text(path, "".join(json.dumps(row) + "\n" for row in rows))


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """The rows of a JSONL file ([] when it does not exist)."""
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _number(value: Any, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def markdown(report: Mapping[str, Any]) -> str:
    """The Markdown tables of an evaluation report (the sections it holds)."""
    title = f"{report['run']} on {report['split']}"
    if report.get("nav"):
        title += f" (+nav {report['nav']})"
    if report.get("oracles"):
        title += f" (oracles: {', '.join(report['oracles'])})"
    lines = [f"# Evaluation: {title}", ""]
    lines.append(
        f"method `{report.get('method', '?')}`, {report.get('episodes', '?')} episodes of "
        f"`{report.get('store', '?')}`, run seed {report.get('seed', '?')}"
    )
    if report.get("command"):
        lines.append(f"command: `{report['command']}`")
    lines.append("")
    offline = report.get("offline")
    if offline:
        lines += _offline_lines(offline)
    tasks = report.get("tasks")
    if tasks:
        lines += _task_lines(tasks, bool(report.get("nav")))
    subtasks = report.get("subtasks")
    if subtasks:
        lines += _subtask_lines(subtasks)
    return "\n".join(lines).rstrip() + "\n"


def _offline_lines(section: Mapping[str, Any]) -> list[str]:
    sources = section["sources"]
    kinds = ordered_kinds(k for values in sources.values() for k in kinds_of(values))
    rows = [
        [source, _number(values.get("v_exact"))]
        + [_number(values.get(f"kind/{k}")) for k in kinds]
        + [_number(values.get("steps"))]
        for source, values in sources.items()
    ]
    return [
        "## Offline: v_exact (% of expert steps matched under teacher forcing, Eq. 12)",
        "",
        *_table(["instructions", "all", *kinds, "steps"], rows),
        "",
        f"{section.get('seconds', 0):.1f} s",
        "",
    ]


_TASK_COLUMNS = ("episodes", "v_task", "v_task_plw", "gc", "gc_plw", "mean_steps")


def _task_lines(section: Mapping[str, Any], nav: bool) -> list[str]:
    header = ["task type", "episodes", "v_task", "PLW", "GC", "PLW GC", "mean steps"]
    groups = {"all": section["metrics"], **section.get("by_type", {})}
    rows = [[name] + [_number(values.get(c)) for c in _TASK_COLUMNS]
            for name, values in groups.items()]  # fmt: skip
    reasons = ", ".join(f"{k} {v}" for k, v in section.get("end_reasons", {}).items())
    failures = section.get("failures", {})
    verdicts = ", ".join(f"{k} {v}" for k, v in failures.get("verdicts", {}).items())
    first = ", ".join(f"{k} {v}" for k, v in failures.get("first_failed_subgoal", {}).items())
    pose_free = ", ".join(
        f"{k} {v}" for k, v in failures.get("first_failed_subgoal_pose_free", {}).items()
    )
    lines = [
        "## Tasks: v_task, goal conditions (GC) and their path-length-weighted versions (%)",
        "",
        *_table(header, rows),
        "",
        f"ended: {reasons}",
    ]
    if verdicts:
        lines.append(f"verdicts: {verdicts}")
    if first:
        lines.append(f"first failed subgoal: {first}")
    if pose_free:
        lines.append(f"first failed interaction (pose-free index): {pose_free}")
    if nav:
        lines.append(f"navigator steps: {section.get('navigator_share', 0.0):.1f} % of all steps")
        refused = ", ".join(f"{k} {v}" for k, v in failures.get("navigator_refused", {}).items())
        if refused:
            lines.append(
                f"navigation instructions the navigator refused (the policy took them): {refused}"
            )
        if failures.get("replanned"):
            lines.append(
                "refused instructions the describer replaced "
                f"(agent.replan_absent, agent.replan_steps): {failures['replanned']}"
            )
        if failures.get("replanned_next"):
            lines.append(
                "planned steps of an object the scene lacks, rewritten before their Go to "
                f"(agent.replan_steps): {failures['replanned_next']}"
            )
    if failures.get("replaced_unreached"):
        lines.append(
            "Go tos written after one that ended out of reach of the next step "
            f"(agent.replan_unreached): {failures['replaced_unreached']}"
        )
    lines += [_timing(section), ""]
    return lines


def _subtask_lines(section: Mapping[str, Any]) -> list[str]:
    values = section["metrics"]
    kinds = kinds_of(values)
    header = [*kinds, "all", "mean over kinds"]
    rows = [
        [_number(values.get(f"kind/{k}")) for k in kinds]
        + [_number(values.get("v_subtask")), _number(values.get("v_subtask_mean_over_kinds"))],
        [_number(values.get(f"count/{k}")) for k in kinds] + [_number(values.get("subtasks")), ""],
    ]
    reasons = ", ".join(f"{k} {v}" for k, v in section.get("end_reasons", {}).items())
    return [
        "## Subtasks: v_subtask (%, each after its expert prefix, Eq. 11); second row: counts",
        "",
        *_table(header, rows),
        "",
        f"ended: {reasons}",
        _timing(section),
        "",
    ]


def _timing(section: Mapping[str, Any]) -> str:
    seconds = section.get("seconds", 0.0)
    count = section.get("count", 0)
    rate = count / seconds if seconds else float("nan")
    return (
        f"{seconds:.1f} s with {section.get('workers', 1)} worker(s), batches of "
        f"{section.get('batch_size', '?')} ({rate:.1f} per s)"
    )
