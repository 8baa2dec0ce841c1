"""Training the baselines: run folders, learning, reuse of finished stages, pseudo labels."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from slhsp.baselines.agent import load_baseline
from slhsp.baselines.methods import STAGES as BASELINE_STAGES
from slhsp.baselines.stages import PSEUDO_LABELS, policy_examples, train_baseline
from slhsp.config import load_config, read_run_config
from slhsp.training.run import RunError, Spaces
from slhsp.training.stages import prepare_run
from slhsp.training.synthetic import SPACE, SPEC
from tests.baselines.helpers import (
    SYNTHETIC_OVERRIDES,
    SYNTHETIC_TRAIN,
    SYNTHETIC_VALID,
    baseline_config,
    train_quietly,
)

SPACES = Spaces(SPEC, SPACE)


def _metrics(folder: Path) -> dict:
    return json.loads((folder / "metrics.json").read_text())


@pytest.mark.parametrize("method", BASELINE_STAGES)
def test_a_baseline_run_folder_is_laid_out_as_slhsp_s(
    synthetic_baselines: dict[str, Path], method: str
) -> None:
    folder = synthetic_baselines[method]
    assert read_run_config(folder / "config.yaml").method == method
    for name in ("split.json", "tokenizer.json", "spaces.json"):
        assert (folder / name).is_file()
    assert list(_metrics(folder)) == list(BASELINE_STAGES[method])
    for stage in BASELINE_STAGES[method]:
        if stage not in ("segment", "labels"):
            assert (folder / stage / "model.safetensors").is_file(), stage
    assert {"time_s", "train_examples"} <= set(_metrics(folder)["policy"])


@pytest.mark.parametrize("method", BASELINE_STAGES)
def test_the_policy_fits_its_training_episodes(
    synthetic_baselines: dict[str, Path], method: str
) -> None:
    agent = load_baseline(synthetic_baselines[method], method)
    predictions = agent.teacher_forced(SYNTHETIC_TRAIN, "plan")
    right = np.concatenate(
        [a == e.actions for (a, _), e in zip(predictions, SYNTHETIC_TRAIN, strict=True)]
    )
    expert = np.concatenate([e.actions for e in SYNTHETIC_TRAIN])
    majority = np.bincount(expert).max() / len(expert)  # always the commonest action
    assert right.mean() > majority + 0.2, (method, right.mean(), majority)
    valid = _metrics(synthetic_baselines[method])["policy"]["valid"]
    figure = valid["goal" if method == "seq2seq" else "plan"]["v_exact"]
    assert 0.0 <= figure <= 100.0


def test_finished_stages_are_skipped_and_a_removed_stage_is_retrained_alike(
    synthetic_baselines: dict[str, Path], tmp_path: Path
) -> None:
    source = synthetic_baselines["seq2seq2seq"]
    folder = tmp_path / "copy"
    shutil.copytree(source, folder)
    config = baseline_config("seq2seq2seq", SYNTHETIC_OVERRIDES)
    data = {"train": SYNTHETIC_TRAIN, "valid": {"valid": SYNTHETIC_VALID}, "spaces": SPACES}
    started = time.perf_counter()
    train_quietly(config, folder, **data)
    assert time.perf_counter() - started < 5 and _metrics(folder) == _metrics(source)
    shutil.rmtree(folder / "policy")
    train_baseline(config, folder, stages=["policy"], log=lambda line: None, **data)
    assert (folder / "policy" / "model.safetensors").read_bytes() == (
        source / "policy" / "model.safetensors"
    ).read_bytes()


def test_a_stage_needing_an_earlier_one_names_it(tmp_path: Path) -> None:
    config = load_config("tiny", ["method=pseudo_label"])
    data = {"train": SYNTHETIC_TRAIN, "valid": {}, "spaces": SPACES}
    with pytest.raises(RunError, match="labeler"):
        train_baseline(config, tmp_path, stages=["labels"], log=lambda line: None, **data)


def test_unknown_stages_and_methods_are_rejected(tmp_path: Path) -> None:
    data = {"train": SYNTHETIC_TRAIN, "valid": {}, "spaces": SPACES}
    with pytest.raises(ValueError, match="not a baseline"):
        train_baseline(load_config("tiny"), tmp_path, **data)
    with pytest.raises(ValueError, match="no stage"):
        train_baseline(load_config("tiny", ["method=seq2seq"]), tmp_path, stages=["labeler"])


def test_pseudo_labels_name_the_unannotated_trajectories_and_real_labels_are_kept(
    synthetic_baselines: dict[str, Path],
) -> None:
    folder = synthetic_baselines["pseudo_label"]
    config = load_config("tiny", ["method=pseudo_label", *SYNTHETIC_OVERRIDES])
    run = prepare_run(config, folder, SYNTHETIC_TRAIN, {}, SPACES, log=lambda line: None)
    records = json.loads((folder / PSEUDO_LABELS).read_text())["episodes"]
    ann = run.split.ann
    assert ann and set(records) == {
        e.episode_id for e in SYNTHETIC_TRAIN if e.trajectory_id not in ann
    }
    segments = json.loads((folder / "segments.json").read_text())["ends"]
    for episode_id, record in records.items():
        assert record["ends"] == segments[episode_id]
        assert len(record["labels"]) == len(record["ends"])
    by_steps = {id(e.observations): e for e in SYNTHETIC_TRAIN}  # examples share the arrays
    examples = policy_examples(run)
    assert sorted(by_steps[id(x.observations)].episode_id for x in examples) == sorted(
        e.episode_id for e in SYNTHETIC_TRAIN
    )
    for example in examples:
        episode = by_steps[id(example.observations)]
        (texts,) = example.texts
        if episode.trajectory_id in ann:  # the real segmentation and plan texts
            assert example.ends == tuple(s.end for s in episode.subtasks)
            assert texts == tuple(run.text_ids(s.plan_text or "") for s in episode.subtasks)
        else:
            record = records[episode.episode_id]
            assert list(example.ends) == record["ends"]
            assert texts == tuple(run.text_ids(label) for label in record["labels"])
    labeler = _metrics(folder)["labeler"]["valid"]
    assert 0.0 <= labeler["exact_match"] <= 1.0 and labeler["segments"] > 0
    assert _metrics(folder)["labels"]["episodes"] == len(records)


def test_pseudo_labels_cover_renavigated_trajectories_too(
    synthetic_baselines: dict[str, Path], tmp_path: Path
) -> None:
    from slhsp.data.store import save_episodes
    from tests.training.fixtures import renavigated_copies

    store = save_episodes(tmp_path / "renav.npz", renavigated_copies(SYNTHETIC_TRAIN, keep=2))
    overrides = [*SYNTHETIC_OVERRIDES, f"data.renavigated={store}", "describer.kind=retrieval"]
    config = baseline_config("pseudo_label", overrides)
    folder = tmp_path / "run"
    shutil.copytree(synthetic_baselines["pseudo_label"] / "separator", folder / "separator")
    data = {"train": SYNTHETIC_TRAIN, "valid": {"valid": SYNTHETIC_VALID}, "spaces": SPACES}
    train_quietly(config, folder, **data)
    records = json.loads((folder / PSEUDO_LABELS).read_text())["episodes"]
    # a renavigated copy is labelled exactly when its expert trajectory is outside the ann subset
    renavigated = sorted(key.removesuffix("+scene") for key in records if key.endswith("+scene"))
    assert renavigated and renavigated == sorted(k for k in records if not k.endswith("+scene"))
    labels = _metrics(folder)["labels"]
    assert labels["episodes"] == len(records) and labels["segments_that_are_true_subtasks"] >= 0
