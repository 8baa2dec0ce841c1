"""What the rest of the package needs to know about a method: one ``Method`` record.

Each method's package defines its record (SLHSP's in :mod:`slhsp.agent.method`, the baselines'
in :mod:`slhsp.baselines.methods`); :func:`find_method` finds it by name, the built-in ones and
any a plugin declares under the ``slhsp.methods`` entry-point group (:mod:`slhsp.registry`).
``slhsp train`` trains a record's stages, ``slhsp evaluate`` loads its policy and its offline
predictor, the experiments read which stages each evaluation part needs and its display name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slhsp.config import Config, read_run_config
from slhsp.log import Log
from slhsp.log import info as log_info
from slhsp.registry import find_method as _find

PARTS = ("offline", "tasks", "subtasks", "tsne")
"""The evaluation parts (see :mod:`slhsp.experiments.registry`)."""
INSTRUCTION_SOURCES = ("plan", "human", "describer")
"""What conditions each ground-truth subtask under teacher forcing (offline ``v_exact``)."""
ANNOTATION_READS = ("data.ann_percent", "data.step_texts")
"""The settings a stage trained on the annotations reads: which episodes keep them, and in
which words their steps are planned."""
RENAVIGATED_READS = "data.renavigated"
"""The setting a stage that learns from the renavigated trajectories reads (the low level's
stages from the segmentation on)."""


@dataclass(frozen=True)
class Method:
    """A method: its stages, how to train them, its policy and what each evaluation needs."""

    name: str
    display_name: str  # how tables name it
    stages: tuple[str, ...]  # in the order they run; `slhsp train --stage` takes these
    train: Callable[[Config, Path, tuple[str, ...], Log], dict[str, Any]]
    """``(config, run folder, stages, log)``: train those stages; returns ``metrics.json``."""
    load_policy: Callable[[Path, str, Any, bool], Any]
    """``(run folder, device, agent config or None, with_planner)``: its ``Policy``."""
    offline_predictor: Callable[[Path, Sequence[str]], Any]
    """``(run folder, instruction sources)``: a teacher-forced predictor that loads only the
    networks those sources need."""
    training_stages: Mapping[str, tuple[str, ...]]
    """part -> the stages trained before it can be evaluated (a part absent: not offered)."""
    inference_stages: Mapping[str, tuple[str, ...]]
    """part -> the networks whose weights its results depend on."""
    sources: tuple[str, ...] = INSTRUCTION_SOURCES
    """The offline instruction sources it accepts."""
    output_files: Mapping[str, str] = field(default_factory=dict)
    """Stages without weights -> the file each writes in the run folder."""
    stage_files: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    """Stage -> the files or folders it writes in the run folder beside its own folder."""
    reads: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    """Stage -> the config sections (or dotted keys) its results depend on besides the data,
    seed and tokenizer, upstream stages' included (empty: ``slhsp train --reuse-from`` is not
    offered)."""

    def __post_init__(self) -> None:
        for table in (self.training_stages, self.inference_stages):
            unknown = set(table) - set(PARTS)
            if unknown:
                raise ValueError(f"method {self.name!r}: unknown part(s) {sorted(unknown)}")
            for part, stages in table.items():
                if set(stages) - set(self.stages):
                    raise ValueError(f"method {self.name!r}: part {part} names unknown stages")
        if self.reads and set(self.reads) != set(self.stages):
            raise ValueError(f"method {self.name!r}: `reads` must name every stage")

    def check_stages(self, stages: Sequence[str]) -> tuple[str, ...]:
        """``stages`` in pipeline order, or a ValueError naming the unknown ones."""
        unknown = [s for s in stages if s not in self.stages]
        if unknown:
            raise ValueError(
                f"{self.name} has no stage(s) {', '.join(unknown)}; its stages: "
                f"{', '.join(self.stages)}"
            )
        return tuple(s for s in self.stages if s in stages)


def find_method(name: str) -> Method:
    """The record of the method ``name`` (ValueError naming the known ones)."""
    method = _find(name)
    if not isinstance(method, Method):
        raise TypeError(f"method {name!r} is registered as a {type(method).__name__}, not a Method")
    return method


def method_stages(name: str) -> tuple[str, ...]:
    """The stages of ``name`` in the order they run."""
    return find_method(name).stages


def train_method(
    config: Config,
    run_dir: str | Path,
    stages: Sequence[str] | None = None,
    log: Log | None = None,
) -> dict[str, Any]:
    """Train ``config.method`` (all stages, or ``stages``) into ``run_dir``; its metrics.json."""
    method = find_method(config.method)
    wanted = method.stages if stages is None else method.check_stages(stages)
    return method.train(config, Path(run_dir), wanted, log or log_info)


def run_method(run_dir: str | Path) -> Method:
    """The method a run folder was trained with."""
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: not a run folder (no config.yaml)")
    return find_method(read_run_config(path).method)


def load_policy(
    run_dir: str | Path,
    device: str = "cpu",
    config: Any = None,
    with_planner: bool = True,
) -> Any:
    """The ``Policy`` of a trained run, whatever its method (``with_planner=False``: low level
    only); ``config``: agent settings (``AgentConfig``) in place of the run's."""
    return run_method(run_dir).load_policy(Path(run_dir), device, config, with_planner)
