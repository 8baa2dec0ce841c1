"""Replanning a step the agent cannot do (``agent.replan_absent``, ``agent.replan_steps``,
beyond the paper).

With a navigator, a "Go to" that names nothing the room holds is refused by the navigator
(:mod:`slhsp.evaluation.supervision`, ``navigator_refused: absent``). Instead of leaving it to
the policy, the agent can have its describer write another instruction in that place, never
the refused text nor one refused there before, and follow it. With ``agent.replan_steps`` the
same holds for the other steps: one that acts on an object the scene holds none of is
rewritten before the Go to leads to it (``ahead``), or in its place.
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
    interaction: bool = False,
    ahead: bool = False,
) -> str | None:
    """Have the describer write another instruction in place of ``refused`` and follow it: the
    current instruction, not yet acted on (a Go to under ``agent.replan_absent``; an
    ``interaction`` under ``agent.replan_steps``), or with ``ahead`` the one planned after it
    (``agent.replan_steps``). The plan ahead is written again from the new text. Returns it, or
    None (off, no describer, nothing else, or only one of ``tried``: the texts refused before
    in this place)."""
    config = agent.config
    enabled = config.replan_steps or (config.replan_absent and not (interaction or ahead))
    instead = getattr(agent.planner, "instead", None)
    if (
        not enabled
        or instead is None
        or state.low_level
        or state.done[episode]
        or state.subtask_steps[episode] != 0
        or (state.instructions[episode] != refused and not ahead)
    ):
        return None
    assert agent.planner is not None
    before = state.plans[episode] if ahead else state.plans[episode][:-1]
    if ahead and state.planned[episode][len(before) : len(before) + 1] != [refused]:
        return None  # the planned next step is not the refused one
    grounding = (
        state.grounding[episode].current(len(before)) if state.grounding is not None else None
    )
    text = instead(state.goals[episode], before, refused, grounding)
    if text is None or text == refused or text in tried:
        return None
    if not ahead:
        agent.force_instruction(state, episode, text)
    written = agent.planner.plan_ahead([state.goals[episode]], [[*before, text]])
    state.planned[episode] = written[0] if written is not None else [*before, text]
    return text
