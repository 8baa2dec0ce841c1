"""Planners: the describer (paper 3.4) and the goal as the only instruction (seq2seq)."""

from __future__ import annotations

from collections.abc import Sequence

from slhsp.models.describer import Describer

PLAN_BATCH = 256


class DescriberPlanner:
    """pi_de(g_j | g_1:j-1, I): greedy plans do not depend on observations, so each episode's
    whole plan is written in a few batched calls at the start; a forced instruction makes the
    describer continue from it instead."""

    stepwise = True

    def __init__(self, describer: Describer, max_subtasks: int) -> None:
        self.describer = describer
        self.max_subtasks = max_subtasks

    def plan_ahead(
        self, goals: Sequence[str], plans: Sequence[Sequence[str]]
    ) -> list[list[str | None]]:
        """Each episode's greedy plan after ``plans``, in batched describer calls."""
        planned: list[list[str | None]] = [list(p) for p in plans]
        open_rows = list(range(len(goals)))
        for _ in range(self.max_subtasks + 1):
            if not open_rows:
                break
            still = []
            for start in range(0, len(open_rows), PLAN_BATCH):
                chunk = open_rows[start : start + PLAN_BATCH]
                texts = self.describer.next_instructions(
                    [goals[i] for i in chunk],
                    [list(planned[i]) for i in chunk],  # type: ignore[misc]
                )
                for i, text in zip(chunk, texts, strict=True):
                    planned[i].append(text)
                    if text is not None and len(planned[i]) <= self.max_subtasks:
                        still.append(i)
            open_rows = still
        return planned

    def next_instructions(
        self, goals: Sequence[str], plans: Sequence[Sequence[str]]
    ) -> list[str | None]:
        """The describer's next instruction of each episode."""
        return self.describer.next_instructions(list(goals), [list(p) for p in plans])


class GoalPlanner:
    """A flat policy's "plan": the goal is its one instruction, for the whole episode."""

    stepwise = False

    def plan_ahead(
        self, goals: Sequence[str], plans: Sequence[Sequence[str]]
    ) -> list[list[str | None]] | None:
        """Nothing is written ahead."""
        return None

    def next_instructions(
        self, goals: Sequence[str], plans: Sequence[Sequence[str]]
    ) -> list[str | None]:
        """The goal."""
        return list(goals)
