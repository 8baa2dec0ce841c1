"""The paper's metrics on hand-computed cases."""

from __future__ import annotations

import pytest

from slhsp.data.matching import ActionMatch, exact_match_metrics
from slhsp.evaluation.metrics import (
    SubtaskOutcome,
    TaskOutcome,
    path_length_weight,
    subtask_metrics,
    task_metrics,
    task_metrics_by_type,
)


def test_path_length_weight_follows_alfred() -> None:
    assert path_length_weight(10, 10) == 1.0
    assert path_length_weight(10, 20) == 0.5  # a longer path is discounted
    assert path_length_weight(10, 5) == 1.0  # a shorter path is not rewarded beyond 1
    with pytest.raises(ValueError, match="positive"):
        path_length_weight(0, 3)


def test_task_metrics() -> None:
    outcomes = [
        TaskOutcome("a", True, steps=20, expert_steps=10, task_type="x"),
        TaskOutcome("b", True, steps=10, expert_steps=10, task_type="y"),
        TaskOutcome("c", False, steps=5, expert_steps=10, task_type="y"),
        TaskOutcome("d", False, steps=1000, expert_steps=10, task_type="y"),
    ]
    metrics = task_metrics(outcomes)
    assert metrics["v_task"] == 50.0
    assert metrics["v_task_plw"] == pytest.approx(100 * (0.5 + 1.0) / 4)
    by_type = task_metrics_by_type(outcomes)
    assert by_type["x"]["v_task"] == 100.0
    assert by_type["y"]["v_task"] == pytest.approx(100 / 3)
    assert task_metrics([]) == {"episodes": 0}


def test_subtask_metrics_per_kind_and_means() -> None:
    outcomes = [
        SubtaskOutcome("e", 0, "Goto", True, 3, 3),
        SubtaskOutcome("e", 1, "Goto", False, 9, 3),
        SubtaskOutcome("e", 2, "Goto", False, 9, 3),
        SubtaskOutcome("e", 3, "Pickup", True, 1, 1),
    ]
    metrics = subtask_metrics(outcomes)
    assert metrics["kind/Goto"] == pytest.approx(100 / 3)
    assert metrics["kind/Pickup"] == 100.0
    assert metrics["v_subtask"] == 50.0
    assert metrics["v_subtask_mean_over_kinds"] == pytest.approx((100 / 3 + 100) / 2)


def test_exact_match_metrics() -> None:
    metrics = exact_match_metrics([ActionMatch("Goto", 7, 10), ActionMatch("Put", 1, 2)])
    assert metrics["v_exact"] == pytest.approx(100 * 8 / 12)
    assert metrics["kind/Goto"] == 70.0 and metrics["kind/Put"] == 50.0
    assert exact_match_metrics([]) == {"steps": 0}
