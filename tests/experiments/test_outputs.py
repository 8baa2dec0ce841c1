"""Every experiment's CSV / Markdown / PNG from (fake) finished results, and their numbers."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import pytest

from slhsp.experiments import figures, ladder, tables
from slhsp.experiments.demo import demo_table, write_demo
from slhsp.experiments.registry import EvalSpec
from slhsp.experiments.results import Results
from slhsp.experiments.setup import Setup

KINDS = ("GotoLocation", "PickupObject", "PutObject", "CoolObject", "HeatObject", "CleanObject",
         "SliceObject", "ToggleObject")  # fmt: skip


def fake_value(evaluation: EvalSpec) -> float:
    """A figure that depends on the run's seed, method and annotation (so means are known)."""
    run = evaluation.run
    base = {"slhsp": 50.0, "pseudo_label": 30.0, "seq2seq": 10.0, "seq2seq2seq": 20.0}[run.method]
    oracles = 10.0 * len(evaluation.oracles)
    return base + run.ann / 10 + 2.0 * run.seed + (5.0 if evaluation.nav else 0.0) + oracles


def fake_metrics(self: Results, evaluation: EvalSpec) -> dict[str, Any] | None:
    if evaluation.run.seed == 2 and evaluation.run.method == "seq2seq":
        return None  # one missing result: shown as partial
    value = fake_value(evaluation)
    if evaluation.part == "offline":
        return {"v_exact": value, "human/v_exact": value - 20.0}
    if evaluation.part == "tasks":
        return {"v_task": value, "v_task_plw": value / 2, "gc": value + 1.0}
    if evaluation.part == "subtasks":
        figures = {f"kind/{k}": value + i for i, k in enumerate(KINDS)}
        figures["v_subtask_mean_over_kinds"] = value + 3.5
        figures["v_subtask"] = value
        return figures
    return fake_tsne()


def fake_tsne() -> dict[str, Any]:
    points = [
        {"kind": kind, "source": source, "episode_id": f"e{i}", "subtask": 0, "x": float(i),
         "y": float(k + (source == "prior"))}
        for k, kind in enumerate(("goto", "pickup"))
        for source in ("prior", "posterior")
        for i in range(5)
    ]  # fmt: skip
    return {
        "kinds": ["goto", "pickup"], "per_kind": 5, "perplexity": 5.0, "chance": 0.5,
        "nearest_posterior_agreement": {"goto": 0.8, "pickup": 0.6}, "points": points,
    }  # fmt: skip


@pytest.fixture
def fake_results(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(Results, "metrics", fake_metrics)


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as stream:
        return list(csv.DictReader(stream))


def setup_for(env: str, tmp_path: Path) -> Setup:
    return Setup(env=env, preset="tiny", seeds=3, out=tmp_path, workers=1)


@pytest.mark.usefixtures("fake_results")
def test_table2_alfred_files_and_numbers(tmp_path: Path) -> None:
    setup = setup_for("alfred", tmp_path)
    paths = tables.write_table2(setup, tmp_path / "table2", print)
    assert [p.name for p in paths] == ["table2.csv", "table2.md", "table2.png"]
    assert all(p.stat().st_size > 0 for p in paths)
    rows = read_csv(paths[0])
    slhsp = next(r for r in rows if r["method"] == "slhsp" and r["nav"] == ""
                 and r["split"] == "valid_unseen" and r["metric"] == "v_task")  # fmt: skip
    assert float(slhsp["mean"]) == pytest.approx(51.0 + 2.0)  # seeds 0, 1, 2 -> +0, +2, +4
    assert float(slhsp["std"]) == pytest.approx(2.0)
    assert slhsp["seed_2"] == "55.00"
    assert slhsp["paper"] == "1.2"
    text = paths[1].read_text()
    assert "SLHSP + nav pose (10 %)" in text and "[23.7 (18.5)]" in text
    assert "SLHSP + nav scene (10 %)" in text
    assert "seq2seq (100 %) | 21.0 ± 1.4 (2/3 seeds)" in text  # seed 2 of seq2seq is missing
    assert "images" in text


@pytest.mark.usefixtures("fake_results")
def test_table2_babyai_has_no_paper_numbers_and_no_nav(tmp_path: Path) -> None:
    paths = tables.write_table2(setup_for("babyai", tmp_path), tmp_path / "t2", print)
    rows = read_csv(paths[0])
    assert {r["split"] for r in rows} == {"valid"}
    assert {r["nav"] for r in rows} == {""}
    assert all(r["paper"] == "" for r in rows)
    assert "The paper has no babyai results" in paths[1].read_text()


@pytest.mark.usefixtures("fake_results")
def test_table3_columns_average_and_paper(tmp_path: Path) -> None:
    paths = tables.write_table3(setup_for("alfred", tmp_path), tmp_path / "table3", print)
    text = paths[1].read_text()
    assert "| model | GoTo | Pickup | Put | Cool | Heat | Clean | Slice | Toggle | Avg. |" in text
    rows = read_csv(paths[0])
    avg = next(
        r for r in rows if r["method"] == "slhsp" and r["ann"] == "10" and r["kind"] == "Avg."
    )
    assert float(avg["mean"]) == pytest.approx(51.0 + 2.0 + 3.5)
    assert avg["paper"] == "56"
    assert len(rows) == 6 * 9
    assert paths[2].is_file()


@pytest.mark.usefixtures("fake_results")
def test_table4_grid(tmp_path: Path) -> None:
    paths = tables.write_table4(setup_for("alfred", tmp_path), tmp_path / "table4", print)
    rows = read_csv(paths[0])
    assert [(r["seg"], r["ann"]) for r in rows] == [
        ("10", "1"), ("10", "5"), ("10", "10"), ("100", "10"), ("10", "100"), ("100", "100"),
    ]  # fmt: skip
    assert float(rows[0]["mean"]) == pytest.approx(50.1 + 2.0)
    assert [r["paper"] for r in rows] == ["70.2", "75.0", "76.7", "77.0", "78.1", "78.3"]
    assert "10 % seg + 1 % ann | 52.1 ± 2.0 | 50.10, 52.10, 54.10 | 70.2" in paths[1].read_text()
    assert paths[2].is_file()


@pytest.mark.usefixtures("fake_results")
def test_fig4_curves_and_dashed_lines(tmp_path: Path) -> None:
    paths = figures.write_fig4(setup_for("alfred", tmp_path), tmp_path / "fig4", print)
    rows = read_csv(paths[0])
    fractions = [r["fraction"] for r in rows if r["method"] == "slhsp"]
    assert fractions == ["1", "5", "10", "20", "40", "100"]
    lines = [r for r in rows if r["method"] in ("seq2seq", "seq2seq2seq")]
    assert [r["fraction"] for r in lines] == ["100", "100"]
    assert next(r for r in rows if r["method"] == "seq2seq")["n"] == "2"
    first = rows[0]  # SLHSP at 1 %: plan texts 50.1 + 2 (mean over seeds), human 20 lower
    assert float(first["mean"]) - float(first["human_mean"]) == pytest.approx(20.0)
    assert "human instructions" in paths[1].read_text()
    assert paths[2].is_file() and paths[2].stat().st_size > 10_000


@pytest.mark.usefixtures("fake_results")
def test_fig5_files(tmp_path: Path) -> None:
    paths = figures.write_fig5(setup_for("babyai", tmp_path), tmp_path / "fig5", print)
    assert [p.name for p in paths] == ["fig5.csv", "fig5.md", "fig5.png"]
    assert len(read_csv(paths[0])) == 20
    assert "| goto | 5 | 80 |" in paths[1].read_text()


@pytest.mark.usefixtures("fake_results")
def test_demo_table_and_plots(tmp_path: Path) -> None:
    setup = Setup(env="babyai", preset="demo", seeds=1, out=tmp_path, workers=1, root_dir=tmp_path)
    header, rows = demo_table(setup)
    assert header[0] == "model" and "v_exact" in header and "PLW" in header
    assert [r[0] for r in rows] == [
        "SLHSP (10 %)", "SLHSP (100 %)", "pseudo-label (10 %)",
        "SLHSP (10 %), retrieval describer",
    ]  # fmt: skip
    assert rows[1][1] == "60.0"  # slhsp, ann 100, seed 0: offline v_exact
    names = {p.name for p in write_demo(setup, tmp_path, print)}
    assert {"demo.csv", "demo.md", "demo-exact.png", "demo-online.png", "demo-tsne.png"} <= names


def test_missing_results_still_give_files(tmp_path: Path) -> None:
    setup = setup_for("alfred", tmp_path)  # nothing trained: every cell is "-"
    paths = tables.write_table4(setup, tmp_path / "table4", print)
    assert "| 10 % seg + 1 % ann | - | - | 70.2 |" in paths[1].read_text()
    assert figures.write_fig5(setup, tmp_path / "fig5", print) == []


@pytest.mark.usefixtures("fake_results")
def test_ladder_rows_go_from_all_oracles_to_none(tmp_path: Path) -> None:
    setup = setup_for("alfred", tmp_path)
    paths = ladder.write_ladder(setup, tmp_path / "ladder", print)
    assert [p.name for p in paths] == ["ladder.csv", "ladder.md", "ladder.png"]
    rows = [r for r in read_csv(paths[0]) if r["method"] == "slhsp" and r["split"] == "valid_unseen"
            and r["metric"] == "v_task"]  # fmt: skip
    assert rows[0]["oracles"] == "plan+boundaries+manipulation" and rows[0]["nav"] == "pose"
    assert rows[-1]["oracles"] == "" and rows[-1]["nav"] == ""
    assert len(rows) == 24
    by_key = {(r["oracles"], r["nav"]): float(r["mean"]) for r in rows}
    # the fake figure: 50 + 1 (10 % ann) + 2 * seed (0, 1, 2) -> 53 mean, + 5 with nav, + 10 each
    assert by_key[("plan+boundaries+manipulation", "pose")] == pytest.approx(88.0)
    assert by_key[("", "")] == pytest.approx(53.0)
    text = paths[1].read_text()
    assert "oracles" in text and "valid_seen GC" in text
