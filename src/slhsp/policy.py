"""The contract every trained method's agent satisfies, and loading one from a run folder.

SLHSP's :class:`~slhsp.agent.HierarchicalAgent` and the baselines (seq2seq, seq2seq2seq,
pseudo-label) all step many episodes in lockstep through the same calls, so evaluation,
experiments and the demo treat them alike:

- ``start(goals, instructions=None, prefixes=None) -> AgentState``: begin B episodes; with
  ``instructions`` only the low-level policy runs (subtask evaluation), with ``prefixes`` the
  expert steps before the agent takes over are fed first;
- ``act(state, observations, forced_actions=None, forced_arguments=None)``: actions [B] and
  object arguments [B] (action -1 for episodes that are done);
- ``stop(state, episodes)``, ``end_subtask(state, episodes)``,
  ``force_instruction(state, episode, text)``: control from outside (environment limits, a
  navigator taking over a subtask);
- ``teacher_forced(episodes, instructions)``: the action and argument predicted at every step
  of expert episodes given the expert history (offline v_exact), each ground-truth subtask
  conditioned on its plan text, its human instruction, or the describer's prediction.

The method of a run is ``config.method`` in its ``config.yaml``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from slhsp.config import AgentConfig, read_run_config
from slhsp.data.episode import Episode
from slhsp.envs.base import ActionSpace

if TYPE_CHECKING:
    from slhsp.agent import AgentState, Prefix


@runtime_checkable
class Policy(Protocol):
    """A batched agent: the calls evaluation makes of every method."""

    space: ActionSpace

    def start(
        self,
        goals: Sequence[str],
        instructions: Sequence[str] | None = None,
        prefixes: Sequence[Prefix | None] | None = None,
    ) -> AgentState:
        """Begin one episode per goal (low-level mode when instructions are given)."""
        ...

    def act(
        self,
        state: AgentState,
        observations: Sequence[np.ndarray | None] | np.ndarray,
        forced_actions: Sequence[int] | None = None,
        forced_arguments: Sequence[int] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actions and arguments for the current observations of every episode."""
        ...

    def stop(self, state: AgentState, episodes: Sequence[int], reason: str = ...) -> None:
        """Mark episodes as finished by the caller."""
        ...

    def end_subtask(self, state: AgentState, episodes: Sequence[int]) -> None:
        """End the current subtask of these episodes."""
        ...

    def force_instruction(self, state: AgentState, episode: int, text: str) -> None:
        """Make an episode follow ``text`` from its next step."""
        ...

    def teacher_forced(
        self, episodes: Sequence[Episode], instructions: str = "plan"
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Predicted (actions [T], arguments [T]) per episode under teacher forcing.

        ``instructions``: "plan" (``Subtask.plan_text``), "human" or "describer".
        """
        ...


METHODS = ("slhsp", "seq2seq", "seq2seq2seq", "pseudo_label")


def run_method(run_dir: str | Path) -> str:
    """The method a run folder was trained with."""
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: not a run folder (no config.yaml)")
    return read_run_config(path).method


def load_policy(
    run_dir: str | Path,
    device: str = "cpu",
    config: AgentConfig | None = None,
    with_planner: bool = True,
) -> Policy:
    """The agent of a trained run, whatever its method (``with_planner=False``: low level only)."""
    method = run_method(run_dir)
    if method == "slhsp":
        from slhsp.agent import HierarchicalAgent

        return HierarchicalAgent.load(run_dir, device, config, with_describer=with_planner)
    from slhsp.baselines import load_baseline

    return load_baseline(run_dir, method, device, config, with_planner=with_planner)
