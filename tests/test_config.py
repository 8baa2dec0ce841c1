"""Configuration: defaults, presets, files, overrides and their errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from slhsp.config import AgentConfig, Config, ConfigError, load_config, save_config


def test_defaults_validate() -> None:
    config = load_config()
    assert isinstance(config, Config)
    assert config.skills.beta == 0.01


def test_overrides_are_typed() -> None:
    config = load_config(None, ["skills.beta=0.02", "data.ann_percent=5", "seed=3"])
    assert config.skills.beta == 0.02 and config.data.ann_percent == 5.0 and config.seed == 3


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("skills.betta=1", "unknown key"),
        ("nosuch.x=1", "not a config section"),
        ("data.ann_percent=150", "less than or equal"),
        ("seed", "key=value"),
        ("model.d_model=abc", "d_model"),
    ],
)
def test_bad_overrides_fail_clearly(override: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_config(None, [override])


def test_file_round_trip(tmp_path: Path) -> None:
    config = load_config(None, ["model.z_dim=7"])
    path = tmp_path / "config.yaml"
    save_config(config, path)
    assert load_config(str(path)) == config


def test_unknown_preset_and_bad_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="unknown preset"):
        load_config("nonexistent-preset")
    bad = tmp_path / "bad.yaml"
    bad.write_text("model: [1, 2")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(str(bad))
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(str(tmp_path / "missing.yaml"))


def test_dotted_overrides_reach_the_validation_splits() -> None:
    from slhsp.config import load_config

    config = load_config(
        "tiny", ["data.valid.valid_seen=a.npz", "data.valid.valid_unseen=b.npz", "data.train=t"]
    )
    assert config.data.valid == {"valid_seen": "a.npz", "valid_unseen": "b.npz"}


def test_a_baseline_run_written_before_its_own_sections_reads_them_from_the_old_ones(
    tmp_path: Path,
) -> None:
    import warnings

    import yaml

    from slhsp.config import load_config, read_run_config, save_config

    config = load_config("tiny", ["method=pseudo_label", "skills.lr=0.003", "describer.epochs=7"])
    save_config(config, tmp_path / "config.yaml")
    values = yaml.safe_load((tmp_path / "config.yaml").read_text())
    del values["policy"], values["labeler"]
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(values))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        old = read_run_config(tmp_path / "config.yaml")
    assert any("policy settings are read from skills" in str(w.message) for w in caught)
    assert old.policy.lr == 0.003 and old.labeler.epochs == 7


def test_unknown_methods_and_environments_name_the_known_ones() -> None:
    from slhsp.config import ConfigError, load_config

    with pytest.raises(ConfigError, match="methods: slhsp, seq2seq"):
        load_config("tiny", ["method=nope"])
    with pytest.raises(ConfigError, match="environments: babyai, alfred"):
        load_config("tiny", ["data.env=nope"])


def test_a_preset_lays_its_values_over_its_base() -> None:
    plus, cpu = load_config("cpu-plus"), load_config("cpu")
    assert plus.data.step_texts == "templates" and cpu.data.step_texts == "annotations"
    # everything the preset does not set is its base's, section by section
    assert plus.data.model_dump(exclude={"step_texts"}) == cpu.data.model_dump(
        exclude={"step_texts"}
    )
    assert plus.prior == cpu.prior
    # cpu's describer writes the plan in its decoder (session 26); cpu-plus keeps the paper's
    # input and the step count it was measured with
    before = {"history": "input", "epochs": 8, "decay_epoch": 6, "max_steps": 4100}
    assert plus.describer == cpu.describer.model_copy(update=before)
    assert cpu.describer.history == "decoder" and load_config("paper").describer.history == "input"
    assert cpu.agent.plan_beams == 4 and plus.agent.plan_beams == 1  # session 27
    before = {"arrival": "separator", "arguments_afford": False, "arguments_named": False}
    assert plus.agent == cpu.agent.model_copy(  # session 31: cpu's agent before it
        update={"plan_beams": 1, "replan_unreached": 0, **before}
    )
    assert cpu.agent.arrival == "in_reach_only" and cpu.agent.replan_unreached == 2
    assert load_config("paper").agent == AgentConfig()  # the paper's agent
    assert load_config("paper").agent.plan_beams == 1
    changed = {k for k, v in plus.model_dump().items() if v != cpu.model_dump()[k]}
    assert changed == {"data", "describer", "agent"}
    # every preset trains the separator and the skill VAE in the paper's float32; bfloat16 is an
    # override (trainer.precision), except for the cpu presets' T5s and skill prior (auto)
    presets = ("paper", "cpu", "babyai", "demo", "tiny", "cpu-plus", "cpu-retrieval", "cpu-beyond")
    for preset in presets:
        config = load_config(preset)
        assert config.trainer.precision == "fp32"
        assert config.separator.precision is config.skills.precision is None
        assert config.policy.precision is None
        own = {config.describer.precision, config.labeler.precision, config.prior.precision}
        assert own == ({"auto"} if preset.startswith("cpu") else {None}), preset
    assert load_config("cpu", ["trainer.precision=auto"]).trainer.precision == "auto"
    assert load_config("cpu", ["describer.precision=fp32"]).describer.precision == "fp32"


def test_a_file_base_is_found_beside_it_and_bad_bases_fail_clearly(tmp_path: Path) -> None:
    (tmp_path / "mine.yaml").write_text("base: cpu\nskills:\n  beta: 0.05\n")
    (tmp_path / "child.yaml").write_text("base: mine.yaml\nseed: 3\n")
    child = load_config(str(tmp_path / "child.yaml"))
    assert child.seed == 3 and child.skills.beta == 0.05 and child.skills.epochs == 8
    (tmp_path / "loop.yaml").write_text("base: loop.yaml\n")
    with pytest.raises(ConfigError, match="at most"):
        load_config(str(tmp_path / "loop.yaml"))
    (tmp_path / "list.yaml").write_text("base: [cpu]\n")
    with pytest.raises(ConfigError, match="names one preset"):
        load_config(str(tmp_path / "list.yaml"))


def test_cpu_scene_is_cpu_plus_with_the_low_level_for_the_scene_navigator() -> None:
    scene, plus = load_config("cpu-scene"), load_config("cpu-plus")
    assert scene.separator.hindsight and not plus.separator.hindsight
    assert scene.data.renavigated == "data/alfred/train-scene.npz" and plus.data.renavigated == ""
    assert scene.skills.max_steps == 3288  # cpu's own skill steps on ALFRED train
    assert scene.describer.delexicalize and not plus.describer.delexicalize
    changed = {k for k, v in scene.model_dump().items() if v != plus.model_dump()[k]}
    assert changed == {"data", "separator", "skills", "describer"}
    for paper in ("paper", "cpu", "babyai", "demo", "tiny"):
        config = load_config(paper)
        assert not config.separator.hindsight and config.data.renavigated == ""
        assert not config.describer.delexicalize
        assert config.describer.kind == "t5"
        assert not config.describer.affordances and not config.agent.replan_steps


def test_cpu_retrieval_is_cpu_scene_with_the_describer_by_retrieval() -> None:
    retrieval, scene = load_config("cpu-retrieval"), load_config("cpu-scene")
    assert retrieval.describer.kind == "retrieval" and scene.describer.kind == "t5"
    assert retrieval.describer.neighbours == 5 and retrieval.describer.delexicalize
    # since session 22: the affordance rules and replanning every step the room lacks
    assert retrieval.describer.affordances and retrieval.agent.replan_steps
    assert not scene.describer.affordances and not scene.agent.replan_steps
    changed = {k for k, v in retrieval.model_dump().items() if v != scene.model_dump()[k]}
    assert changed == {"describer", "agent"}


def test_cpu_beyond_is_cpu_retrieval_with_the_cpu_agent_and_feasible_moves() -> None:
    beyond, retrieval, cpu = (load_config(p) for p in ("cpu-beyond", "cpu-retrieval", "cpu"))
    changed = {k for k, v in beyond.model_dump().items() if v != retrieval.model_dump()[k]}
    assert changed == {"agent"}  # evaluation-time settings only: the same training
    session31 = ("arrival", "arguments_afford", "arguments_named", "replan_unreached")
    assert all(getattr(beyond.agent, k) == getattr(cpu.agent, k) for k in session31)
    assert beyond.agent.feasible_moves and not retrieval.agent.feasible_moves
    assert (beyond.agent.max_subtask_steps, retrieval.agent.max_subtask_steps) == (100, 60)
    assert beyond.agent.replan_steps and beyond.agent.plan_beams == 1  # cpu-retrieval's
    for preset in ("paper", "cpu", "babyai", "demo", "tiny", "cpu-plus", "cpu-scene"):
        assert not load_config(preset).agent.feasible_moves, preset
