"""Symbolic ALFRED as a gymnasium environment: ``gymnasium.make("slhsp/AlfredSym-v0", ...)``.

Importing this module registers the id (idempotently; nothing is read at import). The data
root comes from the ``alfred_root`` argument, else ``$SLHSP_ALFRED`` when the environment is made.

- observation: the uint8 [32, 14] view of :mod:`slhsp.envs.alfred.view` (a ``Box``);
- action: ``MultiDiscrete([13, 116])``: an action id and an object class id (ignored by the
  five navigation actions and Stop);
- ``reset(seed=..., options={"trial": "split/task/trial", "annotation": k})`` picks a trial of
  ``split`` (at random with the seed, or the one named) and returns its goal text in ``info``;
- reward 1 when the goal holds; ``terminated`` on Stop or the goal, ``truncated`` at ALFRED's
  limits (1000 steps, 10 failed actions); ``info`` holds ``success`` and ``reason`` of the step.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from slhsp.envs.alfred.actions import ACTIONS, INTERACTIONS, STOP
from slhsp.envs.alfred.env import OBSERVATION_SPEC, AlfredEnv
from slhsp.envs.alfred.objects import NUM_CLASSES
from slhsp.envs.alfred.paths import PLAN_SPLITS, check_split
from slhsp.envs.alfred.scene import SceneLibrary

ENV_ID = "slhsp/AlfredSym-v0"


class AlfredSymEnv(gymnasium.Env):
    """One ALFRED task per episode, drawn from a split."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        split: str = "valid_seen",
        alfred_root: str | Path | None = None,
        max_steps: int = 1000,
        max_failures: int = 10,
        render_mode: str | None = None,
        library: SceneLibrary | None = None,
    ) -> None:
        if check_split(split) not in PLAN_SPLITS:
            raise ValueError(f"split {split!r} has no tasks to run (test trials have no plan)")
        self.split = split
        self.library = library if library is not None else SceneLibrary(alfred_root)
        self.env = AlfredEnv(self.library, max_steps=max_steps, max_failures=max_failures)
        self.render_mode = render_mode
        high = np.array(OBSERVATION_SPEC.vocab_sizes, dtype=np.uint8) - 1
        self.observation_space = spaces.Box(
            low=0, high=np.broadcast_to(high, OBSERVATION_SPEC.shape).copy(), dtype=np.uint8
        )
        self.action_space = spaces.MultiDiscrete([len(ACTIONS), NUM_CLASSES])
        self._goal = ""

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start a task: the trial named in ``options`` or one drawn with the seed."""
        super().reset(seed=seed)
        options = options or {}
        refs = self.library.refs(self.split)
        if not refs:
            raise ValueError(f"{self.library.root}: split {self.split} has no trials")
        if "trial" in options:
            ref = self.library.find(self.split, str(options["trial"]))
        else:
            ref = refs[int(self.np_random.integers(len(refs)))]
        observation = self.env.reset_trial(ref)
        annotations = self.env.trial.annotations
        k = int(options.get("annotation", self.np_random.integers(max(1, len(annotations)))))
        self._goal = annotations[k].task_desc.strip() if annotations else ""
        return observation, {"goal": self._goal, "trial": ref.key, "annotation": k}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Execute ``[action id, class id]``."""
        action_id, argument = (int(v) for v in np.asarray(action).reshape(-1)[:2])
        if action_id not in INTERACTIONS:
            argument = -1
        result = self.env.step(action_id, argument)
        goal = self.env.goal_reached()
        terminated = goal or (action_id == STOP and result.success)
        truncated = result.done and not terminated
        info = {"success": result.success, "reason": result.reason, "goal_reached": goal}
        return result.observation, float(goal), terminated, truncated, info

    def render(self) -> str | None:
        """The view as text (``render_mode="ansi"``)."""
        if self.render_mode == "ansi":
            return f"goal: {self._goal}\n{self.env.describe()}"
        return None


def register() -> None:
    """Register ``slhsp/AlfredSym-v0`` with gymnasium (a no-op when already registered)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=f"{__name__}:AlfredSymEnv")


register()
