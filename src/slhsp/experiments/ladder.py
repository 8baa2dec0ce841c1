"""The oracle ladder: what each learned part of an agent costs in whole tasks.

One row per combination of oracles (:data:`slhsp.evaluation.supervision.ORACLES`: ground-truth
plan texts, ALFRED-check subtask ends, the expert's manipulation) and navigator (``pose``,
``scene``, none), from all oracles down to the full learned agent; each row is ``v_task``, GC
and PLW on both validation splits, over seeds. The rows with the plan and manipulation
oracles and a navigator equal the ceiling of ``slhsp sim ceiling`` for that navigator (no
learned part acts); every step down the ladder hands one part back to the learned agent, and
the drop is that part's cost.

Methods: SLHSP and the two baselines that plan (pseudo-label and seq2seq2seq, whose policies
follow instructions), at the annotation of Table 2; ``--methods`` picks among them. seq2seq
reads no plan, so no oracle applies to it.

Writes ``ladder.csv`` (every figure with its std and seeds), ``ladder.md`` and
``ladder.png`` (v_task per row, grouped by split).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

from slhsp.evaluation.supervision import ORACLES
from slhsp.experiments.output import markdown_table, write_csv, write_markdown
from slhsp.experiments.registry import (
    EvalSpec,
    RunSpec,
    has_navigator,
    setting_label,
    task_splits,
)
from slhsp.experiments.results import Results
from slhsp.experiments.setup import Setup
from slhsp.experiments.tables import footer_lines, seed_header, stat_cells
from slhsp.log import Log
from slhsp.viz.charts import lying_bars

LADDER_METHODS: tuple[tuple[str, float, float], ...] = (
    ("slhsp", 10, 10),
    ("pseudo_label", 10, 10),
    ("seq2seq2seq", 100, 100),
)
LADDER_NAVS = ("pose", "scene", "")
LADDER_METRICS = (("v_task", "v_task"), ("gc", "GC"), ("v_task_plw", "PLW"))


def ladder_rows(env: str) -> list[tuple[tuple[str, ...], str]]:
    """(oracles, navigator) of each row: for each navigator, all oracles first, none last."""
    navs = LADDER_NAVS if has_navigator(env) else ("",)
    combos = [
        c for size in range(len(ORACLES), -1, -1) for c in itertools.combinations(ORACLES, size)
    ]
    return [(combo, nav) for nav in navs for combo in combos]


def row_label(oracles: Sequence[str], nav: str) -> str:
    """ "oracles plan+manipulation, nav pose" style names."""
    return f"oracles {'+'.join(oracles) or 'none'}, nav {nav or 'none'}"


def ladder_evaluations(env: str, seeds: Sequence[int]) -> list[EvalSpec]:
    """Online task evaluations of every method, row and split, per seed."""
    return [
        EvalSpec(RunSpec(method, seg, ann, seed), split, "tasks", nav, oracles)
        for seed in seeds
        for method, seg, ann in LADDER_METHODS
        for oracles, nav in ladder_rows(env)
        for split in task_splits(env)
    ]


def write_ladder(setup: Setup, folder: Path, log: Log) -> list[Path]:
    """ladder.csv / .md / .png."""
    results = Results(setup)
    splits = task_splits(setup.env)
    methods = [m for m in LADDER_METHODS if setup.methods is None or m[0] in setup.methods]
    csv_rows, md_rows, labels = [], [], []
    series: dict[str, list[tuple[float, float]]] = {}
    for method, seg, ann in methods:
        for oracles, nav in ladder_rows(setup.env):
            label = row_label(oracles, nav)
            label = f"{setting_label(method, seg, ann)}: {label}" if len(methods) > 1 else label
            cells = [setting_label(method, seg, ann), "+".join(oracles) or "none", nav or "none"]
            for split in splits:
                for key, name in LADDER_METRICS:
                    summary = results.summary((method, seg, ann), split, "tasks", key, nav, oracles)
                    csv_rows.append([method, seg, ann, "+".join(oracles), nav, split, name,
                                     *stat_cells(summary, setup.seed_list)])  # fmt: skip
                    cells.append(summary.text())
                    if key == "v_task":
                        series.setdefault(split, []).append((summary.mean, summary.std))
            md_rows.append(cells)
            labels.append(label)
    header = ["method", "seg", "ann", "oracles", "nav", "split", "metric", "mean", "std", "n"]
    csv_path = write_csv(folder / "ladder.csv", header + seed_header(setup.seed_list), csv_rows)
    columns = [f"{split} {name}" for split in splits for _, name in LADDER_METRICS]
    md = [
        f"# Oracle ladder: v_task, GC and PLW % -- {setup.env}, preset {setup.preset}",
        "",
        "Each row replaces the named parts by ground truth: plan (the plan texts), boundaries",
        "(a subtask ends when its ALFRED check holds), manipulation (the expert's actions in",
        "non-navigation subtasks); nav: the navigator of the navigation subtasks. The rows with",
        "plan + manipulation and a navigator are that navigator's ceiling (`slhsp sim ceiling`).",
        "",
        *markdown_table(["model", "oracles", "nav", *columns], md_rows),
        *footer_lines(setup),
    ]
    md_path = write_markdown(folder / "ladder.md", md)
    png = lying_bars(
        labels, series, folder / "ladder.png", f"Oracle ladder: v_task ({setup.env})", "v_task (%)"
    )
    return [csv_path, md_path, png]
