"""The pseudo-label baseline's labeler: a segment's observations and actions -> its plan text.

As in (SL)^3 (Sharma, Torralba and Andreas, ACL 2022), a model trained on the annotated
segments names the segments the separator cut out of unannotated trajectories. It is a T5
encoder-decoder (``transformers``, sized by the describer section, trained from scratch with
the run's tokenizer) whose encoder reads, through ``inputs_embeds``, the goal's word
embeddings (T5's own table) followed by one token per step of the segment (the observation +
action embedding of ``models/observation.StepEmbedding``), each part with a learned type
embedding; T5's relative position biases order them. The decoder writes the plan text
("Go to the X" for ALFRED navigation) and is trained with token cross-entropy; labelling is
greedy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor, nn
from transformers import GenerationConfig, PreTrainedTokenizerBase

from slhsp.config import Config
from slhsp.data.batching import pad_sequences
from slhsp.data.episode import Episode
from slhsp.models.describer import Describer
from slhsp.models.loss import LossOutput
from slhsp.models.observation import StepEmbedding
from slhsp.training.examples import StepsExample, collate_steps, collate_text
from slhsp.training.run import Spaces

GOAL, STEP = 0, 1


@dataclass(frozen=True)
class LabelExample(StepsExample):
    """The steps of one segment, the goal's token ids and the target text's ids (training)."""

    goal: tuple[int, ...] = ()
    target: tuple[int, ...] = ()


def segment_example(
    episode: Episode, start: int, end: int, goal: tuple[int, ...], target: tuple[int, ...] = ()
) -> LabelExample:
    """The example of steps ``start..end`` (inclusive) of an episode (views, no copies)."""
    span = slice(start, end + 1)
    return LabelExample(
        episode.observations[span],
        episode.actions[span],
        episode.action_args[span],
        goal=goal,
        target=target,
    )


def collate_labels(examples: Sequence[LabelExample]) -> dict[str, Tensor]:
    """Padded steps, goal tokens, and labels (-100 on padding) when targets are given."""
    batch = collate_steps(examples)
    batch["goal"], batch["goal_mask"] = collate_text([e.goal for e in examples])
    if all(e.target for e in examples):
        batch["labels"] = pad_sequences([torch.as_tensor(e.target) for e in examples], -100)
    return batch


class Labeler(nn.Module):
    """T5 over [goal words; segment steps] -> plan text."""

    def __init__(self, text: Describer, steps: StepEmbedding, max_new_tokens: int) -> None:
        super().__init__()
        self.text = text  # the T5 and its tokenizer, with the describer's loss and target ids
        self.steps = steps
        self.kinds = nn.Embedding(2, text.model.config.d_model)
        self.max_new_tokens = max_new_tokens

    @classmethod
    def for_run(cls, config: Config, spaces: Spaces, tokenizer: PreTrainedTokenizerBase) -> Labeler:
        """An untrained labeler with the describer section's T5 sizes and the run's tokenizer."""
        scratch = config.labeler.model_copy(update={"pretrained": None})
        text = Describer.build(scratch, tokenizer)
        steps = StepEmbedding(spaces.observation, spaces.action, scratch.d_model)
        return cls(text, steps, scratch.max_new_tokens)

    def target_ids(self, text: str) -> tuple[int, ...]:
        """Token ids of a target text (cut to the longest label)."""
        return tuple(self.text.target_ids(text))

    def encoder_inputs(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        """The T5 encoder's input embeddings and attention mask."""
        # goal: [B, L]; observations: [B, T, *obs] -> embeds [B, L + T, D], mask [B, L + T]
        words = self.text.model.get_input_embeddings()(batch["goal"]) + self.kinds.weight[GOAL]
        steps = self.steps(batch["observations"], batch["actions"], batch["arguments"])
        embeds = torch.cat([words, steps + self.kinds.weight[STEP]], dim=1)
        mask = torch.cat([batch["goal_mask"], batch["step_valid"]], dim=1)
        return embeds, mask.long()

    def loss(self, batch: dict[str, Tensor]) -> LossOutput:
        """Token cross-entropy of the target texts, summed (unit: a target token)."""
        embeds, mask = self.encoder_inputs(batch)
        logits = self.text(None, mask, batch["labels"], inputs_embeds=embeds)
        return self.text.loss(logits, batch["labels"])

    @torch.no_grad()
    def label(self, batch: dict[str, Tensor]) -> list[str]:
        """The greedy plan text of every segment of a batch."""
        embeds, mask = self.encoder_inputs(batch)
        text = self.text
        generation = GenerationConfig(
            max_new_tokens=self.max_new_tokens,
            do_sample=False,
            num_beams=1,
            decoder_start_token_id=text.model.config.decoder_start_token_id,
            eos_token_id=text.eos_id,
            pad_token_id=text.pad_id,
        )
        out = text.model.generate(
            inputs_embeds=embeds, attention_mask=mask, generation_config=generation
        )
        labels = []
        for row in out[:, 1:].tolist():
            kept = row[: row.index(text.eos_id)] if text.eos_id in row else row
            labels.append(text.tokenizer.decode(kept, skip_special_tokens=True).strip())
        return labels
