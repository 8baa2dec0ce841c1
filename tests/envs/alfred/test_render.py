"""The top-down render writes a PNG."""

from __future__ import annotations

from pathlib import Path

from slhsp.envs.alfred.paths import TrialRef
from slhsp.envs.alfred.render import render_trial
from slhsp.envs.alfred.scene import SceneLibrary
from tests.envs.alfred.conftest import TOY_TASK, TOY_TRIAL


def test_render_writes_a_png(toy_library: SceneLibrary, tmp_path: Path) -> None:
    trial = toy_library.trial(TrialRef("train", TOY_TASK, TOY_TRIAL))
    out = render_trial(toy_library.scene(trial.floor_plan), trial, tmp_path / "map.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
