"""Start a run folder from the finished stages of another: an ablation that changes one stage's
settings trains only that stage and the stages built on it.

A stage's results depend on the shared settings (:data:`SHARED`: seed, method, data, tokenizer
size) and on the config sections its method's record names for it (``Method.reads``, upstream
stages' sections included: SLHSP's prior reads the model, separator, skills and prior sections,
because it is trained on the separator's segments through the skill encoder; its describer reads
only its own). :func:`reuse_stages` copies every finished stage of the source whose settings
agree with the new configuration: its folder, the files it writes beside it
(``Method.stage_files``) and its entry in ``metrics.json``. Evaluation results are not copied.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from slhsp.config import Config, read_run_config
from slhsp.log import info as log_info
from slhsp.methods import Method
from slhsp.training import checkpoint
from slhsp.training.run import CONFIG, METRICS, SPACES, SPLIT, TOKENIZER, RunError, stage_finished
from slhsp.training.stages import with_absolute_paths

SHARED = (
    "seed",
    "method",
    "data.env",
    "data.train",
    "data.seg_percent",
    "data.ann_percent",
    "data.split_seed",
    "data.max_episodes",
    "model.vocab_size",
)
"""Settings every stage depends on (they fix the split and the tokenizer)."""
RUN_FILES = (SPLIT, TOKENIZER, SPACES)


def reuse_stages(
    source: str | Path,
    folder: str | Path,
    config: Config,
    method: Method,
    log: Callable[[str], None] = log_info,
) -> list[str]:
    """Copy into ``folder`` each finished stage of ``source`` whose settings agree with
    ``config``; returns the stages copied. A RunError when the shared settings differ, the
    source is no finished run of ``method`` or the method does not declare what its stages read.
    """
    source, folder = Path(source), Path(folder)
    if not method.reads:
        raise RunError(f"method {method.name!r} does not declare what its stages read")
    if not (source / CONFIG).is_file():
        raise RunError(f"{source}: not a run folder (no {CONFIG}) to reuse stages from")
    if source.resolve() == folder.resolve():
        raise RunError(f"{source}: a run cannot reuse its own stages")
    stored = _flat(read_run_config(source / CONFIG))
    wanted = _flat(config)
    shared = _differences(stored, wanted, SHARED)
    if shared:
        raise RunError(
            f"{source}: its run differs in settings every stage depends on ({'; '.join(shared)})"
            "; nothing can be reused"
        )
    folder.mkdir(parents=True, exist_ok=True)
    for name in RUN_FILES:
        if (source / name).is_file() and not (folder / name).exists():
            _copy(source / name, folder / name)
    metrics = _metrics(folder)
    source_metrics = _metrics(source)
    reused = []
    for stage in method.stages:
        output = method.output_files.get(stage)
        if stage in metrics or not stage_finished(source, stage, output):
            continue
        differs = _differences(stored, wanted, method.reads[stage])
        if differs:
            log(f"{stage}: trained again ({'; '.join(differs)})")
            continue
        for name in (output or stage, *method.stage_files.get(stage, ())):
            if (source / name).exists():
                _copy(source / name, folder / name)
        metrics[stage] = source_metrics[stage]
        checkpoint.write_json(folder / METRICS, metrics)
        reused.append(stage)
    if reused:
        log(f"reused from {source}: {', '.join(reused)}")
    return reused


def _flat(config: Config) -> dict[str, Any]:
    flat: dict[str, Any] = {}

    def walk(values: dict[str, Any], prefix: str) -> None:
        for key, value in values.items():
            if isinstance(value, dict) and key != "valid":
                walk(value, f"{prefix}{key}.")
            else:
                flat[f"{prefix}{key}"] = value

    walk(with_absolute_paths(config).model_dump(mode="json"), "")
    return flat


def _differences(
    stored: dict[str, Any], wanted: dict[str, Any], prefixes: tuple[str, ...]
) -> list[str]:
    """``key: old -> new`` for every setting under ``prefixes`` that differs."""
    keys = [k for k in wanted.keys() | stored.keys() if any(_under(k, p) for p in prefixes)]
    return [
        f"{key}: {stored.get(key)!r} -> {wanted.get(key)!r}"
        for key in sorted(keys)
        if stored.get(key) != wanted.get(key)
    ]


def _under(key: str, prefix: str) -> bool:
    return key == prefix or key.startswith(f"{prefix}.")


def _metrics(folder: Path) -> dict[str, Any]:
    path = folder / METRICS
    return dict(checkpoint.read_json(path)) if path.is_file() else {}


def _copy(source: Path, target: Path) -> None:
    """Copy a file or folder to ``target`` through a temporary name (nothing half-copied)."""
    partial = target.with_name(f".{target.name}.partial")
    if partial.is_dir():
        shutil.rmtree(partial)
    if source.is_dir():
        shutil.copytree(source, partial)
    else:
        shutil.copy2(source, partial)
    if target.is_dir():
        shutil.rmtree(target)
    os.replace(partial, target)
