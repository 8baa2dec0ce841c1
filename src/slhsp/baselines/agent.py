"""The baselines' agents: the lockstep agent with a text-conditioned policy as its controller.

- seq2seq2seq and the pseudo-label baseline: SLHSP's describer plans, the
  instruction-conditioned policy (``network.py``) acts greedily from the current instruction's
  encoded tokens and the whole history, and the separator ends each subtask exactly as in
  SLHSP. The only difference to SLHSP's agent is the controller.
- seq2seq: every step reads the goal (:class:`~slhsp.agent.planners.GoalPlanner`); no plan and
  no separator: an episode runs until the policy takes the environment's Stop action (ALFRED;
  on BabyAI the environment ends it) or the caller stops it. In low-level mode (subtask
  evaluation, ``start(goals, instructions=...)``) it still reads the goal, not the instruction
  (it never saw instructions), and its subtask ends only at ``max_subtask_steps`` or when the
  caller stops it (the environment's subtask check).

Both take the environment's Stop action as the end of the episode (reason ``stop_action``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import Tensor

from slhsp.agent.instructions import check_source, subtask_texts
from slhsp.agent.lockstep import LockstepAgent
from slhsp.agent.parts import (
    ControllerRows,
    NoTerminator,
    PrefixBatch,
    Terminator,
    action_rule,
    argument_rules,
    arrival_rule,
)
from slhsp.agent.planners import DescriberPlanner, GoalPlanner
from slhsp.agent.policy import Predictions, TeacherForced
from slhsp.agent.separator import SeparatorTerminator
from slhsp.agent.texts import TextIds
from slhsp.baselines.examples import stop_action
from slhsp.baselines.methods import STAGES
from slhsp.baselines.network import TextConditionedPolicy, build_policy
from slhsp.baselines.teacher_forcing import teacher_forced_predictions
from slhsp.config import AgentConfig, read_run_config
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.envs.base import ActionSpace
from slhsp.models.observation import previous_actions
from slhsp.models.planning import InstructionWriter
from slhsp.training.examples import collate_text
from slhsp.training.run import RunModels, load_models, require_stage
from slhsp.training.trainer import load_weights

POLICY = "policy"


@dataclass
class TextRows(ControllerRows):
    """The policy's caches, previous action and encoded text of each running episode."""

    memory: Tensor | None = None  # [R, L, D] token features of the current text
    memory_mask: Tensor | None = None  # [R, L] real tokens


class TextController:
    """An instruction-conditioned policy (``reads_goal``: the flat policy, conditioned on the
    goal whatever the instruction)."""

    def __init__(
        self,
        policy: TextConditionedPolicy,
        texts: TextIds,
        reads_goal: bool,
        space: ActionSpace,
        describer: InstructionWriter | None = None,
    ) -> None:
        self.policy = policy.to(texts.device).eval()
        self.texts = texts
        self.reads_goal = reads_goal
        self.describer = describer  # the "describer" source of teacher forcing
        self.start_token = policy.actions.start
        self.space = space
        self.stop_action = stop_action(space)

    def start(self, goals: Sequence[str]) -> TextRows:
        """Fresh caches, the start token and an empty text memory."""
        count, device, width = len(goals), self.texts.device, self.texts.max_tokens
        return TextRows(
            caches=self.policy.decoder.new_caches(),
            previous_action=torch.full((count,), self.start_token, device=device),
            previous_argument=torch.full((count,), NO_ARGUMENT, device=device),
            memory=torch.zeros(count, width, self.policy.d_model, device=device),
            memory_mask=torch.zeros(count, width, dtype=torch.bool, device=device),
        )

    def feed(self, rows: ControllerRows, goals: Sequence[str], prefix: PrefixBatch) -> None:
        """Run the prefixes through the decoder, each segment reading its own text."""
        texts = prefix.texts
        if self.reads_goal:
            texts = [[goal] * len(row) for goal, row in zip(goals, texts, strict=True)]
        text, text_mask = self._segment_tokens(texts)
        memory, memory_mask = self.policy.segment_memory(text, text_mask, prefix.segments)
        previous, previous_args = previous_actions(
            prefix.actions, prefix.arguments, self.policy.actions.start
        )
        inputs = self.policy.step_inputs(prefix.observations, previous, previous_args)
        self.policy(inputs, prefix.positions, prefix.valid, memory, memory_mask, rows.caches)

    def _segment_tokens(self, texts: list[list[str]]) -> tuple[Tensor, Tensor]:
        """Token ids [B, J, L] of each episode's segment texts, and their mask."""
        count = max(len(row) for row in texts)
        flat = [row[j] if j < len(row) else None for row in texts for j in range(count)]
        ids, _ = collate_text([self.texts(t) if t is not None else () for t in flat])
        ids = ids.view(len(texts), count, -1).to(self.texts.device)
        return ids, ids != 0

    def condition(
        self,
        rows: ControllerRows,
        which: Tensor,
        goals: list[str],
        instructions: list[str],
        observations: Tensor,
    ) -> None:
        """Encode the text each of these rows follows now into its memory (the observation is
        not read)."""
        assert isinstance(rows, TextRows)
        assert rows.memory is not None and rows.memory_mask is not None
        ids, mask = self.texts.batch(goals if self.reads_goal else instructions)
        encoded = self.policy.encode_texts(ids, mask)
        width = ids.shape[1]
        rows.memory[which] = 0.0
        rows.memory[which, :width] = encoded
        rows.memory_mask[which] = False
        rows.memory_mask[which, :width] = mask

    def step(
        self, rows: ControllerRows, observations: Tensor, positions: Tensor
    ) -> tuple[Tensor, Tensor | None]:
        """Action and argument logits of one step, from the text each episode follows."""
        assert isinstance(rows, TextRows)
        assert rows.memory is not None and rows.memory_mask is not None
        assert rows.previous_action is not None and rows.previous_argument is not None
        inputs = self.policy.step_inputs(
            observations, rows.previous_action[:, None], rows.previous_argument[:, None]
        )
        valid = torch.ones(positions.shape[0], 1, dtype=torch.bool, device=positions.device)
        return self.policy(
            inputs, positions, valid, rows.memory, rows.memory_mask[:, None, :], rows.caches
        )

    def teacher_forced(self, episodes: Sequence[Episode], instructions: str) -> Predictions:
        """Predicted (actions [T], arguments [T]) per episode given the expert history.

        Each ground-truth subtask reads its plan text, its human instruction or the describer's
        prediction (``instructions``; where the describer ended the plan the actions are -1);
        the flat policy reads the goal at every step (``instructions`` is checked but has
        nothing to choose).
        """
        if self.reads_goal:
            check_source(instructions)
            texts = None
        else:
            texts = subtask_texts(episodes, instructions, self.describer)
        return teacher_forced_predictions(
            self.policy, episodes, self.texts, texts, self.space, self.texts.device
        )


def baseline_agent(
    models: RunModels,
    policy: TextConditionedPolicy,
    flat: bool,
    config: AgentConfig | None = None,
    device: str | torch.device = "cpu",
) -> LockstepAgent:
    """The agent of a baseline: flat (seq2seq) or describer + policy + separator."""
    config = config or models.config.agent
    device = torch.device(device)
    texts = TextIds(models.tokenizer, models.config.model.max_text_tokens, device)
    controller = TextController(policy, texts, flat, models.spaces.action, models.describer)
    terminator: Terminator = NoTerminator()
    if not flat:
        if models.separator is None:
            raise ValueError("this agent needs the run's trained separator")
        terminator = SeparatorTerminator(models.separator, texts)
    planner = (
        GoalPlanner()
        if flat
        else DescriberPlanner(
            models.describer, config.max_subtasks, config.repeat_after_ok, config.plan_beams
        )
        if models.describer is not None
        else None
    )
    chosen = config.boundary_threshold
    threshold = chosen if chosen is not None else models.boundary_threshold
    return LockstepAgent(
        planner, controller, terminator, models.spaces.action, models.spaces.observation,
        config, threshold, device, argument_rules(models, config, steps=not flat),
        arrival_rule(models, config), action_rule(models, config),
    )  # fmt: skip


def load_policy_network(run_dir: Path, models: RunModels, needed_by: str) -> TextConditionedPolicy:
    """A baseline run's trained text-conditioned policy."""
    spaces = models.spaces
    policy = build_policy(
        spaces.observation, spaces.action, len(models.tokenizer), models.config.model
    )
    load_weights(policy, require_stage(Path(run_dir), POLICY, needed_by))
    return policy


def policy_predictor(run_dir: str | Path, sources: Sequence[str]) -> TeacherForced:
    """A baseline's teacher-forced predictor from its policy alone (and its describer when
    ``sources`` has "describer"), on the CPU."""
    flat = read_run_config(Path(run_dir) / "config.yaml").method == "seq2seq"
    models = load_models(
        run_dir, "cpu", ("describer",) if "describer" in sources and not flat else ()
    )
    policy = load_policy_network(Path(run_dir), models, "offline v_exact")
    texts = TextIds(models.tokenizer, models.config.model.max_text_tokens, torch.device("cpu"))
    controller = TextController(policy, texts, flat, models.spaces.action, models.describer)
    return controller.teacher_forced


def load_baseline(
    run_dir: str | Path,
    method: str,
    device: str | torch.device = "cpu",
    config: AgentConfig | None = None,
    with_planner: bool = True,
) -> LockstepAgent:
    """The agent of a trained baseline run (``with_planner=False``: no describer: low level)."""
    flat = method == "seq2seq"
    if method not in STAGES:
        raise ValueError(f"unknown baseline {method!r}; baselines: {', '.join(STAGES)}")
    if flat:
        stages: tuple[str, ...] = ()
    else:
        stages = ("separator", "describer") if with_planner else ("separator",)
    models = load_models(run_dir, device, stages)
    if models.config.method != method:
        raise ValueError(f"{run_dir}: trained with method {models.config.method!r}, not {method!r}")
    policy = load_policy_network(Path(run_dir), models, "loading the run")
    return baseline_agent(models, policy, flat, config, device)
