"""The expert's demonstrations with each arrival knocked off its pose, and the way back.

Online without a navigator, a learned Go to ends near the expert's pose but seldom on it
(ALFRED's GotoLocation check holds within 3 actions), and the interaction that follows fails
from there: the expert's demonstrations never show an interaction that starts off the pose.
:func:`perturb_trial` replays a trial's expert and, after each GotoLocation that an interaction
follows, moves the agent by 1 to ``max_actions`` random navigation actions that are not
recorded, then records the shortest way back to the expert's pose as the first steps of the
interaction's subgoal (the noise injection of DART, Laskey et al. 2017: the states the noise
leads to, labelled with the expert's correction). The objects are the expert's: no object moves
while the agent is knocked off its pose. Like :mod:`slhsp.envs.alfred.renavigate` it reads only
what a demonstration holds, so it applies to the unannotated set D as much as to the annotated
one, and its episodes are kept only when every action succeeds and the goal holds at the end.
"""

from __future__ import annotations

import zlib

import numpy as np

from slhsp.data.episode import NO_ARGUMENT
from slhsp.envs.alfred.actions import (
    LOOK_DOWN,
    LOOK_UP,
    MOVE_AHEAD,
    ROTATE_LEFT,
    ROTATE_RIGHT,
    execute,
)
from slhsp.envs.alfred.navigator import path_back
from slhsp.envs.alfred.renavigate import GOTO, Renavigation, expert_step
from slhsp.envs.alfred.scene import Scene
from slhsp.envs.alfred.state import State, initial_state
from slhsp.envs.alfred.trial import Trial

KNOCKS = (MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT, LOOK_UP, LOOK_DOWN)
"""The navigation actions that knock the agent off its pose."""


def perturb_trial(
    scene: Scene, trial: Trial, max_actions: int = 2, record: bool = True
) -> Renavigation:
    """Replay ``trial`` with every arrival before an interaction knocked off its pose by 1 to
    ``max_actions`` unrecorded actions, and the way back recorded in the interaction's subgoal
    (random, seeded by the trial's id: the same trial gives the same episode)."""
    if max_actions < 1:
        raise ValueError(f"max_actions must be at least 1, not {max_actions}")
    assert trial.task_type is not None and trial.pddl is not None
    rng = np.random.default_rng(zlib.crc32(trial.ref.key.encode()))
    state = initial_state(scene, trial)
    by_subgoal: list[list[tuple[int, int]]] = [[] for _ in trial.subgoals]
    for low in trial.low_actions:
        by_subgoal[low.subgoal].append(expert_step(low))
    out = Renavigation()
    for j, subgoal in enumerate(trial.subgoals):
        steps = list(by_subgoal[j])
        previous = trial.subgoals[j - 1] if j else None
        if previous is not None and previous.kind == GOTO and subgoal.kind != GOTO:
            steps = _knock(state, rng, max_actions) + steps
        if not out.take(state, steps, j, subgoal.kind, record):
            return out
    out.check_goal(state, trial)
    return out


def _knock(state: State, rng: np.random.Generator, max_actions: int) -> list[tuple[int, int]]:
    """Knock the agent off its pose (unrecorded); the way back to it, as steps."""
    pose = (state.cell, state.rotation, state.horizon)
    for _ in range(int(rng.integers(1, max_actions + 1))):
        for action in rng.permutation(KNOCKS):
            if not execute(state, int(action), NO_ARGUMENT):
                break
    back = path_back(state, pose)
    if back is None:  # cannot happen on a connected floor; stay where the knock left it
        return []
    return [(action, NO_ARGUMENT) for action in back]
