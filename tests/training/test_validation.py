"""Describer validation decodes in batches of similar input length, in the queries' order."""

from __future__ import annotations

from collections.abc import Sequence

from slhsp.training.validation import free_running_plans, next_instructions_by_length


class EchoDescriber:
    """Writes "<goal> <n>" for a context of n instructions (None after 2); records batches."""

    def __init__(self) -> None:
        self.batches: list[list[int]] = []

    def next_instructions(
        self, goals: Sequence[str], previous: Sequence[Sequence[str]], groundings=None
    ) -> list[str | None]:
        pairs = list(zip(goals, previous, strict=True))
        self.batches.append([len(g) + sum(len(p) + 3 for p in prev) for g, prev in pairs])
        return [f"{g} {len(p)}" if len(p) < 2 else None for g, p in pairs]


def test_next_instructions_by_length_keeps_the_queries_order() -> None:
    goals = ["a" * n for n in (9, 1, 5, 3, 7, 2, 8)]
    previous = [[], ["x"], [], ["yy", "z"], [], [], ["w"]]
    describer = EchoDescriber()
    got = next_instructions_by_length(describer, goals, previous, [None] * len(goals), 3)
    pairs = zip(goals, previous, strict=True)
    assert got == [f"{g} {len(p)}" if len(p) < 2 else None for g, p in pairs]
    assert [len(b) for b in describer.batches] == [3, 3, 1]
    flat = [size for batch in describer.batches for size in batch]
    assert flat == sorted(flat)  # each batch holds neighbours in input length


def test_free_running_plans_stop_at_the_end_of_each_plan() -> None:
    describer = EchoDescriber()
    plans = free_running_plans(describer, ["bb", "a", "ccc"], batch_size=2, max_subtasks=5)
    assert plans == [["bb 0", "bb 1"], ["a 0", "a 1"], ["ccc 0", "ccc 1"]]
    assert sum(len(b) for b in describer.batches) == 9  # three rounds of three open plans
