"""The baselines' low-level policy: p(a_t | text, o_1:t, a_1:t-1), a text-conditioned decoder.

It is SLHSP's skill decoder (``models/skills.SkillDecoder``) with text in place of the skill:
a causal transformer decoder over the whole episode whose input at step t is the observation
embedding + the embedding of the previous action (a start token at t = 0) + the step's
position in the episode, with an action head and, when actions take an object class, an
argument head. Its second (cross-) attention reads the tokens of a text encoded by a language
encoder (``models/language.LanguageEncoder``) instead of one token per skill z; a mask lets
step t attend only to the tokens of its own segment's text. So one pass decodes a whole
episode, each segment with its own text:

- seq2seq: one segment, the goal (p(a_t | I, o_1:t, a_1:t-1));
- seq2seq2seq and the pseudo-label baseline: one segment per subtask, its instruction
  (p(a_t | g_j, o_1:t, a_1:t-1)).

Acting online, ``forward`` with key/value caches (``models/blocks.KVCache``) costs one query
per step; the current text's tokens are the whole cross-attention memory.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from slhsp.config import ModelConfig
from slhsp.envs.base import ActionSpace, ObservationSpec
from slhsp.models.blocks import KVCache, Transformer, causal_mask, sinusoid
from slhsp.models.language import LanguageEncoder
from slhsp.models.loss import LossOutput
from slhsp.models.observation import ActionEmbedding, build_observation_encoder, previous_actions
from slhsp.models.skills import action_accuracy, action_nll


class TextConditionedPolicy(nn.Module):
    """Step inputs and encoded texts -> action (and object-class) logits per step."""

    def __init__(
        self, spec: ObservationSpec, space: ActionSpace, vocab_size: int, config: ModelConfig
    ) -> None:
        super().__init__()
        self.d_model = config.d_model
        self.observations = build_observation_encoder(spec, config.d_model)
        self.actions = ActionEmbedding(space, config.d_model)
        self.language = LanguageEncoder(vocab_size, config)
        self.decoder = Transformer(
            config.d_model, config.n_layers, config.n_heads, config.d_ff, config.dropout, cross=True
        )
        self.action_head = nn.Linear(config.d_model, space.num_actions)
        self.argument_head = (
            nn.Linear(config.d_model, space.num_arguments) if space.num_arguments else None
        )

    # ---- conditioning -------------------------------------------------------------------

    def encode_texts(self, text: Tensor, text_mask: Tensor) -> Tensor:
        """Token features of padded texts."""
        # text, text_mask: [N, L] -> [N, L, D]
        return self.language(text, text_mask)

    def segment_memory(
        self, text: Tensor, text_mask: Tensor, segments: Tensor
    ) -> tuple[Tensor, Tensor]:
        """Cross-attention memory of the segment texts and which steps may read which token."""
        # text, text_mask: [B, J, L]; segments: [B, T] (-1 on padding)
        # -> memory [B, J * L, D], memory_mask [B, T, J * L]
        batch, count, length = text.shape
        real = text_mask.reshape(batch * count, length).any(-1).nonzero().squeeze(-1)
        encoded = self.encode_texts(
            text.reshape(batch * count, length)[real],
            text_mask.reshape(batch * count, length)[real],
        )
        memory = encoded.new_zeros(batch * count, length, self.d_model).index_copy(0, real, encoded)
        owner = torch.arange(count, device=text.device).repeat_interleave(length)  # [J * L]
        memory_mask = (segments[:, :, None] == owner) & text_mask.reshape(batch, 1, count * length)
        return memory.reshape(batch, count * length, self.d_model), memory_mask

    # ---- decoding -----------------------------------------------------------------------

    def step_inputs(
        self, observations: Tensor, previous: Tensor, previous_arguments: Tensor
    ) -> Tensor:
        """The decoder's input tokens: observation embedding + previous action embedding."""
        # observations: [B, P, *obs]; previous, previous_arguments: [B, P] -> [B, P, D]
        return self.observations(observations) + self.actions(previous, previous_arguments)

    def forward(
        self,
        inputs: Tensor,
        positions: Tensor,
        step_valid: Tensor,
        memory: Tensor,
        memory_mask: Tensor,
        caches: list[KVCache] | None = None,
    ) -> tuple[Tensor, Tensor | None]:
        """Logits of the steps ``inputs`` (after the cached ones, with ``caches``)."""
        # inputs: [B, P, D]; positions, step_valid: [B, P]; memory: [B, M, D];
        # memory_mask: [B, P, M] -> action logits [B, P, A], argument logits [B, P, O] or None
        x = inputs + sinusoid(positions, self.d_model)
        mask = causal_mask(inputs.shape[1], inputs.device) & step_valid[:, None, :]
        hidden = self.decoder(x, mask, memory, memory_mask, caches, step_valid)
        arguments = self.argument_head(hidden) if self.argument_head is not None else None
        return self.action_head(hidden), arguments

    def decode(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor | None]:
        """Teacher-forced logits of every step of a collated batch (``examples.collate_policy``)."""
        actions, arguments, step_valid = batch["actions"], batch["arguments"], batch["step_valid"]
        previous, previous_args = previous_actions(actions, arguments, self.actions.start)
        inputs = self.step_inputs(batch["observations"], previous, previous_args)
        memory, memory_mask = self.segment_memory(
            batch["text"], batch["text_mask"], batch["segments"]
        )
        positions = torch.arange(actions.shape[1], device=actions.device).expand_as(actions)
        return self(inputs, positions, step_valid, memory, memory_mask)

    def loss(self, batch: dict[str, Tensor]) -> LossOutput:
        """Cross-entropy of the expert's actions (and object classes), summed; unit: a step."""
        actions, arguments, step_valid = batch["actions"], batch["arguments"], batch["step_valid"]
        action_logits, argument_logits = self.decode(batch)
        nll = action_nll(action_logits, argument_logits, actions, arguments, step_valid)
        metrics = action_accuracy(action_logits, argument_logits, actions, arguments, step_valid)
        return LossOutput(
            total=nll,
            count=step_valid.sum(),
            metrics={
                "action_accuracy": metrics["action_correct"],
                "exact_accuracy": metrics["exact_correct"],
            },
        )


def build_policy(
    spec: ObservationSpec, space: ActionSpace, vocab_size: int, config: ModelConfig
) -> TextConditionedPolicy:
    """An untrained policy sized by the run's model section (the skill decoder's sizes)."""
    return TextConditionedPolicy(spec, space, vocab_size, config)
