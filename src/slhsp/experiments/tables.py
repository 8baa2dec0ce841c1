"""The paper's Tables 2, 3 and 4: the evaluations each needs and the files each writes.

- Table 2: online ``v_task`` (PLW in parentheses) on each validation split for SLHSP and the
  pseudo-label baseline at 10 %, seq2seq and seq2seq2seq at 100 %, and (ALFRED, which has a
  navigator) the "+nav" variants of SLHSP and pseudo-label at 10 %.
- Table 3: online ``v_subtask`` per subtask type on the main split (valid_unseen) and the mean
  over types ("Avg."), for SLHSP and pseudo-label at 10 % and 100 %, seq2seq2seq and seq2seq.
- Table 4: offline ``v_exact`` (plan-text instructions) of SLHSP on the seg/ann grid.

Every table is written as ``<name>.csv`` (each figure, its std and every seed's value, the
paper's number), ``<name>.md`` (ours, the paper's in brackets) and ``<name>.png`` (bars with
standard deviations as error bars).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from slhsp.evaluation.report import ordered_kinds
from slhsp.experiments import paper
from slhsp.experiments.aggregate import Summary, seed_columns
from slhsp.experiments.output import markdown_table, number, write_csv, write_markdown
from slhsp.experiments.registry import (
    EvalSpec,
    RunSpec,
    has_navigator,
    main_split,
    percent_text,
    setting_label,
    task_splits,
)
from slhsp.experiments.results import Results
from slhsp.experiments.setup import Setup
from slhsp.log import Log
from slhsp.viz.charts import grouped_bars

Setting = tuple[str, float, float]
TABLE2_ROWS: tuple[tuple[str, float, float, str], ...] = (
    ("slhsp", 10, 10, ""),
    ("pseudo_label", 10, 10, ""),
    ("seq2seq", 100, 100, ""),
    ("seq2seq2seq", 100, 100, ""),
    ("slhsp", 10, 10, "pose"),
    ("pseudo_label", 10, 10, "pose"),
    ("slhsp", 10, 10, "scene"),
    ("pseudo_label", 10, 10, "scene"),
    # not in the paper's table: the baseline that plans with every annotation, under the same
    # navigators, so that every planner is compared with each navigator
    ("seq2seq2seq", 100, 100, "pose"),
    ("seq2seq2seq", 100, 100, "scene"),
)
TABLE3_ROWS: tuple[Setting, ...] = (
    ("slhsp", 10, 10),
    ("pseudo_label", 10, 10),
    ("seq2seq2seq", 100, 100),
    ("seq2seq", 100, 100),
    ("slhsp", 100, 100),
    ("pseudo_label", 100, 100),
)
TABLE4_GRID: tuple[tuple[float, float], ...] = (
    (10, 1), (10, 5), (10, 10), (100, 10), (10, 100), (100, 100),
)  # fmt: skip


def seed_header(seeds: Sequence[int]) -> list[str]:
    """CSV column names of the per-seed values."""
    return [f"seed_{s}" for s in seeds]


def stat_cells(summary: Summary, seeds: Sequence[int]) -> list[object]:
    """CSV cells of a figure over seeds: mean, std, n and each seed's value."""
    return [number(summary.mean, 2), number(summary.std, 2), summary.n,
            *seed_columns([summary], seeds)[0]]  # fmt: skip


def _stat(summary: Summary) -> tuple[float, float]:
    return (summary.mean, summary.std)


def _bracket(ours: str, reference: float | None) -> str:
    return f"{ours} [{reference:g}]" if reference is not None else ours


def footer_lines(setup: Setup, extra: Sequence[str] = ()) -> list[str]:
    """The lines under a table: seeds, preset, limit and the note on the paper's numbers."""
    seeds = f"{setup.seeds} seed(s) ({', '.join(map(str, setup.seed_list))})"
    limit = f", first {setup.limit} episodes per split" if setup.limit else ""
    lines = ["", f"{seeds}, preset `{setup.preset}`{limit}: mean ± sample std over seeds."]
    if paper.reports(setup.env):
        lines.append(paper.NOTE)
    else:
        lines.append(f"The paper has no {setup.env} results: no paper numbers.")
    return lines + list(extra)


# ---- Table 2 ----------------------------------------------------------------------------------


def table2_rows(env: str) -> list[tuple[str, float, float, str]]:
    """Table 2's rows for ``env`` (the "+nav" rows only where there is a navigator)."""
    return [row for row in TABLE2_ROWS if has_navigator(env) or not row[3]]


def table2_evaluations(env: str, seeds: Sequence[int]) -> list[EvalSpec]:
    """Online task evaluations of every row on every split, per seed."""
    return [
        EvalSpec(RunSpec(method, seg, ann, seed), split, "tasks", nav)
        for seed in seeds
        for method, seg, ann, nav in table2_rows(env)
        for split in task_splits(env)
    ]


def write_table2(setup: Setup, folder: Path, log: Log) -> list[Path]:
    """table2.csv / .md / .png."""
    results = Results(setup)
    splits = task_splits(setup.env)
    csv_rows, md_rows = [], []
    series: dict[str, list[tuple[float, float]]] = {}
    references: dict[str, list[float | None]] = {}
    for method, seg, ann, nav in table2_rows(setup.env):
        label = setting_label(method, seg, ann, nav)
        cells = [label]
        published = paper.TABLE2.get((method, seg, ann, nav), {})
        published = published if paper.reports(setup.env) else {}
        for split in splits:
            task = results.summary((method, seg, ann), split, "tasks", "v_task", nav)
            plw = results.summary((method, seg, ann), split, "tasks", "v_task_plw", nav)
            ref_task, ref_plw = published.get(split, (None, None))
            for name, summary, reference in (("v_task", task, ref_task), ("plw", plw, ref_plw)):
                csv_rows.append(
                    [method, seg, ann, nav, split, name, *stat_cells(summary, setup.seed_list),
                     "" if reference is None else reference]
                )  # fmt: skip
            cell = f"{task.text()} ({plw.text()})"
            if ref_task is not None:
                cell += f" [{ref_task:g} ({number(ref_plw)})]"
            cells.append(cell)
            series.setdefault(split, []).append(_stat(task))
            references.setdefault(split, []).append(ref_task)
        md_rows.append(cells)
    header = ["method", "seg", "ann", "nav", "split", "metric", "mean", "std", "n"]
    csv_path = write_csv(
        folder / "table2.csv", header + seed_header(setup.seed_list) + ["paper"], csv_rows
    )
    md = [
        f"# Table 2: task success v_task % (PLW %) -- {setup.env}, preset {setup.preset}",
        "",
        *markdown_table(["model", *(f"{s} v_task (PLW)" for s in splits)], md_rows),
        *footer_lines(
            setup, ["[paper v_task (PLW)] in brackets."] if paper.reports(setup.env) else []
        ),
    ]
    if paper.reports(setup.env):
        md.append(paper.TABLE2_NAV_NOTE)
    md_path = write_markdown(folder / "table2.md", md)
    labels = [setting_label(m, s, a, n) for m, s, a, n in table2_rows(setup.env)]
    png = grouped_bars(
        labels, series, folder / "table2.png", f"Table 2: v_task ({setup.env})", "v_task (%)",
        references if paper.reports(setup.env) else None,
    )  # fmt: skip
    return [csv_path, md_path, png]


# ---- Table 3 ----------------------------------------------------------------------------------


def table3_evaluations(env: str, seeds: Sequence[int]) -> list[EvalSpec]:
    """Online subtask evaluations of every row on the main split, per seed."""
    return [
        EvalSpec(RunSpec(method, seg, ann, seed), main_split(env), "subtasks")
        for seed in seeds
        for method, seg, ann in TABLE3_ROWS
    ]


def subtask_kinds(setup: Setup, results: Results, settings: Sequence[Setting]) -> list[str]:
    """Table 3's columns: ALFRED's eight kinds, or every kind the results name (BabyAI)."""
    if paper.reports(setup.env):
        return list(paper.TABLE3_KINDS)
    found: set[str] = set()
    for method, seg, ann in settings:
        for seed in setup.seed_list:
            evaluation = EvalSpec(
                RunSpec(method, seg, ann, seed), main_split(setup.env), "subtasks"
            )
            figures = results.metrics(evaluation) or {}
            found.update(k.split("/", 1)[1] for k in figures if k.startswith("kind/"))
    return ordered_kinds(found)


def write_table3(setup: Setup, folder: Path, log: Log) -> list[Path]:
    """table3.csv / .md / .png."""
    results = Results(setup)
    split = main_split(setup.env)
    kinds = subtask_kinds(setup, results, TABLE3_ROWS)
    keys = [*(f"kind/{k}" for k in kinds), "v_subtask_mean_over_kinds"]
    names = [*kinds, "Avg."]
    csv_rows, md_rows = [], []
    series: dict[str, list[tuple[float, float]]] = {}
    references: dict[str, list[float | None]] = {}
    for method, seg, ann in TABLE3_ROWS:
        label = setting_label(method, seg, ann)
        published = paper.TABLE3.get((method, seg, ann, "")) if paper.reports(setup.env) else None
        cells = [label]
        series[label], references[label] = [], []
        for index, (name, key) in enumerate(zip(names, keys, strict=True)):
            summary = results.summary((method, seg, ann), split, "subtasks", key)
            reference = published[index] if published is not None else None
            csv_rows.append(
                [method, seg, ann, name, *stat_cells(summary, setup.seed_list),
                 "" if reference is None else reference]
            )  # fmt: skip
            cells.append(_bracket(summary.text(0), reference))
            series[label].append(_stat(summary))
            references[label].append(reference)
        md_rows.append(cells)
    headers = list(paper.TABLE3_HEADERS) if paper.reports(setup.env) else kinds
    header = ["method", "seg", "ann", "kind", "mean", "std", "n"]
    csv_path = write_csv(
        folder / "table3.csv", header + seed_header(setup.seed_list) + ["paper"], csv_rows
    )
    md = [
        f"# Table 3: subtask success v_subtask % on {split} -- {setup.env}, preset {setup.preset}",
        "",
        *markdown_table(["model", *headers, "Avg."], md_rows),
        *footer_lines(setup, ["Avg. is the mean over subtask types; [paper] in brackets."]),
    ]
    md_path = write_markdown(folder / "table3.md", md)
    png = grouped_bars(
        [*headers, "Avg."], series, folder / "table3.png",
        f"Table 3: v_subtask on {split} ({setup.env})", "v_subtask (%)",
        references if paper.reports(setup.env) else None,
    )  # fmt: skip
    return [csv_path, md_path, png]


# ---- Table 4 ----------------------------------------------------------------------------------


def table4_evaluations(env: str, seeds: Sequence[int]) -> list[EvalSpec]:
    """Offline evaluations of SLHSP on the seg/ann grid, per seed."""
    return [
        EvalSpec(RunSpec("slhsp", seg, ann, seed), main_split(env), "offline")
        for seed in seeds
        for seg, ann in TABLE4_GRID
    ]


def write_table4(setup: Setup, folder: Path, log: Log) -> list[Path]:
    """table4.csv / .md / .png."""
    results = Results(setup)
    split = main_split(setup.env)
    csv_rows, md_rows, stats, references = [], [], [], []
    for seg, ann in TABLE4_GRID:
        summary = results.summary(("slhsp", seg, ann), split, "offline", "v_exact")
        reference = paper.TABLE4.get((seg, ann)) if paper.reports(setup.env) else None
        per_seed = seed_columns([summary], setup.seed_list)[0]
        csv_rows.append([seg, ann, *stat_cells(summary, setup.seed_list),
                         "" if reference is None else reference])  # fmt: skip
        setting = f"{percent_text(seg)} % seg + {percent_text(ann)} % ann"
        md_rows.append([setting, summary.text(), ", ".join(v for v in per_seed if v) or "-",
                        number(reference)])  # fmt: skip
        stats.append(_stat(summary))
        references.append(reference)
    header = ["seg", "ann", "mean", "std", "n", *seed_header(setup.seed_list), "paper"]
    csv_path = write_csv(folder / "table4.csv", header, csv_rows)
    md = [
        f"# Table 4: offline v_exact % of SLHSP on {split} -- {setup.env}, preset {setup.preset}",
        "",
        *markdown_table(["annotation setting", "v_exact (ours)", "per seed", "paper"], md_rows),
        *footer_lines(setup, ["v_exact: teacher-forced exact match with plan-text instructions."]),
    ]
    md_path = write_markdown(folder / "table4.md", md)
    labels = [f"{percent_text(s)}/{percent_text(a)}" for s, a in TABLE4_GRID]
    png = grouped_bars(
        labels, {"SLHSP": stats}, folder / "table4.png",
        f"Table 4: offline v_exact on {split} ({setup.env}), seg % / ann %", "v_exact (%)",
        {"SLHSP": references} if paper.reports(setup.env) else None,
    )  # fmt: skip
    return [csv_path, md_path, png]
