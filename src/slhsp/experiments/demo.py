"""The one-command demo (``slhsp demo``): the whole method end to end on BabyAI, in minutes.

It generates MiniBossLevel bot demonstrations (``DEMO_DATA``, no download), trains SLHSP with
10 % and with 100 % annotations and the pseudo-label baseline with 10 % (preset ``demo``, sized to
run in well under 15 minutes on 2 CPU cores), and SLHSP at 10 % with the retrieval describer of
``cpu-retrieval`` (the variant ``retrieval``: the low level is the 10 % run's, only the
describer is built anew, in seconds), evaluates each offline (``v_exact``) and online
(``v_task`` with PLW, ``v_subtask``) on the valid split, and writes into the output folder:

- ``demo.md`` / ``demo.csv``: the comparison table (also printed);
- ``demo-exact.png``: offline ``v_exact`` against the annotation fraction (Figure 4 style);
- ``demo-online.png``: every figure of every method as bars;
- ``demo-tsne.png`` (+ .csv, .md): Figure 5 for the SLHSP 10 % run;
- ``curves-<run>.png``: the training curves of each run.

It is an experiment like the others (:mod:`slhsp.experiments.sweep`): data, runs and
evaluations live under the output folder (``data/``, ``runs/``) and are reused when the demo
is run again, so a rerun only rewrites the table and the plots.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from slhsp.envs.babyai.spec import BabyAIData
from slhsp.experiments.figures import write_tsne_files
from slhsp.experiments.output import markdown_table, number, write_csv, write_markdown
from slhsp.experiments.registry import EvalSpec, RunSpec, setting_label
from slhsp.experiments.results import Results
from slhsp.experiments.setup import Setup
from slhsp.experiments.sweep import Experiment
from slhsp.log import Log
from slhsp.machine import cores

DEMO_PRESET = "demo"
DEMO_DATA = BabyAIData(
    level="MiniBossLevel", train_episodes=1000, valid_episodes=100, train_seed=0, valid_seed=1
)
DEMO_ROWS: tuple[tuple[str, float, float, str], ...] = (
    ("slhsp", 10, 10, ""),
    ("slhsp", 100, 100, ""),
    ("pseudo_label", 10, 10, ""),
    ("slhsp", 10, 10, "retrieval"),
)
"""(method, seg %, ann %, variant) of each row, in training order: a variant's run follows the
run whose stages it shares."""
SPLIT = "valid"
COLUMNS = (
    ("offline", "v_exact", "v_exact"),
    ("subtasks", "v_subtask", "v_subtask"),
    ("subtasks", "v_subtask_mean_over_kinds", "v_subtask (mean over types)"),
    ("tasks", "v_task", "v_task"),
    ("tasks", "v_task_plw", "PLW"),
)


def demo_setup(out: Path, workers: int | None = None, progress: bool = True) -> Setup:
    """The demo's setup: BabyAI, the demo preset and data, one seed, everything under ``out``."""
    return Setup(
        env="babyai",
        preset=DEMO_PRESET,
        seeds=1,
        out=out,
        workers=workers or cores(),
        data_dir=out / "data",
        data_settings=DEMO_DATA.settings(),
        progress=progress,
        root_dir=out,
    )


def demo_evaluations(env: str, seeds: Sequence[int]) -> list[EvalSpec]:
    """Offline, subtask and task evaluations of each demo run, and the t-SNE samples."""
    evaluations = [
        EvalSpec(RunSpec(method, seg, ann, seed, variant), SPLIT, part)
        for seed in seeds
        for method, seg, ann, variant in DEMO_ROWS
        for part in ("offline", "subtasks", "tasks")
    ]
    return [*evaluations, EvalSpec(RunSpec("slhsp", 10, 10, seeds[0]), SPLIT, "tsne")]


def demo_table(setup: Setup) -> tuple[list[str], list[list[str]]]:
    """The comparison table: one row per demo run, the figures of ``COLUMNS`` (in %)."""
    results = Results(setup)
    rows = []
    for method, seg, ann, variant in DEMO_ROWS:
        run = RunSpec(method, seg, ann, setup.seed_list[0], variant)
        cells = [setting_label(method, seg, ann, variant=variant)]
        for part, key, _ in COLUMNS:
            cells.append(number(results.value(EvalSpec(run, SPLIT, part), key)))
        rows.append(cells)
    return ["model", *(title for _, _, title in COLUMNS)], rows


def write_demo(setup: Setup, folder: Path, log: Log) -> list[Path]:
    """The demo's table and plots (see the module docstring)."""
    from slhsp.viz.charts import fraction_curves, grouped_bars
    from slhsp.viz.curves import plot_curves

    header, rows = demo_table(setup)
    files = [write_csv(folder / "demo.csv", header, rows)]
    data = DEMO_DATA
    lines = [
        f"# slhsp demo: BabyAI {data.level}, {data.train_episodes} train / "
        f"{data.valid_episodes} valid demonstrations, preset `{setup.preset}`, seed 0",
        "",
        *markdown_table(header, rows),
        "",
        "All figures in % on the valid split: v_exact offline (teacher-forced, plan texts), "
        "v_subtask online after the expert prefix, v_task online from the goal alone "
        "(PLW: path-length weighted).",
    ]
    files.append(write_markdown(folder / "demo.md", lines))
    results = Results(setup)
    seed = setup.seed_list[0]

    def stat(method: str, x: float, part: str, key: str) -> tuple[float, float]:
        return _value(results, RunSpec(method, x, x, seed), part, key)

    fractions = sorted({ann for _, _, ann, variant in DEMO_ROWS if not variant})
    curves = {
        name: [stat(method, x, "offline", "v_exact") for x in fractions]
        for method, name in (("slhsp", "SLHSP"), ("pseudo_label", "pseudo-label"))
    }
    files.append(
        fraction_curves(fractions, curves, {}, folder / "demo-exact.png",
                        "demo: offline v_exact against annotation (BabyAI, seed 0)", "v_exact (%)")
    )  # fmt: skip
    series = {
        setting_label(m, s, a, variant=v): [
            _value(results, RunSpec(m, s, a, seed, v), part, key) for part, key, _ in COLUMNS
        ]
        for m, s, a, v in DEMO_ROWS
    }
    files.append(
        grouped_bars([title for _, _, title in COLUMNS], series, folder / "demo-online.png",
                     "demo: offline and online figures (BabyAI valid, seed 0)", "%")
    )  # fmt: skip
    tsne = results.metrics(EvalSpec(RunSpec("slhsp", 10, 10, seed), SPLIT, "tsne"))
    if tsne is not None:
        title = f"demo: skills of SLHSP (10 %) on BabyAI {SPLIT}"
        files += write_tsne_files(tsne, folder, "demo-tsne", title)
    for method, seg, ann, variant in DEMO_ROWS:
        run_dir = setup.run_dir(RunSpec(method, seg, ann, seed, variant))
        if any(run_dir.glob("*/log.csv")):
            files.append(plot_curves(run_dir, folder / f"curves-{run_dir.name}.png"))
    return files


def _value(results: Results, run: RunSpec, part: str, key: str) -> tuple[float, float]:
    """One figure of one demo run as (value, spread 0); NaN where it is missing."""
    value = results.value(EvalSpec(run, SPLIT, part), key)
    return (float("nan") if value is None else value, 0.0)


DEMO = Experiment(
    "demo",
    "BabyAI end to end: SLHSP 10 % and 100 %, pseudo-label 10 %, SLHSP 10 % with the retrieval "
    "describer, offline and online",
    demo_evaluations,
    write_demo,
)
