"""The experiments ``slhsp experiment NAME`` knows, by name (paper Tables 2-4, Figures 4-6)."""

from __future__ import annotations

from slhsp.experiments import compare, figures, ladder, tables
from slhsp.experiments.sweep import Experiment

EXPERIMENTS: dict[str, Experiment] = {
    experiment.name: experiment
    for experiment in (
        Experiment(
            "table2",
            "online v_task (PLW) of SLHSP, pseudo-label, seq2seq, seq2seq2seq (+nav)",
            tables.table2_evaluations,
            tables.write_table2,
        ),
        Experiment(
            "table3",
            "online v_subtask per subtask type, SLHSP and baselines at 10 % and 100 %",
            tables.table3_evaluations,
            tables.write_table3,
        ),
        Experiment(
            "table4",
            "offline v_exact of SLHSP on the seg/ann grid",
            tables.table4_evaluations,
            tables.write_table4,
        ),
        Experiment(
            "ladder",
            "v_task, GC and PLW with oracles for the plan, boundaries and manipulation (+nav)",
            ladder.ladder_evaluations,
            ladder.write_ladder,
        ),
        Experiment(
            "compare",
            "every registered method (plugins too) at 10 % annotation: v_exact, v_subtask, v_task",
            compare.compare_evaluations,
            compare.write_compare,
        ),
        Experiment(
            "fig4",
            "offline v_exact against annotation fraction, SLHSP vs pseudo-label",
            figures.fig4_evaluations,
            figures.write_fig4,
        ),
        Experiment(
            "fig5",
            "t-SNE of skill-prior and skill-posterior samples per subtask type",
            figures.fig5_evaluations,
            figures.write_fig5,
        ),
        Experiment(
            "fig6",
            "trajectory maps of a success and a failure of the SLHSP agent",
            figures.fig6_evaluations,
            figures.write_fig6,
        ),
    )
}


def experiment_named(name: str) -> Experiment:
    """The experiment called ``name`` (a ValueError listing the names otherwise)."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; experiments: {', '.join(EXPERIMENTS)}")
    return EXPERIMENTS[name]
