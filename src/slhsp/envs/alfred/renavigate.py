"""The expert's demonstrations with their navigation replaced by the ``scene`` navigator's.

Every learned low level is trained on the expert's trajectories, so it starts each
manipulation from where the expert stood; online, the ``scene`` navigator leaves it somewhere
else in reach. :func:`renavigate_trial` replays a trial's expert with every GotoLocation
subgoal replaced by the ``scene`` navigator's shortest path to a pose from which the objects
the next subgoal acts on are in reach (the navigator's preferred distances,
:data:`~slhsp.envs.alfred.navigator.PREFERRED_REACH`), and the expert's own actions in every
other subgoal, acting on the instances the expert acted on. It reads only what a
demonstration holds (actions and the objects they act on), never a language annotation, so
it applies to the unannotated set D as much as to the annotated one.

A trial is kept only when every action succeeds and the goal holds at the end; otherwise the
reason is returned (:class:`Renavigation` with ``failure``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from slhsp.data.episode import NO_ARGUMENT
from slhsp.envs.alfred.actions import ACTION_ID, execute
from slhsp.envs.alfred.goals import goal_satisfied
from slhsp.envs.alfred.navigator import path_to_instances
from slhsp.envs.alfred.objects import CLASS_ID, object_class
from slhsp.envs.alfred.scene import Scene
from slhsp.envs.alfred.state import State, initial_state
from slhsp.envs.alfred.trial import LowAction, Trial

GOTO = "GotoLocation"


@dataclass
class Renavigation:
    """A trial replayed with the ``scene`` navigator's paths: its actions, object classes,
    the subgoal of each action and the observation before each (``failure``: why it was not
    kept, '' when it was)."""

    actions: list[int] = field(default_factory=list)
    arguments: list[int] = field(default_factory=list)
    subgoals: list[int] = field(default_factory=list)
    observations: list[np.ndarray] = field(default_factory=list, repr=False)
    failure: str = ""

    def take(
        self, state: State, steps: list[tuple[int, int]], subgoal: int, kind: str, record: bool
    ) -> bool:
        """Execute ``steps`` of subgoal ``subgoal`` (of ``kind``) and keep each (``record``: and
        the observation before it); False, with ``failure`` set, when one fails."""
        from slhsp.envs.alfred.view import FEATURES

        for action, argument in steps:
            if record:
                observation = state.view().observation.copy()
                observation[0, FEATURES - 1] = state.last_failed
                self.observations.append(observation)
            reason = execute(state, action, argument)
            state.last_failed = bool(reason)
            if reason:
                self.failure = f"subgoal {subgoal} ({kind}): {reason}"
                return False
            self.actions.append(action)
            self.arguments.append(argument)
            self.subgoals.append(subgoal)
        return True

    def check_goal(self, state: State, trial: Trial) -> None:
        """Set ``failure`` when the trial's goal does not hold in ``state`` at the end."""
        assert trial.task_type is not None and trial.pddl is not None
        if not goal_satisfied(state, trial.task_type, trial.pddl):
            self.failure = "goal not reached"

    def spans(self, count: int) -> list[tuple[int, int]]:
        """(first, last) action index of each of ``count`` subgoals (inclusive)."""
        spans = [[-1, -1] for _ in range(count)]
        for t, subgoal in enumerate(self.subgoals):
            span = spans[subgoal]
            span[0] = t if span[0] < 0 else span[0]
            span[1] = t
        return [(first, last) for first, last in spans]


def renavigate_trial(scene: Scene, trial: Trial, record: bool = True) -> Renavigation:
    """Replay ``trial`` with the ``scene`` navigator's path in place of each GotoLocation
    (``record``: keep the observation before each action, as the expert's episodes do)."""
    assert trial.task_type is not None and trial.pddl is not None
    state = initial_state(scene, trial)
    by_subgoal: list[list[LowAction]] = [[] for _ in trial.subgoals]
    for low in trial.low_actions:
        by_subgoal[low.subgoal].append(low)
    out = Renavigation()
    for j, subgoal in enumerate(trial.subgoals):
        if subgoal.kind == GOTO:
            following = by_subgoal[j + 1] if j + 1 < len(by_subgoal) else []
            steps, failure = _navigation(state, following)
        else:
            steps, failure = [expert_step(low) for low in by_subgoal[j]], ""
        if failure:
            out.failure = f"subgoal {j} ({subgoal.kind}): {failure}"
            return out
        if not out.take(state, steps, j, subgoal.kind, record):
            return out
    out.check_goal(state, trial)
    return out


def expert_step(low: LowAction) -> tuple[int, int]:
    """The expert's action and the class of the object it acts on, as a step."""
    target = low.target_id
    return ACTION_ID[low.action], CLASS_ID[object_class(target)] if target else NO_ARGUMENT


def _navigation(state: State, following: list[LowAction]) -> tuple[list[tuple[int, int]], str]:
    """The navigator's path to where the objects ``following`` acts on are in reach; those
    objects become the ones the interactions act on (``state.preferred``)."""
    targets: list[int] = []
    for low in following:
        index = state.index_of.get(low.target_id or "", -1)
        if index >= 0 and index not in targets:
            targets.append(index)
    if not targets:
        return [], "the next subgoal acts on no known object"
    found = path_to_instances(state, targets[:1], {targets[0]: targets[1:]})
    if found is None:
        return [], f"no reachable pose has {state.ids[targets[0]]} in reach"
    path, _, _ = found
    state.preferred = tuple(targets)
    return [(action, NO_ARGUMENT) for action in path], ""
