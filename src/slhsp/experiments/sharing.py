"""Stages one run of a sweep can take from another that trained them on the same inputs.

The separator, the segmentation and the skill VAE never read an instruction: they depend on
the seed, the data and the seg subset, not on the ann fraction (the sparse split draws the two
subsets independently, and the tokenizer is trained on all train text). So SLHSP at 10 % seg
and 1, 5, 10 or 100 % ann trains them once, and the pseudo-label and seq2seq2seq baselines
reuse SLHSP's separator (and segmentation) at the same seg fraction. A stage is taken only
when the configuration sections it reads are equal in both runs
(:data:`STAGE_SECTIONS`); what is copied is exactly what training it would have written
(:data:`STAGE_FILES`), and ``metrics.json`` gets the donor's entry for it last, so an
interrupted copy is never taken for a finished stage. ``tests/experiments/test_sharing.py``
checks that a copied stage equals one trained anew.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from slhsp.config import Config, read_run_config
from slhsp.training.run import CONFIG, METRICS, TOKENIZER, read_json, update_metrics

Log = Callable[[str], None]
SHAREABLE = ("separator", "segment", "skills")
"""The stages that read no instruction, in pipeline order."""
_SEPARATOR_SECTIONS = ("seed", "data", "model", "separator", "trainer")
STAGE_SECTIONS: dict[str, tuple[str, ...]] = {
    "separator": _SEPARATOR_SECTIONS,
    "segment": _SEPARATOR_SECTIONS,
    "skills": (*_SEPARATOR_SECTIONS, "skills"),
}
"""The configuration sections each shareable stage reads (``data`` without ``ann_percent``)."""
STAGE_FILES: dict[str, tuple[str, ...]] = {
    "separator": ("separator", "boundary.json"),
    "segment": ("segments.json",),
    "skills": ("skills",),
}
"""What each shareable stage writes into the run folder (besides its metrics entry)."""


def stage_key(config: Config, stage: str) -> str:
    """What ``stage`` depends on in ``config``, as text (equal keys: identical training)."""
    record: dict[str, Any] = config.model_dump(mode="json")
    record["data"].pop("ann_percent", None)
    record["trainer"].pop("progress", None)
    return json.dumps({name: record[name] for name in STAGE_SECTIONS[stage]}, sort_keys=True)


def _finished(run_dir: Path, stage: str, metrics: dict[str, Any]) -> bool:
    return stage in metrics and all((run_dir / name).exists() for name in STAGE_FILES[stage])


def _metrics(run_dir: Path) -> dict[str, Any]:
    path = run_dir / METRICS
    try:
        value = read_json(path) if path.is_file() else {}
    except (OSError, ValueError):
        return {}
    return value if isinstance(value, dict) else {}


def donor_stages(config: Config, wanted: Sequence[str], donor_dir: Path) -> tuple[str, ...]:
    """The leading shareable stages of ``wanted`` that ``donor_dir`` finished on equal inputs."""
    try:
        donor = read_run_config(donor_dir / CONFIG)
    except (OSError, ValueError):
        return ()
    metrics = _metrics(donor_dir)
    taken: list[str] = []
    for stage in SHAREABLE:
        if stage not in wanted:
            continue
        if stage_key(donor, stage) != stage_key(config, stage):
            break
        if not _finished(donor_dir, stage, metrics):
            break
        taken.append(stage)
    return tuple(taken)


def share_stages(
    config: Config, run_dir: Path, wanted: Sequence[str], runs_dir: Path, log: Log
) -> tuple[str, ...]:
    """Copy into a fresh ``run_dir`` the shareable stages of ``wanted`` from the sibling run
    under ``runs_dir`` that finished most of them; the stages copied.

    A run that already has a stage, a tokenizer or any metrics of its own is left alone.
    """
    if (run_dir / METRICS).exists() or (run_dir / TOKENIZER).exists():
        return ()
    best: tuple[Path, tuple[str, ...]] | None = None
    siblings = sorted(p for p in runs_dir.glob("*") if p.is_dir() and p != run_dir)
    for sibling in siblings:
        stages = donor_stages(config, wanted, sibling)
        if stages and (best is None or len(stages) > len(best[1])):
            best = (sibling, stages)
    if best is None:
        return ()
    donor, stages = best
    run_dir.mkdir(parents=True, exist_ok=True)
    _copy(donor / TOKENIZER, run_dir / TOKENIZER)
    metrics = _metrics(donor)
    for stage in stages:
        for name in STAGE_FILES[stage]:
            _copy(donor / name, run_dir / name)
        update_metrics(run_dir, stage, {**metrics[stage], "copied_from": str(donor)})
    log(f"{', '.join(stages)} taken from {donor.name} (same inputs)")
    return stages


def _copy(source: Path, target: Path) -> None:
    """Copy a file or folder under a temporary name, then rename it into place."""
    partial = target.with_name(f".{target.name}.partial")
    if partial.is_dir():
        shutil.rmtree(partial)
    if source.is_dir():
        shutil.copytree(source, partial)
    else:
        shutil.copy2(source, partial)
    partial.rename(target)
