"""A describer that writes the whole plan in its decoder (``describer.history=decoder``).

Beyond the paper, whose T5 reads the goal and the instructions so far joined in one input
(:class:`~slhsp.models.describer.Describer`): here the encoder reads the goal alone, and the
decoder writes ``g_1 </s> g_2 </s> ... <eop> </s>``, so the instructions so far are its own
earlier tokens. It is the same factorisation pi_de(g_j | g_1:j-1, I), written one instruction at
a time at inference as before, but one training example covers a whole plan: the goal is
encoded once per plan and every instruction once, where the paper's input encodes the goal and
the growing plan again for each of its instructions.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from slhsp.envs.grounding import Grounding
from slhsp.envs.lexicon import Slot
from slhsp.models.describer import Describer, clipped_ids, decoded_text, generated_ids


class PlanDescriber(Describer):
    """T5 whose encoder reads the goal and whose decoder continues the plan so far."""

    def input_ids(
        self, goal: str, previous: Sequence[str] = (), grounding: Grounding | None = None
    ) -> list[int]:
        """Token ids of the goal (its objects as placeholders where delexicalised)."""
        ids = self.tokenizer(self._delexicalized(goal, self.slots(goal)))["input_ids"]
        return clipped_ids(ids, self.max_input_tokens)

    def prefix_ids(self, goal: str, previous: Sequence[str]) -> list[int]:
        """The decoder's tokens before the next instruction: each instruction so far and its
        end token; the oldest instructions are dropped until they fit ``max_input_tokens``."""
        rows = [self.target_ids(p, goal) for p in previous]
        while sum(map(len, rows)) > self.max_input_tokens and rows:
            rows = rows[1:]
        return [token for row in rows for token in row]

    def plan_target_ids(self, goal: str, plan: Sequence[str]) -> list[int]:
        """Training target: every instruction of ``plan``, then the end of plan (the
        instructions beyond ``max_input_tokens`` are left out, the end of plan with them)."""
        ids: list[int] = []
        for instruction in plan:
            row = self.target_ids(instruction, goal)
            if len(ids) + len(row) > self.max_input_tokens:
                return ids
            ids += row
        return ids + self.target_ids(None, goal)

    def _queries(
        self,
        goals: Sequence[str],
        previous: Sequence[Sequence[str]],
        contexts: Sequence[Grounding | None],
    ) -> list[tuple[list[int], list[int]]]:
        """Per episode: the goal's ids and the decoder's ids so far."""
        return [
            (self.input_ids(g), self.prefix_ids(g, p)) for g, p in zip(goals, previous, strict=True)
        ]

    def _generate(
        self,
        inputs: list,
        sample: bool,
        beams: int = 1,
        banned: list[list[int]] | None = None,
        prefix: list[list[int]] | None = None,
    ) -> list[str | None]:
        """The texts that continue each episode's decoder ids (``inputs``: ``_queries``'s
        pairs; the shorter plans so far are padded on the left and masked)."""
        return super()._generate(
            [goal for goal, _ in inputs], sample, beams, banned, [so_far for _, so_far in inputs]
        )

    @torch.no_grad()
    def whole_plans(
        self, goals: Sequence[str], previous: Sequence[Sequence[str]], beams: int
    ) -> list[list[str | None]]:
        """Each episode's instructions after ``previous``, from one beam search over the rest
        of the plan (the most likely plan, not the most likely next instruction at each step);
        None last where the plan ends within ``max_input_tokens`` tokens (else it was cut)."""
        if not goals:
            return []
        queries, slots, banned = self._prepared(goals, previous, [None] * len(goals))
        rows = generated_ids(
            self,
            [goal for goal, _ in queries],
            False,
            beams,
            banned,
            [so_far for _, so_far in queries],
            [self.end_id],
            self.max_input_tokens,
        )
        return [self._split_plan(row, slot) for row, slot in zip(rows[::beams], slots, strict=True)]

    def _split_plan(self, ids: list[int], slots: tuple[Slot, ...]) -> list[str | None]:
        """The instructions of generated plan tokens (each ends at an eos, the last one also
        at the end of plan; an unfinished one is dropped), then None if the plan ended."""
        ended = self.end_id in ids
        if ended:
            ids = ids[: ids.index(self.end_id)]
        pieces: list[list[int]] = [[]]
        for token in ids:
            if token == self.eos_id:
                pieces.append([])
            else:
                pieces[-1].append(token)
        complete = pieces if ended and pieces[-1] else pieces[:-1]
        ends = (self.eos_id, self.end_id)
        texts = [self._filled(decoded_text(self.tokenizer, p, ends), slots) for p in complete]
        return [*texts, None] if ended else texts


def describer_class(history: str) -> type[Describer]:
    """The T5 describer that reads the instructions so far where ``history`` says."""
    return PlanDescriber if history == "decoder" else Describer
