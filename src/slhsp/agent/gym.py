"""Running an agent in a gymnasium environment whose observation is the spec array."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from slhsp.agent.policy import AgentState, Policy


def act_in_gym(
    agent: Policy,
    env: Any,
    goal: str | None = None,
    max_steps: int = 1000,
    to_action: Callable[[int, int], Any] | None = None,
    **reset_kwargs: Any,
) -> tuple[list[tuple[int, int]], float, AgentState]:
    """Run the agent for one episode of a gymnasium env whose observation is the spec array.

    ``goal`` defaults to ``info["goal"]`` of ``env.reset(**reset_kwargs)`` (the ALFRED gym env
    returns it there). ``to_action(action, argument)`` builds the env's action; the default is
    the action id when the action space has no arguments, else ``[action, argument]`` with
    argument 0 for actions that take none (as ``MultiDiscrete`` needs). Returns the actions
    taken, the summed reward and the final agent state. Example::

        import gymnasium, slhsp.envs.alfred.gym_env
        env = gymnasium.make("slhsp/AlfredSym-v0", split="valid_unseen")
        taken, reward, state = act_in_gym(HierarchicalAgent.load("runs/cpu"), env, seed=0)
    """
    convert = to_action or (
        (lambda a, g: np.array([a, max(g, 0)])) if agent.space.num_arguments else (lambda a, g: a)
    )
    observation, info = env.reset(**reset_kwargs)
    if goal is None:
        if "goal" not in info:
            raise ValueError("the env's reset info has no 'goal': pass goal=...")
        goal = str(info["goal"])
    state = agent.start([goal])
    taken: list[tuple[int, int]] = []
    total = 0.0
    for _ in range(max_steps):
        actions, arguments = agent.act(state, [observation])
        if state.done[0] and actions[0] < 0:
            break
        taken.append((int(actions[0]), int(arguments[0])))
        observation, reward, terminated, truncated, _ = env.step(convert(actions[0], arguments[0]))
        total += float(reward)
        if terminated or truncated:
            agent.stop(state, [0])
            break
    return taken, total, state
