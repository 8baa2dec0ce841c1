"""The lockstep agent: a planner, a low-level controller and a terminator stepping B episodes.

For each episode the planner writes the next instruction from the goal and the instructions so
far; the controller is conditioned on it and acts greedily (object class for interactions);
after each action the terminator gives the probability that the subtask just ended, and above
``threshold`` (or after ``agent.max_subtask_steps``) the planner is asked for the next
instruction. An episode ends at the planner's end of plan, after ``agent.max_subtasks``
instructions, when the controller takes its stop action, or when the caller stops it.

Every call is batched over the running episodes; finished ones are dropped from the parts'
rows. Modes: the full agent (``start(goals)``); the low-level policy alone (``start(goals,
instructions=[...])``: the controller follows the given instruction, the terminator decides
when it is done), used for subtask evaluation after an expert prefix (``Prefix``); and
externally driven steps (``act(..., forced_actions=...)``, ``end_subtask``,
``force_instruction``, ``set_plans``) for navigators and oracles.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from slhsp.agent.parts import (
    ActionRule,
    ArgumentRules,
    ArrivalRule,
    Controller,
    Planner,
    Terminator,
    observation_tensor,
    prefix_batch,
    with_forced,
)
from slhsp.agent.planners import GivenPlans, assign_instructions
from slhsp.agent.policy import (
    IN_REACH,
    MAX_SUBTASK_STEPS,
    STOP_ACTION,
    STOPPED,
    SUBTASK_DONE,
    AgentState,
    Predictions,
    Prefix,
)
from slhsp.agent.replanning import replace_unreached, replan_instead
from slhsp.config import AgentConfig
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.envs.base import ActionSpace, ObservationSpec
from slhsp.envs.grounding import GroundingMemory


def grounding_memories(planner: Planner, count: int) -> list[GroundingMemory] | None:
    """One memory per episode for a grounded planner (None: it reads no grounding)."""
    if not planner.grounded:
        return None
    return [GroundingMemory(planner.observation_reader) for _ in range(count)]


def observe_all(state: AgentState, observations: Sequence[np.ndarray | None] | np.ndarray) -> None:
    """Keep the current observations for the rules that read them when planning, and read
    the running episodes' ones into their grounding memories (each once; ``act`` does it,
    and a caller that plans before acting calls it first)."""
    state.latest = observations
    if state.grounding is None:
        return
    for i in state.running:
        if observations[i] is not None:
            state.grounding[i].note(np.asarray(observations[i]), int(state.steps[i]))


def close_cut_subtask(state: AgentState, episode: int) -> None:
    """Give a verdict to a subtask the caller cut short by forcing a new instruction."""
    if state.grounding is None or state.instructions[episode] is None:
        return
    memory = state.grounding[episode]
    if memory.ended is None and len(memory.verdicts) < len(state.plans[episode]):
        memory.end_subtask(timed_out=False, observed=True)


def put_instruction(state: AgentState, episode: int, text: str) -> None:
    """Make ``text`` the episode's current instruction: in place of the current one if no step
    was taken under it, else as a new subtask after it (the cut one gets its verdict)."""
    if state.instructions[episode] is not None and state.subtask_steps[episode] == 0:
        state.plans[episode].pop()  # never acted on: replaced
    else:
        close_cut_subtask(state, episode)
    state.begin(episode, text)


def condition_pending(controller: Controller, state: AgentState, observations: Tensor) -> None:
    """Condition the controller rows whose episode has a new instruction, with the current
    observations [R, *obs] of all rows."""
    chosen = [row for row, i in enumerate(state.rows) if state.unconditioned[i]]
    if not chosen:
        return
    episodes = [state.rows[row] for row in chosen]
    which = torch.as_tensor(chosen, device=observations.device)
    ahead = (
        {"following": [state.following(i) for i in episodes]}
        if getattr(controller, "reads_following", False)
        else {}
    )
    controller.condition(
        state.controller, which, [state.goals[i] for i in episodes],
        [state.instructions[i] or "" for i in episodes], observations[which], **ahead,
    )  # fmt: skip
    state.unconditioned[episodes] = False


def end_arrivals(
    agent: LockstepAgent,
    state: AgentState,
    observations: Sequence[np.ndarray | None] | np.ndarray,
    forced_actions: Sequence[int] | None,
) -> set[int]:
    """End the walked Go tos that have arrived by ``agent.arrival`` (after a step at least);
    returns the episodes whose Go to the separator may not end at this step (``in_reach_only``:
    those the rule reads as not arrived yet)."""
    rule = agent.arrival
    if rule is None or not rule.ends:
        return set()
    readings = rule.readings(state, observations, forced_actions)
    for i, arrived in readings.items():
        if arrived and state.subtask_steps[i] > 0:
            agent._end(state, i, IN_REACH)
    return {i for i, arrived in readings.items() if not arrived} if rule.only else set()


def drop_finished(state: AgentState, device: torch.device) -> None:
    """Drop finished episodes from the parts' rows."""
    keep = [row for row, i in enumerate(state.rows) if not state.done[i]]
    if len(keep) == len(state.rows):
        return
    index = torch.as_tensor(keep, dtype=torch.long, device=device)
    state.controller.select(index)
    state.terminator.select(index)
    state.rows = [state.rows[row] for row in keep]


class LockstepAgent:
    """Batched inference composed of a planner, a controller and a terminator."""

    def __init__(
        self,
        planner: Planner | None,
        controller: Controller,
        terminator: Terminator,
        space: ActionSpace,
        observation: ObservationSpec,
        config: AgentConfig,
        threshold: float,
        device: str | torch.device = "cpu",
        arguments: ArgumentRules | None = None,
        arrival: ArrivalRule | None = None,
        actions: ActionRule | None = None,
    ) -> None:
        self.planner = planner
        self.arguments = arguments or ArgumentRules()  # what an interaction may name
        self.actions = actions or ActionRule()  # agent.feasible_moves: what an action may be
        self.arrival = arrival  # agent.arrival: what ends a walked Go to beside the separator
        self.controller = controller
        self.terminator = terminator
        self.space = space
        self.observation = observation
        self.config = config
        self.threshold = threshold
        self.device = torch.device(device)
        self.takes_argument = torch.from_numpy(space.interaction_mask()).to(self.device)

    # ---- starting ---------------------------------------------------------------------------

    def start(
        self,
        goals: Sequence[str],
        instructions: Sequence[str] | None = None,
        prefixes: Sequence[Prefix | None] | None = None,
        episode_ids: Sequence[str] | None = None,
    ) -> AgentState:
        """Begin B episodes: the full agent, or with ``instructions`` the low-level policy
        (``episode_ids`` are not needed: a learned agent knows only the goal)."""
        del episode_ids
        state = AgentState.fresh(goals, instructions, prefixes)
        if not state.low_level and self.planner is None:
            raise ValueError("this agent was loaded without a planner: pass instructions")
        prefix_list = list(prefixes) if prefixes is not None else [None] * len(goals)
        with torch.inference_mode():
            state.controller = self.controller.start(state.goals)
            state.terminator = self.terminator.start(state.goals)
            if any(p is not None and len(p) for p in prefix_list):
                self._feed(state, prefix_list, instructions)
            if state.low_level:
                self._condition(state, list(range(len(goals))))
        if not state.low_level:
            assert self.planner is not None
            state.grounding = grounding_memories(self.planner, len(state.goals))
            ahead = self.planner.plan_ahead(state.goals, state.plans)
            state.planned = ahead if ahead is not None else [list(p) for p in state.plans]
        return state

    def _feed(
        self, state: AgentState, prefixes: list[Prefix | None], instructions: Sequence[str] | None
    ) -> None:
        """Run the expert prefixes through the controller and terminator in one batched pass."""
        batch = prefix_batch(prefixes, instructions, self.observation.shape, self.device)
        self.controller.feed(state.controller, state.goals, batch)
        self.terminator.feed(state.terminator, batch)
        last = (torch.as_tensor(batch.lengths, device=self.device) - 1).clamp(min=0)
        index = torch.arange(len(batch.lengths), device=self.device)
        rows, has = state.controller, batch.has
        rows.previous_action = torch.where(has, batch.actions[index, last], rows.previous_action)
        rows.previous_argument = torch.where(
            has, batch.arguments[index, last], rows.previous_argument
        )
        state.steps[:] = batch.lengths

    # ---- planning ---------------------------------------------------------------------------

    def plan(self, state: AgentState) -> list[str | None]:
        """Give every running episode that needs one its next instruction; returns them all.

        An episode whose plan is over (or too long) is marked done here.
        """
        if self.planner is not None:
            self._condition(state, replace_unreached(self, state))
            fresh = assign_instructions(state, self.planner, self.config.max_subtasks)
            if fresh:
                self._condition(state, fresh)
        return list(state.instructions)

    def follow_given_plans(self) -> None:
        """Without a planner (loaded without its describer), plan only from ``set_plans``."""
        if self.planner is None:
            self.planner = GivenPlans()

    def set_plans(self, state: AgentState, plans: Sequence[Sequence[str]]) -> None:
        """Follow ``plans`` (one list of instruction texts per episode) instead of the
        planner's; each plan ends after its last text (the plan oracle)."""
        if self.planner is None or not self.planner.stepwise:
            raise ValueError(f"{type(self).__name__} reads no plan: no plan oracle for it")
        if len(plans) != len(state.goals):
            raise ValueError(f"{len(plans)} plans for {len(state.goals)} episodes")
        state.planned = [
            [*done, *plan, None] for done, plan in zip(state.plans, plans, strict=True)
        ]

    # ---- acting -----------------------------------------------------------------------------

    def act(
        self,
        state: AgentState,
        observations: Sequence[np.ndarray | None] | np.ndarray,
        forced_actions: Sequence[int] | None = None,
        forced_arguments: Sequence[int] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actions [B] and object arguments [B] for the current observations of all B episodes.

        Episodes that are done (before or during this call) get action -1. A forced action
        (``forced_actions[i] >= 0``) is taken instead of the controller's and enters the
        history; its subtask then ends only through ``end_subtask``.
        """
        count = len(state.goals)
        if len(observations) != count:
            raise ValueError(f"{len(observations)} observations for {count} episodes")
        observe_all(state, observations)
        walking: set[int] = set()  # walked Go tos the separator may not end now
        if not state.low_level:
            walking = end_arrivals(self, state, observations, forced_actions)
            self.plan(state)
        drop_finished(state, self.device)
        actions = np.full(count, -1, dtype=np.int64)
        arguments = np.full(count, NO_ARGUMENT, dtype=np.int64)
        state.subtask_ended[:] = False
        if not state.rows:
            return actions, arguments
        rows = state.rows
        missing = [i for i in rows if observations[i] is None]
        if missing:
            raise ValueError(f"no observation for running episode(s) {missing}")
        with torch.inference_mode():
            obs = observation_tensor(observations, rows, self.observation, self.device)[:, None]
            positions = torch.as_tensor(state.steps[rows], device=self.device)[:, None]
            condition_pending(self.controller, state, obs[:, 0])
            chosen, chosen_args, forced = self._decide(
                state, obs, positions, forced_actions, forced_arguments
            )
            probabilities = self.terminator.end_probabilities(
                state.terminator, obs, chosen, chosen_args, positions
            )
        chosen_np, args_np = chosen.cpu().numpy(), chosen_args.cpu().numpy()
        for row, i in enumerate(rows):
            actions[i], arguments[i] = chosen_np[row], args_np[row]
            state.steps[i] += 1
            state.subtask_steps[i] += 1
            state.end_probability[i] = probabilities[row]
            if forced[row]:
                continue
            if probabilities[row] > self.threshold and i not in walking:
                self._end(state, i, SUBTASK_DONE)
            elif state.subtask_steps[i] >= self.config.max_subtask_steps:
                self._end(state, i, MAX_SUBTASK_STEPS)
        stop = self.controller.stop_action
        if stop is not None:
            for i in np.flatnonzero(actions == stop):
                if not state.done[i]:
                    state.finish(int(i), STOP_ACTION)
        return actions, arguments

    observe = staticmethod(observe_all)

    def _decide(
        self,
        state: AgentState,
        observations: Tensor,
        positions: Tensor,
        forced_actions: Sequence[int] | None,
        forced_arguments: Sequence[int] | None,
    ) -> tuple[Tensor, Tensor, np.ndarray]:
        """The greedy action and argument of each running episode, or the forced ones."""
        rows = state.rows
        action_logits, argument_logits = self.controller.step(
            state.controller, observations, positions
        )
        chosen = self.actions.greedy(action_logits[:, 0], observations[:, 0])
        chosen_args = torch.full_like(chosen, NO_ARGUMENT)
        if argument_logits is not None:
            texts = [state.instructions[i] for i in rows]
            greedy = self.arguments.greedy(argument_logits[:, 0], observations[:, 0], chosen, texts)
            chosen_args = torch.where(self.takes_argument[chosen], greedy, chosen_args)
        chosen, chosen_args, forced = with_forced(
            chosen, chosen_args, rows, forced_actions, forced_arguments
        )
        state.controller.previous_action, state.controller.previous_argument = chosen, chosen_args
        return chosen, chosen_args, forced

    # ---- control ----------------------------------------------------------------------------

    def stop(self, state: AgentState, episodes: Sequence[int], reason: str = STOPPED) -> None:
        """Mark episodes as finished by the caller (environment done or over its limits)."""
        for i in episodes:
            if not state.done[i]:
                state.finish(i, reason)

    def end_subtask(self, state: AgentState, episodes: Sequence[int]) -> None:
        """End the current subtask of these episodes (the next ``act`` plans the next one)."""
        for i in episodes:
            if not state.done[i]:
                self._end(state, i, SUBTASK_DONE, observed=True)

    def force_instruction(self, state: AgentState, episode: int, text: str) -> None:
        """Make episode ``episode`` follow ``text`` from its next step, as a new subtask.

        It replaces the current instruction if no step was taken under it; the planner then
        continues from the plan with ``text`` in it.
        """
        if state.done[episode]:
            raise ValueError(f"episode {episode} is done")
        put_instruction(state, episode, text)
        self._condition(state, [episode])

    replan = replan_instead  # agent.replan_absent: slhsp.agent.replanning

    # ---- offline ----------------------------------------------------------------------------

    def teacher_forced(
        self, episodes: Sequence[Episode], instructions: str = "plan"
    ) -> Predictions:
        """Greedy (actions [T], arguments [T]) of each expert episode given the expert history,
        each ground-truth subtask conditioned on ``instructions`` (offline ``v_exact``)."""
        return self.controller.teacher_forced(episodes, instructions)

    # ---- internals --------------------------------------------------------------------------

    def _end(self, state: AgentState, i: int, reason: str, observed: bool = False) -> None:
        if not state.low_level and self.planner is not None and not self.planner.stepwise:
            state.subtask_steps[i] = 0  # the whole episode is one "subtask"
            return
        state.subtask_ended[i] = True
        state.note_subtask_end(i, reason)
        if state.grounding is not None:
            state.grounding[i].end_subtask(reason == MAX_SUBTASK_STEPS, observed)
        if state.low_level:
            state.finish(i, reason)
        else:
            state.needs_instruction[i] = True

    def _condition(self, state: AgentState, episodes: Sequence[int]) -> None:
        """Condition the controller of these episodes on their current instructions at their
        next step (which brings the observation the instruction starts at)."""
        state.unconditioned[list(episodes)] = True
