"""The benchmark scripts that compare kernels run and report what they say they do."""

from __future__ import annotations

import argparse
import copy
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
import torch

from slhsp.models.observation import CategoricalObservationEncoder
from tests.training import fixtures

synthetic_run = fixtures.synthetic_run

REPO = Path(__file__).resolve().parents[1]


def test_train_throughput_compares_the_kernels_of_every_stage(tmp_path: Path) -> None:
    out = tmp_path / "kernels.json"
    subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "train_throughput.py"), "--config", "tiny",
         "--synthetic", "12", "--kernels", "--repeats", "1", "--threads", "1", "--json", str(out)],
        check=True, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    rows = json.loads(out.read_text())
    assert [r["stage"] for r in rows] == ["separator", "skills", "prior", "describer"]
    for row in rows:
        assert row["speedup"] == row["trainer_units_per_s"] / row["torch_units_per_s"] > 0
        assert len(row["rates"]["torch"]) == len(row["rates"]["trainer"]) == 1


def test_train_throughput_compares_a_stage_as_it_is_and_compiled(tmp_path: Path) -> None:
    out = tmp_path / "compiled.json"
    subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "train_throughput.py"), "--config", "tiny",
         "--synthetic", "12", "--compile", "--stages", "prior", "--repeats", "1", "--threads", "1",
         "--json", str(out)],
        check=True, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    (row,) = json.loads(out.read_text())
    assert row["stage"] == "prior" and row["compiling_s"] > 0
    assert row["speedup"] == row["compiled_units_per_s"] / row["eager_units_per_s"] > 0
    assert len(row["rates"]["eager"]) == len(row["rates"]["compiled"]) == 1


def _benchmark(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, REPO / "benchmarks" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_dropout_as_one_product_gives_the_masked_fill_kernels_float32_values() -> None:
    from slhsp.models.dropout import dropout

    bench = _benchmark("dropout_kernel")
    x = torch.randn(32, 46, 128, requires_grad=True)
    results = []
    for kernel in (dropout, bench.masked_fill_dropout):
        torch.manual_seed(5)
        out = kernel(x, 0.1)
        (grad,) = torch.autograd.grad((out * torch.arange(out.numel()).view_as(out)).sum(), x)
        results.append((out, grad))
    (out, grad), (expected, expected_grad) = results
    assert torch.equal(out, expected) and torch.equal(grad, expected_grad)
    # bfloat16 (trainer.precision: bf16): the same mask, the scale rounded to bfloat16
    torch.manual_seed(5)
    half = dropout(x.detach().bfloat16(), 0.1)
    assert torch.equal(half != 0, expected != 0)
    assert torch.allclose(half.float(), expected.detach(), rtol=1.2e-2)  # 3 roundings
    assert bench.seconds_per_call(dropout, x, 0.1, calls=1) > 0


def test_pooling_over_filled_rows_equals_the_former_dense_pooling() -> None:
    bench = _benchmark("observation_pooling")
    torch.manual_seed(0)
    encoder = CategoricalObservationEncoder(bench.SYNTHETIC, 16)
    reference = copy.deepcopy(encoder)
    observations = bench.synthetic_observations(3, 9, 0.3)
    observations[0, 0] = 0  # an empty observation pools to zeros in both
    weights = torch.randn(3, 9, 16)
    got, expected = encoder(observations), bench.dense_pooling(reference, observations)
    assert torch.allclose(got, expected, atol=1e-5)
    (got * weights).sum().backward()
    (expected * weights).sum().backward()
    for (name, p), (_, q) in zip(
        encoder.named_parameters(), reference.named_parameters(), strict=True
    ):
        assert torch.allclose(p.grad, q.grad, atol=1e-4), name


def test_observation_pooling_benchmark_reports_a_ratio() -> None:
    out = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "observation_pooling.py"), "--batches", "2",
         "--batch", "2", "--repeats", "1", "--json"],
        check=True, capture_output=True, text=True, timeout=300,
    ).stdout  # fmt: skip
    row = json.loads(out)
    assert row["speedup"] == row["dense_ms"] / row["filled_rows_ms"] > 0


def test_describer_logits_benchmark_times_both_losses_and_they_agree() -> None:
    out = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "describer_logits.py"), "--config", "tiny",
         "--synthetic", "12", "--batches", "2", "--repeats", "1", "--threads", "1", "--json"],
        check=True, capture_output=True, text=True, timeout=300,
    ).stdout  # fmt: skip
    row = json.loads(out)
    assert row["speedup"] == row["real_tokens_units_per_s"] / row["full_vocabulary_units_per_s"]
    assert row["threads"] == 1 and len(row["rates"]["real_tokens"]) == 1


def test_the_former_full_vocabulary_loss_equals_the_describers(tmp_path: Path) -> None:
    from slhsp.config import load_config
    from slhsp.training.run import Spaces
    from slhsp.training.stages import describer_job, prepare_run
    from slhsp.training.synthetic import SPACE, SPEC, synthetic_episodes

    bench = _benchmark("describer_logits")
    config = load_config("tiny", ["trainer.progress=false", "data.ann_percent=100"])
    run = prepare_run(config, tmp_path, synthetic_episodes(6), {}, Spaces(SPEC, SPACE))
    job = describer_job(run)
    batch = job.collate(job.dataset[:5])
    assert (batch["labels"] == -100).any()
    job.model.eval()
    got, expected = job.loss_fn(job.model, batch), bench.full_vocabulary_loss(job.model, batch)
    torch.testing.assert_close(got.total, expected.total)
    assert got.metrics["token_accuracy"] == expected.metrics["token_accuracy"]


def test_pipeline_variants_may_name_another_checkouts_source(tmp_path: Path) -> None:
    bench = _benchmark("cpu_pipeline")
    assert bench.parse_variant("after=") == ("after", [])
    (tmp_path / "slhsp").mkdir()
    name, overrides = bench.parse_variant(f"before@{tmp_path}=seed=1,trainer.progress=false")
    assert (name, overrides) == (f"before@{tmp_path}", ["seed=1", "trainer.progress=false"])
    env = bench.source_env(name)
    assert env is not None and env["PYTHONPATH"].split(os.pathsep)[0] == str(tmp_path.resolve())
    assert bench.source_env("after") is None
    with pytest.raises(argparse.ArgumentTypeError, match="holds no slhsp package"):
        bench.parse_variant(f"before@{tmp_path / 'nowhere'}=")


def test_interaction_distance_measures_the_expert_and_the_scene_navigators_poses(
    tmp_path: Path,
) -> None:
    from tests.envs.alfred.conftest import write_toy_root

    root = write_toy_root(tmp_path / "alfred")
    result = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "interaction_distance.py"), "--split", "train",
         "--alfred-root", str(root)],
        check=True, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    summary = json.loads(result.stdout)
    assert summary["split"] == "train"
    measured = [g for g in ("movable", "static") if summary[g]["pairs"]]
    assert measured  # the toy plans go to an apple, a microwave, a counter
    for group in measured:
        for pose in ("expert", "scene"):
            stats = summary[group][pose]
            assert 0 < stats["median"] <= stats["p90"] <= 2.0


def test_go_to_arrivals_replays_the_expert_on_its_pose_with_the_object_in_reach(
    tmp_path: Path,
) -> None:
    from slhsp.envs.alfred.actions import ACTIONS
    from slhsp.envs.alfred.objects import CLASSES, human_name
    from slhsp.envs.alfred.paths import list_trials
    from slhsp.envs.alfred.renavigate import expert_step
    from slhsp.envs.alfred.scene import SceneLibrary
    from tests.envs.alfred.conftest import write_toy_root

    root = write_toy_root(tmp_path / "alfred")
    library = SceneLibrary(root)
    rows = []
    for ref in list_trials(root, "train"):
        trial = library.trial(ref)
        go_to = trial.subgoals[0]
        steps = [expert_step(low) for low in trial.low_actions if low.subgoal == 0]
        actions = [ACTIONS[a] + (f"({CLASSES[g]})" if g >= 0 else "") for a, g in steps]
        text = f"Go to the {human_name(go_to.target)}"
        record = {"text": text, "executor": "policy", "actions": actions}
        rows.append({"section": "tasks", "episode_id": f"{ref.key}/0", "records": [record]})
    records = tmp_path / "records.jsonl"
    records.write_text("".join(json.dumps(row) + "\n" for row in [{"section": "offline"}, *rows]))
    result = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "go_to_arrivals.py"), "--records",
         str(records), "--alfred-root", str(root)],
        check=True, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    summary = json.loads(result.stdout)
    assert summary["episodes"] == len(rows) > 0
    assert summary["end_on_pose"] == summary["in_reach_at_the_end"] == 1.0
    assert summary["median_actions_at_the_end"] == 0.0


def _task_rows(path: Path, plans: dict[str, tuple[list[str], bool]]) -> Path:
    rows = [
        {"section": "tasks", "episode_id": episode, "instructions": plan, "success": success}
        for episode, (plan, success) in plans.items()
    ]
    path.write_text("".join(json.dumps(row) + "\n" for row in [{"section": "offline"}, *rows]))
    return path


def test_plan_errors_splits_tasks_by_whether_the_plan_has_the_true_interactions(
    tmp_path: Path,
) -> None:
    bench = _benchmark("plan_errors")
    true = [
        "Go to the counter",
        "Pick up the apple",
        "Go to the fridge",
        "Put the apple in the fridge",
    ]
    agent = _task_rows(tmp_path / "agent.jsonl", {
        "same": (true, True),
        "other goto": (["Go to the table", *true[1:]], False),
        "wrong pickup": (["Go to the counter", "Pick up the egg", *true[2:]], False),
        "short": (true[:2], False),
    })  # fmt: skip
    episodes = ("same", "other goto", "wrong pickup", "short")
    truth = _task_rows(tmp_path / "true.jsonl", {e: (true, e != "short") for e in episodes})
    report = bench.compare(bench.read_tasks(agent), bench.read_tasks(truth))
    assert report["tasks"] == 4 and report["whole_plan_right"] == 1
    assert report["right_interactions"] == {
        "tasks": 2, "v_task_agent": 50.0, "v_task_true_plan": 100.0,
    }  # fmt: skip
    assert report["wrong_interactions"] == {
        "tasks": 2, "v_task_agent": 0.0, "v_task_true_plan": 50.0,
    }  # fmt: skip
    assert report["first_divergence"] == {"wrong:pick up": 1, "missing": 1}
    with pytest.raises(SystemExit, match="no task rows"):
        bench.read_tasks(_task_rows(tmp_path / "empty.jsonl", {}))


def test_describer_validation_benchmark_batches_by_length_with_the_same_metrics(
    tmp_path: Path, synthetic_run: Path
) -> None:
    from slhsp.data.store import save_episodes
    from slhsp.training.synthetic import synthetic_episodes

    store = tmp_path / "valid.npz"
    save_episodes(store, synthetic_episodes(6, seed=3))
    run = synthetic_run
    out = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "describer_validation.py"), "--run", str(run),
         "--split", str(store), "--repeats", "1", "--threads", "1", "--json"],
        check=True, capture_output=True, text=True, timeout=300,
    ).stdout  # fmt: skip
    row = json.loads(out)
    assert row["same_metrics"] is True and row["episodes"] == 6
    assert row["ratio"] == row["by_length_s"] / row["query_order_s"] > 0


def test_pipeline_rounds_pair_each_variant_with_the_first_of_its_round() -> None:
    bench = _benchmark("cpu_pipeline")
    quality = {"v_exact_valid_seen": 78.2, "describer_em_valid_seen": 21.85}
    results = {
        "before": [{"wall_s": 100.0, **quality}, {"wall_s": 200.0, **quality}],
        "after": [
            {"wall_s": 90.0, **quality},
            {**quality, "wall_s": 170.0, "v_exact_valid_seen": 1.0},
        ],
    }
    rows = bench.combined(results)
    assert rows["before"]["ratio"] == 1.0 and rows["before"]["wall_s"] == 150.0
    assert rows["after"]["ratio"] == round((0.9 + 0.85) / 2, 3)  # paired, not 130 / 150
    assert rows["after"]["walls"] == [90.0, 170.0]
    assert rows["before"]["same_quality"] and not rows["after"]["same_quality"]
    single = bench.combined({"a": [{"wall_s": 10.0}], "b": [{"wall_s": 5.0}]})
    assert single["b"] == {"wall_s": 5.0, "ratio": 0.5}


def test_the_pipeline_waits_for_a_quiet_machine_and_says_when_it_is_not(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    bench = _benchmark("cpu_pipeline")
    readings = iter([1.8, 1.2, 0.1])
    monkeypatch.setattr(bench, "busy_cores", lambda window: next(readings))
    assert bench.wait_for_quiet(60.0, poll_s=0.0) == 0.1  # waited through two busy readings
    assert "warning" not in capsys.readouterr().err
    monkeypatch.setattr(bench, "busy_cores", lambda window: 1.5)
    assert bench.wait_for_quiet(0.0) == 1.5
    assert "1.5 core(s) busy" in capsys.readouterr().err


def test_decoder_on_prior_fine_tunes_the_decoder_and_writes_a_loadable_run(
    tmp_path: Path, synthetic_run: Path
) -> None:
    from slhsp.data.store import save_episodes
    from slhsp.training.run import load_models
    from slhsp.training.synthetic import synthetic_episodes

    train, valid = tmp_path / "train.npz", tmp_path / "valid.npz"
    save_episodes(train, synthetic_episodes(48, seed=0))  # the fixture's train episodes
    save_episodes(valid, synthetic_episodes(12, seed=1))
    out = tmp_path / "tuned"
    command = [
        sys.executable, str(REPO / "benchmarks" / "decoder_on_prior.py"), "--run",
        str(synthetic_run), "--train", str(train), "--split", str(valid), "--steps", "4",
        "--batch-size", "4", "--lr", "0.01", "--threads", "1", "--out", str(out), "--json",
    ]  # fmt: skip
    done = subprocess.run(command, check=True, capture_output=True, text=True, timeout=300)
    row = json.loads(done.stdout)
    assert row["trajectories"] > 0 and row["steps"] == 4
    assert set(row["before"]["valid"]) == set(row["after"]["valid"]) >= {"exact_accuracy"}
    tuned = load_models(out, stages=("skills",)).skills  # the new weights pass their checksum
    original = load_models(synthetic_run, stages=("skills",)).skills
    changed = [
        name for (name, a), (_, b) in zip(
            tuned.state_dict().items(), original.state_dict().items(), strict=True
        ) if not torch.equal(a, b)
    ]  # fmt: skip
    assert changed and not any(name.startswith("encoder.") for name in changed)
