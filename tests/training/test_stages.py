"""The training stages: the whole pipeline, its run folder, reuse, and clear errors."""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import replace
from pathlib import Path

import pytest

from slhsp.config import load_config
from slhsp.data.text import load_tokenizer
from slhsp.training.run import RunError, Spaces, load_models
from slhsp.training.segment import boundary_scores, ends_from_probabilities
from slhsp.training.stages import STAGES, prepare_run, run_stages
from slhsp.training.synthetic import SPACE, SPEC, synthetic_episodes
from tests.training import fixtures
from tests.training.fixtures import BABYAI_TRAIN, SYNTHETIC_OVERRIDES, TrainedRun

babyai_stores = fixtures.babyai_stores
babyai_run = fixtures.babyai_run
synthetic_run = fixtures.synthetic_run

SPACES = Spaces(SPEC, SPACE)


def test_tiny_preset_runs_every_stage_on_babyai_quickly(babyai_run: TrainedRun) -> None:
    assert babyai_run.seconds < 120
    metrics = json.loads((babyai_run.folder / "metrics.json").read_text())
    assert set(metrics) == set(STAGES)
    valid = metrics["separator"]["valid"]
    assert {"precision", "recall", "f1", "f1_tol1"} <= set(valid)
    assert metrics["segment"]["episodes"] == BABYAI_TRAIN
    assert 0.0 <= metrics["skills"]["valid"]["z_from_q"]["action_accuracy"] <= 1.0
    prior = metrics["prior"]["valid"]
    assert {"z_from_prior_plan", "z_from_prior_human", "z_from_q", "kl_plan"} <= set(prior)
    assert 0.0 <= metrics["describer"]["valid"]["exact_match"] <= 1.0


def test_run_folder_holds_config_split_tokenizer_spaces_and_weights(
    babyai_run: TrainedRun,
) -> None:
    folder = babyai_run.folder
    names = {p.name for p in folder.iterdir()}
    expected = {"config.yaml", "split.json", "tokenizer.json", "spaces.json", "segments.json"}
    assert expected | {"metrics.json", "describer_spec", *STAGES} - {"segment"} <= names
    split = json.loads((folder / "split.json").read_text())
    assert split["summary"]["seg_trajectories"] == len(split["seg"]) == BABYAI_TRAIN // 2
    segments = json.loads((folder / "segments.json").read_text())["ends"]
    assert len(segments) == BABYAI_TRAIN
    models = load_models(folder)
    assert models.describer is not None and models.separator is not None


def test_tokenizer_is_trained_on_all_train_text_and_shared_by_annotation_settings(
    tmp_path: Path,
) -> None:
    train = synthetic_episodes(10)
    marked = [
        replace(
            e,
            goal=f"{e.goal} zanzibar",
            subtasks=tuple(replace(s, instruction=f"quokka {s.instruction}") for s in e.subtasks),
        )
        for e in train
    ]
    vocabularies = []
    for ann in (10, 100):
        config = load_config("tiny", [f"data.ann_percent={ann}"])
        prepare_run(config, tmp_path / str(ann), train=marked, valid={}, spaces=SPACES)
        tokenizer = load_tokenizer(tmp_path / str(ann) / "tokenizer.json")
        assert tokenizer.tokenize("zanzibar") == ["▁zanzibar"]  # goals are train text
        assert tokenizer.tokenize("quokka") == ["▁quokka"]  # so are all instructions
        vocabularies.append(tokenizer.get_vocab())
    assert vocabularies[0] == vocabularies[1]


def test_synthetic_pipeline_learns_boundaries_actions_and_plans(synthetic_run: Path) -> None:
    metrics = json.loads((synthetic_run / "metrics.json").read_text())
    assert metrics["separator"]["valid"]["f1"] > 0.9
    assert metrics["segment"]["all"]["f1"] > 0.9
    assert metrics["skills"]["valid"]["z_from_q"]["action_accuracy"] > 0.8
    assert metrics["prior"]["valid"]["z_from_prior_plan"]["action_accuracy"] > 0.7
    assert metrics["describer"]["valid"]["exact_match"] > 0.2  # an untrained one gets 0


def test_finished_stages_are_skipped_and_stages_run_alone(
    tmp_path: Path, synthetic_run: Path
) -> None:
    copy = tmp_path / "run"
    shutil.copytree(synthetic_run, copy)
    config = load_config("tiny", SYNTHETIC_OVERRIDES)
    before = json.loads((copy / "metrics.json").read_text())
    train, valid = synthetic_episodes(48, seed=0), {"valid": synthetic_episodes(12, seed=1)}
    started = time.perf_counter()
    after = run_stages(config, copy, train=train, valid=valid, spaces=SPACES)
    assert after == before and time.perf_counter() - started < 20
    shutil.rmtree(copy / "prior")
    del after["prior"]
    (copy / "metrics.json").write_text(json.dumps(after))
    again = run_stages(config, copy, ["prior"], train=train, valid=valid, spaces=SPACES)
    assert "prior" in again and (copy / "prior" / "model.safetensors").is_file()


def test_a_stage_without_its_predecessor_fails_clearly(tmp_path: Path) -> None:
    config = load_config("tiny")
    train = synthetic_episodes(8)
    with pytest.raises(RunError, match="segment stage"):
        run_stages(config, tmp_path / "a", ["skills"], train=train, valid={}, spaces=SPACES)
    with pytest.raises(RunError, match="'skills' stage"):
        run_stages(config, tmp_path / "b", ["prior"], train=train, valid={}, spaces=SPACES)
    with pytest.raises(RunError, match="'separator' stage"):
        run_stages(config, tmp_path / "c", ["segment"], train=train, valid={}, spaces=SPACES)


def test_another_configuration_in_the_same_folder_is_refused(tmp_path: Path) -> None:
    train = synthetic_episodes(8)
    config = load_config("tiny", ["separator.epochs=1"])
    run_stages(config, tmp_path, ["separator"], train=train, valid={}, spaces=SPACES)
    changed = load_config("tiny", ["separator.epochs=1", "skills.beta=0.5"])
    with pytest.raises(RunError, match=r"skills\.beta: 0\.01 -> 0\.5"):
        run_stages(changed, tmp_path, ["separator"], train=train, valid={}, spaces=SPACES)
    moved = load_config("tiny", ["separator.epochs=1", "trainer.log_every=5"])
    run_stages(moved, tmp_path, ["separator"], train=train, valid={}, spaces=SPACES)


def test_missing_train_store_and_unknown_stage_fail_clearly(tmp_path: Path) -> None:
    with pytest.raises(RunError, match=r"data\.train is empty"):
        run_stages(load_config("tiny"), tmp_path / "x")
    with pytest.raises(ValueError, match="unknown stage"):
        run_stages(load_config("tiny"), tmp_path / "y", ["nonsense"])


def test_ends_and_boundary_scores() -> None:
    import numpy as np

    assert ends_from_probabilities(np.array([0.1, 0.9, 0.2, 0.7, 0.1]), 0.5) == (1, 3, 4)
    assert ends_from_probabilities(np.array([0.1, 0.9]), 0.5) == (1,)
    exact = boundary_scores([(1, 5, 9)], [(2, 5, 9)])
    assert exact["precision"] == exact["recall"] == 0.5
    near = boundary_scores([(1, 5, 9)], [(2, 5, 9)], tolerance=1)
    assert near["f1"] == 1.0
    assert boundary_scores([(9,)], [(9,)])["boundaries"] == 0.0
