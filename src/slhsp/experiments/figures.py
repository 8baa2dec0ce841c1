"""The paper's Figures 4, 5 and 6: the evaluations each needs and the files each writes.

- Figure 4: offline ``v_exact`` against the annotation fraction (seg = ann = 1, 5, 10, 20,
  40, 100 %) for SLHSP and the pseudo-label baseline, seq2seq and seq2seq2seq at 100 % as
  dashed lines; error bars are the standard deviation over seeds.
- Figure 5: t-SNE of skill-prior and skill-posterior samples per subtask type, from the SLHSP
  10 % run of the first seed (:mod:`slhsp.viz.tsne`).
- Figure 6: the SLHSP 10 % agent's own episodes, one success and one failure of its online
  evaluation (the first of each in episode order), drawn as maps (:mod:`slhsp.viz.trajectory`).
  They are run again, alone, with the agent's actions recorded; the result file says when the
  re-run's outcome differs from the evaluation's.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from slhsp.experiments import paper
from slhsp.experiments.jobs import read_section, result_path
from slhsp.experiments.output import markdown_table, write_csv, write_markdown
from slhsp.experiments.registry import EvalSpec, RunSpec, display_name, main_split
from slhsp.experiments.results import Results
from slhsp.experiments.setup import Setup
from slhsp.experiments.tables import footer_lines, seed_header, stat_cells
from slhsp.log import Log

FIG4_FRACTIONS: tuple[float, ...] = (1, 5, 10, 20, 40, 100)
FIG4_CURVES = ("slhsp", "pseudo_label")
FIG4_LINES = ("seq2seq", "seq2seq2seq")


# ---- Figure 4 ---------------------------------------------------------------------------------


def fig4_evaluations(env: str, seeds: Sequence[int]) -> list[EvalSpec]:
    """Offline evaluations: SLHSP and pseudo-label at each fraction, the flat baselines at 100.

    In the order they are run: the 10 % setting for every seed, then 100 % for every seed (the
    settings the paper's findings compare), then the flat baselines and the other fractions, so
    a sweep stopped early has the former, with a spread over seeds.
    """
    split = main_split(env)
    first = [x for x in FIG4_FRACTIONS if x in (10, 100)]
    rest = [x for x in FIG4_FRACTIONS if x not in first]

    def curves(fractions: Sequence[float]) -> list[EvalSpec]:
        return [
            EvalSpec(RunSpec(method, x, x, seed), split, "offline")
            for x in fractions
            for seed in seeds
            for method in FIG4_CURVES
        ]

    lines = [
        EvalSpec(RunSpec(method, 100, 100, seed), split, "offline")
        for seed in seeds
        for method in FIG4_LINES
    ]
    return curves(first) + lines + curves(rest)


def write_fig4(setup: Setup, folder: Path, log: Log) -> list[Path]:
    """fig4.csv / .md / .png."""
    from slhsp.viz.charts import fraction_curves

    results = Results(setup)
    split = main_split(setup.env)
    alfred = paper.reports(setup.env)
    csv_rows, md_rows, human_rows = [], [], []
    series: dict[str, list[tuple[float, float]]] = {}
    references: dict[str, list[float | None]] = {}
    for method in FIG4_CURVES:
        label = display_name(method)
        cells, human_cells = [label], [label]
        for x in FIG4_FRACTIONS:
            summary = results.summary((method, x, x), split, "offline", "v_exact")
            human = results.summary((method, x, x), split, "offline", "human/v_exact")
            reference = paper.fig4_reference(method, x) if alfred else None
            csv_rows.append([method, x, *stat_cells(summary, setup.seed_list),
                             "" if reference is None else reference,
                             *stat_cells(human, [])])  # fmt: skip
            cells.append(summary.text() + (f" [{reference:g}]" if reference is not None else ""))
            human_cells.append(human.text())
            series.setdefault(label, []).append((summary.mean, summary.std))
            series.setdefault(f"{label}, human instructions", []).append((human.mean, human.std))
            references.setdefault(label, []).append(reference)
        md_rows.append(cells)
        human_rows.append(human_cells)
    lines: dict[str, tuple[float, float]] = {}
    for method in FIG4_LINES:
        summary = results.summary((method, 100, 100), split, "offline", "v_exact")
        human = results.summary((method, 100, 100), split, "offline", "human/v_exact")
        csv_rows.append([method, 100, *stat_cells(summary, setup.seed_list), "",
                         *stat_cells(human, [])])  # fmt: skip
        md_rows.append([f"{method} (100 %, dashed)", *([""] * (len(FIG4_FRACTIONS) - 1)),
                        summary.text()])  # fmt: skip
        human_rows.append([f"{method} (100 %)", *([""] * (len(FIG4_FRACTIONS) - 1)),
                           human.text()])  # fmt: skip
        lines[method] = (summary.mean, summary.std)
    header = ["method", "fraction", "mean", "std", "n", *seed_header(setup.seed_list), "paper",
              "human_mean", "human_std", "human_n"]  # fmt: skip
    csv_path = write_csv(folder / "fig4.csv", header, csv_rows)
    columns = ["model", *(f"{x:g} %" for x in FIG4_FRACTIONS)]
    md = [
        f"# Figure 4: offline v_exact % against annotation (seg = ann) on {split} -- "
        f"{setup.env}, preset {setup.preset}",
        "",
        *markdown_table(columns, md_rows),
        "",
        "The same runs with the human instructions in place of the plan texts (GotoLocation's "
        "human instruction describes the route, its plan text is the template):",
        "",
        *markdown_table(columns, human_rows),
        *footer_lines(
            setup, ["[paper] where its text gives the number (Table 4)."] if alfred else []
        ),
    ]
    md_path = write_markdown(folder / "fig4.md", md)
    png = fraction_curves(
        FIG4_FRACTIONS, series, lines, folder / "fig4.png",
        f"Figure 4: offline v_exact on {split} ({setup.env}, {setup.seeds} seed(s))",
        "v_exact (%)", references if alfred else None,
    )  # fmt: skip
    return [csv_path, md_path, png]


# ---- Figure 5 ---------------------------------------------------------------------------------


def fig5_evaluations(env: str, seeds: Sequence[int]) -> list[EvalSpec]:
    """Skill samples of the first seed's SLHSP 10 % run on the main split."""
    return [EvalSpec(RunSpec("slhsp", 10, 10, seeds[0]), main_split(env), "tsne")]


def write_tsne_files(section: dict, folder: Path, stem: str, title: str) -> list[Path]:
    """<stem>.csv (the embedded points), <stem>.md (agreement per type), <stem>.png."""
    from slhsp.viz.tsne import plot_tsne

    points = section["points"]
    csv_path = write_csv(
        folder / f"{stem}.csv",
        ["kind", "source", "episode_id", "subtask", "x", "y"],
        [[p["kind"], p["source"], p["episode_id"], p["subtask"], p["x"], p["y"]] for p in points],
    )
    agreement = section["nearest_posterior_agreement"]
    rows = [
        [kind, section["per_kind"], f"{100 * agreement[kind]:.0f}"] for kind in section["kinds"]
    ]
    md = [
        f"# {title}",
        "",
        f"t-SNE (scikit-learn, perplexity {section['perplexity']:g}) of one skill-prior sample "
        "(from the subtask's plan text) and one skill-posterior sample (from its ground-truth "
        f"segment) for {section['per_kind']} subtasks of each type.",
        "",
        *markdown_table(["type", "subtasks", "nearest posterior of the same type (%)"], rows),
        "",
        f"Chance: {100 * section['chance']:.0f} % (the nearest posterior sample in z space, "
        "before t-SNE, to each prior sample).",
    ]
    md_path = write_markdown(folder / f"{stem}.md", md)
    return [csv_path, md_path, plot_tsne(section, folder / f"{stem}.png", title)]


def write_fig5(setup: Setup, folder: Path, log: Log) -> list[Path]:
    """fig5.csv / .md / .png (nothing when the samples are not computed yet)."""
    (evaluation,) = fig5_evaluations(setup.env, setup.seed_list)
    section = Results(setup).metrics(evaluation)
    if section is None:
        log(f"fig5: {evaluation.name} not done; no figure written")
        return []
    title = f"Figure 5: {evaluation.run.name} on {evaluation.split} ({setup.env})"
    return write_tsne_files(section, folder, "fig5", title)


# ---- Figure 6 ---------------------------------------------------------------------------------


def fig6_evaluations(env: str, seeds: Sequence[int]) -> list[EvalSpec]:
    """The online task evaluation of the first seed's SLHSP 10 % run on the main split."""
    return [EvalSpec(RunSpec("slhsp", 10, 10, seeds[0]), main_split(env), "tasks")]


def pick_episodes(rows: Sequence[dict]) -> dict[str, str]:
    """The first successful and the first failed task episode: {"success": id, "failure": id}."""
    chosen: dict[str, str] = {}
    for row in rows:
        if row.get("section") != "tasks":
            continue
        chosen.setdefault("success" if row["success"] else "failure", row["episode_id"])
    return chosen


def write_fig6(setup: Setup, folder: Path, log: Log) -> list[Path]:
    """fig6.csv / .md and fig6-success.png / fig6-failure.png."""
    from slhsp.evaluation.report import read_jsonl
    from slhsp.experiments.jobs import split_episodes
    from slhsp.viz.trajectory import render_trace, trace_tasks

    (evaluation,) = fig6_evaluations(setup.env, setup.seed_list)
    run_dir = setup.run_dir(evaluation.run)
    if Results(setup).metrics(evaluation) is None:
        log(f"fig6: {evaluation.name} not done; no figure written")
        return []
    path = result_path(run_dir, evaluation)
    chosen = pick_episodes(read_jsonl(path.with_suffix(".jsonl")))
    by_id = {e.episode_id: e for e in split_episodes(setup, evaluation)}
    names = [name for name in ("success", "failure") if name in chosen]
    log(f"fig6: tracing {', '.join(f'{n} {chosen[n]}' for n in names)}")
    traces = trace_tasks(run_dir, [by_id[chosen[n]] for n in names], setup.env, setup.alfred_root)
    files: list[Path] = []
    csv_rows, md = (
        [],
        [f"# Figure 6: {evaluation.run.name} on {evaluation.split} ({setup.env})", ""],
    )
    section = read_section(path, "tasks") or {}
    count = section.get("count", "?")
    for name, trace in zip(names, traces, strict=True):
        png = render_trace(trace, folder / f"fig6-{name}.png", setup.alfred_root)
        files.append(png)
        agrees = trace.success == (name == "success")
        plan = " | ".join(trace.instructions)
        csv_rows.append([name, trace.episode.episode_id, trace.success, trace.steps,
                         len(trace.episode), trace.end_reason, plan])  # fmt: skip
        md += [
            f"## {name}: {trace.episode.episode_id}",
            "",
            f"![{name}](fig6-{name}.png)",
            "",
            f"goal: {trace.episode.goal}; re-run: {'success' if trace.success else 'failure'} "
            f"({trace.end_reason}) in {trace.steps} steps, expert {len(trace.episode)}"
            + ("" if agrees else " (differs from the evaluation's outcome)"),
            "",
            *(f"{j + 1}. {text}" for j, text in enumerate(trace.instructions)),
            "",
        ]
    missing = [n for n in ("success", "failure") if n not in chosen]
    if missing:
        md.append(f"No {' or '.join(missing)} among the {count} evaluated episodes.")
    header = ["case", "episode_id", "success", "steps", "expert_steps", "end_reason", "plan"]
    files.insert(0, write_csv(folder / "fig6.csv", header, csv_rows))
    files.insert(1, write_markdown(folder / "fig6.md", md))
    return files
