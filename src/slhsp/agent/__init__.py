"""Agents that step many episodes in lockstep, composed of parts (``lockstep``, ``parts``).

- ``policy``: the contract every agent satisfies (``Policy``), its ``AgentState`` and ``Prefix``;
- ``lockstep``: ``LockstepAgent``, the bookkeeping done once for every method;
- ``parts``: the protocols of its parts (planner, controller, terminator);
- ``planners``, ``skills``, ``separator``: the describer, SLHSP's skill prior + decoder, and the
  separator as those parts; ``hierarchical``: SLHSP's agent from a run folder;
- ``instructions``, ``teacher_forcing``: the texts of teacher-forced evaluation and SLHSP's
  teacher-forced predictions; ``gym``: one episode in a gymnasium environment.
"""

from slhsp.agent.hierarchical import HierarchicalAgent
from slhsp.agent.lockstep import LockstepAgent
from slhsp.agent.policy import AgentState, Policy, Prefix

__all__ = ["AgentState", "HierarchicalAgent", "LockstepAgent", "Policy", "Prefix"]
