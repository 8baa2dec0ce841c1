"""Charts of experiment figures: grouped bars (tables; lying bars for long row names, as the
oracle ladder's) and curves against annotation (Figure 4).

Both take means and standard deviations over seeds and draw the deviations as error bars; a
paper reference, where given, is drawn as a black tick (bars) or a hollow marker (curves).
Values are percentages; ``nan`` marks a missing figure (nothing is drawn for it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from slhsp.viz.files import save_figure

Stat = tuple[float, float]  # (mean, std)
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf")


def grouped_bars(
    groups: Sequence[str],
    series: Mapping[str, Sequence[Stat]],
    out: Path,
    title: str,
    ylabel: str,
    references: Mapping[str, Sequence[float | None]] | None = None,
) -> Path:
    """Bars of each series (mean, error bar = std) for every group, paper values as ticks."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    width = 0.8 / max(1, len(series))
    figure = Figure(figsize=(max(6.0, 1.1 * len(groups) * max(1, len(series)) * 0.5 + 3), 4.2),
                    dpi=110)  # fmt: skip
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    x = np.arange(len(groups), dtype=np.float64)
    for k, (label, stats) in enumerate(series.items()):
        offset = x - 0.4 + width * (k + 0.5)
        means = np.array([m for m, _ in stats], dtype=np.float64)
        stds = np.array([0.0 if math.isnan(s) else s for _, s in stats], dtype=np.float64)
        color = PALETTE[k % len(PALETTE)]
        axes.bar(offset, np.nan_to_num(means), width * 0.92, yerr=stds, color=color,
                 label=label, capsize=2.5, error_kw={"lw": 0.8})  # fmt: skip
        for position, value in zip(offset, (references or {}).get(label, ()), strict=False):
            if value is not None:
                axes.plot([position - width * 0.45, position + width * 0.45], [value, value],
                          color="black", lw=1.6)  # fmt: skip
    axes.set_xticks(x)
    axes.set_xticklabels(groups, fontsize=8, rotation=15 if len(groups) > 4 else 0)
    axes.set_ylabel(ylabel, fontsize=9)
    axes.set_title(title + ("\n(black ticks: paper, measured on images)" if references else ""),
                   fontsize=9)  # fmt: skip
    axes.legend(fontsize=7, ncols=min(3, len(series)))
    axes.grid(axis="y", alpha=0.3)
    figure.tight_layout()
    return save_figure(figure, out)


def lying_bars(
    rows: Sequence[str],
    series: Mapping[str, Sequence[Stat]],
    out: Path,
    title: str,
    xlabel: str,
) -> Path:
    """Horizontal bars of each series (mean, error bar = std) for every row, first row on top."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    height = 0.8 / max(1, len(series))
    figure = Figure(figsize=(9.0, 1.2 + 0.22 * len(rows) * max(1, len(series))), dpi=110)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    y = np.arange(len(rows), dtype=np.float64)[::-1]
    for k, (label, stats) in enumerate(series.items()):
        offset = y + 0.4 - height * (k + 0.5)
        means = np.array([m for m, _ in stats], dtype=np.float64)
        stds = np.array([0.0 if math.isnan(s) else s for _, s in stats], dtype=np.float64)
        axes.barh(offset, np.nan_to_num(means), height * 0.92, xerr=stds,
                  color=PALETTE[k % len(PALETTE)], label=label, capsize=2.0,
                  error_kw={"lw": 0.8})  # fmt: skip
    axes.set_yticks(y)
    axes.set_yticklabels(rows, fontsize=7)
    axes.set_xlabel(xlabel, fontsize=9)
    axes.set_title(title, fontsize=9)
    axes.legend(fontsize=7, loc="lower right")
    axes.grid(axis="x", alpha=0.3)
    figure.tight_layout()
    return save_figure(figure, out)


def fraction_curves(
    fractions: Sequence[float],
    series: Mapping[str, Sequence[Stat]],
    lines: Mapping[str, Stat],
    out: Path,
    title: str,
    ylabel: str,
    references: Mapping[str, Sequence[float | None]] | None = None,
) -> Path:
    """Curves against the annotation fraction (log x axis, error bars = std) and dashed lines."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 4.4), dpi=110)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    x = np.asarray(fractions, dtype=np.float64)
    for k, (label, stats) in enumerate(series.items()):
        color = PALETTE[k % len(PALETTE)]
        means = np.array([m for m, _ in stats], dtype=np.float64)
        stds = np.array([0.0 if math.isnan(s) else s for _, s in stats], dtype=np.float64)
        axes.errorbar(x, means, yerr=stds, marker="o", ms=4, color=color, label=label,
                      capsize=3, lw=1.4)  # fmt: skip
        paper = [(f, v) for f, v in zip(x, (references or {}).get(label, ()), strict=False)
                 if v is not None]  # fmt: skip
        if paper:
            axes.plot(*zip(*paper, strict=True), "o", mfc="none", mec=color, ms=8,
                      label=f"{label} (paper)")  # fmt: skip
    for k, (label, (mean, std)) in enumerate(lines.items()):
        if math.isnan(mean):
            continue
        color = PALETTE[(len(series) + k) % len(PALETTE)]
        axes.axhline(mean, ls="--", color=color, lw=1.2, label=f"{label} (100 %)")
        if not math.isnan(std) and std > 0:
            axes.axhspan(mean - std, mean + std, color=color, alpha=0.12)
    axes.set_xscale("log")
    axes.set_xticks(x)
    axes.set_xticklabels([f"{f:g}" for f in fractions])
    axes.set_xlabel("annotated trajectories (%): seg = ann", fontsize=9)
    axes.set_ylabel(ylabel, fontsize=9)
    axes.set_title(title, fontsize=9)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=7)
    figure.tight_layout()
    return save_figure(figure, out)
