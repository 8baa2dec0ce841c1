"""How much the trainer costs: timesteps/s of :func:`fit` against bare optimisation steps.

:func:`bare_step_rate` times the minimum a training step needs (forward, backward, gradient
clipping when configured, AdamW step) on batches collated and moved to the device beforehand.
:func:`trainer_overhead` runs :func:`slhsp.training.trainer.fit` for one epoch and the bare loop
on the same batches, and returns both rates and their ratio (1.0: the trainer costs nothing).
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch

from slhsp.config import StageConfig, TrainerConfig, load_config
from slhsp.data.batching import epoch_batches
from slhsp.training.precision import resolve_precision, stage_precision, training_precision
from slhsp.training.run import Spaces
from slhsp.training.stages import Run, prepare_run
from slhsp.training.synthetic import SPACE, SPEC, synthetic_episodes
from slhsp.training.trainer import LossFn, fit, normalised_loss, to_device, training_mode


def trainer_batches(
    dataset: Sequence[Any],
    collate: Callable[[list[Any]], Any],
    batch_size: int,
    seed: int,
    epoch: int = 0,
    lengths: Sequence[int] | None = None,
) -> list[Any]:
    """The collated global batches that :func:`fit` trains on in ``epoch`` (one process)."""
    order = epoch_batches(len(dataset), batch_size, seed, epoch, lengths)
    return [collate([dataset[int(i)] for i in indices]) for indices in order]


def bare_step_rate(
    model: torch.nn.Module,
    loss_fn: LossFn,
    batches: Sequence[Any],
    optim_cfg: StageConfig,
    trainer_cfg: TrainerConfig,
    count_units: Callable[[Any], int] | None = None,
    warmup: int = 2,
) -> float:
    """Units per second of plain forward/backward/clip/AdamW steps over ``batches``.

    Trains a deep copy of ``model`` (the caller's model is untouched) on the trainer's device
    with its kernels (dropout, optimizer) and precision. The batches are moved to the device
    before timing; the first ``warmup`` batches are run once untimed.
    """
    device = trainer_cfg.device
    net = copy.deepcopy(model).to(device)
    optimizer = training_mode(net, optim_cfg, trainer_cfg)
    params = [p for group in optimizer.param_groups for p in group["params"]]
    on_device = [to_device(batch, device) for batch in batches]
    where = torch.device(device)
    chosen = stage_precision(optim_cfg.precision, trainer_cfg.precision)
    precision = resolve_precision(chosen, where)

    def step(batch: Any) -> torch.Tensor | float:
        with training_precision(precision, where):
            out = loss_fn(net, batch)
        normalised_loss(out.total, out.count).backward()
        if optim_cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(params, optim_cfg.grad_clip)
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
        return out.count

    for batch in on_device[:warmup]:
        step(batch)
    _synchronize(device)
    start = time.perf_counter()
    counts = [step(batch) for batch in on_device]
    _synchronize(device)
    elapsed = time.perf_counter() - start
    if count_units is not None:
        units = float(sum(count_units(batch) for batch in batches))
    else:
        units = float(sum(float(c) for c in counts))
    return units / elapsed


def trainer_overhead(
    model: torch.nn.Module,
    loss_fn: LossFn,
    dataset: Sequence[Any],
    collate: Callable[[list[Any]], Any],
    optim_cfg: StageConfig,
    trainer_cfg: TrainerConfig,
    seed: int = 0,
    lengths: Sequence[int] | None = None,
    count_units: Callable[[Any], int] | None = None,
) -> dict[str, float]:
    """Units/s of one epoch of :func:`fit` and of bare steps on the same batches, and the ratio.

    Both train deep copies of ``model``. ``fit`` runs with the given trainer settings (logging,
    checkpoints and progress as configured) into a temporary run folder.
    """
    batches = trainer_batches(dataset, collate, optim_cfg.batch_size, seed, 0, lengths)
    # bare steps first: they also warm up the process (allocator, lazy imports) for fit
    bare = bare_step_rate(model, loss_fn, batches, optim_cfg, trainer_cfg, count_units)
    one_epoch = optim_cfg.model_copy(update={"epochs": 1})
    with tempfile.TemporaryDirectory() as scratch:
        result = fit(
            "throughput", copy.deepcopy(model), loss_fn, dataset, collate, one_epoch,
            trainer_cfg, Path(scratch), seed, lengths=lengths, count_units=count_units,
        )  # fmt: skip
    trained = result.history[-1]["units_per_s"]
    return {"trainer_units_per_s": trained, "bare_units_per_s": bare, "ratio": trained / bare}


def _synchronize(device: str | torch.device) -> None:
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize()


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of a benchmark that builds a run's stages: preset, data, threads, overrides."""
    parser.add_argument("--config", default="cpu", help="preset or YAML file")
    parser.add_argument("--train", help="train episode store (default: the config's data.train)")
    parser.add_argument("--synthetic", type=int, help="use N synthetic episodes instead")
    parser.add_argument("--episodes", type=int, default=300, help="train episodes to use")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: free cores)")
    parser.add_argument("overrides", nargs="*", help="config key=value overrides")


def benchmark_run(args: argparse.Namespace, folder: str | Path, overrides: Sequence[str]) -> Run:
    """A run in ``folder`` on the first ``--episodes`` train episodes (or synthetic ones), every
    one annotated, no progress bars, ``--threads`` torch threads (0: the free cores)."""
    if args.threads:
        torch.set_num_threads(args.threads)
    chosen = [*args.overrides, *overrides, "trainer.progress=false", "data.ann_percent=100"]
    chosen += [f"data.max_episodes={args.episodes}", f"trainer.num_threads={args.threads}"]
    if args.train:
        chosen.append(f"data.train={args.train}")
    config = load_config(args.config, chosen)
    train = spaces = None
    if args.synthetic:
        train, spaces = synthetic_episodes(args.synthetic), Spaces(SPEC, SPACE)
    return prepare_run(config, folder, train=train, valid={}, spaces=spaces)
