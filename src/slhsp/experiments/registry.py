"""The run registry: which trained runs and which evaluations each experiment needs.

A run is one method trained with one annotation setting and one seed (:class:`RunSpec`); its
folder name ``<method>-seg<S>-ann<A>-s<seed>`` (``-<variant>`` added for a run of one of
:data:`VARIANTS`) is the same in every experiment, so table2,
table3 and fig4 share the runs they have in common. An evaluation (:class:`EvalSpec`) is one
part of one run on one split:

- ``offline``: teacher-forced ``v_exact`` with plan-text instructions (Eq. 12);
- ``tasks``: online ``v_task`` and PLW of the full agent (``nav``: the "+nav" variant);
- ``subtasks``: online ``v_subtask`` of the low-level policy after each expert prefix;
- ``tsne``: skill-prior and skill-posterior samples (Figure 5), computed when plotting.

Each part needs some training stages (:func:`training_stages`: what must be trained first)
and reads some networks (:func:`inference_stages`: the weights its results depend on). A run
is trained only up to what its evaluations need; offline ``v_exact`` with plan texts needs no
describer (SLHSP up to ``prior``, seq2seq2seq only its ``policy``, pseudo-label up to
``policy``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from slhsp.methods import PARTS, find_method, method_stages
from slhsp.registry import find_env, method_names


def display_name(method: str) -> str:
    """How tables name a method (its record's display name)."""
    return find_method(method).display_name


def percent_text(value: float) -> str:
    """``10.0`` -> ``"10"``, ``0.5`` -> ``"0.5"`` (as run names and tables write percentages)."""
    return f"{value:g}"


VARIANTS: dict[str, tuple[tuple[str, ...], str]] = {
    "retrieval": (
        ("describer.kind=retrieval", "describer.delexicalize=true"),
        "retrieval describer",
    ),
}
"""Named changes of the preset a run can carry: variant -> (its ``key=value`` overrides, how a
table row names it). The run folder's name ends with ``-<variant>``; its stages that read none
of the changed settings are shared with the run without it (:mod:`slhsp.experiments.sharing`)."""


@dataclass(frozen=True, order=True)
class RunSpec:
    """One method trained with seg % / ann % of the train trajectories and one seed, from the
    preset or from one of its :data:`VARIANTS`."""

    method: str
    seg: float
    ann: float
    seed: int = 0
    variant: str = ""

    def __post_init__(self) -> None:
        names = method_names()
        if self.method not in names:
            raise ValueError(f"unknown method {self.method!r}; methods: {', '.join(names)}")
        if self.variant and self.variant not in VARIANTS:
            raise ValueError(f"unknown variant {self.variant!r}; variants: {', '.join(VARIANTS)}")
        for name, value in (("seg", self.seg), ("ann", self.ann)):
            if not 0 < value <= 100:
                raise ValueError(f"{name} must be a percentage in (0, 100], got {value}")

    @property
    def name(self) -> str:
        """The run folder's name, shared by every experiment."""
        name = f"{self.method}-seg{percent_text(self.seg)}-ann{percent_text(self.ann)}-s{self.seed}"
        return f"{name}-{self.variant}" if self.variant else name

    @property
    def setting(self) -> tuple[str, float, float, str]:
        """(method, seg, ann, variant): what the seeds of one table row share."""
        return (self.method, self.seg, self.ann, self.variant)

    def overrides(self) -> list[str]:
        """The ``key=value`` overrides that make this run from a preset."""
        return [
            f"method={self.method}",
            f"seed={self.seed}",
            f"data.seg_percent={self.seg:g}",
            f"data.ann_percent={self.ann:g}",
            *(VARIANTS[self.variant][0] if self.variant else ()),
        ]


def setting_label(method: str, seg: float, ann: float, nav: str = "", variant: str = "") -> str:
    """A table row's name: "SLHSP (10 %)", "SLHSP + nav pose (10 %)", "SLHSP (10 % seg + 1 %
    ann)", "SLHSP (10 %), retrieval describer"."""
    name = display_name(method) + (f" + nav {nav}" if nav else "")
    if seg == ann:
        label = f"{name} ({percent_text(ann)} %)"
    else:
        label = f"{name} ({percent_text(seg)} % seg + {percent_text(ann)} % ann)"
    return f"{label}, {VARIANTS[variant][1]}" if variant else label


@dataclass(frozen=True, order=True)
class EvalSpec:
    """One part of one run evaluated on one split."""

    run: RunSpec
    split: str
    part: str
    nav: str = ""  # the "+nav" navigator (pose, scene), "" for none
    oracles: tuple[str, ...] = ()  # parts replaced by ground truth (supervision.ORACLES)

    def __post_init__(self) -> None:
        if self.part not in PARTS:
            raise ValueError(f"unknown evaluation part {self.part!r}; parts: {', '.join(PARTS)}")
        if (self.nav or self.oracles) and self.part != "tasks":
            raise ValueError("+nav and oracles apply to the online task evaluation only")
        if self.part not in find_method(self.run.method).training_stages:
            raise ValueError(f"{self.run.method} has no {self.part} evaluation")

    @property
    def name(self) -> str:
        """For progress lines and the dry-run listing."""
        name = f"{self.run.name} {self.split} {self.part}{f' +nav {self.nav}' if self.nav else ''}"
        return name + (f" oracle {'+'.join(self.oracles)}" if self.oracles else "")

    @property
    def file_stem(self) -> str:
        """Base name of the result file in ``RUN/eval/`` (the runner's, tagged with the part)."""
        from slhsp.evaluation.report import result_name

        return result_name(self.split, self.nav, self.oracles, self.part)


def training_stages(method: str, part: str) -> tuple[str, ...]:
    """The stages ``method`` must have trained before ``part`` can be evaluated."""
    return find_method(method).training_stages[part]


def inference_stages(method: str, part: str) -> tuple[str, ...]:
    """The trained networks whose weights ``part``'s results depend on."""
    return find_method(method).inference_stages[part]


def stages_to_train(evaluations: Sequence[EvalSpec]) -> dict[RunSpec, tuple[str, ...]]:
    """Each run of ``evaluations`` (in order of first use) with the union of the stages its
    evaluations need, in pipeline order."""
    needed: dict[RunSpec, set[str]] = {}
    for evaluation in evaluations:
        wanted = training_stages(evaluation.run.method, evaluation.part)
        needed.setdefault(evaluation.run, set()).update(wanted)
    return {
        run: tuple(s for s in method_stages(run.method) if s in stages)
        for run, stages in needed.items()
    }


def main_split(env: str) -> str:
    """The split of the single-split experiments (ALFRED's valid_unseen, BabyAI's valid)."""
    return find_env(env).main_split


def task_splits(env: str) -> tuple[str, ...]:
    """Table 2's splits, in the paper's column order (unseen, then seen)."""
    return find_env(env).task_splits


def has_navigator(env: str) -> bool:
    """Whether the environment has a navigator for the "+nav" variant (BabyAI has none)."""
    return find_env(env).has_navigator
