"""Replanning a step the agent cannot do (``agent.replan_absent``, ``agent.replan_steps``,
``agent.replan_unreached``; beyond the paper).

With a navigator, a "Go to" that names nothing the room holds is refused by the navigator
(:mod:`slhsp.evaluation.supervision`, ``navigator_refused: absent``). Instead of leaving it to
the policy, the agent can have its describer write another instruction in that place, never
the refused text nor one refused there before, and follow it. With ``agent.replan_steps`` the
same holds for the other steps: one that acts on an object the scene holds none of is
rewritten before the Go to leads to it (``ahead``), or in its place.

With ``agent.replan_unreached`` (navigator or not) a Go to that has ended where the observation
shows out of reach what the next planned step acts on is followed by another place the
describer writes in its stead, as if the Go to had not been planned.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import TYPE_CHECKING

import numpy as np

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


def replace_unreached(agent: LockstepAgent, state: AgentState) -> list[int]:
    """``agent.replan_unreached``: each running episode whose Go to has just ended with the
    latest observation showing out of reach what the next planned instruction acts on gets
    another place, written by the describer in place of that Go to (never one that ended out
    of reach here, at most ``replaces`` in a row); the plan ahead is written again from it.
    Returns the episodes that got one (their controller is to be conditioned)."""
    rule, instead = agent.arrival, getattr(agent.planner, "instead", None)
    if rule is None or not rule.replaces or instead is None or state.latest is None:
        return []
    assert agent.planner is not None
    fresh = []
    for i in state.running:
        seen, plan, tried = state.latest[i], state.plans[i], state.unreached[i]
        if not state.needs_instruction[i] or not plan or seen is None:
            continue
        following, seen = state.following(i), np.asarray(seen)
        out_of_reach = rule.reads(seen, plan[-1], following or "") is False
        out_of_reach = out_of_reach and not (rule.hides is not None and rule.hides(seen))
        if not out_of_reach or len(tried) >= rule.replaces:
            tried.clear()  # arrived, no Go to, or out of places: the plan goes on
            continue
        tried.append(plan[-1])
        before = plan[: len(plan) - len(tried)]  # the plan without this place's Go tos
        grounding = state.grounding[i].current(len(before)) if state.grounding is not None else None
        text = instead(state.goals[i], before, plan[-1], grounding)
        if (
            text is None
            or text in tried
            or rule.reads(seen, text, following or "") is None  # no Go to
            or len(plan) >= agent.config.max_subtasks
        ):
            tried.clear()
            continue
        state.begin(i, text)
        written = agent.planner.plan_ahead([state.goals[i]], [[*before, text]])
        rest = written[0][len(before) + 1 :] if written is not None else []
        state.planned[i] = [*plan, *rest]
        fresh.append(i)
    return fresh
