"""SLHSP's agent: describer -> skill prior -> skill decoder, the separator ends subtasks.

A :class:`~slhsp.agent.lockstep.LockstepAgent` with SLHSP's parts: the describer plans
(:class:`~slhsp.agent.planners.DescriberPlanner`), the skill prior and decoder act
(:class:`~slhsp.agent.skills.SkillController`) and the separator ends subtasks above the
threshold the separator stage chose on held-out data (``agent.boundary_threshold`` overrides
it). Example (the same lockstep loop as ``slhsp evaluate``)::

    from slhsp.agent import HierarchicalAgent
    from slhsp.data.store import load_episodes
    from slhsp.envs.babyai import BabyAIEnv
    from slhsp.evaluation.online import run_tasks

    agent = HierarchicalAgent.load("runs/babyai")
    episodes = load_episodes("data/babyai/valid.npz")[:16]
    outcomes = run_tasks(agent, [BabyAIEnv() for _ in episodes], episodes)
    print(sum(o.success for o in outcomes) / len(outcomes))
"""

from __future__ import annotations

from pathlib import Path

import torch

from slhsp.agent.lockstep import LockstepAgent
from slhsp.agent.parts import action_rule, argument_rules, arrival_rule
from slhsp.agent.planners import DescriberPlanner
from slhsp.agent.separator import SeparatorTerminator
from slhsp.agent.skills import SkillController
from slhsp.agent.texts import TextIds
from slhsp.config import AgentConfig
from slhsp.training.run import RunModels, load_models


class HierarchicalAgent(LockstepAgent):
    """The lockstep agent built from the networks of an SLHSP run folder."""

    def __init__(
        self,
        models: RunModels,
        config: AgentConfig | None = None,
        device: str | torch.device = "cpu",
        seed: int = 0,
    ) -> None:
        needed = ("separator", "skills", "prior")
        missing = [name for name in needed if getattr(models, name) is None]
        if missing:
            raise ValueError(f"the agent needs the trained {', '.join(missing)} network(s)")
        assert models.separator is not None
        config = config or models.config.agent
        device = torch.device(device)
        texts = TextIds(models.tokenizer, models.config.model.max_text_tokens, device)
        generator = torch.Generator(device=device).manual_seed(seed)
        chosen = config.boundary_threshold
        super().__init__(
            DescriberPlanner(
                models.describer, config.max_subtasks, config.repeat_after_ok, config.plan_beams
            )
            if models.describer is not None
            else None,
            SkillController(models, texts, config.sample_skill, generator),
            SeparatorTerminator(models.separator, texts),
            models.spaces.action,
            models.spaces.observation,
            config,
            chosen if chosen is not None else models.boundary_threshold,
            device,
            argument_rules(models, config),
            arrival_rule(models, config),
            action_rule(models, config),
        )
        self.models = models

    @classmethod
    def load(
        cls,
        run_dir: str | Path,
        device: str | torch.device = "cpu",
        config: AgentConfig | None = None,
        with_describer: bool = True,
    ) -> HierarchicalAgent:
        """The agent of a trained run (``with_describer=False``: low-level mode only)."""
        stages = ("separator", "skills", "prior", "describer")
        if not with_describer:
            stages = stages[:3]
        return cls(load_models(run_dir, device, stages), config, device)
