"""Replanning a step the agent cannot do (``agent.replan_absent``, beyond the paper).

With a navigator, a "Go to" that names nothing the room holds is refused by the navigator
(:mod:`slhsp.evaluation.supervision`, ``navigator_refused: absent``). Instead of leaving it to
the policy, the agent can have its describer write another instruction in that place, never
the refused text nor one refused there before, and follow it.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import TYPE_CHECKING

from slhsp.agent.policy import AgentState

if TYPE_CHECKING:
    from slhsp.agent.lockstep import LockstepAgent


def replan_instead(
    agent: LockstepAgent,
    state: AgentState,
    episode: int,
    refused: str,
    tried: Collection[str] = (),
) -> str | None:
    """With ``agent.replan_absent``: have the describer write another instruction in place of
    the current one, ``refused``, not yet acted on, and follow it (the plan ahead is written
    again from it); the new text, or None (off, no describer, nothing else, or only one of
    ``tried``: the texts refused before in this place)."""
    instead = getattr(agent.planner, "instead", None)
    if (
        not agent.config.replan_absent
        or instead is None
        or state.low_level
        or state.done[episode]
        or state.subtask_steps[episode] != 0
        or state.instructions[episode] != refused
    ):
        return None
    assert agent.planner is not None
    before = state.plans[episode][:-1]
    grounding = (
        state.grounding[episode].current(len(before)) if state.grounding is not None else None
    )
    text = instead(state.goals[episode], before, refused, grounding)
    if text is None or text == refused or text in tried:
        return None
    agent.force_instruction(state, episode, text)
    ahead = agent.planner.plan_ahead([state.goals[episode]], [state.plans[episode]])
    if ahead is not None:
        state.planned[episode] = ahead[0]
    return text
