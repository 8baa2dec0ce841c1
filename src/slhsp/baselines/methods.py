"""The baselines' ``Method`` records (paper 4.2): seq2seq, seq2seq2seq and pseudo-label."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from slhsp.config import Config
from slhsp.methods import ANNOTATION_READS, RENAVIGATED_READS, Log, Method

POLICY, LABELER, LABELS = "policy", "labeler", "labels"
STAGES: dict[str, tuple[str, ...]] = {
    "seq2seq": (POLICY,),
    "seq2seq2seq": ("separator", POLICY, "describer"),
    "pseudo_label": ("separator", "segment", LABELER, LABELS, POLICY, "describer"),
}


def _train(config: Config, run_dir: Path, stages: tuple[str, ...], log: Log) -> dict[str, Any]:
    from slhsp.baselines.stages import train_baseline

    return train_baseline(config, run_dir, stages, log=log)


def _loader(method: str) -> Any:
    def load(run_dir: Path, device: str, config: Any, with_planner: bool) -> Any:
        from slhsp.baselines.agent import load_baseline

        return load_baseline(run_dir, method, device, config, with_planner=with_planner)

    return load


def _offline_predictor(run_dir: Path, sources: Sequence[str]) -> Any:
    from slhsp.baselines.agent import policy_predictor

    return policy_predictor(run_dir, sources)


def _record(
    name: str, display_name: str, offline: tuple[str, ...], low_level: tuple[str, ...]
) -> Method:
    """A baseline whose offline part needs ``offline`` trained, its subtasks ``low_level``
    and its tasks every stage."""
    stages = STAGES[name]
    reads = (POLICY,) if name == "seq2seq" else ("separator", POLICY)
    return Method(
        name=name,
        display_name=display_name,
        stages=stages,
        train=_train,
        load_policy=_loader(name),
        offline_predictor=_offline_predictor,
        training_stages={
            "offline": offline,
            "subtasks": low_level,
            "tasks": stages,
        },
        inference_stages={
            "offline": (POLICY,),
            "subtasks": reads,
            "tasks": reads + (("describer",) if "describer" in stages else ()),
        },
        output_files={"segment": "segments.json", LABELS: "pseudo_labels.json"}
        if name == "pseudo_label"
        else {},
        stage_files={"separator": ("boundary.json",), "describer": ("describer_spec",)},
        reads=_stage_reads(stages),
    )


def _stage_reads(stages: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    """What each stage reads: SLHSP's separator, segmentation and (without pseudo labels)
    describer are trained by the same code on the same inputs; every other stage reads the
    method, the ann fraction, the model section, the renavigated trajectories and the sections
    of itself and every stage before it."""
    sections = ("separator", LABELER, POLICY, "describer")
    reads: dict[str, tuple[str, ...]] = {}
    for i, stage in enumerate(stages):
        if stage == "separator":
            reads[stage] = ("model", "separator")
        elif stage == "segment":
            reads[stage] = ("model", "separator", RENAVIGATED_READS)
        elif stage == "describer" and LABELER not in stages:
            reads[stage] = ("describer", *ANNOTATION_READS)
        else:
            own = (s for s in stages[: i + 1] if s in sections)
            reads[stage] = ("method", *ANNOTATION_READS, "model", RENAVIGATED_READS, *own)
    return reads


_LABELLED = ("separator", "segment", LABELER, LABELS, POLICY)
SEQ2SEQ = _record("seq2seq", "seq2seq", (POLICY,), (POLICY,))
SEQ2SEQ2SEQ = _record("seq2seq2seq", "seq2seq2seq", (POLICY,), ("separator", POLICY))
PSEUDO_LABEL = _record("pseudo_label", "pseudo-label", _LABELLED, _LABELLED)
