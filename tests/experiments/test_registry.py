"""The run registry: run names, runs shared between experiments, the stages each one trains."""

from __future__ import annotations

import pytest

from slhsp.experiments.catalog import EXPERIMENTS, experiment_named
from slhsp.experiments.demo import DEMO
from slhsp.experiments.registry import (
    EvalSpec,
    RunSpec,
    inference_stages,
    setting_label,
    stages_to_train,
    training_stages,
)

SLHSP_UP_TO_PRIOR = ("separator", "segment", "skills", "prior")
SLHSP_ALL = (*SLHSP_UP_TO_PRIOR, "describer")


def runs_of(name: str, env: str = "alfred", seeds: tuple[int, ...] = (0,)) -> set[str]:
    return {e.run.name for e in experiment_named(name).evaluations(env, list(seeds))}


def test_run_names_are_stable_and_readable() -> None:
    assert RunSpec("slhsp", 10, 1, 0).name == "slhsp-seg10-ann1-s0"
    assert RunSpec("pseudo_label", 100.0, 100.0, 2).name == "pseudo_label-seg100-ann100-s2"
    assert RunSpec("slhsp", 0.5, 10, 1).name == "slhsp-seg0.5-ann10-s1"
    assert RunSpec("slhsp", 10, 5, 3).overrides() == [
        "method=slhsp", "seed=3", "data.seg_percent=10", "data.ann_percent=5",
    ]  # fmt: skip
    variant = RunSpec("slhsp", 10, 10, 0, "retrieval")
    assert variant.name == "slhsp-seg10-ann10-s0-retrieval"
    assert variant.overrides()[-2:] == ["describer.kind=retrieval", "describer.delexicalize=true"]
    assert variant.setting != RunSpec("slhsp", 10, 10, 0).setting


def test_setting_labels() -> None:
    assert setting_label("slhsp", 10, 10) == "SLHSP (10 %)"
    assert setting_label("pseudo_label", 10, 10, nav="pose") == "pseudo-label + nav pose (10 %)"
    assert setting_label("slhsp", 10, 1) == "SLHSP (10 % seg + 1 % ann)"
    assert setting_label("slhsp", 10, 10, variant="retrieval") == (
        "SLHSP (10 %), retrieval describer"
    )


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (("nope", 10, 10), "unknown method"),
        (("slhsp", 0, 10), "seg must be"),
        (("slhsp", 10, 101), "ann must be"),
        (("slhsp", 10, 10, 0, "nope"), "unknown variant"),
    ],
)
def test_bad_runs_are_refused(arguments: tuple, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        RunSpec(*arguments)


def test_bad_evaluations_are_refused() -> None:
    run = RunSpec("slhsp", 10, 10)
    with pytest.raises(ValueError, match="unknown evaluation part"):
        EvalSpec(run, "valid", "nope")
    with pytest.raises(ValueError, match="nav"):
        EvalSpec(run, "valid", "offline", nav="pose")
    with pytest.raises(ValueError, match="no tsne"):
        EvalSpec(RunSpec("seq2seq", 100, 100), "valid", "tsne")


def test_tables_and_figure4_share_their_runs() -> None:
    table2, table3, fig4 = runs_of("table2"), runs_of("table3"), runs_of("fig4")
    shared = {"slhsp-seg10-ann10-s0", "pseudo_label-seg10-ann10-s0", "seq2seq-seg100-ann100-s0",
              "seq2seq2seq-seg100-ann100-s0"}  # fmt: skip
    assert shared <= table2 & table3 & fig4
    assert {"slhsp-seg100-ann100-s0", "pseudo_label-seg100-ann100-s0"} <= table3 & fig4
    assert runs_of("table4") & fig4 == {"slhsp-seg10-ann10-s0", "slhsp-seg100-ann100-s0"}
    assert runs_of("fig5") == runs_of("fig6") == {"slhsp-seg10-ann10-s0"}


def test_run_and_evaluation_counts_per_seed() -> None:
    counts = {
        name: (len(runs_of(name)), len(EXPERIMENTS[name].evaluations("alfred", [0])))
        for name in EXPERIMENTS
    }
    assert counts == {
        "table2": (4, 20),  # 4 rows x 2 splits + 6 "+nav" rows (pose, scene) x 2 splits
        "ladder": (3, 144),  # 3 methods x 8 oracle sets x 3 navigators (none too) x 2 splits
        "table3": (6, 6),
        "table4": (6, 6),
        "compare": (4, 12),  # every registered method x (offline, subtasks, tasks)
        "fig4": (14, 14),
        "fig5": (1, 1),
        "fig6": (1, 1),
    }
    assert len(EXPERIMENTS["table4"].evaluations("alfred", [0, 1, 2])) == 18
    assert len(runs_of("fig4", seeds=(0, 1, 2))) == 42


def test_babyai_has_one_split_and_no_navigator() -> None:
    evaluations = EXPERIMENTS["table2"].evaluations("babyai", [0])
    assert {e.split for e in evaluations} == {"valid"}
    assert not any(e.nav for e in evaluations)
    alfred = EXPERIMENTS["table2"].evaluations("alfred", [0])
    assert {e.split for e in alfred} == {"valid_seen", "valid_unseen"}
    assert sum(e.nav == "pose" for e in alfred) == sum(e.nav == "scene" for e in alfred) == 6


def test_each_experiment_trains_only_what_it_needs() -> None:
    table4 = stages_to_train(EXPERIMENTS["table4"].evaluations("alfred", [0]))
    assert set(table4.values()) == {SLHSP_UP_TO_PRIOR}
    fig4 = {
        r.name: s
        for r, s in stages_to_train(EXPERIMENTS["fig4"].evaluations("alfred", [0])).items()
    }
    assert fig4["seq2seq2seq-seg100-ann100-s0"] == ("policy",)
    assert fig4["seq2seq-seg100-ann100-s0"] == ("policy",)
    assert fig4["pseudo_label-seg10-ann10-s0"] == (
        "separator", "segment", "labeler", "labels", "policy",
    )  # fmt: skip
    assert fig4["slhsp-seg1-ann1-s0"] == SLHSP_UP_TO_PRIOR
    table3 = {
        r.name: s
        for r, s in stages_to_train(EXPERIMENTS["table3"].evaluations("alfred", [0])).items()
    }
    assert table3["slhsp-seg10-ann10-s0"] == SLHSP_UP_TO_PRIOR
    assert table3["seq2seq2seq-seg100-ann100-s0"] == ("separator", "policy")
    table2 = {
        r.name: s
        for r, s in stages_to_train(EXPERIMENTS["table2"].evaluations("alfred", [0])).items()
    }
    assert table2["slhsp-seg10-ann10-s0"] == SLHSP_ALL
    assert table2["seq2seq-seg100-ann100-s0"] == ("policy",)


def test_union_of_needs_and_order_of_first_use() -> None:
    run = RunSpec("slhsp", 10, 10)
    other = RunSpec("seq2seq", 100, 100)
    needed = stages_to_train(
        [
            EvalSpec(other, "v", "offline"),
            EvalSpec(run, "v", "offline"),
            EvalSpec(run, "v", "tasks"),
        ]
    )
    assert list(needed) == [other, run]
    assert needed[run] == SLHSP_ALL


def test_parts_read_fewer_networks_than_they_train() -> None:
    for method in ("slhsp", "seq2seq2seq", "pseudo_label"):
        for part in ("offline", "subtasks", "tasks"):
            assert set(inference_stages(method, part)) <= set(training_stages(method, part))
    assert "describer" not in inference_stages("slhsp", "subtasks")
    assert inference_stages("pseudo_label", "offline") == ("policy",)


def test_demo_runs() -> None:
    runs = {e.run.name for e in DEMO.evaluations("babyai", [0])}
    assert runs == {
        "slhsp-seg10-ann10-s0", "slhsp-seg100-ann100-s0", "pseudo_label-seg10-ann10-s0",
        "slhsp-seg10-ann10-s0-retrieval",
    }  # fmt: skip
    parts = {(e.run.name, e.part) for e in DEMO.evaluations("babyai", [0])}
    assert ("slhsp-seg10-ann10-s0", "tsne") in parts
    assert len(parts) == 13
    # the variant's run comes after the run it shares its low level with
    names = list(dict.fromkeys(e.run.name for e in DEMO.evaluations("babyai", [0])))
    assert names.index("slhsp-seg10-ann10-s0") < names.index("slhsp-seg10-ann10-s0-retrieval")


def test_unknown_experiment() -> None:
    with pytest.raises(ValueError, match="experiments: table2, table3"):
        experiment_named("table9")


def test_methods_filter_keeps_only_their_runs_and_refuses_unknown_names(tmp_path) -> None:
    from slhsp.experiments.setup import Setup
    from slhsp.experiments.sweep import experiment_evaluations

    fig4 = experiment_named("fig4")
    everything = experiment_evaluations(fig4, Setup(env="alfred", preset="cpu", out=tmp_path))
    only = experiment_evaluations(
        fig4, Setup(env="alfred", preset="cpu", out=tmp_path, methods=("slhsp",))
    )
    assert {e.run.method for e in everything} == {"slhsp", "pseudo_label", "seq2seq", "seq2seq2seq"}
    assert only == [e for e in everything if e.run.method == "slhsp"] and len(only) == 6
    with pytest.raises(ValueError, match="unknown nope"):
        Setup(env="alfred", preset="cpu", out=tmp_path, methods=("nope",))
