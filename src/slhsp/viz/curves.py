"""Training curves of a run: every trained stage's loss (and one accuracy) in one picture.

Each stage folder of a run holds the trainer's ``log.csv`` (a row every ``log_every`` steps)
and ``history.csv`` (a row per epoch). One panel per stage, in pipeline order: the logged
loss against the optimisation step (line), the epoch means (dots), and on a second axis the
first logged accuracy-like figure (``exact_accuracy``, ``accuracy``, ``token_accuracy``, ...).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from slhsp.viz.files import save_figure

STAGE_ORDER = ("separator", "skills", "prior", "labeler", "policy", "describer")
ACCURACY_COLUMNS = ("exact_accuracy", "action_accuracy", "token_accuracy", "accuracy")


def read_rows(path: Path) -> list[dict[str, float]]:
    """The numeric columns of a CSV log (empty when the file is missing)."""
    if not path.is_file():
        return []
    rows = []
    try:
        with path.open(newline="", encoding="utf-8") as stream:
            for row in csv.DictReader(stream):
                parsed = {}
                for key, value in row.items():
                    try:
                        parsed[key] = float(value)
                    except (TypeError, ValueError):
                        continue
                rows.append(parsed)
    except (UnicodeDecodeError, csv.Error) as error:
        raise ValueError(
            f"{path}: not a readable training log ({error}); delete it, or retrain the stage"
        ) from None
    return rows


def logged_stages(run_dir: Path) -> list[str]:
    """The stages of a run that have a ``log.csv``, in pipeline order."""
    found = {p.parent.name for p in Path(run_dir).glob("*/log.csv")}
    return [s for s in STAGE_ORDER if s in found] + sorted(found - set(STAGE_ORDER))


def plot_curves(run_dir: str | Path, out: str | Path) -> Path:
    """Write the training curves of every logged stage of ``run_dir`` to the PNG ``out``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    run_dir = Path(run_dir)
    stages = logged_stages(run_dir)
    if not stages:
        raise FileNotFoundError(f"{run_dir}: no stage has a log.csv (nothing trained yet?)")
    columns = min(3, len(stages))
    rows = math.ceil(len(stages) / columns)
    figure = Figure(figsize=(4.6 * columns, 3.2 * rows + 0.5), dpi=100)
    FigureCanvasAgg(figure)
    grid = figure.subplots(rows, columns, squeeze=False)
    for index, axes in enumerate(grid.flat):
        if index >= len(stages):
            axes.axis("off")
            continue
        stage = stages[index]
        log = read_rows(run_dir / stage / "log.csv")
        history = read_rows(run_dir / stage / "history.csv")
        steps = [r["step"] for r in log if "loss" in r]
        axes.plot(steps, [r["loss"] for r in log if "loss" in r], color="#1f77b4", lw=1.2)
        epochs = [r for r in history if "train_loss" in r and "step" in r]
        axes.plot([r["step"] for r in epochs], [r["train_loss"] for r in epochs], "o",
                  color="#1f77b4", ms=3.5, label="epoch mean")  # fmt: skip
        axes.set_xlabel("step", fontsize=8)
        axes.set_ylabel("loss", fontsize=8, color="#1f77b4")
        axes.tick_params(labelsize=7)
        accuracy = next((c for c in ACCURACY_COLUMNS if log and c in log[0]), None)
        if accuracy is not None:
            twin = axes.twinx()
            twin.plot([r["step"] for r in log], [r.get(accuracy, math.nan) for r in log],
                      color="#ff7f0e", lw=1.0)  # fmt: skip
            twin.set_ylabel(accuracy, fontsize=8, color="#ff7f0e")
            twin.tick_params(labelsize=7)
        seconds = sum(r.get("time_s", 0.0) for r in history)
        axes.set_title(f"{stage} ({len(history)} epochs, {seconds:.0f} s)", fontsize=9)
    figure.suptitle(f"training curves: {run_dir.name}", fontsize=10)
    figure.tight_layout(rect=(0, 0, 1, 0.95))
    return save_figure(figure, out)
