"""Figures over seeds: mean, sample std, missing seeds, text."""

from __future__ import annotations

import math

import pytest

from slhsp.experiments.aggregate import seed_columns, summarize


def test_mean_and_sample_std_over_seeds() -> None:
    summary = summarize([(2, 80.0), (0, 70.0), (1, 75.0)])
    assert summary.seeds == (0, 1, 2)
    assert summary.values == (70.0, 75.0, 80.0)
    assert summary.mean == pytest.approx(75.0)
    assert summary.std == pytest.approx(5.0)  # sample std (ddof = 1)
    assert summary.text() == "75.0 ± 5.0"


def test_one_seed_has_no_spread_and_no_seed_has_no_value() -> None:
    one = summarize([(0, 12.345)])
    assert one.std == 0.0
    assert one.text(2) == "12.35"
    none = summarize([(0, None), (1, float("nan"))])
    assert none.n == 0 and math.isnan(none.mean) and math.isnan(none.std)
    assert none.text() == "-"
    assert none.missing == (0, 1)


def test_missing_seeds_are_left_out_and_marked() -> None:
    summary = summarize([(0, 10.0), (1, None), (2, 20.0)])
    assert summary.mean == pytest.approx(15.0)
    assert summary.missing == (1,)
    assert summary.text() == "15.0 ± 7.1 (2/3 seeds)"
    assert seed_columns([summary], [0, 1, 2]) == [["10.00", "", "20.00"]]
