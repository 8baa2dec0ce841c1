"""Planners: the describer (paper 3.4), the goal as the only instruction (seq2seq), and given
plans (the plan oracle, :class:`GivenPlans`).

A grounded describer (``describer.grounded``, beyond the paper) plans in closed loop: nothing
is written ahead, and each next instruction reads the episode's grounding (how each earlier
instruction ended, what the agent has observed), kept by the lockstep agent."""

from __future__ import annotations

from collections.abc import Sequence

from slhsp.agent.parts import Planner
from slhsp.agent.policy import END_OF_PLAN, MAX_SUBTASKS, AgentState
from slhsp.envs.grounding import OK, Grounding, verdict_of
from slhsp.models.planning import InstructionWriter, WholePlanWriter

PLAN_BATCH = 256


class DescriberPlanner:
    """pi_de(g_j | g_1:j-1, I): greedy plans do not depend on observations, so each episode's
    whole plan is written in a few batched calls at the start; a forced instruction makes the
    describer continue from it instead. A grounded describer writes one instruction at a time,
    after each subtask ends, from the episode's grounding."""

    stepwise = True

    def __init__(
        self,
        describer: InstructionWriter,
        max_subtasks: int,
        repeat_after_ok: bool = False,
        plan_beams: int = 1,
    ) -> None:
        self.describer = describer
        self.max_subtasks = max_subtasks
        self.repeat_after_ok = repeat_after_ok
        # beyond the paper: a describer that writes whole plans searches over them with this
        # many beams (1: greedy, one instruction at a time, the paper's decoding)
        self.plan_beams = plan_beams
        self.plan_writer: WholePlanWriter | None = None
        if plan_beams > 1:
            if not isinstance(describer, WholePlanWriter):
                raise ValueError(
                    f"agent.plan_beams={plan_beams} needs a describer that writes whole plans "
                    "(describer.history=decoder); this one writes one instruction at a time"
                )
            self.plan_writer = describer
        self.grounded = describer.grounded
        self.observation_reader = describer.observation_reader

    def plan_ahead(
        self, goals: Sequence[str], plans: Sequence[Sequence[str]]
    ) -> list[list[str | None]] | None:
        """Each episode's greedy plan after ``plans``, in batched describer calls (None for a
        grounded describer: it plans as the episode goes)."""
        if self.grounded:
            return None
        planned: list[list[str | None]] = [list(p) for p in plans]
        open_rows = list(range(len(goals)))
        if self.plan_writer is not None:
            for chunk in _batches(open_rows):
                written = self.plan_writer.whole_plans(
                    [goals[i] for i in chunk],
                    [list(planned[i]) for i in chunk],  # type: ignore[misc]
                    self.plan_beams,
                )
                for i, rest in zip(chunk, written, strict=True):
                    planned[i] += rest
            # a plan cut by the token limit goes on one instruction at a time
            open_rows = [i for i in open_rows if self._goes_on(planned[i])]
        for _ in range(self.max_subtasks + 1):
            if not open_rows:
                break
            for chunk in _batches(open_rows):
                texts = self.describer.next_instructions(
                    [goals[i] for i in chunk],
                    [list(planned[i]) for i in chunk],  # type: ignore[misc]
                )
                for i, text in zip(chunk, texts, strict=True):
                    planned[i].append(text)
            open_rows = [i for i in open_rows if self._goes_on(planned[i])]
        return planned

    def _goes_on(self, plan: Sequence[str | None]) -> bool:
        """Whether a plan written ahead needs more instructions: not ended, not too long."""
        return plan[-1:] != [None] and len(plan) <= self.max_subtasks

    def next_instructions(
        self,
        goals: Sequence[str],
        plans: Sequence[Sequence[str]],
        groundings: Sequence[Grounding] | None = None,
    ) -> list[str | None]:
        """The describer's next instruction of each episode (from its grounding, if grounded;
        unless ``repeat_after_ok``, never the last instruction again when it ended ok)."""
        if self.grounded:
            avoid = None
            if not self.repeat_after_ok and groundings is not None:
                avoid = [_ended_ok(p, g) for p, g in zip(plans, groundings, strict=True)]
            return self.describer.next_instructions(
                list(goals), [list(p) for p in plans], groundings=groundings, avoid=avoid
            )
        return self.describer.next_instructions(list(goals), [list(p) for p in plans])

    def instead(
        self, goal: str, plan: Sequence[str], avoid: str, grounding: Grounding | None = None
    ) -> str | None:
        """The describer's next instruction after ``plan`` other than ``avoid`` (None: none)."""
        groundings = [grounding] if self.grounded and grounding is not None else None
        (text,) = self.describer.next_instructions(
            [goal], [list(plan)], groundings=groundings, avoid=[avoid]
        )
        return text


class GoalPlanner:
    """A flat policy's "plan": the goal is its one instruction, for the whole episode."""

    stepwise = False
    grounded = False
    observation_reader = None

    def plan_ahead(
        self, goals: Sequence[str], plans: Sequence[Sequence[str]]
    ) -> list[list[str | None]] | None:
        """Nothing is written ahead."""
        return None

    def next_instructions(
        self,
        goals: Sequence[str],
        plans: Sequence[Sequence[str]],
        groundings: Sequence[Grounding] | None = None,
    ) -> list[str | None]:
        """The goal."""
        return list(goals)


class GivenPlans(GoalPlanner):
    """The plan oracle's planner: the plans come from outside (``LockstepAgent.set_plans``,
    which writes them ahead); an episode without one has nothing to do."""

    stepwise = True

    def next_instructions(
        self, goals: Sequence[str], plans: Sequence[Sequence[str]], groundings: object = None
    ) -> list[str | None]:
        """The end of the plan (only a plan given by ``set_plans`` is followed)."""
        return [None] * len(goals)


def _batches(rows: list[int]) -> list[list[int]]:
    """``rows`` in describer batches of at most ``PLAN_BATCH``."""
    return [rows[start : start + PLAN_BATCH] for start in range(0, len(rows), PLAN_BATCH)]


def assign_instructions(state: AgentState, planner: Planner, max_subtasks: int) -> list[int]:
    """Give each running episode that needs one its next instruction (from the plan written
    ahead, else the planner); end those whose plan is over or too long. Returns the episodes
    that got a new instruction."""
    need = [i for i in state.running if state.needs_instruction[i]]
    if not need:
        return []
    unplanned = [i for i in need if not _next_known(state, i)]
    if unplanned:
        goals, plans = [state.goals[i] for i in unplanned], [state.plans[i] for i in unplanned]
        if state.grounding is not None:
            groundings = [state.grounding[i].current(len(state.plans[i])) for i in unplanned]
            texts = planner.next_instructions(goals, plans, groundings)
        else:
            texts = planner.next_instructions(goals, plans)
        for i, text in zip(unplanned, texts, strict=True):
            state.planned[i] = [*state.plans[i], text]
    fresh = []
    for i in need:
        text = state.planned[i][len(state.plans[i])]
        if text is None:
            state.finish(i, END_OF_PLAN)
        elif len(state.plans[i]) >= max_subtasks:
            state.finish(i, MAX_SUBTASKS)
        else:
            state.begin(i, text)
            fresh.append(i)
    return fresh


def _ended_ok(plan: Sequence[str], grounding: Grounding) -> str | None:
    """The last instruction of ``plan`` when it ended ok, else None."""
    return plan[-1] if plan and verdict_of(grounding, len(plan) - 1) == OK else None


def _next_known(state: AgentState, i: int) -> bool:
    planned, done = state.planned[i], state.plans[i]
    return len(planned) > len(done) and planned[: len(done)] == done
