"""One training loop for every stage: AdamW, step-decay LR, clipping, checkpoint/resume, DDP, logs.

A stage calls :func:`fit` with its model, a loss function and its examples. The stage's folder
``run_dir/<stage>/`` receives

- ``log.csv``: one row every ``trainer.log_every`` steps (step, epoch, loss, lr, units/s, metrics);
- ``history.csv``: one row per epoch (the same rows as ``TrainResult.history``);
- ``tb/``: TensorBoard events (when ``trainer.tensorboard``);
- ``checkpoint.pt``: the full training state every ``trainer.checkpoint_every`` steps and at each
  epoch end (deleted once the stage is finished);
- ``model.safetensors`` and ``done.json`` when the stage is finished.

Determinism and resume. The batch order of an epoch is a pure function of ``(seed, epoch)``
(:func:`slhsp.data.batching.epoch_batches`), and before every step the python, numpy and torch
generators are reseeded from ``(seed, stage, step, rank)``. Dropout masks, sampled latents and any
random choice in ``collate`` are therefore the same whether or not the run was interrupted, and a
checkpoint needs no generator state: it holds the full model state dict (frozen parts included),
the AdamW state, the step, the epoch, the position within the epoch, the running log sums and the
history. A run killed at any point resumes from its last checkpoint and ends with the same weights,
bit for bit, as an uninterrupted run (on CPU; on GPU only as far as the kernels are deterministic).

Loss normalisation. ``loss_fn`` returns the SUM of the loss over the batch's units and the number
of units; the trainer divides by the unit count summed over all ranks, so the gradient of a
global batch is the same on one process or on many.

Distributed. Under ``torchrun`` every rank takes its strided share of each GLOBAL batch
(``optim.batch_size`` examples in all), model and loss run inside one DDP module (so ``loss_fn``
gets the plain model and may call any submodule), and only rank 0 writes files; every rank reads
the checkpoint when resuming (several nodes need a shared run folder). A rank left without
examples by a short last batch runs one example with zero weight, so DDP's reduction still
matches. Metric names must be the same in every batch.

Modes. ``fit`` calls ``model.train()`` at the start and after each evaluation; a frozen
submodule that must stay in eval mode (no dropout) should be kept there by the model's own
``train()`` override.

Speed. Per-step metrics stay on the device and are reduced once every ``log_every`` steps (one
synchronisation for the loss, the metrics, the unit counts and the NaN check); a NaN or infinite
loss is therefore detected at the next log or checkpoint step, named by the exact step where it
first appeared, and no checkpoint is written after it.
"""

from __future__ import annotations

import csv
import gc
import logging
import math
import random
import time
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn.parallel import DistributedDataParallel
from tqdm.auto import tqdm

from slhsp.config import StageConfig, TrainerConfig
from slhsp.data.batching import epoch_batches, shard_batch
from slhsp.models.dropout import use_fast_dropout
from slhsp.models.loss import LossOutput, Number
from slhsp.training import checkpoint, distributed
from slhsp.training.checkpoint import CheckpointError
from slhsp.training.precision import resolve_precision, stage_precision, training_precision

# A metric is a sum over the batch's units (divided by the unit count when logged) or a pair
# (sum, denominator) for metrics with their own denominator (e.g. accuracy on interaction steps).

LOGGER = logging.getLogger(__name__)
CHECKPOINT = "checkpoint.pt"
WEIGHTS = "model.safetensors"
DONE = "done.json"
LOG = "log.csv"
HISTORY = "history.csv"
CHECKPOINT_FORMAT = 1


@dataclass
class TrainResult:
    """Summary of a finished stage (also stored in ``done.json``)."""

    stage: str
    steps: int
    epochs: int
    final_loss: float
    history: list[dict[str, float]]  # one row per epoch
    weights_path: Path  # run_dir/<stage>/model.safetensors


class NonFiniteLossError(FloatingPointError):
    """The loss became NaN or infinite; the message names the stage, step and epoch."""


LossFn = Callable[[torch.nn.Module, Any], LossOutput]


def learning_rate(optim: StageConfig, epoch: int) -> float:
    """Step decay (paper 4.4): ``lr`` for 0-based epochs < ``decay_epoch``, then ``lr_final``."""
    return optim.lr if epoch < optim.decay_epoch else optim.lr_final


def budgeted(optim: StageConfig, batches_per_epoch: int) -> StageConfig:
    """``optim`` with its epochs cut to fit ``optim.max_steps`` (the decay epoch scaled alike).

    Whole epochs are kept (at least one), so a budget never ends training mid-epoch.
    """
    if optim.max_steps is None or optim.epochs * batches_per_epoch <= optim.max_steps:
        return optim
    epochs = max(1, optim.max_steps // max(1, batches_per_epoch))
    decay = min(epochs, math.ceil(optim.decay_epoch * epochs / optim.epochs))
    return optim.model_copy(update={"epochs": epochs, "decay_epoch": decay})


FUSED = ("cpu", "cuda")
"""Devices torch's fused AdamW runs on."""


def make_optimizer(
    model: torch.nn.Module, optim: StageConfig, fused: bool = False
) -> torch.optim.AdamW:
    """AdamW over the parameters that require gradients (frozen submodules are left out);
    ``fused``: torch's one-kernel AdamW (the same update)."""
    params = [p for p in model.parameters() if p.requires_grad]
    if not params:
        raise ValueError(f"{type(model).__name__} has no trainable parameters")
    fusable = fused and all(p.is_floating_point() and p.device.type in FUSED for p in params)
    return torch.optim.AdamW(
        params, lr=optim.lr, weight_decay=optim.weight_decay, fused=True if fusable else None
    )


def training_mode(
    model: torch.nn.Module, optim: StageConfig, trainer: TrainerConfig
) -> torch.optim.AdamW:
    """Put ``model`` in training mode with the trainer's dropout kernel; its optimizer."""
    model.train()
    if trainer.fast_dropout:
        use_fast_dropout(model)
    return make_optimizer(model, optim, fused=trainer.fused_optimizer)


def to_device(batch: Any, device: torch.device | str) -> Any:
    """Move every tensor in a (nested) dict/list/tuple batch to ``device``."""
    if isinstance(batch, torch.Tensor):
        return batch.to(device, non_blocking=True)
    if isinstance(batch, Mapping):
        return type(batch)({k: to_device(v, device) for k, v in batch.items()})
    if isinstance(batch, tuple) and hasattr(batch, "_fields"):  # namedtuple
        return type(batch)(*(to_device(v, device) for v in batch))
    if isinstance(batch, list | tuple):
        return type(batch)(to_device(v, device) for v in batch)
    return batch


def normalised_loss(total: torch.Tensor, count: torch.Tensor | float) -> torch.Tensor:
    """``total`` divided by the unit count (a zero count gives a zero loss, not NaN)."""
    if isinstance(count, torch.Tensor):
        return total / count.to(total.dtype).clamp_min(1e-12)
    return total / max(float(count), 1e-12)


def stage_dir(run_dir: Path, stage: str) -> Path:
    """The folder of one stage inside a run folder."""
    return Path(run_dir) / stage


def stage_done(run_dir: Path, stage: str) -> bool:
    """True when the stage finished: its ``done.json`` marker and weights are present."""
    folder = stage_dir(run_dir, stage)
    return (folder / DONE).is_file() and (folder / WEIGHTS).is_file()


def write_unoptimised_stage(run_dir: Path, stage: str, model: torch.nn.Module) -> TrainResult:
    """Finish a stage whose model is built without optimisation (a retrieval describer): its
    weights and ``done.json``, as :func:`fit` writes them, with no steps."""
    folder = stage_dir(run_dir, stage)
    folder.mkdir(parents=True, exist_ok=True)
    result = TrainResult(stage, 0, 0, math.nan, [], folder / WEIGHTS)
    _save_finished(model, result, {})
    return result


def _save_finished(model: torch.nn.Module, result: TrainResult, extra: Mapping[str, Any]) -> None:
    """Write ``result``'s weights and the ``done.json`` beside them (with ``extra`` and the
    weights' hash)."""
    checkpoint.save_weights(model, result.weights_path)
    record: dict[str, Any] = {**asdict(result), "weights": WEIGHTS, **extra}
    del record["weights_path"]
    record["sha256"] = checkpoint.file_sha256(result.weights_path)
    checkpoint.write_json(result.weights_path.parent / DONE, record)


def weights_problem(run_dir: Path, stage: str) -> str | None:
    """What is wrong with a finished stage's weights (None: nothing, or not finished): missing,
    another hash than the one ``done.json`` recorded, or not a readable safetensors file."""
    folder = stage_dir(run_dir, stage)
    if not (folder / DONE).is_file():
        return None
    weights = folder / WEIGHTS
    if not weights.is_file():
        return f"{weights} is missing"
    try:
        recorded = checkpoint.read_json(folder / DONE).get("sha256")
    except (OSError, ValueError, AttributeError):
        return f"{folder / DONE} is unreadable"
    if recorded is not None:
        if checkpoint.file_sha256(weights) != recorded:
            return f"{weights} is not the file training wrote (its hash differs)"
        return None
    try:  # written before hashes were recorded: at least a readable safetensors file
        from safetensors import safe_open

        with safe_open(str(weights), "pt") as handle:
            list(handle.keys())
    except Exception as error:  # safetensors raises its own error types
        return f"{weights} is not a readable safetensors file ({type(error).__name__})"
    return None


def verify_weights(run_dir: Path, stage: str) -> None:
    """CheckpointError, in one line that says how to recover, when ``weights_problem``."""
    problem = weights_problem(run_dir, stage)
    if problem is not None:
        raise CheckpointError(
            f"the {stage} stage's weights are damaged: {problem}; `slhsp train --config "
            f"{Path(run_dir) / 'config.yaml'} --out {run_dir}` retrains {stage} and the stages "
            "built on it"
        )


def load_weights(model: torch.nn.Module, path: Path) -> None:
    """Load a stage's ``model.safetensors`` into ``model`` (strict; errors name the file)."""
    checkpoint.load_weights(model, path)


def read_result(run_dir: Path, stage: str) -> TrainResult:
    """The :class:`TrainResult` stored in a finished stage's ``done.json``."""
    folder = stage_dir(run_dir, stage)
    record = checkpoint.read_json(folder / DONE)
    try:
        return TrainResult(
            stage=record["stage"],
            steps=int(record["steps"]),
            epochs=int(record["epochs"]),
            final_loss=float(record["final_loss"]),
            history=list(record["history"]),
            weights_path=folder / record["weights"],
        )
    except (KeyError, TypeError, ValueError) as error:
        raise CheckpointError(f"{folder / DONE}: not a finished-stage marker ({error})") from error


def fit(
    stage: str,
    model: torch.nn.Module,
    loss_fn: LossFn,
    dataset: Sequence[Any],
    collate: Callable[[list[Any]], Any],
    optim: StageConfig,
    trainer: TrainerConfig,
    run_dir: Path,
    seed: int,
    lengths: Sequence[int] | None = None,
    count_units: Callable[[Any], int] | None = None,
    evaluate: Callable[[torch.nn.Module], dict[str, float]] | None = None,
    find_unused_parameters: bool = False,
) -> TrainResult:
    """Train ``model`` on ``dataset`` for one stage, resuming or skipping work already on disk.

    ``loss_fn(model, batch)`` always receives the plain model (under torchrun the trainer wraps
    model and loss together in DDP, so any submodule may be called) and the batch on the device.
    ``lengths`` turns on length bucketing; ``count_units(batch)`` gives the units (timesteps) of
    a collated batch for the units/s metric (default: the loss's unit count). ``evaluate(model)``
    runs after every epoch on rank 0 in eval mode under ``torch.no_grad()``; its metrics join the
    epoch's history row as ``eval/<name>``. ``find_unused_parameters`` is passed to DDP (needed
    when some trainable parameters get no gradient in a step). A finished stage is not retrained:
    its stored weights are loaded into ``model`` and its stored result is returned.
    """
    if stage_done(run_dir, stage):  # (prepare_run checked its hash: training.run.repair_damaged)
        result = read_result(run_dir, stage)
        load_weights(model, result.weights_path)
        return result
    if optim.epochs > 0 and len(dataset) == 0:
        raise ValueError(f"stage {stage!r}: the dataset is empty")
    job = _Job(
        stage, model, loss_fn, dataset, collate, optim, trainer, Path(run_dir), seed,
        lengths, count_units, evaluate, find_unused_parameters,
    )  # fmt: skip
    ctx = distributed.setup(trainer.device)
    run = None
    try:
        run = _StageRun(job, ctx)
        return run.run()
    finally:
        del run  # DDP's reducer holds work of the process group: free it before the group
        if ctx.active:
            gc.collect()
        distributed.teardown(ctx)


@dataclass(frozen=True)
class _Job:
    """The arguments of one :func:`fit` call."""

    stage: str
    model: torch.nn.Module
    loss_fn: LossFn
    dataset: Sequence[Any]
    collate: Callable[[list[Any]], Any]
    optim: StageConfig
    trainer: TrainerConfig
    run_dir: Path
    seed: int
    lengths: Sequence[int] | None
    count_units: Callable[[Any], int] | None
    evaluate: Callable[[torch.nn.Module], dict[str, float]] | None
    find_unused_parameters: bool


def seed_everything(seed: int, device: torch.device | None = None) -> None:
    """Seed python, numpy and torch (CPU, and the CUDA device in use) from one integer."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.default_generator.manual_seed(seed)
    if device is not None and device.type == "cuda":
        torch.cuda.manual_seed(seed)


def derived_seed(*parts: int) -> int:
    """A 63-bit seed mixed from integers (splitmix64), so nearby inputs give unrelated seeds."""
    state = 0x9E3779B97F4A7C15
    mask = 2**64 - 1
    for part in parts:
        state = (state ^ (part & mask)) * 0xBF58476D1CE4E5B9 & mask
        state = (state ^ (state >> 27)) * 0x94D049BB133111EB & mask
        state ^= state >> 31
    return state >> 1


class _Sums:
    """Per-step metrics kept on the device, reduced over ranks in one go at each sync."""

    def __init__(self) -> None:
        self.names: tuple[str, ...] | None = None  # columns after the step loss, fixed by step 1
        self.rows: list[list[Number]] = []  # pending steps: [step loss, *columns]
        self.first_step = 0  # global step number of rows[0]
        self.window: dict[str, float] = {}  # reduced sums since the last log row
        self.epoch: dict[str, float] = {}  # reduced sums since the epoch began

    def add(self, step: int, row: list[Number], names: tuple[str, ...]) -> None:
        if self.names is None:
            self.names = names
        elif names != self.names:
            raise ValueError(
                f"loss_fn returned metrics {_metric_names(names)} at step {step} but "
                f"{_metric_names(self.names)} before: every batch must report the same names"
            )
        if not self.rows:
            self.first_step = step
        self.rows.append(row)

    def sync(self, ctx: distributed.Distributed, device: torch.device) -> list[float]:
        """Reduce pending steps into the window and epoch sums; returns the global step losses."""
        if not self.rows:
            return []
        columns = list(zip(*self.rows, strict=True))
        flat = torch.cat([_as_float64(column, device) for column in columns])
        values = distributed.all_reduce_sum(ctx, flat).tolist()
        steps = len(self.rows)
        step_losses = values[:steps]
        assert self.names is not None
        for i, name in enumerate(self.names, start=1):
            column_sum = math.fsum(values[i * steps : (i + 1) * steps])
            self.window[name] = self.window.get(name, 0.0) + column_sum
            self.epoch[name] = self.epoch.get(name, 0.0) + column_sum
        self.rows = []
        return step_losses

    def state(self) -> dict[str, Any]:
        assert not self.rows, "sync before saving"
        return {"window": dict(self.window), "epoch": dict(self.epoch)}

    def load(self, state: Mapping[str, Any]) -> None:
        self.window = dict(state["window"])
        self.epoch = dict(state["epoch"])


def _metric_names(columns: Sequence[str]) -> list[str]:
    return [c.partition(":")[2] for c in columns if c.startswith("metric:")]


def _as_float64(values: Sequence[Number], device: torch.device) -> torch.Tensor:
    tensors = [v for v in values if isinstance(v, torch.Tensor)]
    if len(tensors) == len(values):
        flat = torch.stack([t.detach().reshape(()).to(torch.float64) for t in tensors])
        return flat.to(device)
    return torch.tensor(
        [float(v.detach()) if isinstance(v, torch.Tensor) else float(v) for v in values],
        dtype=torch.float64,
        device=device,
    )


def _metrics(sums: Mapping[str, float]) -> dict[str, float]:
    """Loss, gradient norm and metric means from reduced sums."""
    count = sums.get("count", 0.0)
    out = {"loss": sums.get("total", 0.0) / count if count else math.nan}
    if "grad_norm" in sums:
        out["grad_norm"] = sums["grad_norm"] / sums["steps"]
    for name, value in sums.items():
        if name.startswith("metric:"):
            key = name[len("metric:") :]
            denominator = sums.get(f"denom:{key}", count)
            out[key] = value / denominator if denominator else math.nan
    return out


class _LossModule(torch.nn.Module):
    """Model and loss as one module, so DDP's forward covers whatever the loss calls."""

    def __init__(self, model: torch.nn.Module, loss_fn: LossFn) -> None:
        super().__init__()
        self.model = model
        self.loss_fn = loss_fn

    def forward(self, batch: Any) -> LossOutput:
        return self.loss_fn(self.model, batch)


class _StageRun:
    """State of one call of :func:`fit` (one stage on one rank)."""

    def __init__(self, job: _Job, ctx: distributed.Distributed) -> None:
        self.job, self.ctx, self.device = job, ctx, ctx.device
        self.stage, self.model = job.stage, job.model
        self.n_batches = math.ceil(len(job.dataset) / job.optim.batch_size)
        self.optim = budgeted(job.optim, self.n_batches)
        self.folder = stage_dir(job.run_dir, job.stage)
        if job.lengths is not None and len(job.lengths) != len(job.dataset):
            raise ValueError(
                f"stage {job.stage!r}: {len(job.lengths)} lengths for {len(job.dataset)} examples"
            )
        if job.trainer.num_threads > 0:
            torch.set_num_threads(job.trainer.num_threads)
        seed_everything(job.seed, self.device)
        self.model.to(self.device)
        self.precision = resolve_precision(
            stage_precision(self.optim.precision, job.trainer.precision), self.device
        )
        self.optimizer = training_mode(self.model, self.optim, job.trainer)
        self.params = [p for group in self.optimizer.param_groups for p in group["params"]]
        self.step = 0  # optimisation steps done
        self.epoch = 0  # 0-based epoch in progress
        self.position = 0  # batches of that epoch done
        self.history: list[dict[str, float]] = []
        self.sums = _Sums()
        self.stage_key = zlib.crc32(job.stage.encode())
        _resume(self)
        self.forward: Callable[[Any], LossOutput] = self._wrap(job.find_unused_parameters)
        self.logs = _StageLogs(self.folder, job.trainer.tensorboard and ctx.is_main)
        self.window_start = time.perf_counter()

    # ---- setup -----------------------------------------------------------------------------

    def _fingerprint(self) -> dict[str, Any]:
        o = self.optim
        settings = {
            "seed": self.job.seed, "examples": len(self.job.dataset), "batch_size": o.batch_size,
            "bucketing": self.job.lengths is not None, "lr": o.lr, "lr_final": o.lr_final,
            "decay_epoch": o.decay_epoch, "weight_decay": o.weight_decay, "grad_clip": o.grad_clip,
        }  # fmt: skip
        if self.precision != "fp32":  # (checkpoints of fp32 stages keep their fingerprint)
            settings["precision"] = self.precision
        return settings

    def _wrap(self, find_unused_parameters: bool) -> Callable[[Any], LossOutput]:
        if not self.ctx.active:
            return lambda batch: self.job.loss_fn(self.model, batch)
        device_ids = [self.device] if self.device.type == "cuda" else None
        return DistributedDataParallel(
            _LossModule(self.model, self.job.loss_fn),
            device_ids=device_ids,
            find_unused_parameters=find_unused_parameters,
        )

    # ---- the loop --------------------------------------------------------------------------

    def run(self) -> TrainResult:
        if self.ctx.is_main:
            self.logs.open(self.step)
        bar = tqdm(
            total=self.optim.epochs * self.n_batches,
            initial=min(self.step, self.optim.epochs * self.n_batches),
            desc=self.stage,
            disable=not (self.job.trainer.progress and self.ctx.is_main),
            dynamic_ncols=True,
        )
        try:
            while self.epoch < self.optim.epochs:
                self._train_epoch(bar)
            result = _finish(self)
        finally:
            bar.close()
            self.logs.close()
        distributed.barrier(self.ctx)
        return result

    def _train_epoch(self, bar: Any) -> None:
        lr = learning_rate(self.optim, self.epoch)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        batches = epoch_batches(
            len(self.job.dataset),
            self.optim.batch_size,
            self.job.seed,
            self.epoch,
            self.job.lengths,
        )
        epoch_start, steps_before = time.perf_counter(), self.step
        while self.position < len(batches):
            self._train_step(batches[self.position])
            self.position += 1
            bar.update(1)
            if self.step % self.job.trainer.log_every == 0:
                self._log_window(lr, bar)
            if self.step % self.job.trainer.checkpoint_every == 0 and self.position < len(batches):
                self._checkpoint()
        self._end_epoch(lr, epoch_start, self.step - steps_before, bar)

    def _train_step(self, global_batch: np.ndarray) -> None:
        ctx = self.ctx
        self.step += 1
        rng_seed = derived_seed(self.job.seed, self.stage_key, self.step, ctx.rank)
        seed_everything(rng_seed, self.device)
        indices = shard_batch(global_batch, ctx.rank, ctx.world_size)
        idle = len(indices) == 0  # a short last batch leaves some ranks without examples
        if idle:
            indices = global_batch[:1]  # run one example with zero weight to join DDP's reduce
        batch_cpu = self.job.collate([self.job.dataset[int(i)] for i in indices])
        units = self.job.count_units(batch_cpu) if self.job.count_units is not None else None
        batch = to_device(batch_cpu, self.device)
        out = self._forward(batch)
        if not (isinstance(out.total, torch.Tensor) and out.total.requires_grad):
            raise TypeError(
                f"stage {self.stage!r}: LossOutput.total must be a tensor with grad "
                f"(got {type(out.total).__name__}); are all parameters frozen?"
            )
        total, count = out.total, out.count
        if idle:
            total, count = total * 0.0, 0.0
        if ctx.active:
            local = count.detach() if isinstance(count, torch.Tensor) else torch.tensor(count)
            global_count = distributed.all_reduce_sum(
                ctx, local.to(self.device, torch.float64).reshape(1)
            )[0]
        else:
            global_count = count
        loss = normalised_loss(total, global_count)
        (loss * ctx.world_size if ctx.active else loss).backward()
        share = 1.0 / ctx.world_size  # per-rank share of per-step columns (sums to 1 over ranks)
        names = ["total", "count", "units", "steps"]
        if units is None:
            units = count
        row: list[Number] = [loss.detach(), total.detach(), count, 0.0 if idle else units, share]
        if self.optim.grad_clip > 0:
            norm = torch.nn.utils.clip_grad_norm_(self.params, self.optim.grad_clip)
            names.append("grad_norm")
            row.append(norm * share)  # equal on all ranks
        self.optimizer.step()
        self.optimizer.zero_grad(set_to_none=True)
        for key in sorted(out.metrics):
            value = out.metrics[key]
            if isinstance(value, tuple):
                names += [f"metric:{key}", f"denom:{key}"]
                row += [value[0], value[1]] if not idle else [0.0, 0.0]
            else:
                names.append(f"metric:{key}")
                row.append(value if not idle else 0.0)
        self.sums.add(self.step, row, tuple(names))

    def _forward(self, batch: Any) -> LossOutput:
        try:
            with training_precision(self.precision, self.device):
                return self.forward(batch)
        except RuntimeError as error:
            if self.ctx.active and "find_unused_parameters" in str(error):
                raise RuntimeError(
                    f"stage {self.stage!r}, step {self.step}: some trainable parameters got no "
                    "gradient under DDP; call fit(..., find_unused_parameters=True)"
                ) from error
            raise

    def _sync(self) -> None:
        """Reduce pending metrics; stop on a non-finite loss before anything is written."""
        first = self.sums.first_step
        step_losses = self.sums.sync(self.ctx, self.device)
        for offset, value in enumerate(step_losses):
            if not math.isfinite(value):
                raise NonFiniteLossError(
                    f"stage {self.stage!r}: loss is {value} at step {first + offset} "
                    f"(epoch {self.epoch + 1} of {self.optim.epochs}); the last good checkpoint "
                    f"is {self.folder / CHECKPOINT}"
                )

    def _log_window(self, lr: float, bar: Any) -> None:
        self._sync()
        window, self.sums.window = self.sums.window, {}
        if not window:
            return
        now = time.perf_counter()
        elapsed, self.window_start = now - self.window_start, now
        row = {"step": self.step, "epoch": self.epoch + 1, **_metrics(window)}
        row["lr"] = lr
        row["units_per_s"] = window.get("units", 0.0) / elapsed if elapsed > 0 else math.nan
        if not self.ctx.is_main:
            return
        self.logs.write_step(row, self.step)
        bar.set_postfix(loss=f"{row['loss']:.4g}", lr=f"{lr:.2g}", refresh=False)

    def _checkpoint(self) -> None:
        self._sync()
        if self.ctx.is_main:
            checkpoint.save_checkpoint(self.folder / CHECKPOINT, self._state())

    def _state(self) -> dict[str, Any]:
        return {
            "format": CHECKPOINT_FORMAT,
            "stage": self.stage,
            "fingerprint": self._fingerprint(),
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "step": self.step,
            "epoch": self.epoch,
            "position": self.position,
            "history": self.history,
            "sums": self.sums.state(),
        }

    def _end_epoch(self, lr: float, epoch_start: float, steps: int, bar: Any) -> None:
        self._log_window(lr, bar)
        train_time = time.perf_counter() - epoch_start
        epoch_sums, self.sums.epoch = self.sums.epoch, {}
        metrics = _metrics(epoch_sums)
        row: dict[str, float] = {"epoch": self.epoch + 1, "step": self.step}
        row.update({f"train_{k}": v for k, v in metrics.items()})
        row["lr"] = lr
        row.update(self._evaluate())
        row["time_s"] = train_time
        row["steps_per_s"] = steps / train_time if train_time > 0 else math.nan
        units = epoch_sums.get("units", 0.0)
        row["units_per_s"] = units / train_time if train_time > 0 else math.nan
        self.history.append(row)
        self.epoch += 1
        self.position = 0
        if self.ctx.is_main:
            self.logs.write_epoch(self.history, self.step)
        self._checkpoint()

    def _evaluate(self) -> dict[str, float]:
        if self.job.evaluate is None:
            return {}
        metrics: dict[str, float] = {}
        if self.ctx.is_main:
            seed_everything(
                derived_seed(self.job.seed, self.stage_key, self.step, 2**32), self.device
            )
            self.model.eval()
            start = time.perf_counter()
            with torch.no_grad():
                metrics = {f"eval/{k}": float(v) for k, v in self.job.evaluate(self.model).items()}
            metrics["eval_time_s"] = time.perf_counter() - start
            self.model.train()
        shared = distributed.broadcast_from_main(self.ctx, metrics)
        assert isinstance(shared, dict)
        return shared


def _resume(self: _StageRun) -> None:
    """Load the stage's checkpoint into ``self`` when there is one (settings checked)."""
    path = self.folder / CHECKPOINT
    if self.ctx.is_main:
        checkpoint.remove_stale_temporaries(self.folder)
    if not path.is_file():
        return
    state = checkpoint.load_checkpoint(path)
    if state.get("format") != CHECKPOINT_FORMAT or state.get("stage") != self.stage:
        raise CheckpointError(f"{path}: not a checkpoint of stage {self.stage!r}")
    stored, now = state["fingerprint"], self._fingerprint()
    changed = [f"{k}: {stored.get(k)!r} -> {v!r}" for k, v in now.items() if stored.get(k) != v]
    if changed:
        raise CheckpointError(
            f"{path}: written with other settings ({'; '.join(changed)}); restore them or "
            "delete the checkpoint to restart the stage"
        )
    try:
        self.model.load_state_dict(state["model"])
    except RuntimeError as error:
        raise CheckpointError(f"{path}: does not fit the model: {error}") from error
    self.optimizer.load_state_dict(state["optimizer"])
    self.step, self.epoch, self.position = state["step"], state["epoch"], state["position"]
    if self.ctx.is_main:
        LOGGER.info(
            "%s: resuming from its checkpoint at step %d (epoch %d of %d)",
            self.stage,
            self.step,
            self.epoch + 1,
            self.optim.epochs,
        )
    self.history = list(state["history"])
    self.sums.load(state["sums"])


def _finish(self: _StageRun) -> TrainResult:
    """Write the weights and ``done.json`` (rank 0); the stage's result."""
    final_loss = self.history[-1].get("train_loss", math.nan) if self.history else math.nan
    result = TrainResult(
        stage=self.stage,
        steps=self.step,
        epochs=self.epoch,
        final_loss=float(final_loss),
        history=self.history,
        weights_path=self.folder / WEIGHTS,
    )
    if self.ctx.is_main:
        extra = {
            "optim": self.optim.model_dump(mode="json"),
            "trainer": self.job.trainer.model_dump(mode="json"),
            "seed": self.job.seed,
            "world_size": self.ctx.world_size,
            "precision": self.precision,
        }
        _save_finished(self.model, result, extra)
        (self.folder / CHECKPOINT).unlink(missing_ok=True)
    return result


class _StageLogs:
    """A stage's ``log.csv``, ``history.csv`` and TensorBoard events (rank 0 only)."""

    def __init__(self, folder: Path, tensorboard: bool) -> None:
        self.folder = folder
        self.tensorboard = tensorboard
        self.writer: Any = None  # TensorBoard SummaryWriter
        self.log_file: Any = None
        self.log_writer: csv.DictWriter[str] | None = None

    def open(self, step: int) -> None:
        """Open the logs to append after ``step`` (rows written later are dropped)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        log_path = self.folder / LOG
        header = _truncate_log(log_path, step)
        self.log_file = log_path.open("a", newline="")
        if header:
            self.log_writer = csv.DictWriter(
                self.log_file, header, restval="", extrasaction="ignore"
            )
        if self.tensorboard:
            from torch.utils.tensorboard import SummaryWriter  # slow import: only when used

            self.writer = SummaryWriter(str(self.folder / "tb"), purge_step=step + 1)

    def write_step(self, row: dict[str, float], step: int) -> None:
        """One ``log.csv`` row (and its TensorBoard scalars)."""
        if self.log_writer is None:
            self.log_writer = csv.DictWriter(self.log_file, list(row), extrasaction="ignore")
            self.log_writer.writeheader()
        self.log_writer.writerow(row)
        self.log_file.flush()
        if self.writer is not None:
            for key, value in row.items():
                if key not in ("step", "epoch"):
                    self.writer.add_scalar(f"train/{key}", value, step)

    def write_epoch(self, history: list[dict[str, float]], step: int) -> None:
        """``history.csv`` with the epoch just ended (and its TensorBoard scalars)."""
        _write_history(self.folder / HISTORY, history)
        if self.writer is not None:
            for key, value in history[-1].items():
                if key not in ("epoch", "step"):
                    tag = key if key.startswith("eval/") else f"epoch/{key}"
                    self.writer.add_scalar(tag, value, step)

    def close(self) -> None:
        """Close the checkpoint."""
        if self.log_file is not None:
            self.log_file.close()
        if self.writer is not None:
            self.writer.close()


def _truncate_log(path: Path, last_step: int) -> list[str] | None:
    """Drop log rows after ``last_step`` (written after the checkpoint we resume from)."""
    if not path.is_file():
        return None
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except (UnicodeDecodeError, csv.Error) as error:
        kept_as = path.with_name(f"{path.name}.unreadable")
        path.replace(kept_as)
        LOGGER.warning("%s: unreadable (%s); kept as %s, a new log starts", path, error, kept_as)
        return None
    if not rows:
        return None
    header, kept = rows[0], [rows[0]]
    for row in rows[1:]:
        if len(row) != len(header):
            continue  # a line torn by a kill
        try:
            if int(row[0]) <= last_step:
                kept.append(row)
        except ValueError:
            continue

    def write(temporary: Path) -> None:
        with temporary.open("w", newline="") as out:
            csv.writer(out).writerows(kept)

    checkpoint.atomic_write(path, write)
    return header


def _write_history(path: Path, history: list[dict[str, float]]) -> None:
    columns: list[str] = []
    for row in history:
        columns += [k for k in row if k not in columns]

    def write(temporary: Path) -> None:
        with temporary.open("w", newline="") as out:
            writer = csv.DictWriter(out, columns, restval="")
            writer.writeheader()
            writer.writerows(history)

    checkpoint.atomic_write(path, write)
