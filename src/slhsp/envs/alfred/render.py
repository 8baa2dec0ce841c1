"""Top-down picture of a trial (the paper's Figure 6): floor, objects and the agent's path.

Reachable cells are drawn as a light floor (cells the layout file lacks but an expert visited are
a shade darker); static objects as labelled squares; the task's objects as labelled dots. The
agent's path is coloured by subtask: thick lines for navigation subtasks, thin ones otherwise;
each interaction is a circle with a line to the object acted on, and the 60-degree view cone is
drawn at every step (faintly) and at interactions (stronger). The legend lists the subtasks with
their instructions. Drawn with matplotlib's Agg canvas (no display needed).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from slhsp.data.episode import Subtask
from slhsp.envs.alfred.actions import execute
from slhsp.envs.alfred.episodes import align_subtasks
from slhsp.envs.alfred.geometry import FACING, GRID
from slhsp.envs.alfred.objects import CLASSES, IS_MOVABLE, human_name
from slhsp.envs.alfred.replay import expert_actions
from slhsp.envs.alfred.scene import Scene
from slhsp.envs.alfred.state import initial_state
from slhsp.envs.alfred.trial import Trial

VIEW_CONE_LENGTH = 0.6
INTERACTION_CONE_LENGTH = 1.0


def _task_classes(trial: Trial) -> set[int]:
    names: set[str] = set()
    if trial.pddl is not None:
        for name in (trial.pddl.object_target, trial.pddl.parent_target,
                     trial.pddl.toggle_target, trial.pddl.mrecep_target):  # fmt: skip
            if name:
                names.add(name)
    names.update(s.target for s in trial.subgoals)
    return {CLASSES.index(n) for n in names if n in CLASSES}


def render_trial(
    scene: Scene,
    trial: Trial,
    out: str | Path,
    annotation: int = 0,
    actions: Sequence[tuple[int, int]] | None = None,
    title: str | None = None,
    subtasks: Sequence[Subtask] | None = None,
) -> Path:
    """Draw ``trial`` (its expert, or ``actions`` as (action, class) pairs) to the PNG ``out``.

    ``subtasks`` colour the steps instead of the annotation's (e.g. an agent's instructions).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle, Wedge

    state = initial_state(scene, trial)
    if actions is None:
        ids, args = expert_actions(trial)
        actions = list(zip(ids.tolist(), args.tolist(), strict=True))
    annotations = trial.annotations
    chosen = annotations[annotation] if annotations else None
    if subtasks is None:
        subtasks = align_subtasks(trial, chosen)[0] if chosen is not None and trial.has_plan else ()
    step_subtask = np.zeros(len(actions), dtype=np.int64)
    for j, subtask in enumerate(subtasks):
        step_subtask[subtask.start : min(subtask.end + 1, len(actions))] = j

    poses = [(state.cell, state.rotation)]
    interactions = []
    for t, (action, argument) in enumerate(actions):
        reason = execute(state, int(action), int(argument))
        if argument >= 0 and not reason and state.last_target >= 0:
            target = state.positions[state.last_target].copy()
            interactions.append((t, state.cell, state.rotation, target))
        poses.append((state.cell, state.rotation))

    figure = Figure(figsize=(11, 8), dpi=110)
    FigureCanvasAgg(figure)
    axes = figure.add_axes((0.04, 0.05, 0.58, 0.86))
    colors = [
        "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
        "#7f7f7f", "#bcbd22", "#17becf",
    ]  # fmt: skip

    def color(j: int) -> str:
        return colors[j % len(colors)]

    for index, (gx, gz) in enumerate(scene.cells):
        shade = "#ececec" if index < scene.layout_cells else "#dcdcdc"
        axes.add_patch(Rectangle((gx * GRID - GRID / 2, gz * GRID - GRID / 2), GRID, GRID,
                                 facecolor=shade, edgecolor="white", linewidth=0.4))  # fmt: skip
    for index in range(scene.num_static):
        x, _, z = scene.static_positions[index]
        axes.plot(x, z, "s", color="#555555", markersize=5, zorder=8)
        axes.annotate(human_name(CLASSES[int(scene.static_classes[index])]), (x, z), fontsize=6,
                      color="#333333", xytext=(3, 3), textcoords="offset points",
                      zorder=8)  # fmt: skip
    relevant = _task_classes(trial)
    start_state = initial_state(scene, trial)
    for index in range(scene.num_static, start_state.num_objects):
        if not start_state.active[index] or not IS_MOVABLE[start_state.classes[index]]:
            continue
        x, _, z = start_state.positions[index]
        if int(start_state.classes[index]) in relevant:
            axes.plot(x, z, "o", color="black", markersize=4, zorder=8)
            axes.annotate(human_name(start_state.class_name(index)), (x, z), fontsize=7,
                          weight="bold", xytext=(3, -8), textcoords="offset points",
                          zorder=8)  # fmt: skip
        else:
            axes.plot(x, z, ".", color="#aaaaaa", markersize=3)

    xy = np.array([scene.cells[c] for c, _ in poses], dtype=np.float64) * GRID
    for t in range(len(actions)):
        j = int(step_subtask[t])
        navigation = bool(subtasks) and subtasks[j].kind == "GotoLocation"
        (x0, z0), (x1, z1) = xy[t], xy[t + 1]
        if (x0, z0) != (x1, z1):
            shift = 0.025 * ((j % 5) - 2)  # overlapping subtask paths stay distinguishable
            axes.plot([x0 + shift, x1 + shift], [z0 + shift, z1 + shift], color=color(j),
                      linewidth=3.2 if navigation else 1.5, solid_capstyle="round",
                      zorder=3)  # fmt: skip
        cell, rotation = poses[t + 1]
        yaw = math.degrees(math.atan2(FACING[rotation][1], FACING[rotation][0]))
        axes.add_patch(Wedge((x1, z1), VIEW_CONE_LENGTH, yaw - 30, yaw + 30, facecolor=color(j),
                             alpha=0.05, edgecolor="none", zorder=2))  # fmt: skip
    for t, cell, rotation, target in interactions:
        j = int(step_subtask[t])
        x, z = scene.cells[cell] * GRID
        yaw = math.degrees(math.atan2(FACING[rotation][1], FACING[rotation][0]))
        axes.add_patch(Wedge((x, z), INTERACTION_CONE_LENGTH, yaw - 30, yaw + 30,
                             facecolor="white", alpha=0.55, edgecolor=color(j), linewidth=0.6,
                             zorder=4))  # fmt: skip
        axes.plot(x, z, "o", markersize=11, markerfacecolor="none", markeredgecolor=color(j),
                  markeredgewidth=2, zorder=6)  # fmt: skip
        axes.plot([x, target[0]], [z, target[2]], ":", color=color(j), linewidth=1, zorder=5)
    axes.plot(*xy[0], marker="*", color="black", markersize=14, zorder=7, label="start")
    axes.plot(*xy[-1], marker="X", color="black", markersize=10, zorder=7, label="end")
    axes.set_aspect("equal")
    axes.autoscale_view()
    axes.set_xlabel("x (m)")
    axes.set_ylabel("z (m)")
    axes.tick_params(labelsize=7)
    goal = title or (chosen.task_desc.strip() if chosen is not None else trial.ref.key)
    figure.suptitle(f"{goal}\n{trial.ref.key}  ({trial.floor_plan})", fontsize=9)

    legend = figure.add_axes((0.64, 0.05, 0.35, 0.86))
    legend.axis("off")
    step = min(0.07, 0.97 / max(1, len(subtasks)))
    for j, subtask in enumerate(subtasks):
        text = subtask.instruction or ""
        head = f"{j + 1}. {subtask.template or subtask.kind}"
        y = 0.97 - j * step
        legend.plot([0.0, 0.06], [y, y], color=color(j),
                    linewidth=3.2 if subtask.kind == "GotoLocation" else 1.5)  # fmt: skip
        body = "\n".join(textwrap.wrap(text, 62)[:2])
        legend.text(0.08, y, f"{head}\n{body}" if body else head, fontsize=6.5, va="top")
    legend.set_xlim(0, 1)
    legend.set_ylim(0, 1)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out)
    return out
