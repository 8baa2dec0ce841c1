"""What every describer offers the agent and the evaluations: the next instruction of each
episode (:class:`slhsp.models.describer.Describer`, the paper's T5, and
:class:`slhsp.models.retrieval_describer.RetrievalDescriber`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

from slhsp.envs.grounding import Grounding, ObservationReader
from slhsp.envs.lexicon import Lexicon


class InstructionWriter(Protocol):
    """A describer pi_de: goal and instructions so far -> next instruction (None: the end)."""

    grounded: bool
    lexicon: Lexicon | None
    names_objects: bool
    observation_reader: ObservationReader | None

    def next_instructions(
        self,
        goals: Sequence[str],
        previous: Sequence[Sequence[str]],
        sample: bool = False,
        groundings: Sequence[Grounding | None] | None = None,
        avoid: Sequence[str | None] | None = None,
    ) -> list[str | None]:
        """The next instruction of each episode."""
        ...

    def eval(self) -> Any:
        """Inference mode (a torch module's)."""
        ...


@runtime_checkable
class WholePlanWriter(Protocol):
    """A describer that can also search over whole plans at once
    (:class:`slhsp.models.plan_describer.PlanDescriber`)."""

    def whole_plans(
        self, goals: Sequence[str], previous: Sequence[Sequence[str]], beams: int
    ) -> list[list[str | None]]:
        """Each episode's instructions after ``previous`` (None last where the plan ends)."""
        ...
