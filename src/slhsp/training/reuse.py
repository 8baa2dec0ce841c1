"""Finished stages one run can take from another: those trained on the same inputs.

A stage's results depend on the shared settings (:data:`SHARED`: seed, data, seg fraction,
tokenizer size) and on what its method's record names for it (``Method.reads``: config
sections or dotted keys, upstream stages' included, and ``"method"`` where the training differs
by method). SLHSP's separator, segmentation and skill VAE never read an instruction, so they do
not depend on the ann fraction; its prior reads the model, separator, skills and prior sections
(it is trained through the skill encoder), the ann fraction and the step texts
(``data.step_texts``); its describer only its own section, the ann fraction and the step
texts. :func:`stage_key` is that dependency as text: two runs with equal
keys train a stage identically, whatever their method (the baselines' separator and
segmentation are SLHSP's).

:func:`reuse_stages` (``slhsp train --reuse-from RUN``) copies every finished stage of one run
whose key agrees; :mod:`slhsp.experiments.sharing` picks the donor among a sweep's runs. What
is copied is exactly what training the stage writes (its folder or output file and
``Method.stage_files``), and ``metrics.json`` gets the donor's entry for it last (with
``copied_from``), so an interrupted copy is never taken for a finished stage. Evaluation
results are never copied.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from slhsp.config import Config, read_run_config
from slhsp.log import Log
from slhsp.log import info as log_info
from slhsp.methods import Method, find_method
from slhsp.training.run import CONFIG, METRICS, TOKENIZER, RunError, read_json, update_metrics
from slhsp.training.stages import flat_settings, setting_changes

SHARED = (
    "seed",
    "data.env",
    "data.train",
    "data.seg_percent",
    "data.split_seed",
    "data.max_episodes",
    "model.vocab_size",
)
"""Settings every stage depends on (the split's seg subset and the tokenizer)."""
RUN_FILES = (TOKENIZER,)
"""Run files every stage is built on, copied with the stages (the split and the spaces are
written anew from the configuration)."""


def stage_key(config: Config, stage: str, method: Method | None = None) -> str:
    """What ``stage`` depends on in ``config``, as text (equal keys: identical training)."""
    method = method or find_method(config.method)
    reads = method.reads.get(stage)
    if reads is None:
        raise RunError(f"method {method.name!r} does not declare what its stage {stage!r} reads")
    flat = flat_settings(config)
    wanted = (*SHARED, *(r for r in reads if r != "method"))
    record = {key: value for key, value in flat.items() if any(_under(key, p) for p in wanted)}
    if "method" in reads:
        record["method"] = config.method
    return json.dumps({"stage": stage, **record}, sort_keys=True)


def finished_stages(folder: Path, method: Method) -> dict[str, dict[str, Any]]:
    """The stages ``folder`` finished (with their files), each with its ``metrics.json`` entry."""
    metrics = _metrics(folder)
    return {
        stage: metrics[stage]
        for stage in method.stages
        if stage in metrics and all((folder / name).exists() for name in stage_files(method, stage))
    }


def stage_files(method: Method, stage: str) -> tuple[str, ...]:
    """What training ``stage`` writes into the run folder (besides its metrics entry)."""
    own = method.output_files.get(stage, stage)
    return (own, *method.stage_files.get(stage, ()))


def donor_stages(
    config: Config, wanted: Sequence[str], donor: Path, method: Method | None = None
) -> tuple[str, ...]:
    """The stages of ``wanted`` that the run ``donor`` finished on the inputs ``config`` gives
    them (pipeline order; nothing when ``donor`` is no readable run)."""
    method = method or find_method(config.method)
    try:
        donor_config = read_run_config(donor / CONFIG)
        donor_method = find_method(donor_config.method)
    except (OSError, ValueError):
        return ()
    done = finished_stages(donor, donor_method)
    return tuple(
        stage
        for stage in method.stages
        if stage in wanted
        and stage in done
        and stage in donor_method.reads
        and stage in method.reads  # a method that declares nothing takes nothing
        and stage_key(donor_config, stage, donor_method) == stage_key(config, stage, method)
    )


def copy_stages(donor: Path, folder: Path, stages: Sequence[str], method: Method) -> None:
    """Copy ``stages`` (finished in ``donor``) and the run files into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in RUN_FILES:
        if (donor / name).is_file() and not (folder / name).exists():
            copy_path(donor / name, folder / name)
    metrics = _metrics(donor)
    for stage in stages:
        for name in stage_files(method, stage):
            if (donor / name).exists():
                copy_path(donor / name, folder / name)
        update_metrics(folder, stage, {**metrics[stage], "copied_from": str(donor)})


def reuse_stages(
    source: str | Path,
    folder: str | Path,
    config: Config,
    method: Method | None = None,
    log: Log = log_info,
) -> list[str]:
    """Copy into ``folder`` each finished stage of the run ``source`` that ``config`` would
    train identically and ``folder`` has not finished; returns the stages copied. A RunError
    when ``source`` is no run folder, is ``folder`` itself, or differs in :data:`SHARED`."""
    source, folder = Path(source), Path(folder)
    method = method or find_method(config.method)
    if not (source / CONFIG).is_file():
        raise RunError(f"{source}: not a run folder (no {CONFIG}) to reuse stages from")
    if folder.exists() and source.resolve() == folder.resolve():
        raise RunError(f"{source}: a run cannot reuse its own stages")
    stored = read_run_config(source / CONFIG)
    stored_settings, wanted_settings = flat_settings(stored), flat_settings(config)
    shared = _differences(stored_settings, wanted_settings, SHARED)
    if shared:
        raise RunError(
            f"{source}: its run differs in settings every stage depends on ({'; '.join(shared)})"
            "; nothing can be reused"
        )
    have = finished_stages(folder, method) if folder.is_dir() else {}
    wanted = [s for s in method.stages if s not in have]
    taken = donor_stages(config, wanted, source, method)
    in_source = finished_stages(source, find_method(stored.method))
    for stage in wanted:
        if stage not in taken and stage in in_source:
            reads = [r for r in method.reads.get(stage, ()) if r != "method"]
            differs = _differences(stored_settings, wanted_settings, reads) or ["method"]
            log(f"{stage}: trained again ({'; '.join(differs)})")
    if taken:
        copy_stages(source, folder, taken, method)
        log(f"reused from {source}: {', '.join(taken)}")
    return list(taken)


def copy_path(source: Path, target: Path) -> None:
    """Copy a file or folder under a temporary name, then rename it into place."""
    partial = target.with_name(f".{target.name}.partial")
    if partial.is_dir():
        shutil.rmtree(partial)
    if source.is_dir():
        shutil.copytree(source, partial)
    else:
        shutil.copy2(source, partial)
    if target.is_dir():
        shutil.rmtree(target)
    partial.replace(target)


def _differences(
    stored: dict[str, Any], wanted: dict[str, Any], prefixes: Sequence[str]
) -> list[str]:
    """``key: old -> new`` for every setting under ``prefixes`` that differs."""
    return setting_changes(stored, wanted, lambda key: any(_under(key, p) for p in prefixes))


def _under(key: str, prefix: str) -> bool:
    return key == prefix or key.startswith(f"{prefix}.")


def _metrics(folder: Path) -> dict[str, Any]:
    path = folder / METRICS
    try:
        value = read_json(path) if path.is_file() else {}
    except (OSError, ValueError):
        return {}
    return value if isinstance(value, dict) else {}
