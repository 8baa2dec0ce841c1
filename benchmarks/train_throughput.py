"""Training throughput of every SLHSP stage: timesteps/s of ``fit`` and of bare steps.

For each training stage (separator, skills, prior, describer) the stage's own model, loss,
examples and collation are built exactly as ``slhsp train`` builds them, from the first
``--episodes`` train episodes (all of them segmented and annotated). One epoch of
:func:`slhsp.training.trainer.fit` (the preset's trainer settings, no progress bar) is timed
against bare forward/backward/clip/AdamW steps on the same collated batches
(:func:`slhsp.training.throughput.trainer_overhead`), ``--repeats`` times after a few
untimed warm-up steps; the medians are reported (other work on the machine moves single
runs a lot). The skills stage trains on ground-truth
segments here (no separator needed) and the prior on targets from an untrained skill encoder:
the work per step is the same. Units: real timesteps (separator, skills), instructions
(prior), target tokens (describer).

``--kernels`` times bare steps instead, with torch's dropout and loop AdamW
(``trainer.fast_dropout=false trainer.fused_optimizer=false``) against the trainer's kernels,
alternating, and prints the speed-up. ``--compile`` times bare steps of the stage's loss as
it is against the same under ``torch.compile`` (inductor, dynamic shapes: the batches' lengths
vary), alternating, after one untimed pass over every batch (which compiles each shape; its
time is printed too).

    .venv/bin/python benchmarks/train_throughput.py --config cpu --train data/alfred/train.npz
    .venv/bin/python benchmarks/train_throughput.py --config cpu --train data/alfred/train.npz \
        --kernels --threads 1
    .venv/bin/python benchmarks/train_throughput.py --config cpu --train data/alfred/train.npz \
        --compile --threads 1 --stages skills,describer
    .venv/bin/python benchmarks/train_throughput.py --config babyai --train boss.npz
    .venv/bin/python benchmarks/train_throughput.py --config tiny --synthetic 200
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

import torch

from slhsp.training.examples import SkillExample, ends_of, steps_of
from slhsp.training.run import build_skills
from slhsp.training.stages import (
    StageJob,
    describer_job,
    one_per_trajectory,
    prior_job,
    separator_job,
    skills_job,
)
from slhsp.training.throughput import (
    add_run_arguments,
    bare_step_rate,
    benchmark_run,
    trainer_batches,
    trainer_overhead,
)


def main() -> None:
    """Print one row per stage: fit units/s, bare units/s, ratio (and write --json)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_arguments(parser)
    parser.add_argument("--stages", default="separator,skills,prior,describer")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per stage (median)")
    parser.add_argument("--json", help="also write the figures to this JSON file")
    parser.add_argument(
        "--kernels", action="store_true",
        help="compare bare steps with torch's dropout and loop AdamW against the trainer's kernels",
    )  # fmt: skip
    parser.add_argument(
        "--compile", action="store_true",
        help="compare bare steps as they are against the same under torch.compile",
    )  # fmt: skip
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        run = benchmark_run(args, folder, ["data.seg_percent=100"])
        config = run.config
        for name in args.stages.split(","):
            job = _job(run, name)
            if args.kernels:
                rows.append(_kernel_rates(name, job, config, args.repeats))
                continue
            if args.compile:
                rows.append(_compiled_rates(name, job, config, args.repeats))
                continue
            started = time.perf_counter()
            _warm_up(job, config)
            runs = [_overhead(job, config) for _ in range(args.repeats)]
            fit_rate = statistics.median(r["trainer_units_per_s"] for r in runs)
            bare_rate = statistics.median(r["bare_units_per_s"] for r in runs)
            figures = {
                "stage": name,
                "examples": len(job.dataset),
                "trainer_units_per_s": fit_rate,
                "bare_units_per_s": bare_rate,
                "ratio": fit_rate / bare_rate,
                "ratios": [r["ratio"] for r in runs],
                "wall_s": time.perf_counter() - started,
            }
            rows.append(figures)
            print(
                f"{name:>10}: fit {figures['trainer_units_per_s']:9.1f} units/s, bare "
                f"{figures['bare_units_per_s']:9.1f} units/s, ratio {figures['ratio']:.3f} "
                f"(runs {', '.join(f'{r:.2f}' for r in figures['ratios'])}; "
                f"{len(job.dataset)} examples, {torch.get_num_threads()} threads)",
                flush=True,
            )
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(rows, handle, indent=2)


def _overhead(job: StageJob, config) -> dict[str, float]:  # type: ignore[no-untyped-def]
    return trainer_overhead(
        job.model, job.loss_fn, job.dataset, job.collate, job.optim, config.trainer,
        config.seed, lengths=job.lengths, count_units=job.units,
    )  # fmt: skip


TORCH_KERNELS = {"fast_dropout": False, "fused_optimizer": False}


def _kernel_rates(name: str, job: StageJob, config, repeats: int) -> dict:  # type: ignore[no-untyped-def]
    """Bare units/s with torch's kernels and with the trainer's, alternating, medians; the ratio."""
    batches = trainer_batches(job.dataset, job.collate, job.optim.batch_size, 0, 0, job.lengths)
    torch_kernels = config.trainer.model_copy(update=TORCH_KERNELS)
    sides = {"torch": (job.loss_fn, torch_kernels), "trainer": (job.loss_fn, config.trainer)}
    _warm_up(job, config)
    rates, (torch_rate, trainer_rate) = _alternate(job, batches, sides, repeats)
    _report(name, ("torch kernels", "trainer's"), (torch_rate, trainer_rate), len(batches), "")
    return {"stage": name, "torch_units_per_s": torch_rate, "trainer_units_per_s": trainer_rate,
            "speedup": trainer_rate / torch_rate, "rates": rates}  # fmt: skip


def _compiled_rates(name: str, job: StageJob, config, repeats: int) -> dict:  # type: ignore[no-untyped-def]
    """Bare units/s of the loss as it is and under torch.compile, alternating, medians; the
    ratio and the compiling pass's time."""
    batches = trainer_batches(job.dataset, job.collate, job.optim.batch_size, 0, 0, job.lengths)
    compiled = torch.compile(job.loss_fn, dynamic=True)
    sides = {"eager": (job.loss_fn, config.trainer), "compiled": (compiled, config.trainer)}
    _warm_up(job, config)
    started = time.perf_counter()
    bare_step_rate(job.model, compiled, batches, job.optim, config.trainer)  # every shape
    compiling = time.perf_counter() - started
    rates, (eager_rate, compiled_rate) = _alternate(job, batches, sides, repeats)
    detail = f"compiling pass {compiling:.1f} s, "
    _report(name, ("eager", "torch.compile"), (eager_rate, compiled_rate), len(batches), detail)
    return {
        "stage": name, "eager_units_per_s": eager_rate, "compiled_units_per_s": compiled_rate,
        "speedup": compiled_rate / eager_rate, "compiling_s": compiling, "rates": rates,
    }  # fmt: skip


def _alternate(job: StageJob, batches: list, sides: dict, repeats: int) -> tuple[dict, list]:  # type: ignore[type-arg]
    """Bare units/s of each side's (loss, trainer settings), the sides alternating ``repeats``
    times; every rate per side, and each side's median."""
    rates: dict[str, list[float]] = {kind: [] for kind in sides}
    for _ in range(repeats):
        for kind, (loss, trainer) in sides.items():
            rates[kind].append(bare_step_rate(job.model, loss, batches, job.optim, trainer))
    return rates, [statistics.median(rates[kind]) for kind in sides]


def _report(name: str, labels: tuple[str, str], rates: tuple[float, float], batches: int,
            detail: str) -> None:  # fmt: skip
    """One line: both sides' units/s and the second's ratio to the first."""
    (first, second), (a, b) = labels, rates
    print(
        f"{name:>10}: {first} {a:9.1f} units/s, {second} {b:9.1f} units/s, x{b / a:.3f} "
        f"({detail}{batches} batches, {torch.get_num_threads()} threads)",
        flush=True,
    )


def _warm_up(job: StageJob, config) -> None:  # type: ignore[no-untyped-def]
    """A few untimed steps, so one-off start-up costs fall on neither side of the ratio."""
    batches = trainer_batches(job.dataset, job.collate, job.optim.batch_size, 0, 0, job.lengths)
    bare_step_rate(job.model, job.loss_fn, batches[:4], job.optim, config.trainer)


def _job(run, name: str) -> StageJob:  # type: ignore[no-untyped-def]
    if name == "separator":
        return separator_job(run)
    if name == "skills":
        episodes = one_per_trajectory(run.train)
        return skills_job(run, [SkillExample(**steps_of(e), ends=ends_of(e)) for e in episodes])
    if name == "prior":
        skills = build_skills(run.config, run.spaces, run.vocab_size).eval()
        return prior_job(run, skills)
    if name == "describer":
        return describer_job(run)
    raise SystemExit(f"unknown stage {name!r}")


if __name__ == "__main__":
    main()
