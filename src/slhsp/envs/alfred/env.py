"""The symbolic ALFRED environment behind the project's :class:`Environment` contract.

``AlfredEnv.reset(episode)`` sets up the trial named by the episode's ``info`` (split, task,
trial); ``step(action, argument)`` executes one of the 13 actions (an interaction names an
object class id); the episode ends on Stop, after ``max_steps`` actions or ``max_failures``
failed ones (ALFRED's limits: 1000 and 10). For subtask evaluation, ``replay(episode, t)``
executes the expert's first t actions (they do not count against the limits) and
``start_subtask(episode, j)`` arms the check of subtask j. Subgoals are checked as ALFRED
checks them (:mod:`slhsp.envs.alfred.subgoals`): in a whole task the expert plan's subgoal
index advances after every step whose check holds (``subgoals_completed``; with
``pose_free=True`` the index that also passes a GotoLocation once the subgoal after it holds),
and the goal conditions are ALFRED's (``goal_conditions``, the GC metric).

Navigators for "+nav" (``navigator=``): ``pose`` goes to the target pose of the expert
plan's GotoLocation that the instruction names (the first not yet reached whose class
matches; else as ``scene``), ``scene`` reads only the scene and the planned instructions: it
goes to where the object the next instruction acts on is in reach, choosing the instance the
interaction that follows then acts on; ``expert`` replays the expert's own GotoLocation
actions (for ceilings: the agent must stand where the expert stood).

Many environments share one :class:`~slhsp.envs.alfred.scene.SceneLibrary` (``AlfredEnv.many``):
scenes and initial task states are built once and copied on reset, so hundreds of environments
can step in lockstep in one process.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.envs.alfred.actions import ACTIONS, INTERACTIONS, STOP, execute
from slhsp.envs.alfred.goals import goal_conditions, goal_satisfied
from slhsp.envs.alfred.mentions import mention_spans
from slhsp.envs.alfred.navigator import path_to_pose
from slhsp.envs.alfred.objects import CLASS_ID, CLASSES, lookup_class
from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.replay import expert_actions
from slhsp.envs.alfred.scene import SceneLibrary
from slhsp.envs.alfred.scene_navigator import scene_path, target_classes
from slhsp.envs.alfred.state import State, initial_state
from slhsp.envs.alfred.subgoals import SubgoalProgress
from slhsp.envs.alfred.trial import Subgoal, Trial
from slhsp.envs.alfred.view import FEATURES, ROWS, VOCAB_SIZES, describe
from slhsp.envs.base import ActionSpace, Environment, ObservationSpec, StepResult

ACTION_SPACE = ActionSpace(actions=ACTIONS, arguments=CLASSES, interactions=INTERACTIONS)
OBSERVATION_SPEC = ObservationSpec(
    kind="categorical", shape=(ROWS, FEATURES), dtype="uint8", vocab_sizes=VOCAB_SIZES
)
STATE_CACHE_SIZE = 512
"""Initial task states kept per library (each a few kB)."""
NAVIGATORS = ("pose", "scene", "expert")
"""The navigators ``AlfredEnv.navigate`` can be (see the module docstring)."""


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
        navigator: str = "pose",
    ) -> None:
        if navigator not in NAVIGATORS:
            raise ValueError(f"unknown navigator {navigator!r}; known: {', '.join(NAVIGATORS)}")
        self.library = library if library is not None else SceneLibrary(alfred_root)
        self.navigator = navigator
        self.max_steps = max_steps
        self.max_failures = max_failures
        self._state: State | None = None
        self._trial: Trial | None = None
        self._steps = 0
        self._failures = 0
        self._done = False
        self._progress: SubgoalProgress | None = None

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
        self._progress = SubgoalProgress(self._state, trial.subgoals)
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
        if self._progress is not None:
            self._progress.update(state, int(action))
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

    def goal_conditions(self) -> tuple[int, int]:
        """(goal conditions met, goal conditions) of the trial's goal now (ALFRED's GC)."""
        trial = self.trial
        assert trial.task_type is not None and trial.pddl is not None
        return goal_conditions(self.state, trial.task_type, trial.pddl)

    def subgoals_completed(self, pose_free: bool = False) -> int | None:
        """How many subgoals of the expert plan have been completed in order (ALFRED's
        subgoal index; in subtask mode counted from the armed subtask's first subgoal);
        ``pose_free``: a GotoLocation also counts once the subgoal after it is completed
        (:mod:`slhsp.envs.alfred.subgoals`)."""
        if self._progress is None:
            return None
        return self._progress.pose_free if pose_free else self._progress.completed

    def subgoal_kind(self, index: int) -> str:
        """The kind of the expert plan's subgoal ``index`` ("" past the end)."""
        subgoals = self.trial.subgoals
        return subgoals[index].kind if 0 <= index < len(subgoals) else ""

    def subtask_subgoals(self, episode: Episode) -> list[tuple[int, int]]:
        """(first, last) plan subgoal index of each subtask of ``episode`` (of this trial)."""
        spans = []
        for subtask in episode.subtasks:
            inside = self.trial.subgoals_within(subtask.start, subtask.end)
            if not inside:
                raise ValueError(f"episode {episode.episode_id!r}: a subtask covers no subgoal")
            spans.append((inside[0].index, inside[-1].index))
        return spans

    def is_navigation(self, text: str) -> bool:
        """Whether ``text`` is a "Go to the X" instruction naming a known class."""
        if not text.strip().lower().startswith("go to"):
            return False
        return _goto_class(text, self.state) is not None

    def replay(self, episode: Episode, until_step: int) -> np.ndarray:
        """Reset to ``episode`` and execute its first ``until_step`` expert actions; they do not
        count against the step and failure limits."""
        self.reset(episode)
        state = self.state
        for t in range(until_step):
            state.last_failed = bool(
                execute(state, int(episode.actions[t]), int(episode.action_args[t]))
            )
        self._progress = None  # the expert's steps are not tracked; start_subtask arms
        return self.observation()

    def start_subtask(self, episode: Episode, index: int) -> None:
        """Arm the check of subtask ``index`` of ``episode`` on the current state."""
        subtask = episode.subtasks[index]
        subgoals = self.trial.subgoals_within(subtask.start, subtask.end)
        if not subgoals:
            raise ValueError(f"episode {episode.episode_id!r}: subtask {index} covers no subgoal")
        self.start_subgoals(subgoals[0].index, subgoals[-1].index)

    def start_subgoals(self, first: int, last: int) -> None:
        """Arm ALFRED's checks of plan subgoals ``first..last`` (inclusive), in order."""
        self._progress = SubgoalProgress(self.state, self.trial.subgoals, first, last)

    def subtask_done(self) -> bool:
        """Whether every subgoal of the armed subtask has been completed."""
        if self._progress is None:
            raise RuntimeError("AlfredEnv: call start_subtask() first")
        return self._progress.done

    def describe(self) -> str:
        """The current view as a short text."""
        return describe(self.state)

    def navigate(self, target: str, following: str | None = None) -> list[tuple[int, int]] | None:
        """Navigation actions for the instruction ``target`` by this env's navigator.

        ``target`` is a class name, a human name ("garbage can") or a template instruction
        ("Go to the garbage can"); ``following`` is the planned instruction after it (the
        ``scene`` navigator goes to what that one acts on). None when ``target`` names no class
        or no pose can be reached.
        """
        name = _goto_class(target, self.state)
        if name is None:
            return None
        state = self.state
        state.preferred = ()
        classes = target_classes(name)
        path: list[int] | None = None
        if self.navigator in ("pose", "expert"):
            subgoal = self._next_goto(classes)
            if subgoal is not None and self.navigator == "expert":
                return self._expert_steps(subgoal)
            if subgoal is not None:
                assert subgoal.location is not None
                path = path_to_pose(state, subgoal.location)
        if path is None:
            path = scene_path(self.state, name, following)
        return None if path is None else [(action, NO_ARGUMENT) for action in path]

    def navigation_refusal(self, text: str) -> str:
        """``absent`` when no object of the class ``text`` names is in the scene, else
        ``unreachable``."""
        name = _goto_class(text, self.state)
        if name is None:
            return "absent"
        state = self.state
        present = np.isin(state.classes[state.active], list(target_classes(name)))
        return "unreachable" if bool(present.any()) else "absent"

    def lacks(self, text: str) -> bool:
        """Whether an object the instruction ``text`` names is of no class the scene holds now
        (a slice before anything was sliced, a butter knife in a room with only a knife)."""
        return names_absent(self.state, text)

    def _next_goto(self, classes: set[int]) -> Subgoal | None:
        """The first GotoLocation of the expert plan not yet reached whose class is one of
        ``classes``."""
        start = self._progress.completed if self._progress is not None else 0
        for subgoal in self.trial.subgoals[start:]:
            if subgoal.kind == "GotoLocation" and CLASS_ID[subgoal.target] in classes:
                return subgoal
        return None

    def _expert_steps(self, subgoal: Subgoal) -> list[tuple[int, int]]:
        """The expert's own actions of ``subgoal``."""
        actions, arguments = expert_actions(self.trial)
        first, last = self.trial.subgoal_spans()[subgoal.index]
        return [(int(actions[t]), int(arguments[t])) for t in range(first, last + 1)]

    @property
    def done(self) -> bool:
        """Whether the episode has ended (Stop or a limit)."""
        return self._done


def names_absent(state: State, text: str) -> bool:
    """Whether ``text`` names an object of which ``state`` holds no instance of any class its
    words can mean."""
    present = set(np.unique(state.classes[state.active]).tolist())
    for _, _, _, names in mention_spans(text):
        if not set().union(*(target_classes(name) for name in names)) & present:
            return True
    return False


def _goto_class(text: str, state: State) -> str | None:
    """The class a navigation instruction names: a class's own name where the scene has
    it; else, in a "Go to the X", the class the scene has among those X's words can mean
    ("the lamp": the scene's floor lamp; "the kitchen counter": the counter); else the
    class named (absent from the scene) or None."""
    name, words = _goto_words(text)
    if not text.strip().lower().startswith("go to"):
        return name
    present = {CLASSES[c] for c in np.unique(state.classes[state.active])}
    if name in present:
        return name
    # X must be one name and nothing else: "Go to the fridge, open the door" is no Go to
    spans = [(a, b, c) for a, b, _, c in mention_spans(words) if (a, b) == (0, len(words))]
    meant = sorted(spans[0][2] & present) if spans else []
    if meant:
        return meant[0]
    return name if name is not None or not spans else min(spans[0][2])


def _goto_words(text: str) -> tuple[str | None, str]:
    """(the class X names by its own or human name, else None; X) of "Go to the X" (or X)."""
    text = text.strip().rstrip(".")
    lowered = text.lower()
    for prefix in ("go to the ", "go to a ", "go to "):
        if lowered.startswith(prefix):
            text = text[len(prefix) :]
            break
    return lookup_class(text), text
