"""The arithmetic of training steps: float32, or bfloat16 mixed precision (autocast).

``trainer.precision``:

- ``fp32``: every operation in float32 (the paper's setting, and the default);
- ``bf16``: the forward pass runs under ``torch.autocast`` in bfloat16: linear layers,
  attention and what follows them in bfloat16, cross-entropy in float32 (autocast's own lists);
  the Gaussians of the skill encoder and prior are cast back to float32
  (:class:`~slhsp.models.blocks.GaussianHead`), so their KL terms are float32; weights,
  gradients and the AdamW state stay float32;
- ``auto``: ``bf16`` where the device computes bfloat16 natively (a CPU with AVX-512 BF16 or
  AMX, as oneDNN reports it; a CUDA device that supports it), else ``fp32``.

A stage's own ``precision`` (``describer.precision``, ...; ``null``, the default: none) takes
the place of ``trainer.precision`` for that stage (:func:`stage_precision`). Only training
steps use it: every evaluation and the agent run in float32. A stage resolves it
once and records the result in its ``done.json``; a checkpoint of one precision does not resume
under another.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Literal

import torch


def native_bf16(device: torch.device) -> bool:
    """Whether ``device`` computes bfloat16 matrix products natively (not emulated)."""
    if device.type == "cuda":
        return bool(torch.cuda.is_available() and torch.cuda.is_bf16_supported())
    if device.type == "cpu":
        return bool(
            torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported()
        )
    return False


def resolve_precision(precision: str, device: torch.device) -> Literal["fp32", "bf16"]:
    """``fp32`` or ``bf16``: ``auto`` resolved for ``device``; anything else is an error."""
    if precision == "auto":
        return "bf16" if native_bf16(device) else "fp32"
    if precision not in ("fp32", "bf16"):
        raise ValueError(f"trainer.precision: {precision!r}; expected fp32, bf16 or auto")
    return precision  # type: ignore[return-value]


def stage_precision(own: str | None, trainer: str) -> str:
    """The precision setting a stage trains with: its own where set, else the trainer's."""
    return own if own is not None else trainer


@contextlib.contextmanager
def training_precision(precision: str, device: torch.device) -> Iterator[None]:
    """The context a training step's forward pass runs in (``precision`` already resolved)."""
    if precision == "bf16":
        with torch.autocast(device.type, dtype=torch.bfloat16):
            yield
    else:
        yield
