"""A picture of one agent episode on BabyAI: the grid at start and end, its path per instruction."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from slhsp.data.episode import Episode, Subtask
from slhsp.envs.babyai.levels import make_level, quiet

COLORS = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
)  # fmt: skip


def render_episode(
    episode: Episode,
    actions: Sequence[tuple[int, int]],
    spans: Sequence[Subtask],
    title: str,
    out: Path,
    root: str | None = None,
) -> None:
    """Draw an agent episode: the grid at its start and end, one line per instruction."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    tile = 24
    env = make_level(str(episode.info["level"]))
    with quiet():
        env.reset(seed=int(episode.info["seed"]))
        start = env.get_frame(highlight=False, tile_size=tile)
        cells = [tuple(int(v) for v in env.agent_pos)]
        for action, _ in actions:
            env.step(action)
            cells.append(tuple(int(v) for v in env.agent_pos))
        end = env.get_frame(highlight=False, tile_size=tile)
    figure = Figure(figsize=(13, 5.8), dpi=100)
    FigureCanvasAgg(figure)
    axes_start = figure.add_axes((0.01, 0.04, 0.34, 0.82))
    axes_end = figure.add_axes((0.36, 0.04, 0.34, 0.82))
    legend = figure.add_axes((0.71, 0.04, 0.28, 0.82))
    xy = (np.array(cells, dtype=np.float64) + 0.5) * tile
    for axes, frame, name in ((axes_start, start, "start"), (axes_end, end, "end")):
        axes.imshow(frame)
        axes.set_title(name, fontsize=9)
        axes.axis("off")
    for j, span in enumerate(spans):
        color = COLORS[j % len(COLORS)]
        segment = xy[span.start : span.end + 2]
        shift = 2.0 * ((j % 5) - 2)
        axes_start.plot(segment[:, 0] + shift, segment[:, 1] + shift, color=color, lw=2.5,
                        alpha=0.9)  # fmt: skip
    axes_start.plot(*xy[0], marker="*", color="white", markeredgecolor="black", ms=14)
    axes_start.plot(*xy[-1], marker="X", color="white", markeredgecolor="black", ms=10)
    legend.axis("off")
    step = min(0.1, 0.95 / max(1, len(spans)))
    for j, span in enumerate(spans):
        y = 0.97 - j * step
        legend.plot([0.0, 0.08], [y, y], color=COLORS[j % len(COLORS)], lw=3)
        body = "\n".join(textwrap.wrap(span.instruction or "", 44)[:2])
        legend.text(0.1, y, f"{j + 1}. steps {span.start}-{span.end}\n{body}", fontsize=8,
                    va="top")  # fmt: skip
    legend.set_xlim(0, 1)
    legend.set_ylim(0, 1)
    figure.suptitle(title, fontsize=10)
    figure.savefig(out, format="png")
