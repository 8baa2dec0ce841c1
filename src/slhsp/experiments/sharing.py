"""Stages one run of a sweep takes from a sibling run that trained them on the same inputs.

Which stages two runs would train identically is :mod:`slhsp.training.reuse`'s rule (each
method's record says what each stage reads): SLHSP at 10 % seg and 1, 5, 10 or 100 % ann trains
the separator, the segmentation and the skill VAE once (they read no instruction, and the
sparse split draws the seg and ann subsets independently); the pseudo-label and seq2seq2seq
baselines take SLHSP's separator and segmentation at the same seg fraction, and seq2seq2seq
SLHSP's describer at the same ann fraction. ``tests/experiments/test_sharing.py`` checks that
a copied stage equals one trained anew.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from slhsp.config import Config
from slhsp.log import Log
from slhsp.methods import find_method
from slhsp.training.reuse import copy_stages, donor_stages
from slhsp.training.run import METRICS, TOKENIZER


def share_stages(
    config: Config, run_dir: Path, wanted: Sequence[str], runs_dir: Path, log: Log
) -> tuple[str, ...]:
    """Copy into a fresh ``run_dir`` the stages of ``wanted`` that the sibling run under
    ``runs_dir`` with the most of them finished on the same inputs; the stages copied.

    A run that already has a stage, a tokenizer or any metrics of its own is left alone.
    """
    if (run_dir / METRICS).exists() or (run_dir / TOKENIZER).exists():
        return ()
    method = find_method(config.method)
    best: tuple[Path, tuple[str, ...]] | None = None
    siblings = sorted(p for p in runs_dir.glob("*") if p.is_dir() and p != run_dir)
    for sibling in siblings:
        stages = donor_stages(config, wanted, sibling, method)
        if stages and (best is None or len(stages) > len(best[1])):
            best = (sibling, stages)
    if best is None:
        return ()
    donor, stages = best
    copy_stages(donor, run_dir, stages, method)
    log(f"{', '.join(stages)} taken from {donor.name} (same inputs)")
    return stages
