"""Symbolic ALFRED: a CPU simulator rebuilt from the real ALFRED trajectory data.

Modules, in the order the data flows:

- ``paths``: where the data lives (``--alfred-root`` or ``$SLHSP_ALFRED``) and its folders;
- ``trial``: reading and validating ``traj_data.json`` (full release or stripped files);
- ``objects``: the fixed table of 116 object classes and what each class can do;
- ``scene``: per-floor-plan reconstruction (cells, static objects, interaction poses), cached
  in a ``SceneLibrary`` shared by any number of environments;
- ``containment`` and ``state``: a trial's initial state; ``actions``: the 13 actions;
- ``view``: the egocentric observation tensor and its text; ``goals``: goal and subgoal checks;
- ``navigator``: shortest paths to a pose with an object of a class in reach;
- ``env``: :class:`AlfredEnv`, the project's Environment; ``gym_env``: ``slhsp/AlfredSym-v0``;
- ``replay``, ``episodes``, ``batch``: the expert replayed, training episodes, worker processes;
- ``render``: top-down pictures; ``fuzz``: invariants and random testing; ``bench``: timings.
"""

from slhsp.envs.alfred.actions import ACTIONS
from slhsp.envs.alfred.env import ACTION_SPACE, OBSERVATION_SPEC, AlfredEnv
from slhsp.envs.alfred.objects import CLASSES
from slhsp.envs.alfred.scene import SceneLibrary

__all__ = ["ACTIONS", "ACTION_SPACE", "CLASSES", "OBSERVATION_SPEC", "AlfredEnv", "SceneLibrary"]
