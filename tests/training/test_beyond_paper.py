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


def test_a_prior_that_reads_the_next_instruction_trains_and_is_handed_it_online(
    synthetic_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from slhsp.agent.skills import SkillController
    from slhsp.evaluation.offline import evaluate_offline

    run = retrained(synthetic_run, tmp_path / "run", "prior", "prior.following=true")
    metrics = json.loads((run / "metrics.json").read_text())["prior"]["valid"]
    models = load_models(run, "cpu", ("skills", "prior"))
    assert models.prior is not None and models.prior.reads_following
    episodes = VALID["valid"]
    # the teacher-forced figures read the texts the prior stage's figures read
    predict = lambda eps, s: slhsp_teacher_forced(models, eps, s)  # noqa: E731
    (result,) = evaluate_offline(predict, episodes, ["plan"])
    assert result.metrics["v_exact"] == pytest.approx(
        100 * metrics["z_from_prior_plan"]["exact_accuracy"]
    )
    handed: list[tuple[list[str], list[str | None]]] = []
    condition = SkillController.condition

    def spy(self, rows, which, goals, instructions, observations, following=None):  # type: ignore[no-untyped-def]
        handed.append((list(instructions), list(following or [])))
        condition(self, rows, which, goals, instructions, observations, following)

    monkeypatch.setattr(SkillController, "condition", spy)
    agent = HierarchicalAgent.load(run)
    assert agent.controller.reads_following
    plans = [[s.plan_text or "" for s in e.subtasks] for e in episodes[:2]]
    state = agent.start([e.goal for e in episodes[:2]])
    agent.set_plans(state, plans)
    agent.act(state, [SyntheticEnv().reset(e) for e in episodes[:2]])
    assert handed == [([p[0] for p in plans], [p[1] if len(p) > 1 else None for p in plans])]
    assert not HierarchicalAgent.load(synthetic_run).controller.reads_following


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
    synthetic_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # ALFRED and BabyAI have one; an environment without one is refused with a clear error
    monkeypatch.setattr("slhsp.training.run.environment_lexicon", lambda env: None)
    with pytest.raises(RunError, match="no lexicon"):
        retrained(synthetic_run, tmp_path / "run", "describer", "describer.delexicalize=true")


def test_hindsight_separator_segments_d_and_leaves_the_online_head(tmp_path: Path) -> None:
    config = load_config("tiny", [*SYNTHETIC_OVERRIDES, "separator.hindsight=true"])
    out = tmp_path / "run"
    run_stages(
        config, out, ("separator", "segment"), train=TRAIN, valid=VALID,
        spaces=Spaces(SPEC, SPACE),
    )  # fmt: skip
    boundary = json.loads((out / "boundary.json").read_text())
    assert 0 < boundary["segment_threshold"] < 1 and boundary["segment_f1"] > 0.5
    separator = json.loads((out / "metrics.json").read_text())["separator"]["valid"]
    assert separator["hindsight_f1"] > 0.5 and "hindsight_recall" in separator
    models = load_models(out, "cpu", ("separator",))
    assert models.separator is not None and models.separator.hindsight is not None
    # the online agent's separator is the causal end head: a step's end logit does not move
    # when a later step changes, while its hindsight logit, read one step later, does
    episode = TRAIN[0]
    obs = torch.as_tensor(episode.observations[None]).long()
    actions = torch.as_tensor(episode.actions[None])
    arguments = torch.as_tensor(episode.action_args[None])
    valid = torch.ones_like(actions, dtype=torch.bool)
    goal = torch.as_tensor([models.tokenizer.encode(episode.goal)])
    goal_mask = torch.ones_like(goal, dtype=torch.bool)
    changed = actions.clone()
    changed[0, 3] = (changed[0, 3] + 1) % SPACE.num_actions
    with torch.no_grad():
        before = models.separator.features(obs, actions, arguments, valid, goal, goal_mask)
        after = models.separator.features(obs, changed, arguments, valid, goal, goal_mask)
        head = models.separator.head
        assert torch.allclose(head(before)[0, :3], head(after)[0, :3])
        late_before = models.separator.hindsight_logits(before)
        late_after = models.separator.hindsight_logits(after)
    assert not torch.allclose(late_before[0, 2], late_after[0, 2])
    segments = json.loads((out / "segments.json").read_text())["ends"]
    assert len(segments) == len({e.trajectory_id for e in TRAIN})


def test_renavigated_trajectories_feed_segmentation_skills_and_prior(
    synthetic_run: Path, tmp_path: Path
) -> None:
    from slhsp.data.store import save_episodes

    store = save_episodes(tmp_path / "renav.npz", fixtures.renavigated_copies(TRAIN, keep=2))
    out = tmp_path / "run"
    config = load_config("tiny", [*SYNTHETIC_OVERRIDES, f"data.renavigated={store}"])
    reused = reuse_stages(synthetic_run, out, config, SLHSP)
    assert set(reused) == {"separator", "describer"}  # the renavigated data reach no other
    run_stages(config, out, train=TRAIN, valid=VALID, spaces=Spaces(SPEC, SPACE))
    metrics = json.loads((out / "metrics.json").read_text())
    plain = json.loads((synthetic_run / "metrics.json").read_text())
    trajectories = len({e.trajectory_id for e in TRAIN})
    assert metrics["segment"]["episodes"] == 2 * trajectories
    assert metrics["segment"]["renavigated"]["boundaries"] > 0
    assert metrics["skills"]["train_trajectories"] == 2 * plain["skills"]["train_trajectories"]
    subtasks = sum(len(e.subtasks) for e in TRAIN)
    assert metrics["prior"]["train_skills"] == plain["prior"]["train_skills"] + subtasks
    segments = json.loads((out / "segments.json").read_text())["ends"]
    assert sum(key.endswith("+scene") for key in segments) == trajectories


def test_renavigated_store_of_other_trajectories_is_refused(tmp_path: Path) -> None:
    from dataclasses import replace

    from slhsp.data.store import save_episodes

    foreign = [
        replace(e, info={**e.info, "source_trajectory": "elsewhere/" + e.trajectory_id})
        for e in fixtures.renavigated_copies(TRAIN[:2], keep=2)
    ]
    store = save_episodes(tmp_path / "renav.npz", foreign)
    config = load_config("tiny", [*SYNTHETIC_OVERRIDES, f"data.renavigated={store}"])
    with pytest.raises(RunError, match=r"renavigate no trajectory of data\.train"):
        run_stages(config, tmp_path / "run", ("separator",), train=TRAIN, valid=VALID,
                   spaces=Spaces(SPEC, SPACE))  # fmt: skip


def test_retrieval_describer_is_a_stage_without_optimisation_and_plans_online(
    synthetic_run: Path, tmp_path: Path
) -> None:
    run = retrained(synthetic_run, tmp_path / "run", "describer", "describer.kind=retrieval")
    metrics = json.loads((run / "metrics.json").read_text())["describer"]
    # it holds one plan per annotated episode; the synthetic goals name their plan exactly
    assert metrics["train_examples"] == len(load_models(run, "cpu", ("describer",)).describer
                                            .plans())  # type: ignore[union-attr]  # fmt: skip
    assert metrics["valid"]["exact_match"] > 0.5
    done = json.loads((run / "describer" / "done.json").read_text())
    assert done["steps"] == 0 and len(done["sha256"]) == 64
    agent = HierarchicalAgent.load(run)
    assert agent.planner is not None and not agent.planner.grounded
    episodes = VALID["valid"]
    results = run_tasks(agent, [SyntheticEnv() for _ in episodes], episodes)
    assert all(r.instructions for r in results)


def test_replanning_puts_another_instruction_in_place_of_a_refused_one(
    synthetic_run: Path, tmp_path: Path
) -> None:
    from slhsp.config import AgentConfig

    run = retrained(synthetic_run, tmp_path / "run", "describer", "describer.kind=retrieval")
    episodes = VALID["valid"][:1]
    off = HierarchicalAgent.load(run)
    state = off.start([e.goal for e in episodes])
    off.plan(state)
    first = state.instructions[0]
    assert first is not None and off.replan(state, 0, first) is None  # agent.replan_absent off
    agent = HierarchicalAgent.load(run, config=AgentConfig(replan_absent=True))
    state = agent.start([e.goal for e in episodes])
    agent.plan(state)
    assert agent.replan(state, 0, "not the current instruction") is None
    new = agent.replan(state, 0, first)
    assert new is not None and new != first
    assert state.instructions[0] == new and state.plans[0] == [new]
    assert state.planned[0][0] == new  # the plan ahead is written again from it
    assert agent.replan(state, 0, new, tried=(first, new)) != first


def test_replanning_steps_rewrites_the_planned_next_step_or_an_interaction(
    synthetic_run: Path, tmp_path: Path
) -> None:
    from slhsp.config import AgentConfig

    run = retrained(synthetic_run, tmp_path / "run", "describer", "describer.kind=retrieval")
    goals = [VALID["valid"][0].goal]
    absent_only = HierarchicalAgent.load(run, config=AgentConfig(replan_absent=True))
    state = absent_only.start(goals)
    absent_only.plan(state)
    first, following = state.instructions[0], state.planned[0][1]
    assert first is not None and following is not None
    # agent.replan_absent alone rewrites Go tos only
    assert absent_only.replan(state, 0, following, ahead=True) is None
    assert absent_only.replan(state, 0, first, interaction=True) is None
    agent = HierarchicalAgent.load(run, config=AgentConfig(replan_steps=True))
    state = agent.start(goals)
    agent.plan(state)
    assert agent.replan(state, 0, "not the planned next step", ahead=True) is None
    new = agent.replan(state, 0, following, ahead=True)
    assert new is not None and new != following
    # the current instruction stays; the plan ahead is written again from the new next step
    assert state.instructions[0] == first and state.plans[0] == [first]
    assert state.planned[0][:2] == [first, new]
    agent.end_subtask(state, [0])
    agent.plan(state)
    assert state.instructions[0] == new  # followed when the current subtask ends
