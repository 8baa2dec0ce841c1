"""Offline v_exact: exact matches (object class included) and SLHSP's teacher forcing."""

from __future__ import annotations

import json

import numpy as np
import pytest

from slhsp.agent import HierarchicalAgent
from slhsp.agent.instructions import check_source
from slhsp.agent.teacher_forcing import slhsp_teacher_forced
from slhsp.data.episode import Episode, Subtask
from slhsp.data.matching import action_matches, step_matches
from slhsp.envs.babyai import ACTION_SPACE
from slhsp.evaluation.offline import evaluate_offline, policy_teacher_forced
from slhsp.evaluation.scripted import ExpertPolicy, RandomPolicy
from slhsp.training.run import load_models
from slhsp.training.validation import greedy_actions
from tests.training.fixtures import TrainedRun


def _episode() -> Episode:
    return Episode(
        env="toy", episode_id="e", trajectory_id="e", goal="g",
        observations=np.zeros((4, 1, 1), np.int64),
        actions=np.array([0, 5, 1, 5]), action_args=np.array([-1, 3, -1, 2]),
        subtasks=(Subtask(0, 1, "Goto"), Subtask(2, 3, "Pickup")),
    )  # fmt: skip


def test_an_interaction_matches_only_with_its_object_class() -> None:
    episode = _episode()
    matched = step_matches(episode, np.array([0, 5, 1, 4]), np.array([-1, 4, -1, 2]))
    assert matched.tolist() == [True, False, True, False]
    matches = action_matches([episode], [(np.array([0, 5, 1, 5]), np.array([-1, 3, 7, 2]))])
    # a non-interaction's argument is ignored; per subtask counts
    assert [(m.kind, m.matches, m.total) for m in matches[0]] == [("Goto", 2, 2), ("Pickup", 2, 2)]
    with pytest.raises(ValueError, match="4 steps"):
        step_matches(episode, np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="unknown instruction source"):
        check_source("gold")


def test_teacher_forcing_reproduces_the_prior_stage_figures(
    babyai_run: TrainedRun, babyai_valid: list[Episode]
) -> None:
    models = load_models(babyai_run.folder, stages=("skills", "prior"))
    figures = json.loads((babyai_run.folder / "metrics.json").read_text())["prior"]["valid"]
    for source, key in (("plan", "z_from_prior_plan"), ("human", "z_from_prior_human")):
        predict = lambda eps, s: slhsp_teacher_forced(models, eps, s, batch_size=4)  # noqa: E731
        (result,) = evaluate_offline(predict, babyai_valid, [source])
        assert result.metrics["v_exact"] == pytest.approx(100 * figures[key]["exact_accuracy"])
        assert result.metrics["steps"] == sum(len(e) for e in babyai_valid)


def test_the_skill_diagnostics_give_q_and_zero_skills(
    babyai_run: TrainedRun, babyai_valid: list[Episode]
) -> None:
    models = load_models(babyai_run.folder, stages=("skills", "prior"))
    figures = json.loads((babyai_run.folder / "metrics.json").read_text())["prior"]["valid"]
    predict = lambda eps, s: slhsp_teacher_forced(models, eps, s, batch_size=4)  # noqa: E731
    posterior, zero = evaluate_offline(predict, babyai_valid, ["posterior", "zero"])
    assert posterior.metrics["v_exact"] == pytest.approx(
        100 * figures["z_from_q"]["exact_accuracy"]
    )
    assert zero.metrics["steps"] == sum(len(e) for e in babyai_valid)
    assert models.skills is not None
    z_dim = models.config.model.z_dim
    zeros = [np.zeros((len(e.subtasks), z_dim), np.float32) for e in babyai_valid]
    expected = greedy_actions(models.skills, babyai_valid, zeros, 4, "cpu")
    got = slhsp_teacher_forced(models, babyai_valid, "zero", batch_size=4)
    for (actions, _), (want, _) in zip(got, expected, strict=True):
        np.testing.assert_array_equal(actions, want)
    with pytest.raises(ValueError, match="SLHSP runs only"):
        check_source("posterior")  # a baseline's check: instruction sources only


class _Describer:
    """Writes the true next plan text (or ends every plan at once)."""

    grounded = False
    observation_reader = None

    def __init__(self, ends: bool = False) -> None:
        self.ends = ends
        self.calls = 0

    def eval(self) -> _Describer:
        return self

    def next_instructions(self, goals: list[str], previous: list[list[str]]) -> list[str | None]:
        self.calls += 1
        if self.ends:
            return [None] * len(goals)
        return [_TRUE_PLANS[g][len(p)] for g, p in zip(goals, previous, strict=True)]


_TRUE_PLANS: dict[str, list[str]] = {}


def test_the_describer_source_conditions_on_its_predictions(
    babyai_run: TrainedRun, babyai_valid: list[Episode]
) -> None:
    models = load_models(babyai_run.folder, stages=("skills", "prior"))
    _TRUE_PLANS.update({e.goal: [s.plan_text or "" for s in e.subtasks] for e in babyai_valid})
    plan = slhsp_teacher_forced(models, babyai_valid, "plan")
    models.describer = _Describer()  # type: ignore[assignment]
    described = slhsp_teacher_forced(models, babyai_valid, "describer")
    for (a, g), (b, h) in zip(plan, described, strict=True):
        assert np.array_equal(a, b) and np.array_equal(g, h)
    models.describer = _Describer(ends=True)  # type: ignore[assignment]
    ended = slhsp_teacher_forced(models, babyai_valid, "describer")
    assert all((actions == -1).all() for actions, _ in ended)  # no instruction: no action
    models.describer = None
    with pytest.raises(ValueError, match="describer"):
        slhsp_teacher_forced(models, babyai_valid, "describer")


def test_the_agent_and_scripted_policies_give_their_predictors(
    babyai_run: TrainedRun, babyai_valid: list[Episode]
) -> None:
    agent = HierarchicalAgent.load(babyai_run.folder)
    direct = slhsp_teacher_forced(agent.models, babyai_valid, "plan")
    via = policy_teacher_forced(agent)(babyai_valid, "plan")
    assert all(np.array_equal(a, b) for (a, _), (b, _) in zip(direct, via, strict=True))
    expert = evaluate_offline(policy_teacher_forced(ExpertPolicy(babyai_valid, ACTION_SPACE)),
                              babyai_valid)  # fmt: skip
    assert [r.metrics["v_exact"] for r in expert] == [100.0, 100.0, 100.0]
    (random,) = evaluate_offline(
        policy_teacher_forced(RandomPolicy(ACTION_SPACE)), babyai_valid, ["plan"]
    )
    assert random.metrics["v_exact"] < 40.0
    with pytest.raises(TypeError, match="teacher_forced"):
        policy_teacher_forced(object())
