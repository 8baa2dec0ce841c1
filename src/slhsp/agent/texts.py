"""Goal and instruction texts as the token ids the networks read."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor
from transformers import PreTrainedTokenizerBase

from slhsp.data.text import encode_texts
from slhsp.training.examples import collate_text


class TextIds:
    """The tokenizer of a run, cut to ``max_tokens``, with results on ``device``."""

    def __init__(
        self, tokenizer: PreTrainedTokenizerBase, max_tokens: int, device: torch.device
    ) -> None:
        self.tokenizer = tokenizer
        self.max_tokens = max_tokens
        self.device = device
        self._cache: dict[str, tuple[int, ...]] = {}

    def __call__(self, text: str) -> tuple[int, ...]:
        """The ids of one text (remembered)."""
        ids = self._cache.get(text)
        if ids is None:
            ids = tuple(encode_texts(self.tokenizer, [text], self.max_tokens)[0])  # type: ignore[arg-type]
            self._cache[text] = ids
        return ids

    def batch(self, texts: Sequence[str]) -> tuple[Tensor, Tensor]:
        """Padded ids [B, L] and their mask [B, L] of a batch of texts."""
        rows = encode_texts(self.tokenizer, list(texts), self.max_tokens)  # type: ignore[arg-type]
        ids, mask = collate_text(rows)
        return ids.to(self.device), mask.to(self.device)
