"""The "+nav" variant (paper 4.3, Table 2b): a rule-based navigator executes navigation steps.

Before each lockstep step, every running episode whose current instruction is a navigation one
(the environment's ``navigate(instruction)`` returns a path instead of None; symbolic ALFRED
accepts "Go to the X") gets the navigator's path, computed once when the instruction begins.
Its actions are fed to the policy as ``forced_actions`` (they enter the policy's history); when
the path is used up the subtask is ended (``end_subtask``) and the policy plans its next
instruction. Everything else is the learned agent.

Knowing the current instruction before acting needs the policy to plan first:
``policy.plan(state)`` (the full agent); in low-level mode the instruction is given.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from slhsp.data.episode import NO_ARGUMENT
from slhsp.envs.base import Environment

MAX_ROUNDS = 1000
"""Bound on plan / end-subtask rounds in one step (zero-length paths end at once)."""


class Navigator:
    """Per-episode navigator paths of one lockstep batch."""

    def __init__(self, count: int) -> None:
        self.paths: list[deque[tuple[int, int]] | None] = [None] * count
        self.seen = [-1] * count  # number of instructions when the path was computed
        self.steps = np.zeros(count, dtype=np.int64)  # forced steps per episode

    def forced(
        self, policy: Any, state: Any, envs: Sequence[Environment]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Forced actions and arguments [B] for the next step (-1: the policy decides)."""
        count = len(self.paths)
        for _ in range(MAX_ROUNDS):
            if not state.low_level:
                plan = getattr(policy, "plan", None)
                if plan is None:
                    raise TypeError(
                        f"+nav needs {type(policy).__name__}.plan(state) to know each episode's "
                        "instruction before it acts"
                    )
                plan(state)
            finished = [i for i in state.running if self._path(i, state, envs) == 0]
            if not finished:
                break
            policy.end_subtask(state, finished)
            for i in finished:
                self.paths[i] = None
        actions = np.full(count, -1, dtype=np.int64)
        arguments = np.full(count, NO_ARGUMENT, dtype=np.int64)
        for i in state.running:
            path = self.paths[i]
            if path:
                actions[i], arguments[i] = path.popleft()
                self.steps[i] += 1
        return actions, arguments

    def _path(self, i: int, state: Any, envs: Sequence[Environment]) -> int | None:
        """Steps left on episode i's navigator path (None: not a navigation instruction)."""
        if len(state.plans[i]) != self.seen[i]:
            self.seen[i] = len(state.plans[i])
            text = state.instructions[i]
            path = envs[i].navigate(text) if text else None
            self.paths[i] = deque(path) if path is not None else None
        path = self.paths[i]
        return None if path is None else len(path)
