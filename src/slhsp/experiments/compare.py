"""Every registered method side by side at one annotation setting (``slhsp experiment compare``).

The paper's tables name their methods; this one takes every method the registry knows (the
built-in ones and any plugin's, ``--methods`` picks), each at 10 % seg and 10 % ann, and gives
offline ``v_exact`` (plan texts), online ``v_subtask`` and ``v_task`` with PLW on the
environment's main split, over seeds, for the parts each method offers. Writes
``compare.csv``, ``compare.md`` and ``compare.png``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from slhsp.experiments.output import markdown_table, write_csv, write_markdown
from slhsp.experiments.registry import EvalSpec, RunSpec, main_split, setting_label
from slhsp.experiments.results import Results
from slhsp.experiments.setup import Setup
from slhsp.experiments.tables import footer_lines, seed_header, stat_cells
from slhsp.log import Log
from slhsp.methods import find_method
from slhsp.registry import method_names
from slhsp.viz.charts import grouped_bars

PERCENT = 10.0
COLUMNS = (
    ("offline", "v_exact", "v_exact"),
    ("subtasks", "v_subtask", "v_subtask"),
    ("tasks", "v_task", "v_task"),
    ("tasks", "v_task_plw", "PLW"),
)


def _parts(method: str) -> list[str]:
    offered = find_method(method).training_stages
    return [part for part in dict.fromkeys(p for p, _, _ in COLUMNS) if part in offered]


def compare_evaluations(env: str, seeds: Sequence[int]) -> list[EvalSpec]:
    """Each method's offline, subtask and task evaluations on the main split, every seed."""
    split = main_split(env)
    return [
        EvalSpec(RunSpec(method, PERCENT, PERCENT, seed), split, part)
        for seed in seeds
        for method in method_names()
        for part in _parts(method)
    ]


def write_compare(setup: Setup, folder: Path, log: Log) -> list[Path]:
    """compare.csv / .md / .png."""
    results = Results(setup)
    split = main_split(setup.env)
    methods = [m for m in method_names() if setup.methods is None or m in setup.methods]
    csv_rows, md_rows = [], []
    series: dict[str, list[tuple[float, float]]] = {}
    for method in methods:
        label = setting_label(method, PERCENT, PERCENT)
        cells = [label]
        offered = _parts(method)
        for part, key, name in COLUMNS:
            if part not in offered:
                cells.append("n/a")
                series.setdefault(label, []).append((float("nan"), 0.0))
                continue
            summary = results.summary((method, PERCENT, PERCENT), split, part, key)
            csv_rows.append([method, split, name, *stat_cells(summary, setup.seed_list)])
            cells.append(summary.text())
            series.setdefault(label, []).append((summary.mean, summary.std))
        md_rows.append(cells)
    header = ["method", "split", "metric", "mean", "std", "n"]
    csv_path = write_csv(folder / "compare.csv", header + seed_header(setup.seed_list), csv_rows)
    md = [
        f"# Methods compared at {PERCENT:g} % annotation -- {setup.env} {split}, "
        f"preset {setup.preset}",
        "",
        *markdown_table(["model", *(name for _, _, name in COLUMNS)], md_rows),
        *footer_lines(setup),
    ]
    md_path = write_markdown(folder / "compare.md", md)
    png = grouped_bars(
        [name for _, _, name in COLUMNS], series, folder / "compare.png",
        f"Methods at {PERCENT:g} % annotation ({setup.env} {split})", "%",
    )  # fmt: skip
    return [csv_path, md_path, png]
