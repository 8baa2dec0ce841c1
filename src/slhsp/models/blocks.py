"""Shared transformer blocks: attention with a key/value cache, pre-norm blocks, positions.

Masks are boolean and True where a query MAY attend to a key, shaped [B, Tq, Tk] (or
broadcastable to it). A query row that may attend to nothing (a padded position) is allowed
to attend to everything instead, so no row produces NaN; its output is padding and ignored.

``KVCache`` keeps the keys and values of earlier positions of a self-attention layer so that
incremental decoding (the agent, one step at a time) costs one query per step instead of
re-running the whole history: per-step cost grows linearly with the history, not
quadratically.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.distributions import Normal, kl_divergence

from slhsp.models.dropout import attention


def sinusoid(positions: Tensor, dim: int) -> Tensor:
    """Fixed sinusoidal encodings of integer ``positions`` [...] -> [..., dim]."""
    half = dim // 2
    freqs = torch.exp(
        -math.log(10000.0) * torch.arange(half, device=positions.device, dtype=torch.float32) / half
    )
    angles = positions.to(torch.float32)[..., None] * freqs
    encoding = torch.cat([angles.sin(), angles.cos()], dim=-1)
    if dim % 2:
        encoding = F.pad(encoding, (0, 1))
    return encoding


class KVCache:
    """Keys and values [B, H, S, Dh] of the positions a self-attention layer has seen.

    Storage grows by doubling, so appending one step is amortised O(1) copying.
    ``valid`` [B, S] marks which cached positions are real (a padded language prefix is not).
    """

    def __init__(self) -> None:
        self._keys: Tensor | None = None
        self._values: Tensor | None = None
        self._valid: Tensor | None = None
        self.length = 0

    def append(self, keys: Tensor, values: Tensor, valid: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Add positions (keys/values [B, H, S_new, Dh], valid [B, S_new]); return all so far."""
        new = keys.shape[2]
        if self._keys is None:
            capacity = max(16, new)
            self._keys = keys.new_zeros(*keys.shape[:2], capacity, keys.shape[3])
            self._values = torch.zeros_like(self._keys)
            self._valid = valid.new_zeros(valid.shape[0], capacity)
        elif self.length + new > self._keys.shape[2]:
            capacity = max(2 * self._keys.shape[2], self.length + new)
            self._keys = _grow(self._keys, capacity, dim=2)
            self._values = _grow(self._values, capacity, dim=2)
            self._valid = _grow(self._valid, capacity, dim=1)
        assert self._values is not None and self._valid is not None
        end = self.length + new
        self._keys[:, :, self.length : end] = keys
        self._values[:, :, self.length : end] = values
        self._valid[:, self.length : end] = valid
        self.length = end
        return self._keys[:, :, :end], self._values[:, :, :end], self._valid[:, :end]

    def select(self, rows: Tensor) -> None:
        """Keep only the batch rows ``rows`` (indices), in that order."""
        if self._keys is not None:
            assert self._values is not None and self._valid is not None
            self._keys = self._keys.index_select(0, rows)
            self._values = self._values.index_select(0, rows)
            self._valid = self._valid.index_select(0, rows)


def _grow(tensor: Tensor, capacity: int, dim: int) -> Tensor:
    shape = list(tensor.shape)
    shape[dim] = capacity - shape[dim]
    return torch.cat([tensor, tensor.new_zeros(shape)], dim=dim)


class Attention(nn.Module):
    """Multi-head attention; self-attention when ``context`` is None."""

    def __init__(self, d_model: int, n_heads: int, dropout: float) -> None:
        super().__init__()
        if d_model % n_heads:
            raise ValueError(f"d_model {d_model} is not divisible by n_heads {n_heads}")
        self.n_heads = n_heads
        self.query = nn.Linear(d_model, d_model)
        self.key_value = nn.Linear(d_model, 2 * d_model)
        self.out = nn.Linear(d_model, d_model)
        self.dropout = dropout
        self.fast_dropout = False  # weights dropped by slhsp.models.dropout (use_fast_dropout)

    def forward(
        self,
        x: Tensor,
        mask: Tensor | None = None,
        context: Tensor | None = None,
        cache: KVCache | None = None,
        valid: Tensor | None = None,
    ) -> Tensor:
        """Attend from ``x`` to ``context`` (or to ``x`` and the cached positions).

        With ``cache``, ``mask`` covers only this call's keys; earlier cached keys are visible
        where they are ``valid``; ``valid`` [B, Tq] marks this call's positions for later calls.
        """
        # x: [B, Tq, D]; context: [B, Tk, D]; mask: [B, Tq, Tk] bool
        batch, steps, width = x.shape
        heads = self.n_heads
        q = self.query(x).view(batch, steps, heads, -1).transpose(1, 2)  # [B, H, Tq, Dh]
        source = x if context is None else context
        k, v = self.key_value(source).view(batch, source.shape[1], 2, heads, -1).unbind(2)
        k, v = k.transpose(1, 2), v.transpose(1, 2)  # [B, H, Tk, Dh]
        if cache is not None:
            if valid is None:
                valid = x.new_ones(batch, steps, dtype=torch.bool)
            earlier = cache.length
            k, v, seen = cache.append(k, v, valid)
            past = seen[:, None, :earlier].expand(batch, steps, earlier)
            current = mask if mask is not None else x.new_ones(1, steps, steps, dtype=torch.bool)
            mask = torch.cat([past, current.expand(batch, steps, steps)], dim=-1)
        if mask is not None:
            mask = mask | ~mask.any(dim=-1, keepdim=True)
            mask = mask[:, None]  # [B, 1, Tq, Tk]
        dropout = self.dropout if self.training else 0.0
        if self.fast_dropout and dropout > 0 and q.device.type == "cpu":
            y = attention(q, k, v, mask, dropout)
        else:
            y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=dropout)
        return self.out(y.transpose(1, 2).reshape(batch, steps, width))


class Block(nn.Module):
    """Pre-norm transformer block: self-attention, optional cross-attention, feed-forward."""

    def __init__(
        self,
        d_model: int,
        n_heads: int,
        d_ff: int,
        dropout: float,
        cross: bool = False,
        attention_dropout: float | None = None,
    ) -> None:
        super().__init__()
        self.norm_self = nn.LayerNorm(d_model)
        on_weights = dropout if attention_dropout is None else attention_dropout
        self.self_attention = Attention(d_model, n_heads, on_weights)
        self.norm_cross = nn.LayerNorm(d_model) if cross else None
        self.cross_attention = Attention(d_model, n_heads, on_weights) if cross else None
        self.norm_ff = nn.LayerNorm(d_model)
        self.feed_forward = nn.Sequential(
            nn.Linear(d_model, d_ff), nn.GELU(), nn.Linear(d_ff, d_model), nn.Dropout(dropout)
        )
        self.drop = nn.Dropout(dropout)

    def forward(
        self,
        x: Tensor,
        mask: Tensor | None = None,
        memory: Tensor | None = None,
        memory_mask: Tensor | None = None,
        cache: KVCache | None = None,
        valid: Tensor | None = None,
    ) -> Tensor:
        """One block over ``x`` [B, T, D]; ``memory`` [B, M, D] feeds the cross-attention."""
        x = x + self.drop(self.self_attention(self.norm_self(x), mask, cache=cache, valid=valid))
        if self.cross_attention is not None and self.norm_cross is not None:
            if memory is None:
                raise ValueError("this block has a cross-attention and needs a memory")
            attended = self.cross_attention(self.norm_cross(x), memory_mask, context=memory)
            x = x + self.drop(attended)
        return x + self.feed_forward(self.norm_ff(x))


class Transformer(nn.Module):
    """A stack of pre-norm blocks with a final layer norm."""

    def __init__(
        self,
        d_model: int,
        n_layers: int,
        n_heads: int,
        d_ff: int,
        dropout: float,
        cross: bool = False,
        attention_dropout: float | None = None,
    ) -> None:
        super().__init__()
        self.blocks = nn.ModuleList(
            Block(d_model, n_heads, d_ff, dropout, cross, attention_dropout)
            for _ in range(n_layers)
        )
        self.norm = nn.LayerNorm(d_model)

    def forward(
        self,
        x: Tensor,
        mask: Tensor | None = None,
        memory: Tensor | None = None,
        memory_mask: Tensor | None = None,
        caches: list[KVCache] | None = None,
        valid: Tensor | None = None,
    ) -> Tensor:
        """Run every block; ``caches`` (one per block) enables incremental decoding."""
        # x: [B, T, D] -> [B, T, D]
        for index, block in enumerate(self.blocks):
            cache = caches[index] if caches is not None else None
            x = block(x, mask, memory, memory_mask, cache=cache, valid=valid)
        return self.norm(x)

    def new_caches(self) -> list[KVCache]:
        """Empty key/value caches, one per block."""
        return [KVCache() for _ in self.blocks]


def causal_mask(steps: int, device: torch.device | None = None) -> Tensor:
    """[1, T, T] lower-triangular mask: step t attends to steps <= t."""
    return torch.ones(steps, steps, dtype=torch.bool, device=device).tril()[None]


def masked_mean(x: Tensor, mask: Tensor) -> Tensor:
    """Mean of ``x`` [B, L, D] over positions where ``mask`` [B, L] is True -> [B, D]."""
    weights = mask.to(x.dtype)[..., None]
    return (x * weights).sum(1) / weights.sum(1).clamp(min=1.0)


class GaussianHead(nn.Module):
    """Linear map from features to a diagonal Gaussian (mean, log standard deviation)."""

    def __init__(self, d_model: int, z_dim: int) -> None:
        super().__init__()
        self.linear = nn.Linear(d_model, 2 * z_dim)

    def forward(self, features: Tensor) -> Normal:
        """Features [..., D] -> Normal over [..., z_dim] (float32, also under bf16 autocast)."""
        mean, log_std = self.linear(features).float().chunk(2, dim=-1)
        return Normal(mean, log_std.clamp(-7.0, 2.0).exp())


def gaussian_kl(q: Normal, p: Normal) -> Tensor:
    """Analytic KL(q || p) of diagonal Gaussians, summed over the last dimension."""
    return kl_divergence(q, p).sum(-1)
