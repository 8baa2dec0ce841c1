"""On the real ALFRED data: scene reconstruction, expert replays, episodes, render."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slhsp.envs.alfred.env import AlfredEnv
from slhsp.envs.alfred.episodes import build_episodes
from slhsp.envs.alfred.render import render_trial
from slhsp.envs.alfred.replay import replay_split
from slhsp.envs.alfred.scene import SceneLibrary, expert_poses
from slhsp.envs.alfred.view import VOCAB_SIZES

pytestmark = pytest.mark.alfred


def test_scene_reconstruction(library: SceneLibrary) -> None:
    scene = library.scene("FloorPlan308")  # a valid_unseen floor plan
    assert scene.layout_cells < scene.num_cells
    names = {scene.static_ids[i].split("|")[0] for i in range(scene.num_static)}
    assert {"DeskLamp", "Desk", "Bed"} <= names
    for ref in library.floor_plan_refs("FloorPlan308")[:20]:
        for gx, gz, _, _ in expert_poses(library.trial(ref)):
            assert scene.cell_of(gx, gz) >= 0


@pytest.mark.parametrize("split", ["train", "valid_seen", "valid_unseen"])
def test_expert_replays_reach_their_goals(alfred_root: Path, split: str) -> None:
    report = replay_split(split, alfred_root, limit=40, progress=False)
    summary = report.to_dict()
    assert summary["trials"] == 40
    assert summary["goal_success"] >= 0.975, report.failures()
    assert summary["action_success"] >= 0.99


@pytest.mark.slow
@pytest.mark.parametrize("split", ["train", "valid_seen", "valid_unseen"])
def test_full_split_replay_reaches_995_percent(alfred_root: Path, split: str) -> None:
    report = replay_split(split, alfred_root, workers=2, progress=False)
    summary = report.to_dict()
    assert summary["goal_success"] >= 0.995, report.failures()[:20]
    assert summary["subgoal_success_all"] >= 0.995  # ALFRED's checks


@pytest.mark.slow
@pytest.mark.parametrize(("split", "navigator", "least"), [
    ("valid_unseen", "expert", 1.0), ("valid_seen", "expert", 1.0), ("train", "expert", 0.995),
    ("valid_unseen", "pose", 0.995), ("valid_seen", "pose", 0.995), ("train", "pose", 0.99),
    ("valid_unseen", "scene", 0.90), ("valid_seen", "scene", 0.90), ("train", "scene", 0.90),
])  # fmt: skip
def test_full_split_ceilings(alfred_root: Path, split: str, navigator: str, least: float) -> None:
    from slhsp.evaluation.ceiling import ceiling

    summary, _ = ceiling(split, navigator, alfred_root, workers=2, progress=False)
    assert summary["goal_success"] >= least


def test_episodes_reset_reproduces_the_recorded_view(
    alfred_root: Path, library: SceneLibrary
) -> None:
    report = build_episodes("valid_unseen", alfred_root, limit=6, progress=False)
    assert len(report.episodes) >= 18 and report.skipped == []
    for episode in report.episodes:
        assert (episode.observations < np.array(VOCAB_SIZES)).all()
    env = AlfredEnv(library)
    for episode in report.episodes[::3]:
        assert np.array_equal(env.reset(episode), episode.observations[0])
        for t in range(len(episode)):
            result = env.step(int(episode.actions[t]), int(episode.action_args[t]))
            if t + 1 < len(episode):
                assert np.array_equal(result.observation, episode.observations[t + 1])
        assert env.goal_reached()


def test_render_a_real_trial(library: SceneLibrary, tmp_path: Path) -> None:
    ref = library.refs("valid_seen")[0]
    trial = library.trial(ref)
    out = render_trial(library.scene(trial.floor_plan), trial, tmp_path / "trial.png")
    assert out.stat().st_size > 20_000
