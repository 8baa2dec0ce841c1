"""Beyond the paper: p(z | g, o_m) (``prior.observation``), trained by Algorithm 2 beside the
paper's stages and read by the offline evaluation and the online agent with the observation each
subtask starts at; and the grounded describer (``describer.grounded``), trained on the expert's
groundings and planning in closed loop."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from slhsp.agent import HierarchicalAgent
from slhsp.agent.method import SLHSP, STAGES
from slhsp.agent.teacher_forcing import slhsp_teacher_forced
from slhsp.config import load_config
from slhsp.evaluation.online import run_tasks
from slhsp.training.reuse import reuse_stages
from slhsp.training.run import RunError, Spaces, load_models
from slhsp.training.stages import run_stages
from slhsp.training.synthetic import SPACE, SPEC, SyntheticEnv, synthetic_episodes
from tests.training import fixtures
from tests.training.fixtures import SYNTHETIC_OVERRIDES

synthetic_run = fixtures.synthetic_run
TRAIN, VALID = synthetic_episodes(48, seed=0), {"valid": synthetic_episodes(12, seed=1)}


def retrained(synthetic_run: Path, out: Path, stage: str, *overrides: str) -> Path:
    """The synthetic run with ``stage`` retrained under ``overrides`` (the others reused)."""
    config = load_config("tiny", [*SYNTHETIC_OVERRIDES, *overrides])
    reused = reuse_stages(synthetic_run, out, config, SLHSP)
    assert set(reused) == set(STAGES) - {stage}
    run_stages(config, out, train=TRAIN, valid=VALID, spaces=Spaces(SPEC, SPACE))
    return out


def test_observation_prior_trains_and_drives_the_agent(synthetic_run: Path, tmp_path: Path) -> None:
    run = retrained(synthetic_run, tmp_path / "run", "prior", "prior.observation=true")
    metrics = json.loads((run / "metrics.json").read_text())["prior"]["valid"]
    assert metrics["z_from_prior_plan"]["action_accuracy"] > 0.7
    models = load_models(run, "cpu", ("skills", "prior"))
    assert models.prior is not None and models.prior.reads_observation
    episodes = VALID["valid"]
    predictions = slhsp_teacher_forced(models, episodes, "plan")
    assert [len(a) for a, _ in predictions] == [len(e) for e in episodes]
    # the skill of each subtask depends on its start observation
    first = episodes[0]
    text_ids = models.tokenizer.encode(first.subtasks[0].plan_text or "")
    text = torch.as_tensor([text_ids, text_ids])
    starts = torch.as_tensor(np.stack([first.observations[0], episodes[1].observations[3]]))
    z = models.prior(text, torch.ones_like(text, dtype=torch.bool), starts.long()).mean
    assert not torch.allclose(z[0], z[1])
    agent = HierarchicalAgent.load(run)
    results = run_tasks(agent, [SyntheticEnv() for _ in episodes], episodes)
    assert len(results) == len(episodes) and all(r.steps > 0 for r in results)


def test_grounded_describer_trains_and_plans_in_closed_loop(
    synthetic_run: Path, tmp_path: Path
) -> None:
    # with the fixture's constant lr 0.005 some seeds' grounded describer plans nothing (valid
    # exact match 0.0 on seed 10 of 0-14, 0.11 on seed 13, with torch's dropout; 0.0 on seed 0
    # with the fast one); decayed from 0.002 it reaches 0.24-0.47 on seeds 0, 1, 10 and 13
    run = retrained(
        synthetic_run, tmp_path / "run", "describer",
        "describer.grounded=true", "describer.lr=0.002", "describer.lr_final=0.0005",
    )  # fmt: skip
    metrics = json.loads((run / "metrics.json").read_text())["describer"]
    # retries of failed instructions are extra examples beside one per instruction and end
    plain = json.loads((synthetic_run / "metrics.json").read_text())["describer"]
    assert metrics["train_examples"] > plain["train_examples"]
    assert metrics["valid"]["exact_match"] > 0.2  # an untrained one gets 0
    agent = HierarchicalAgent.load(run)
    assert agent.planner is not None and agent.planner.grounded
    episodes = VALID["valid"]
    state = agent.start([e.goal for e in episodes])
    assert state.grounding is not None and state.planned == [[] for _ in episodes]
    results = run_tasks(agent, [SyntheticEnv() for _ in episodes], episodes)
    assert any(r.instructions for r in results)


def test_delexicalised_describer_needs_an_environment_with_a_lexicon(
    synthetic_run: Path, tmp_path: Path
) -> None:
    with pytest.raises(RunError, match="no lexicon"):
        retrained(synthetic_run, tmp_path / "run", "describer", "describer.delexicalize=true")
