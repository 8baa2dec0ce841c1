"""Figure 6: pictures of the agent's own episodes, its path coloured by its instructions.

:func:`trace_tasks` runs the full agent of a run on some episodes (the online evaluation's
lockstep loop, :func:`slhsp.evaluation.online.run_tasks`) through :class:`TracingPolicy`,
which records every executed action with the index of the instruction it was taken under.
The picture then shows the agent's path, one colour per predicted instruction:

- ALFRED: the top-down map of :func:`slhsp.envs.alfred.render.render_trial` (thick lines for
  navigation instructions, circles at interactions, view cones), the legend listing the
  predicted instructions;
- BabyAI: the full grid at the start and at the end of the episode, the agent's cells joined
  by a line per instruction, the instructions in the legend.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slhsp.data.episode import Episode, Subtask
from slhsp.viz.files import png_target

NAVIGATION_PREFIX = "go to"


@dataclass
class Trace:
    """One agent episode: the actions it executed and the instructions it followed."""

    episode: Episode
    actions: list[tuple[int, int]] = field(default_factory=list)
    instruction_of_step: list[int] = field(default_factory=list)
    instructions: list[str] = field(default_factory=list)
    success: bool = False
    steps: int = 0
    end_reason: str = ""

    def subtasks(self) -> list[Subtask]:
        """The agent's subtasks: consecutive steps under one instruction."""
        spans: list[Subtask] = []
        for t, j in enumerate(self.instruction_of_step):
            text = self.instructions[j] if 0 <= j < len(self.instructions) else ""
            if spans and self.instruction_of_step[spans[-1].start] == j:
                spans[-1] = Subtask(spans[-1].start, t, spans[-1].kind, text)
            else:
                kind = "GotoLocation" if text.lower().startswith(NAVIGATION_PREFIX) else "Act"
                spans.append(Subtask(t, t, kind, text))
        return spans


class TracingPolicy:
    """A Policy that records what the wrapped policy executes (everything else is passed on)."""

    def __init__(self, policy: Any, count: int) -> None:
        self.policy = policy
        self.actions: list[list[tuple[int, int]]] = [[] for _ in range(count)]
        self.instruction_of_step: list[list[int]] = [[] for _ in range(count)]

    def __getattr__(self, name: str) -> Any:
        return getattr(self.policy, name)

    def act(
        self,
        state: Any,
        observations: Any,
        forced_actions: Sequence[int] | None = None,
        forced_arguments: Sequence[int] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The wrapped policy's actions, recorded with the current instruction's index."""
        actions, arguments = self.policy.act(state, observations, forced_actions, forced_arguments)
        for i in np.flatnonzero(actions >= 0):
            self.actions[i].append((int(actions[i]), int(arguments[i])))
            self.instruction_of_step[i].append(len(state.plans[i]) - 1)
        return actions, arguments


def trace_tasks(
    run_dir: str | Path,
    episodes: Sequence[Episode],
    env: str,
    alfred_root: str | None = None,
    navigate: bool = False,
) -> list[Trace]:
    """Run the full agent of ``run_dir`` on ``episodes`` (one lockstep batch) and trace it."""
    import torch

    from slhsp.evaluation.environments import EnvironmentSpec
    from slhsp.evaluation.online import run_tasks
    from slhsp.methods import load_policy

    policy = load_policy(run_dir, "cpu")
    tracer = TracingPolicy(policy, len(episodes))
    envs = EnvironmentSpec(env, alfred_root).make(len(episodes))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as in evaluation workers: the same arithmetic
    try:
        outcomes = run_tasks(tracer, envs, list(episodes), navigate)
    finally:
        torch.set_num_threads(threads)
    return [
        Trace(
            episode=episode,
            actions=tracer.actions[i],
            instruction_of_step=tracer.instruction_of_step[i],
            instructions=list(outcome.instructions),
            success=outcome.success,
            steps=outcome.steps,
            end_reason=outcome.end_reason,
        )
        for i, (episode, outcome) in enumerate(zip(episodes, outcomes, strict=True))
    ]


def headline(trace: Trace) -> str:
    """The picture's title: goal, outcome and length."""
    verdict = "success" if trace.success else f"failure ({trace.end_reason})"
    return (
        f"Task goal: {trace.episode.goal}\n{verdict}, {trace.steps} steps "
        f"(expert {len(trace.episode)})"
    )


def render_trace(trace: Trace, out: Path, alfred_root: str | None = None) -> Path:
    """Draw a traced episode to the PNG ``out`` with its environment's renderer."""
    from slhsp.registry import find_env

    spec = find_env(trace.episode.env)
    if spec.render is None:
        raise ValueError(f"no trajectory picture for environment {trace.episode.env!r}")
    with png_target(out) as temporary:
        spec.render(
            trace.episode, trace.actions, trace.subtasks(), headline(trace), temporary,
            alfred_root,
        )  # fmt: skip
    return out
