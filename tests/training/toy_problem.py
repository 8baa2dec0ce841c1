"""A tiny sequence-regression problem for trainer tests: variable-length sequences, an MLP with
dropout and a frozen input layer, a masked squared-error loss that sums over timesteps."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file

from slhsp.config import StageConfig, TrainerConfig
from slhsp.data.batching import pad_sequences, padding_mask
from slhsp.models.loss import LossOutput

N_FEATURES = 4


def make_dataset(n: int = 40, seed: int = 0) -> list[dict[str, torch.Tensor]]:
    """``n`` sequences of 2..9 steps; the target is a fixed nonlinear function of the input."""
    gen = torch.Generator().manual_seed(seed)
    lengths = torch.randint(2, 10, (n,), generator=gen)
    data = []
    for length in lengths.tolist():
        x = torch.randn(length, N_FEATURES, generator=gen)
        y = torch.tanh(x @ torch.tensor([0.5, -1.0, 0.25, 2.0])) + 0.1 * x[:, 0] ** 2
        data.append({"x": x, "y": y})
    return data


def lengths_of(data: list[dict[str, torch.Tensor]]) -> list[int]:
    """Timesteps per example (for length bucketing)."""
    return [len(item["x"]) for item in data]


def collate(items: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Pad a list of examples into ``x [B, T, F]``, ``y [B, T]`` and ``mask [B, T]``."""
    lengths = [len(item["x"]) for item in items]
    return {
        "x": pad_sequences([item["x"] for item in items]),
        "y": pad_sequences([item["y"] for item in items]),
        "mask": padding_mask(lengths),
    }


def count_units(batch: dict[str, torch.Tensor]) -> int:
    """Real timesteps in a collated batch."""
    return int(batch["mask"].sum())


class ToyModel(torch.nn.Module):
    """Frozen input projection, then a per-step MLP with dropout."""

    def __init__(self, dropout: float = 0.3, seed: int = 0) -> None:
        super().__init__()
        torch.manual_seed(seed)
        self.frozen = torch.nn.Linear(N_FEATURES, 8)
        self.frozen.requires_grad_(False)
        self.hidden = torch.nn.Linear(8, 16)
        self.dropout = torch.nn.Dropout(dropout)
        self.head = torch.nn.Linear(16, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # x: [B, T, F] -> [B, T]
        h = torch.relu(self.hidden(self.frozen(x)))
        return self.head(self.dropout(h)).squeeze(-1)


def loss_fn(model: torch.nn.Module, batch: dict[str, Any]) -> LossOutput:
    """Masked squared error summed over real timesteps, with two logged metrics."""
    mask = batch["mask"]
    err = (model(batch["x"]) - batch["y"]).pow(2) * mask
    first = err[:, 0].detach()
    return LossOutput(
        total=err.sum(),
        count=mask.sum(),
        metrics={
            "abs_err": err.detach().sqrt().sum(),  # a sum over timesteps
            "first_step_err": (first.sum(), float(len(first))),  # its own denominator
        },
    )


def crash_at(call: int) -> Any:
    """:func:`loss_fn` that raises ``RuntimeError("injected")`` at its ``call``-th call."""
    calls = [0]

    def loss(model: torch.nn.Module, batch: dict[str, Any]) -> LossOutput:
        calls[0] += 1
        if calls[0] == call:
            raise RuntimeError("injected")
        return loss_fn(model, batch)

    return loss


def evaluate(model: torch.nn.Module) -> dict[str, float]:
    """Mean squared error on 8 held-out sequences (draws a random number, as samplers do)."""
    batch = collate(make_dataset(8, seed=99))
    torch.rand(3)  # evaluation may use the global generator; training must not depend on it
    err = (model(batch["x"]) - batch["y"]).pow(2) * batch["mask"]
    return {"mse": float(err.sum() / batch["mask"].sum())}


def configs(
    epochs: int = 3,
    batch_size: int = 4,
    log_every: int = 3,
    checkpoint_every: int = 4,
    tensorboard: bool = False,
    precision: str = "fp32",
) -> tuple[StageConfig, TrainerConfig]:
    """Optimisation and trainer settings for the toy runs (decay after the first epoch)."""
    optim = StageConfig(
        epochs=epochs, batch_size=batch_size, lr=3e-3, lr_final=1e-3, decay_epoch=1, grad_clip=1.0
    )
    trainer = TrainerConfig(
        device="cpu",
        checkpoint_every=checkpoint_every,
        log_every=log_every,
        progress=False,
        tensorboard=tensorboard,
        precision=precision,
    )
    return optim, trainer


def read_weights(path: Path) -> dict[str, torch.Tensor]:
    """A safetensors file as a dict of tensors."""
    return load_file(str(path))


def run_fit(
    run_dir: Path,
    *,
    dropout: float = 0.3,
    n: int = 40,
    seed: int = 0,
    loss: Any = loss_fn,
    evaluate: Any = None,
    bucketing: bool = True,
    **config: Any,
) -> Any:
    """Train a fresh toy model on the toy data; returns ``(TrainResult, model)``."""
    from slhsp.training.trainer import fit

    data = make_dataset(n)
    model = ToyModel(dropout)
    optim, trainer = configs(**config)
    result = fit(
        "toy", model, loss, data, collate, optim, trainer, run_dir, seed,
        lengths=lengths_of(data) if bucketing else None,
        count_units=count_units,
        evaluate=evaluate,
    )  # fmt: skip
    return result, model
