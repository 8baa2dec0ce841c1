"""The describer pi_de(g_j | g_1:j-1, I): a T5 model that writes the next instruction.

The goal and the instructions so far are joined into one input string (``describer_input``);
the target is the next instruction in its plan form (``Subtask.plan_text``: ALFRED navigation
becomes "Go to the X"), or the end-of-plan token ``<eop>`` after the last one.

Beyond the paper, a grounded describer (``describer.grounded``) also reads a
:class:`~slhsp.envs.grounding.Grounding`: an earlier instruction that did not end well is marked
"(failed)" or "(timeout)", and a summary of what the agent holds and has seen follows.

By default a small T5 (``transformers.T5ForConditionalGeneration``) is trained from scratch,
sized by the describer section of the config, with the run's tokenizer (``data/text.py``).
``describer.pretrained: PATH`` fine-tunes a local T5 checkpoint (t5-small, as in the paper)
with its own tokenizer, to which ``<eop>`` is added; nothing is ever downloaded. The T5
configuration and tokenizer are written next to the weights (``save_spec``), so a run folder
rebuilds its describer without the original checkpoint.

Beyond the paper, a delexicalised describer (``describer.delexicalize``) reads and writes the
objects its goal names as placeholders (``<o1>``, ...: :mod:`slhsp.envs.lexicon`), filled back
with the goal's words in what it writes; the placeholders are tokens added to its tokenizer.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from transformers import (
    AutoTokenizer,
    GenerationConfig,
    LogitsProcessor,
    LogitsProcessorList,
    PreTrainedTokenizerBase,
    T5Config,
    T5ForConditionalGeneration,
)

from slhsp.config import DescriberConfig
from slhsp.data.batching import pad_sequences, padding_mask
from slhsp.data.text import END_OF_PLAN
from slhsp.envs.grounding import OK, Grounding, ObservationReader, grounding_text, verdict_of
from slhsp.envs.lexicon import PLACEHOLDERS, Lexicon, Slot
from slhsp.models.loss import LossOutput

IGNORE = -100
ALTERNATIVES = 4
"""Beam candidates searched when the describer's first choice is a text it must not write."""


def describer_input(
    goal: str, previous: Sequence[str], dropped: int = 0, grounding: Grounding | None = None
) -> str:
    """The describer's input text: goal, step number, last instruction, the earlier ones (and
    for a grounded describer how each ended, what the agent holds and has seen).

    The step number and the last instruction come first, next to the goal, so that a small
    model trained from scratch need not count or look far back to know where the plan is.
    ``dropped`` counts the earliest instructions left out of ``previous`` (a long plan).
    """

    def marked(text: str, index: int) -> str:
        verdict = verdict_of(grounding, index)
        return f"{text} ({verdict})" if verdict not in (None, OK) else text

    start = len(grounding.verdicts) - len(previous) if grounding is not None else 0
    last = marked(previous[-1], start + len(previous) - 1) if previous else "none"
    earlier = (
        " ; ".join(marked(t, start + i) for i, t in enumerate(previous[:-1]))
        if len(previous) > 1
        else "none"
    )
    step = dropped + len(previous) + 1
    text = f"goal: {goal} step: {step} last: {last} earlier: {earlier}"
    return f"{text} {grounding_text(grounding)}" if grounding is not None else text


def clipped_ids(ids: list[int], limit: int) -> list[int]:
    """``ids`` cut to ``limit`` tokens, keeping the last one (the end-of-sequence token)."""
    return ids[: limit - 1] + ids[-1:] if len(ids) > limit else ids


def _sizes_and_options(config: DescriberConfig) -> tuple[int, int, bool, bool]:
    """A describer's constructor arguments after its T5 and tokenizer, from its config."""
    return config.max_input_tokens, config.max_new_tokens, config.grounded, config.delexicalize


class Describer(nn.Module):
    """T5 wrapper: teacher-forced logits for training, batched greedy planning at inference."""

    def __init__(
        self,
        model: T5ForConditionalGeneration,
        tokenizer: PreTrainedTokenizerBase,
        max_input_tokens: int,
        max_new_tokens: int,
        grounded: bool = False,
        delexicalize: bool = False,
    ) -> None:
        super().__init__()
        self.grounded = grounded
        self.delexicalize = delexicalize
        # the environment's object names (EnvSpec.lexicon), set like the observation reader;
        # a delexicalised describer needs it, the describer's class-level metrics read it
        self.lexicon: Lexicon | None = None
        # whether its plans name objects by their class names (plans in templates), so that a
        # delexicalised describer fills its placeholders with those; set with the lexicon
        self.names_objects = False
        # the environment's observation in words, set by whoever builds or loads it for an
        # environment (a grounded describer's expert groundings are read with it)
        self.observation_reader: ObservationReader | None = None
        self.model = model
        self.tokenizer = tokenizer
        self.max_input_tokens = max_input_tokens
        self.max_new_tokens = max_new_tokens
        self.end_id = int(tokenizer.convert_tokens_to_ids(END_OF_PLAN))
        self.eos_id = int(tokenizer.eos_token_id)
        self.pad_id = int(tokenizer.pad_token_id)

    @classmethod
    def build(cls, config: DescriberConfig, tokenizer: PreTrainedTokenizerBase) -> Describer:
        """A describer from scratch (run tokenizer) or from ``config.pretrained`` (its own);
        a delexicalised one adds the placeholder tokens to (a copy of) that tokenizer."""
        if config.delexicalize and not config.pretrained:
            tokenizer = copy.deepcopy(tokenizer)
            tokenizer.add_tokens(list(PLACEHOLDERS))
        if config.pretrained:
            path = Path(config.pretrained)
            if not path.is_dir():
                raise FileNotFoundError(f"describer.pretrained: {path} is not a local T5 folder")
            tokenizer = AutoTokenizer.from_pretrained(str(path), local_files_only=True)
            if END_OF_PLAN not in tokenizer.get_vocab():
                tokenizer.add_special_tokens({"additional_special_tokens": [END_OF_PLAN]})
            if config.delexicalize:
                tokenizer.add_tokens(list(PLACEHOLDERS))
            model = T5ForConditionalGeneration.from_pretrained(str(path), local_files_only=True)
            model.resize_token_embeddings(len(tokenizer))
        else:
            t5 = T5Config(
                vocab_size=len(tokenizer),
                d_model=config.d_model,
                d_kv=config.d_model // config.n_heads,
                d_ff=config.d_ff,
                num_layers=config.n_layers,
                num_heads=config.n_heads,
                dropout_rate=config.dropout,
                pad_token_id=tokenizer.pad_token_id,
                eos_token_id=tokenizer.eos_token_id,
                decoder_start_token_id=tokenizer.pad_token_id,
            )
            model = T5ForConditionalGeneration(t5)
        return cls(model, tokenizer, *_sizes_and_options(config))

    def save_spec(self, folder: Path) -> None:
        """Write the T5 configuration and the tokenizer to ``folder`` (weights go elsewhere)."""
        folder.mkdir(parents=True, exist_ok=True)
        self.model.config.save_pretrained(str(folder))
        self.tokenizer.save_pretrained(str(folder))

    @classmethod
    def from_spec(cls, folder: Path, config: DescriberConfig) -> Describer:
        """An untrained describer shaped as the one saved by ``save_spec`` (load weights next)."""
        if not (folder / "config.json").is_file():
            raise FileNotFoundError(f"{folder}: no describer spec (config.json); train it first")
        t5 = T5Config.from_pretrained(str(folder), local_files_only=True)
        tokenizer = AutoTokenizer.from_pretrained(str(folder), local_files_only=True)
        return cls(T5ForConditionalGeneration(t5), tokenizer, *_sizes_and_options(config))

    # ---- text <-> ids -------------------------------------------------------------------

    def slots(self, goal: str) -> tuple[Slot, ...]:
        """The objects of ``goal`` that become placeholders (none unless delexicalised)."""
        if not self.delexicalize:
            return ()
        if self.lexicon is None:
            raise RuntimeError(
                "a delexicalised describer needs its environment's lexicon (EnvSpec.lexicon)"
            )
        return self.lexicon.slots(goal)

    def _delexicalized(self, text: str, slots: tuple[Slot, ...]) -> str:
        return self.lexicon.delexicalize(text, slots) if slots and self.lexicon else text

    def input_ids(
        self, goal: str, previous: Sequence[str], grounding: Grounding | None = None
    ) -> list[int]:
        """Token ids of the input; the oldest instructions are dropped until it fits."""
        if self.grounded and grounding is None:
            grounding = Grounding(verdicts=("ok",) * len(previous))
        slots = self.slots(goal)
        goal = self._delexicalized(goal, slots)
        previous = [self._delexicalized(p, slots) for p in previous]
        dropped = 0
        while True:
            text = describer_input(goal, previous, dropped, grounding if self.grounded else None)
            ids = self.tokenizer(text)["input_ids"]
            if len(ids) <= self.max_input_tokens or len(previous) <= 1:
                return clipped_ids(ids, self.max_input_tokens)
            previous, dropped = previous[1:], dropped + 1

    def target_ids(self, instruction: str | None, goal: str = "") -> list[int]:
        """Token ids of the target: the instruction (its goal's objects as placeholders where
        delexicalised), or the end-of-plan token (None)."""
        if instruction is None:
            return [self.end_id, self.eos_id]
        ids = self.tokenizer(self._delexicalized(instruction, self.slots(goal)))["input_ids"]
        return clipped_ids(ids, self.max_new_tokens)

    # ---- training -----------------------------------------------------------------------

    def forward(
        self,
        input_ids: Tensor | None,
        attention_mask: Tensor,
        labels: Tensor,
        inputs_embeds: Tensor | None = None,
    ) -> Tensor:
        """Teacher-forced next-token logits of the real target tokens (``labels`` not IGNORE),
        in row-major order; the encoder reads ``input_ids`` or ``inputs_embeds``."""
        return target_token_logits(self.model, input_ids, attention_mask, labels, inputs_embeds)

    def loss(self, logits: Tensor, labels: Tensor) -> LossOutput:
        """Token cross-entropy summed over target tokens (unit: a target token)."""
        return target_token_loss(logits, labels)

    def collate_texts(
        self, inputs: Sequence[Sequence[int]], targets: Sequence[Sequence[int]] | None = None
    ) -> dict[str, Tensor]:
        """Padded input ids and mask, and labels (IGNORE on padding) when targets are given."""
        batch = {
            "input_ids": pad_sequences([torch.as_tensor(r) for r in inputs], self.pad_id),
            "attention_mask": padding_mask([len(r) for r in inputs]),
        }
        if targets is not None:
            batch["labels"] = pad_sequences([torch.as_tensor(r) for r in targets], IGNORE)
        return batch

    # ---- planning -----------------------------------------------------------------------

    @torch.no_grad()
    def next_instructions(
        self,
        goals: Sequence[str],
        previous: Sequence[Sequence[str]],
        sample: bool = False,
        groundings: Sequence[Grounding | None] | None = None,
        avoid: Sequence[str | None] | None = None,
    ) -> list[str | None]:
        """The next instruction of each episode (greedy unless ``sample``); None = end of plan.
        A grounded describer also reads each episode's grounding (none given: every earlier
        instruction ``ok``, nothing seen). Where ``avoid`` names a text and the describer
        writes exactly it, the best of its other beam candidates is taken instead (the end of
        the plan when every candidate is that text)."""
        if not goals:
            return []
        contexts = list(groundings) if groundings is not None else [None] * len(goals)
        inputs, slots, banned = self._prepared(goals, previous, contexts)
        generated = self._generate(inputs, sample, banned=banned)
        texts = [self._filled(t, s) for t, s in zip(generated, slots, strict=True)]
        avoided = avoid if avoid is not None else [None] * len(goals)
        again = [i for i, (t, a) in enumerate(zip(texts, avoided, strict=True)) if a and t == a]
        if again:
            beams = self._generate(
                [inputs[i] for i in again], False, ALTERNATIVES, [banned[i] for i in again]
            )
            for k, i in enumerate(again):
                candidates = beams[k * ALTERNATIVES : (k + 1) * ALTERNATIVES]
                filled = (self._filled(t, slots[i]) for t in candidates)
                texts[i] = next((t for t in filled if t != avoided[i]), None)
        return texts

    def _prepared(
        self,
        goals: Sequence[str],
        previous: Sequence[Sequence[str]],
        contexts: Sequence[Grounding | None],
    ) -> tuple[list, list[tuple[Slot, ...]], list[list[int]]]:
        """Per episode: what ``_generate`` reads, the goal's slots and the tokens it must not
        write (the placeholders beyond its slots)."""
        slots = [self.slots(g) for g in goals]
        banned = [unfilled_placeholders(self.tokenizer, s, self.delexicalize) for s in slots]
        return self._queries(goals, previous, contexts), slots, banned

    def _queries(
        self,
        goals: Sequence[str],
        previous: Sequence[Sequence[str]],
        contexts: Sequence[Grounding | None],
    ) -> list:
        """What ``_generate`` reads per episode: its input ids."""
        return [self.input_ids(g, p, c) for g, p, c in zip(goals, previous, contexts, strict=True)]

    def _filled(self, text: str | None, slots: tuple[Slot, ...]) -> str | None:
        """``text`` with its placeholders filled back (as it is where not delexicalised)."""
        if text is None or not self.delexicalize or self.lexicon is None:
            return text
        return self.lexicon.relexicalize(text, slots, names=self.names_objects)

    def _generate(
        self,
        inputs: list[list[int]],
        sample: bool,
        beams: int = 1,
        banned: list[list[int]] | None = None,
        prefix: list[list[int]] | None = None,
    ) -> list[str | None]:
        """``beams`` candidate texts per input, best first (greedy when 1, unless ``sample``),
        never writing the token ids ``banned`` for that input; each continues the decoder
        tokens ``prefix`` (none: a text of its own)."""
        ends = (self.eos_id, self.end_id)
        rows = generated_ids(self, inputs, sample, beams, banned, prefix, list(ends))
        return [decoded_text(self.tokenizer, row, ends) for row in rows]


def generated_ids(
    describer: Describer,
    inputs: list[list[int]],
    sample: bool,
    beams: int,
    banned: list[list[int]] | None,
    prefix: list[list[int]] | None,
    stops: list[int],
    max_new_tokens: int | None = None,
) -> list[list[int]]:
    """The describer's generated token ids after each decoder ``prefix`` (none: a text of its
    own), ``beams`` candidates per input, best first (greedy when 1, unless ``sample``), up to
    one of ``stops`` (padded after it), at most ``max_new_tokens`` of them (None: its
    ``max_new_tokens``), never writing the token ids ``banned`` for that input."""
    model = describer.model
    device = next(model.parameters()).device
    processors = LogitsProcessorList()
    if banned and any(banned):
        processors.append(_BannedPerRow(banned, beams))
    batch = describer.collate_texts(inputs)
    generation = GenerationConfig(
        max_new_tokens=max_new_tokens or describer.max_new_tokens,
        do_sample=sample,
        num_beams=beams,
        num_return_sequences=beams,
        decoder_start_token_id=model.config.decoder_start_token_id,
        eos_token_id=stops,
        pad_token_id=describer.pad_id,
    )
    rows = [[generation.decoder_start_token_id, *row] for row in prefix or [[]] * len(inputs)]
    skip = max(map(len, rows))  # shorter prefixes are padded on the left, and masked
    start = [[describer.pad_id] * (skip - len(row)) + row for row in rows]
    shown = [[0] * (skip - len(row)) + [1] * len(row) for row in rows]
    out = model.generate(
        input_ids=batch["input_ids"].to(device),
        attention_mask=batch["attention_mask"].to(device),
        decoder_input_ids=torch.tensor(start, device=device),
        decoder_attention_mask=torch.tensor(shown, device=device),
        generation_config=generation,
        logits_processor=processors,
    )
    return [row[skip:].tolist() for row in out]


def target_token_logits(
    t5: T5ForConditionalGeneration,
    input_ids: Tensor | None,
    attention_mask: Tensor,
    labels: Tensor,
    inputs_embeds: Tensor | None = None,
) -> Tensor:
    """The T5's teacher-forced logits at the real target tokens only: [N, V], row-major."""
    # input_ids, attention_mask: [B, L] (inputs_embeds: [B, L, D]); labels: [B, M] -> [N, V]
    encoded = t5.get_encoder()(
        input_ids=input_ids, attention_mask=attention_mask, inputs_embeds=inputs_embeds
    ).last_hidden_state
    decoded = t5.get_decoder()(
        input_ids=t5.prepare_decoder_input_ids_from_labels(labels=labels),
        encoder_hidden_states=encoded,
        encoder_attention_mask=attention_mask,
        use_cache=False,
    ).last_hidden_state
    # the vocabulary projection only where a target token is (not on the padding)
    hidden = decoded[labels != IGNORE]
    if t5.config.scale_decoder_outputs:
        hidden = hidden * (t5.config.d_model**-0.5)
    return t5.lm_head(hidden)


def target_token_loss(logits: Tensor, labels: Tensor) -> LossOutput:
    """Token cross-entropy of ``target_token_logits`` [N, V] summed over the real tokens of
    ``labels`` [B, M], with token and whole-sequence accuracy (unit: a target token)."""
    real = labels != IGNORE
    targets = labels[real]
    wrong = (logits.argmax(-1) != targets).float()
    rows = real.nonzero()[:, 0]
    wrong_per_row = torch.zeros(len(labels), device=labels.device).index_add_(0, rows, wrong)
    return LossOutput(
        total=F.cross_entropy(logits, targets, reduction="sum"),
        count=real.sum(),
        metrics={
            "token_accuracy": len(targets) - wrong.sum(),
            "sequence_accuracy": ((wrong_per_row == 0).sum(), float(len(labels))),
        },
    )


def decoded_text(
    tokenizer: PreTrainedTokenizerBase, ids: list[int], ends: tuple[int, int]
) -> str | None:
    """The text of generated ``ids`` up to the first of ``ends`` (eos, end of plan); None
    where the end of plan comes first."""
    if ids and ids[0] == ends[1]:
        return None
    stop = [i for i, token in enumerate(ids) if token in ends]
    kept = ids[: stop[0]] if stop else ids
    return tokenizer.decode(kept, skip_special_tokens=True).strip()


def unfilled_placeholders(
    tokenizer: PreTrainedTokenizerBase, slots: tuple[Slot, ...], delexicalize: bool
) -> list[int]:
    """The token ids of the placeholders beyond a goal's ``slots`` (none unless
    ``delexicalize``): they stand for nothing known, so they are never written."""
    if not delexicalize:
        return []
    return [int(tokenizer.convert_tokens_to_ids(p)) for p in PLACEHOLDERS[len(slots) :]]


class _BannedPerRow(LogitsProcessor):
    """Token ids that row ``b`` of a batch (``beams`` rows per input) must not write."""

    def __init__(self, banned: list[list[int]], beams: int) -> None:
        self.banned = banned
        self.beams = beams

    def __call__(self, input_ids: torch.LongTensor, scores: torch.FloatTensor) -> torch.FloatTensor:
        for row in range(scores.shape[0]):
            ids = self.banned[row // self.beams]
            if ids:
                scores[row, ids] = -float("inf")
        return scores
