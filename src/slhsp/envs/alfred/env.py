"""The symbolic ALFRED environment behind the project's :class:`Environment` contract.

``AlfredEnv.reset(episode)`` sets up the trial named by the episode's ``info`` (split, task,
trial); ``step(action, argument)`` executes one of the 13 actions (an interaction names an
object class id); the episode ends on Stop, after ``max_steps`` actions or ``max_failures``
failed ones (ALFRED's limits: 1000 and 10). For subtask evaluation, ``replay(episode, t)``
executes the expert's first t actions (they do not count against the limits) and
``start_subtask(episode, j)`` arms the check of subtask j.

Many environments share one :class:`~slhsp.envs.alfred.scene.SceneLibrary` (``AlfredEnv.many``):
scenes and initial task states are built once and copied on reset, so hundreds of environments
can step in lockstep in one process.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.envs.alfred.actions import ACTIONS, INTERACTIONS, STOP, execute
from slhsp.envs.alfred.goals import SubgoalCheck, goal_satisfied
from slhsp.envs.alfred.navigator import shortest_path
from slhsp.envs.alfred.objects import CLASS_ID, CLASSES, SLICES, lookup_class
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.state import State, initial_state
from slhsp.envs.alfred.trial import Trial
from slhsp.envs.alfred.view import FEATURES, ROWS, VOCAB_SIZES, describe
from slhsp.envs.base import ActionSpace, Environment, ObservationSpec, StepResult

ACTION_SPACE = ActionSpace(actions=ACTIONS, arguments=CLASSES, interactions=INTERACTIONS)
OBSERVATION_SPEC = ObservationSpec(
    kind="categorical", shape=(ROWS, FEATURES), dtype="uint8", vocab_sizes=VOCAB_SIZES
)
STATE_CACHE_SIZE = 512
"""Initial task states kept per library (each a few kB)."""


def trial_ref(episode: Episode) -> TrialRef:
    """The trial an ALFRED episode was recorded from (from its ``info``)."""
    info = episode.info
    try:
        return TrialRef(str(info["split"]), str(info["task"]), str(info["trial"]))
    except KeyError as error:
        raise ValueError(
            f"episode {episode.episode_id!r} is not an ALFRED episode: info lacks {error}"
        ) from None


class AlfredEnv(Environment):
    """Symbolic ALFRED: one task at a time, reset from an episode or a trial."""

    name = "alfred"
    action_space = ACTION_SPACE
    observation_spec = OBSERVATION_SPEC

    def __init__(
        self,
        library: SceneLibrary | None = None,
        *,
        alfred_root: str | Path | None = None,
        max_steps: int = 1000,
        max_failures: int = 10,
    ) -> None:
        self.library = library if library is not None else SceneLibrary(alfred_root)
        self.max_steps = max_steps
        self.max_failures = max_failures
        self._state: State | None = None
        self._trial: Trial | None = None
        self._steps = 0
        self._failures = 0
        self._done = False
        self._check: SubgoalCheck | None = None

    @classmethod
    def many(
        cls, count: int, library: SceneLibrary | None = None, **kwargs: object
    ) -> list[AlfredEnv]:
        """``count`` independent environments sharing one library (scenes are built once)."""
        if library is None:
            library = SceneLibrary(kwargs.pop("alfred_root", None))  # type: ignore[arg-type]
        return [cls(library, **kwargs) for _ in range(count)]  # type: ignore[arg-type]

    # set-up ------------------------------------------------------------------------------
    def reset(self, episode: Episode) -> np.ndarray:
        """Set up the trial of ``episode`` and return the first observation."""
        return self.reset_trial(trial_ref(episode))

    def reset_trial(self, ref: TrialRef) -> np.ndarray:
        """Set up trial ``ref`` (any split with a plan) and return the first observation."""
        trial = self.library.trial(ref)
        if not trial.has_plan:
            raise ValueError(f"{trial.path}: test trials have no task to set up (no plan)")
        cache = self.library.state_cache
        initial = cache.get(ref)
        if initial is None:
            initial = initial_state(self.library.scene(trial.floor_plan), trial)
            initial.view()  # computed once, shared by every reset's copy
            cache[ref] = initial
            while len(cache) > STATE_CACHE_SIZE:
                cache.popitem(last=False)
        else:
            cache.move_to_end(ref)
        self._trial = trial
        self._state = initial.copy()
        self._steps = self._failures = 0
        self._done = False
        self._check = None
        return self.observation()

    @property
    def state(self) -> State:
        """The current task state (after a reset)."""
        if self._state is None:
            raise RuntimeError("AlfredEnv: call reset() first")
        return self._state

    @property
    def trial(self) -> Trial:
        """The current trial (after a reset)."""
        if self._trial is None:
            raise RuntimeError("AlfredEnv: call reset() first")
        return self._trial

    # acting ------------------------------------------------------------------------------
    def observation(self) -> np.ndarray:
        """The current observation, a fresh [ROWS, FEATURES] uint8 array."""
        state = self.state
        observation = state.view().observation.copy()
        observation[0, FEATURES - 1] = state.last_failed
        return observation

    def step(self, action: int, argument: int = NO_ARGUMENT) -> StepResult:
        """Execute one action; failures return ``success=False`` with the reason."""
        state = self.state
        if self._done:
            return StepResult(self.observation(), False, "episode is over", done=True)
        try:
            reason = execute(state, int(action), int(argument))
        except (TypeError, ValueError, OverflowError) as error:
            reason = f"bad action ({action!r}, {argument!r}): {error}"
        self._steps += 1
        state.last_failed = bool(reason)
        if reason:
            self._failures += 1
        self._done = (
            (int(action) == STOP and not reason)
            or self._steps >= self.max_steps
            or self._failures >= self.max_failures
        )
        return StepResult(self.observation(), not reason, reason, done=self._done)

    def goal_reached(self) -> bool:
        """Whether the current state satisfies the trial's goal."""
        trial = self.trial
        assert trial.task_type is not None and trial.pddl is not None
        return goal_satisfied(self.state, trial.task_type, trial.pddl)

    def replay(self, episode: Episode, until_step: int) -> np.ndarray:
        """Reset to ``episode`` and execute its first ``until_step`` expert actions; they do not
        count against the step and failure limits."""
        self.reset(episode)
        state = self.state
        for t in range(until_step):
            state.last_failed = bool(
                execute(state, int(episode.actions[t]), int(episode.action_args[t]))
            )
        return self.observation()

    def start_subtask(self, episode: Episode, index: int) -> None:
        """Arm the check of subtask ``index`` of ``episode`` on the current state."""
        subtask = episode.subtasks[index]
        subgoals = self.trial.subgoals_within(subtask.start, subtask.end)
        if not subgoals:
            raise ValueError(f"episode {episode.episode_id!r}: subtask {index} covers no subgoal")
        self._check = SubgoalCheck.arm(self.state, subgoals)

    def start_subgoal(self, index: int) -> None:
        """Arm the check of plan subgoal ``index`` of the current trial."""
        self._check = SubgoalCheck.arm(self.state, [self.trial.subgoals[index]])

    def subtask_done(self) -> bool:
        """Whether the armed subtask's condition holds."""
        if self._check is None:
            raise RuntimeError("AlfredEnv: call start_subtask() first")
        return self._check.done(self.state)

    def describe(self) -> str:
        """The current view as a short text."""
        return describe(self.state)

    def navigate(self, target: str) -> list[tuple[int, int]] | None:
        """Navigation actions that bring an object of ``target`` in reach.

        ``target`` is a class name, a human name ("garbage can") or a template instruction
        ("Go to the garbage can"); None when it names no class or no pose reaches one.
        """
        text = target.strip().rstrip(".")
        lowered = text.lower()
        for prefix in ("go to the ", "go to a ", "go to "):
            if lowered.startswith(prefix):
                text = text[len(prefix) :]
                break
        name = lookup_class(text)
        if name is None:
            return None
        classes = {CLASS_ID[name]}
        if name in SLICES:
            classes.add(CLASS_ID[SLICES[name][0]])
        path = shortest_path(self.state, classes)
        return None if path is None else [(action, NO_ARGUMENT) for action in path]

    @property
    def done(self) -> bool:
        """Whether the episode has ended (Stop or a limit)."""
        return self._done
