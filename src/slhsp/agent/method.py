"""SLHSP's ``Method`` record: its five stages, its agent and its offline predictor."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from slhsp.agent.instructions import SKILL_SOURCES
from slhsp.config import Config
from slhsp.methods import (
    ANNOTATION_READS,
    INSTRUCTION_SOURCES,
    RENAVIGATED_READS,
    Log,
    Method,
)

STAGES = ("separator", "segment", "skills", "prior", "describer")
LOW_LEVEL = ("separator", "segment", "skills", "prior")
LOW_LEVEL_READS = ("model", "separator", "skills", "prior")
"""Config sections read along the low level: each stage reads those of the stages before it."""


def _train(config: Config, run_dir: Path, stages: tuple[str, ...], log: Log) -> dict[str, Any]:
    from slhsp.training.stages import run_stages

    return run_stages(config, run_dir, stages, log=log)


def _load_policy(run_dir: Path, device: str, config: Any, with_planner: bool) -> Any:
    from slhsp.agent.hierarchical import HierarchicalAgent

    return HierarchicalAgent.load(run_dir, device, config, with_describer=with_planner)


def _offline_predictor(run_dir: Path, sources: Sequence[str]) -> Any:
    from slhsp.agent.teacher_forcing import slhsp_run_predictor

    return slhsp_run_predictor(run_dir, with_describer="describer" in sources)


SLHSP = Method(
    name="slhsp",
    display_name="SLHSP",
    stages=STAGES,
    train=_train,
    load_policy=_load_policy,
    offline_predictor=_offline_predictor,
    training_stages={
        "offline": LOW_LEVEL,
        "tsne": LOW_LEVEL,
        "subtasks": LOW_LEVEL,
        "tasks": STAGES,
    },
    inference_stages={
        "offline": ("skills", "prior"),
        "tsne": ("skills", "prior"),
        "subtasks": ("separator", "skills", "prior"),
        "tasks": ("separator", "skills", "prior", "describer"),
    },
    sources=INSTRUCTION_SOURCES + SKILL_SOURCES,
    output_files={"segment": "segments.json"},
    stage_files={"separator": ("boundary.json",), "describer": ("describer_spec",)},
    reads={
        "separator": LOW_LEVEL_READS[:2],
        "segment": (*LOW_LEVEL_READS[:2], RENAVIGATED_READS),
        "skills": (*LOW_LEVEL_READS[:3], RENAVIGATED_READS),
        "prior": (*LOW_LEVEL_READS, RENAVIGATED_READS, *ANNOTATION_READS),
        "describer": ("describer", *ANNOTATION_READS),
    },
)
