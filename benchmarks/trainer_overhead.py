"""Cost of the generic trainer: timesteps/s of ``fit`` against bare optimisation steps.

A small causal transformer (the ``cpu`` preset's sizes by default) learns to predict the next
token of synthetic sequences of 20-80 steps. One epoch of :func:`slhsp.training.trainer.fit`
(default trainer settings: logs every 20 steps, checkpoint every 200, CSV log, no progress bar,
no TensorBoard unless asked) is timed against forward/backward/clip/AdamW on the same batches.

    .venv/bin/python benchmarks/trainer_overhead.py [--examples 400] [--repeats 3] [--tensorboard]
"""

from __future__ import annotations

import argparse
import statistics

import torch

from slhsp.config import StageConfig, TrainerConfig
from slhsp.data.batching import pad_sequences, padding_mask
from slhsp.models.loss import LossOutput
from slhsp.training.throughput import trainer_overhead

VOCAB = 32


class TinyTransformer(torch.nn.Module):
    """Token embedding, causal transformer encoder, next-token head."""

    def __init__(self, d_model: int, layers: int, heads: int, d_ff: int) -> None:
        super().__init__()
        self.embed = torch.nn.Embedding(VOCAB, d_model)
        layer = torch.nn.TransformerEncoderLayer(d_model, heads, d_ff, 0.1, batch_first=True)
        self.encoder = torch.nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.head = torch.nn.Linear(d_model, VOCAB)

    def forward(self, tokens: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        # tokens, mask: [B, T] -> logits [B, T, V]
        steps = tokens.shape[1]
        causal = torch.ones(steps, steps, dtype=torch.bool, device=tokens.device).triu(1)
        hidden = self.encoder(
            self.embed(tokens), mask=causal, src_key_padding_mask=~mask, is_causal=True
        )
        return self.head(hidden)


def make_data(n: int, seed: int) -> list[torch.Tensor]:
    """Sequences of 20-80 tokens following a noisy cyclic pattern (learnable)."""
    gen = torch.Generator().manual_seed(seed)
    data = []
    for length in torch.randint(20, 81, (n,), generator=gen).tolist():
        start, stride = torch.randint(0, VOCAB, (2,), generator=gen).tolist()
        seq = (start + (stride + 1) * torch.arange(length)) % VOCAB
        noise = torch.rand(length, generator=gen) < 0.1
        data.append(torch.where(noise, torch.randint(0, VOCAB, (length,), generator=gen), seq))
    return data


def collate(items: list[torch.Tensor]) -> dict[str, torch.Tensor]:
    """Pad token sequences; the mask marks real tokens."""
    return {"tokens": pad_sequences(items), "mask": padding_mask([len(s) for s in items])}


def loss_fn(model: torch.nn.Module, batch: dict[str, torch.Tensor]) -> LossOutput:
    """Next-token cross-entropy summed over the real predicted positions."""
    tokens, mask = batch["tokens"], batch["mask"]
    logits = model(tokens, mask)[:, :-1]
    target_mask = mask[:, 1:]
    nll = torch.nn.functional.cross_entropy(
        logits.reshape(-1, VOCAB), tokens[:, 1:].reshape(-1), reduction="none"
    ).view_as(target_mask)
    correct = (logits.argmax(-1) == tokens[:, 1:]) & target_mask
    return LossOutput((nll * target_mask).sum(), target_mask.sum(), {"acc": correct.sum()})


def main() -> None:
    """Measure and print the ratio of trainer to bare timesteps/s."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=400)
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--d-model", type=int, default=128)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=0)
    parser.add_argument("--tensorboard", action="store_true")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    data = make_data(args.examples, seed=0)
    lengths = [len(s) for s in data]
    optim = StageConfig(epochs=1, batch_size=args.batch_size, lr=1e-4, grad_clip=1.0)
    trainer = TrainerConfig(progress=False, tensorboard=args.tensorboard)
    trained, bare = [], []
    for repeat in range(args.repeats):
        torch.manual_seed(repeat)
        model = TinyTransformer(args.d_model, 2, 4, 2 * args.d_model)
        figures = trainer_overhead(
            model, loss_fn, data, collate, optim, trainer, repeat, lengths,
            count_units=lambda batch: int(batch["mask"].sum()),
        )  # fmt: skip
        trained.append(figures["trainer_units_per_s"])
        bare.append(figures["bare_units_per_s"])
        print(
            f"repeat {repeat}: trainer {trained[-1]:.0f} timesteps/s, "
            f"bare {bare[-1]:.0f} timesteps/s, ratio {figures['ratio']:.3f}"
        )
    # on a shared machine other work only ever slows a run down: the fastest run of each is
    # the least disturbed estimate
    print(
        f"best of {args.repeats}: trainer {max(trained):.0f}, bare {max(bare):.0f} timesteps/s, "
        f"ratio {max(trained) / max(bare):.3f}; median ratio "
        f"{statistics.median(t / b for t, b in zip(trained, bare, strict=True)):.3f} "
        f"({torch.get_num_threads()} threads, {args.examples} examples, batch {args.batch_size})"
    )


if __name__ == "__main__":
    main()
