"""An experiment's stores: the renavigated train store of a preset that learns from one."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from slhsp.data.store import load_episodes
from slhsp.experiments.registry import RunSpec
from slhsp.experiments.setup import RENAVIGATED_STORES, Setup, prepare_stores
from tests.envs.alfred.conftest import write_toy_root


def perturbed_preset(folder: Path) -> str:
    """``cpu`` learning from perturbed arrivals, as a preset file."""
    path = folder / "cpu-perturbed.yaml"
    data = {"renavigated": "data/alfred/train-perturbed.npz", "renavigation": "perturbed"}
    path.write_text(yaml.safe_dump({"data": data}))
    return str(path)


@pytest.mark.parametrize("kind", ["scene", "perturbed"])
def test_a_preset_builds_and_names_its_renavigated_store(kind: str, tmp_path: Path) -> None:
    root = write_toy_root(tmp_path / "alfred")
    preset = "cpu-scene" if kind == "scene" else perturbed_preset(tmp_path)
    setup = Setup(
        "alfred", preset, out=tmp_path / "results", alfred_root=str(root),
        data_dir=tmp_path / "data", progress=False, workers=1,
    )  # fmt: skip
    expected = (tmp_path / "data" / RENAVIGATED_STORES[kind]).resolve()
    assert setup.renavigated_store() == expected
    for store in setup.stores().values():  # the toy root has train only: stand-ins
        store.parent.mkdir(parents=True, exist_ok=True)
        store.touch()
    lines: list[str] = []
    prepare_stores(setup, lines.append)
    renavigated = load_episodes(expected)
    assert renavigated and all(e.info["source_trajectory"] for e in renavigated)
    assert all(e.trajectory_id.endswith(f"+{kind}") for e in renavigated)
    assert any("renavigation_failed: 0" in line for line in lines)
    run = RunSpec("slhsp", 10, 10)
    assert setup.config(run).data.renavigated == str(expected)
    plain = Setup("alfred", "cpu-plus", out=tmp_path / "results", data_dir=tmp_path / "data")
    assert plain.renavigated_store() is None and plain.config(run).data.renavigated == ""
