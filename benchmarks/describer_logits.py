"""The describer's training step: vocabulary logits at the real target tokens only, against
the T5's logits at every target position (padding included), as a ratio in one run.

Until session 16 the describer's forward returned the T5's own output, [batch, longest target,
vocabulary] logits, and its loss dropped the padded positions afterwards. It now projects only
the decoder states of real target tokens onto the vocabulary (``Describer.forward``), the same
logits for those tokens (``tests/models/test_describer.py`` checks it). :func:`full_vocabulary_loss`
is the former computation, kept as the reference. The describer, its examples and its batches are
built as ``slhsp train`` builds them, from the first ``--episodes`` train episodes (all of them
annotated); bare forward/backward/clip/AdamW steps with either loss are timed, alternating, and
the medians of ``--repeats`` are reported.

    .venv/bin/python benchmarks/describer_logits.py --config cpu --train data/alfred/train.npz \\
        --threads 1
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile

import torch

from slhsp.models.describer import IGNORE, Describer
from slhsp.models.loss import LossOutput
from slhsp.training.stages import describer_job
from slhsp.training.throughput import (
    add_run_arguments,
    bare_step_rate,
    benchmark_run,
    trainer_batches,
)


def full_vocabulary_loss(model: Describer, batch: dict[str, torch.Tensor]) -> LossOutput:
    """The describer's loss computed as before session 16: the T5's logits at every target
    position, of which the loss keeps the real tokens."""
    labels = batch["labels"]
    t5 = model.model
    decoder_ids = t5.prepare_decoder_input_ids_from_labels(labels=labels)
    logits = t5(batch["input_ids"], batch["attention_mask"], decoder_input_ids=decoder_ids).logits
    return model.loss(logits[labels != IGNORE], labels)


def main() -> None:
    """Time both losses, alternating, and print their medians and the ratio (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_arguments(parser)
    parser.add_argument("--batches", type=int, default=40, help="batches per timing")
    parser.add_argument("--repeats", type=int, default=3, help="alternating timings (median)")
    parser.add_argument("--json", action="store_true", help="print one JSON line")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        run = benchmark_run(args, folder, [])
        config = run.config
        job = describer_job(run)
        batches = trainer_batches(
            job.dataset, job.collate, job.optim.batch_size, 0, 0, job.lengths
        )[: args.batches]
        losses = {"full_vocabulary": full_vocabulary_loss, "real_tokens": job.loss_fn}
        bare_step_rate(job.model, job.loss_fn, batches[:2], job.optim, config.trainer)  # warm-up
        rates: dict[str, list[float]] = {kind: [] for kind in losses}
        for _ in range(args.repeats):
            for kind, loss in losses.items():
                rates[kind].append(
                    bare_step_rate(job.model, loss, batches, job.optim, config.trainer)
                )
    full, real = (statistics.median(rates[k]) for k in losses)
    row = {"full_vocabulary_units_per_s": full, "real_tokens_units_per_s": real,
           "speedup": real / full, "batches": len(batches), "threads": torch.get_num_threads(),
           "rates": rates}  # fmt: skip
    if args.json:
        print(json.dumps(row))
    else:
        print(
            f"describer steps: full-vocabulary logits {full:.1f} target tokens/s, real tokens "
            f"only {real:.1f}: x{real / full:.3f} ({len(batches)} batches, "
            f"{row['threads']} threads)"
        )


if __name__ == "__main__":
    main()
