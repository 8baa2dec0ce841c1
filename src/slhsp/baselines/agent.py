"""The baselines' agents: SLHSP's lockstep agent with a text-conditioned low-level policy.

``InstructionAgent`` (seq2seq2seq and the pseudo-label baseline) is
:class:`~slhsp.agent.HierarchicalAgent` with the skill prior and skill decoder replaced by the
instruction-conditioned policy (``network.py``): the describer writes the plan, the policy
acts greedily from the current instruction's encoded tokens and the whole history, and the
separator ends each subtask exactly as in SLHSP. Planning, separator, external control
(``stop``, ``end_subtask``, ``force_instruction``, forced actions) and the batched bookkeeping
are SLHSP's; this module supplies the low-level parts: the decoder step with its key/value
caches, the expert prefix, the conditioning of each episode and the compaction of finished
ones.

``FlatAgent`` (seq2seq) conditions every step on the goal and has no plan and no separator:
an episode runs until the policy takes the environment's Stop action (ALFRED; on BabyAI the
environment ends it) or the caller stops it. In low-level mode (subtask evaluation,
``start(goals, instructions=...)``) it still reads the goal, not the instruction (it never saw
instructions), and its subtask ends only at ``max_subtask_steps`` or when the caller stops it
(the environment's subtask check).

Both take the environment's Stop action as the end of the episode (reason ``stop_action``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from slhsp.agent import AgentState, HierarchicalAgent, Prefix
from slhsp.baselines.examples import stop_action
from slhsp.baselines.network import TextConditionedPolicy, build_policy
from slhsp.baselines.stages import BASELINE_STAGES, POLICY
from slhsp.baselines.teacher_forcing import teacher_forced_predictions
from slhsp.config import AgentConfig
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.data.text import encode_texts
from slhsp.evaluation.teacher_forcing import Predictions, check_source, subtask_texts
from slhsp.models.observation import previous_actions
from slhsp.training.examples import StepsExample, collate_steps, collate_text, segment_ids
from slhsp.training.run import RunModels, load_models, require_stage
from slhsp.training.trainer import load_weights

STOP_ACTION = "stop_action"


@dataclass
class InstructionState(AgentState):
    """``AgentState`` plus the encoded text each running episode follows (one row each)."""

    memory: Tensor | None = None  # [R, L, D] token features of the current text
    memory_mask: Tensor | None = None  # [R, L] real tokens


class InstructionAgent(HierarchicalAgent):
    """Describer -> instruction-conditioned policy; the separator ends subtasks."""

    def __init__(
        self,
        models: RunModels,
        policy: TextConditionedPolicy,
        config: AgentConfig | None = None,
        device: str | torch.device = "cpu",
        seed: int = 0,
    ) -> None:
        if models.separator is None and not self._plans_itself:
            raise ValueError("this agent needs the run's trained separator")
        # HierarchicalAgent asks for the skill networks: the policy stands in for them there
        separator = models.separator if models.separator is not None else policy
        stand_in = replace(models, separator=separator, skills=policy, prior=policy)
        super().__init__(stand_in, config, device, seed)  # type: ignore[arg-type]
        self.models = models
        self.policy = policy.to(self.device).eval()
        self.stop_action = stop_action(self.space)
        self.text_length = models.config.model.max_text_tokens
        self._token_cache: dict[str, tuple[int, ...]] = {}

    # ---- starting ---------------------------------------------------------------------------

    _state_type = InstructionState

    def _start_networks(
        self,
        state: AgentState,
        prefixes: list[Prefix | None],
        instructions: Sequence[str] | None,
    ) -> None:
        """Fresh caches, start tokens and empty text memory, then the expert prefixes fed."""
        assert isinstance(state, InstructionState)
        count = len(state.goals)
        if self.models.separator is not None:
            state.separator_caches = self.models.separator.start(*self._text(state.goals))
        state.decoder_caches = self.policy.decoder.new_caches()
        state.previous_action = torch.full((count,), self.policy.actions.start, device=self.device)
        state.previous_argument = torch.full((count,), NO_ARGUMENT, device=self.device)
        state.memory = torch.zeros(count, self.text_length, self.policy.d_model, device=self.device)
        state.memory_mask = torch.zeros(
            count, self.text_length, dtype=torch.bool, device=self.device
        )
        if any(p is not None and len(p) for p in prefixes):
            self._feed_history(state, prefixes, instructions)

    def _segment_text(self, state: AgentState, i: int, j: int, current: str | None) -> str:
        """The text conditioning segment ``j`` of episode ``i``'s expert prefix."""
        done = state.plans[i]  # the prefix's subtasks (the current instruction comes later)
        return done[j] if j < len(done) else current or ""

    def _conditioning(self, state: AgentState, i: int) -> str:
        """The text episode ``i`` follows now."""
        return state.instructions[i] or ""

    def _feed_history(
        self,
        state: InstructionState,
        prefixes: list[Prefix | None],
        instructions: Sequence[str] | None,
    ) -> None:
        """Run the expert prefixes through the decoder (and separator) caches in one pass."""
        shape = tuple(self.models.spaces.observation.shape)
        blank = StepsExample(np.zeros((1, *shape)), np.zeros(1, np.int64), np.full(1, NO_ARGUMENT))
        examples, segments, texts, lengths = [], [], [], []
        for i, prefix in enumerate(prefixes):
            current = instructions[i] if instructions is not None else None
            if prefix is None or len(prefix) == 0:  # one padded step, hidden by the mask
                examples.append(blank)
                segments.append(torch.zeros(1, dtype=torch.long))
                texts.append([""])
                lengths.append(0)
                continue
            ends = prefix.ends or (len(prefix) - 1,)
            examples.append(StepsExample(prefix.observations, prefix.actions, prefix.arguments))
            segments.append(torch.from_numpy(segment_ids(ends, len(prefix))))
            texts.append([self._segment_text(state, i, j, current) for j in range(len(ends))])
            lengths.append(len(prefix))
        batch = {k: v.to(self.device) for k, v in collate_steps(examples).items()}
        has = torch.as_tensor(lengths, device=self.device) > 0
        valid = batch["step_valid"] & has[:, None]
        segs = torch.nn.utils.rnn.pad_sequence(segments, batch_first=True, padding_value=-1)
        segs = torch.where(valid, segs.to(self.device), -1)
        text, text_mask = self._segment_tokens(texts)
        memory, memory_mask = self.policy.segment_memory(text, text_mask, segs)
        actions, arguments = batch["actions"], batch["arguments"]
        previous, previous_args = previous_actions(actions, arguments, self.policy.actions.start)
        inputs = self.policy.step_inputs(batch["observations"], previous, previous_args)
        positions = torch.arange(actions.shape[1], device=self.device).expand_as(actions)
        self.policy(inputs, positions, valid, memory, memory_mask, state.decoder_caches)
        if self.models.separator is not None:
            self.models.separator.extend(
                batch["observations"], actions, arguments, positions, valid, state.separator_caches
            )
        last = (torch.as_tensor(lengths, device=self.device) - 1).clamp(min=0)
        rows = torch.arange(len(lengths), device=self.device)
        assert state.previous_action is not None and state.previous_argument is not None
        state.previous_action = torch.where(has, actions[rows, last], state.previous_action)
        state.previous_argument = torch.where(has, arguments[rows, last], state.previous_argument)
        state.steps[:] = lengths

    def _segment_tokens(self, texts: list[list[str]]) -> tuple[Tensor, Tensor]:
        """Token ids [B, J, L] of each episode's segment texts, and their mask."""
        count = max(len(row) for row in texts)
        flat = [row[j] if j < len(row) else None for row in texts for j in range(count)]
        ids, _ = collate_text([self._text_ids(t) if t is not None else () for t in flat])
        ids = ids.view(len(texts), count, -1).to(self.device)
        return ids, ids != 0

    # ---- acting -----------------------------------------------------------------------------

    def act(
        self,
        state: AgentState,
        observations: Sequence[np.ndarray | None] | np.ndarray,
        forced_actions: Sequence[int] | None = None,
        forced_arguments: Sequence[int] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actions [B] and arguments [B] (-1 for done episodes); Stop ends an episode."""
        actions, arguments = super().act(state, observations, forced_actions, forced_arguments)
        if self.stop_action is not None:
            for i in np.flatnonzero(actions == self.stop_action):
                if not state.done[i]:
                    self._finish(state, int(i), STOP_ACTION)
        return actions, arguments

    def _step_logits(
        self, state: AgentState, observations: Tensor, positions: Tensor
    ) -> tuple[Tensor, Tensor | None]:
        """Action and argument logits of one step, from the text each episode follows."""
        assert isinstance(state, InstructionState)
        assert state.memory is not None and state.memory_mask is not None
        assert state.previous_action is not None and state.previous_argument is not None
        inputs = self.policy.step_inputs(
            observations, state.previous_action[:, None], state.previous_argument[:, None]
        )
        valid = torch.ones(len(state.rows), 1, dtype=torch.bool, device=self.device)
        return self.policy(
            inputs, positions, valid, state.memory, state.memory_mask[:, None, :],
            state.decoder_caches,
        )  # fmt: skip

    # ---- internals --------------------------------------------------------------------------

    def _set_skills(self, state: AgentState, episodes: Sequence[int]) -> None:
        """Encode the text each of these episodes follows now into its memory row."""
        assert isinstance(state, InstructionState)
        assert state.memory is not None and state.memory_mask is not None
        where = {i: row for row, i in enumerate(state.rows)}
        chosen = [i for i in episodes if i in where]
        if not chosen:
            return
        with torch.inference_mode():
            ids, mask = self._text([self._conditioning(state, i) for i in chosen])
            encoded = self.policy.encode_texts(ids, mask)
            rows = torch.as_tensor([where[i] for i in chosen], device=self.device)
            width = ids.shape[1]
            state.memory[rows] = 0.0
            state.memory[rows, :width] = encoded
            state.memory_mask[rows] = False
            state.memory_mask[rows, :width] = mask

    def _compact(self, state: AgentState) -> None:
        """Drop finished episodes from the batched caches and memories."""
        assert isinstance(state, InstructionState)
        keep = [row for row, i in enumerate(state.rows) if not state.done[i]]
        if len(keep) == len(state.rows):
            return
        index = torch.as_tensor(keep, dtype=torch.long, device=self.device)
        for cache in (*state.decoder_caches, *state.separator_caches):
            cache.select(index)
        for name in ("memory", "memory_mask", "previous_action", "previous_argument"):
            value = getattr(state, name)
            assert value is not None
            setattr(state, name, value.index_select(0, index))
        state.rows = [state.rows[row] for row in keep]

    def _text_ids(self, text: str) -> tuple[int, ...]:
        ids = self._token_cache.get(text)
        if ids is None:
            ids = tuple(encode_texts(self.models.tokenizer, [text], self.text_length)[0])
            self._token_cache[text] = ids
        return ids

    # ---- offline ----------------------------------------------------------------------------

    def teacher_forced(
        self, episodes: Sequence[Episode], instructions: str = "plan"
    ) -> Predictions:
        """Predicted (actions [T], arguments [T]) per episode given the expert history.

        Each ground-truth subtask reads its plan text, its human instruction or the describer's
        prediction (``instructions``); where the describer ended the plan the actions are -1.
        """
        texts = subtask_texts(episodes, instructions, self.models.describer)
        return teacher_forced_predictions(
            self.policy, episodes, self._text_ids, texts, self.space, self.device
        )


class FlatAgent(InstructionAgent):
    """seq2seq: every step reads the goal; no plan, no separator."""

    @property
    def _plans_itself(self) -> bool:
        return True

    def _segment_text(self, state: AgentState, i: int, j: int, current: str | None) -> str:
        return state.goals[i]

    def _conditioning(self, state: AgentState, i: int) -> str:
        return state.goals[i]

    def plan(self, state: AgentState) -> list[str | None]:
        """The goal is the one "instruction" of a flat policy (given at the first step)."""
        fresh = [i for i in state.running if state.needs_instruction[i]]
        for i in fresh:
            state.plans[i].append(state.goals[i])
            state.instructions[i] = state.goals[i]
            state.needs_instruction[i] = False
        if fresh:
            self._set_skills(state, fresh)
        return list(state.instructions)

    def _separate(
        self,
        state: AgentState,
        observations: Sequence[np.ndarray | None] | np.ndarray,
        actions: Tensor,
        arguments: Tensor,
    ) -> np.ndarray:
        return np.zeros(len(state.rows), dtype=np.float32)  # no subtask ends from within

    def _end(self, state: AgentState, i: int, reason: str) -> None:
        if state.low_level:  # a subtask evaluation ends at max_subtask_steps or from outside
            super()._end(state, i, reason)
        else:  # the whole episode is one "subtask": it ends at Stop or from outside
            state.subtask_steps[i] = 0

    def teacher_forced(
        self, episodes: Sequence[Episode], instructions: str = "plan"
    ) -> Predictions:
        """Predicted (actions [T], arguments [T]) per episode; every step reads the goal
        (``instructions`` is checked but has nothing to choose: seq2seq reads no instruction)."""
        check_source(instructions)
        return teacher_forced_predictions(
            self.policy, episodes, self._text_ids, None, self.space, self.device
        )


def load_baseline(
    run_dir: str | Path,
    method: str,
    device: str | torch.device = "cpu",
    config: AgentConfig | None = None,
    with_planner: bool = True,
) -> InstructionAgent:
    """The agent of a trained baseline run (``with_planner=False``: no describer: low level)."""
    if method not in BASELINE_STAGES:
        raise ValueError(f"unknown baseline {method!r}; baselines: {', '.join(BASELINE_STAGES)}")
    if method == "seq2seq":
        stages: tuple[str, ...] = ()
    else:
        stages = ("separator", "describer") if with_planner else ("separator",)
    models = load_models(run_dir, device, stages)
    if models.config.method != method:
        raise ValueError(f"{run_dir}: trained with method {models.config.method!r}, not {method!r}")
    spaces = models.spaces
    policy = build_policy(
        spaces.observation, spaces.action, len(models.tokenizer), models.config.model
    )
    load_weights(policy, require_stage(Path(run_dir), POLICY, "loading the run"))
    agent_class = FlatAgent if method == "seq2seq" else InstructionAgent
    return agent_class(models, policy, config, device)
