"""The hierarchical agent: lockstep batches, cached decoding, modes and external control."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch

from slhsp.agent import HierarchicalAgent
from slhsp.agent.gym import act_in_gym
from slhsp.agent.parts import ArgumentRules, ArrivalRule
from slhsp.agent.planners import DescriberPlanner
from slhsp.agent.policy import (
    END_OF_PLAN,
    IN_REACH,
    MAX_SUBTASK_STEPS,
    MAX_SUBTASKS,
    STOPPED,
    SUBTASK_DONE,
    Prefix,
)
from slhsp.config import AgentConfig
from slhsp.data.episode import Episode
from slhsp.envs.grounding import TIMEOUT, VERDICTS, Grounding, Observed
from slhsp.evaluation.online import run_tasks
from slhsp.training.synthetic import PICKUP, SPACE, SPEC, SyntheticEnv, synthetic_episodes
from tests.training import fixtures

synthetic_run = fixtures.synthetic_run
EPISODES = synthetic_episodes(12, seed=1)


class OracleDescriber:
    """Writes the true plan of each goal (the agent's mechanics, whatever the describer learned)."""

    grounded = False
    observation_reader = None

    def __init__(self, episodes: list[Episode]) -> None:
        self.plans = {e.goal: [s.plan_text or "" for s in e.subtasks] for e in episodes}

    def eval(self) -> OracleDescriber:
        return self

    def next_instructions(self, goals: list[str], previous: list[list[str]]) -> list[str | None]:
        out: list[str | None] = []
        for goal, done in zip(goals, previous, strict=True):
            plan = self.plans[goal]
            out.append(plan[len(done)] if len(done) < len(plan) else None)
        return out


@pytest.fixture(scope="module")
def trained_agent(synthetic_run: Path) -> HierarchicalAgent:
    return HierarchicalAgent.load(synthetic_run)


@pytest.fixture(scope="module")
def agent(synthetic_run: Path) -> HierarchicalAgent:
    loaded = HierarchicalAgent.load(synthetic_run)
    oracle = OracleDescriber(EPISODES)
    loaded.planner = DescriberPlanner(oracle, loaded.config.max_subtasks)  # type: ignore[arg-type]
    return loaded


def _low_level(
    agent: HierarchicalAgent, episodes: list[Episode], steps: int
) -> tuple[list[list[np.ndarray]], list[list[int]], list[list[float]]]:
    """Run each episode's first instruction; observations, actions, end probabilities."""
    envs = [SyntheticEnv() for _ in episodes]
    observations = [env.reset(e) for env, e in zip(envs, episodes, strict=True)]
    state = agent.start(
        [e.goal for e in episodes], instructions=[e.subtasks[0].plan_text for e in episodes]
    )
    seen: list[list[np.ndarray]] = [[] for _ in episodes]
    taken: list[list[int]] = [[] for _ in episodes]
    ends: list[list[float]] = [[] for _ in episodes]
    for _ in range(steps):
        if not state.running:
            break
        running = state.running
        actions, arguments = agent.act(state, observations)
        for i in running:
            seen[i].append(observations[i])
            taken[i].append(int(actions[i]))
            ends[i].append(float(state.end_probability[i]))
            observations[i] = envs[i].step(int(actions[i]), int(arguments[i])).observation
    return seen, taken, ends


ENDS = {f"policy:{r}" for r in (END_OF_PLAN, STOPPED, MAX_SUBTASKS)} | {
    "max_steps",
    "max_failures",
    "env_done",
}


def test_run_tasks_runs_many_episodes_in_lockstep(agent: HierarchicalAgent) -> None:
    results = run_tasks(agent, [SyntheticEnv() for _ in EPISODES], EPISODES)
    assert len(results) == len(EPISODES)
    for result, episode in zip(results, EPISODES, strict=True):
        assert result.end_reason in ENDS
        assert 0 < result.steps <= 100
        plan = [s.plan_text for s in episode.subtasks]
        assert list(result.instructions) == plan[: len(result.instructions)]
        assert [r["text"] for r in result.records] == list(result.instructions)
    assert sum(r.success for r in results) >= 3  # trained skills follow the true plan


def test_the_trained_describer_plans_in_the_full_agent(trained_agent: HierarchicalAgent) -> None:
    results = run_tasks(trained_agent, [SyntheticEnv() for _ in EPISODES], EPISODES)
    assert any(r.instructions for r in results)
    assert all(r.end_reason in ENDS for r in results)


def test_agent_actions_are_the_networks_greedy_choices_on_the_same_history(
    agent: HierarchicalAgent,
) -> None:
    episode = EPISODES[0]
    seen, taken, ends = _low_level(agent, [episode], steps=6)
    models = agent.models
    obs = torch.as_tensor(np.stack(seen[0]))[None].long()
    actions = torch.as_tensor(taken[0])[None]
    arguments = torch.full_like(actions, -1)
    valid = torch.ones_like(actions, dtype=torch.bool)
    with torch.no_grad():
        ids, mask = agent.controller.texts.batch([episode.subtasks[0].plan_text or ""])
        z = models.prior(ids, mask).mean[:, None]
        logits, argument_logits = models.skills.decode(
            obs, actions, arguments, valid, z, torch.zeros_like(actions)
        )
        goal, goal_mask = agent.controller.texts.batch([episode.goal])
        separator = models.separator(obs, actions, arguments, valid, goal, goal_mask)
    assert logits.argmax(-1)[0].tolist() == taken[0]
    assert np.allclose(torch.sigmoid(separator)[0].numpy(), ends[0], atol=1e-5)
    del argument_logits


def test_episodes_do_not_influence_each_other_in_a_batch(agent: HierarchicalAgent) -> None:
    together = _low_level(agent, EPISODES[:4], steps=8)[1]
    alone = [_low_level(agent, [e], steps=8)[1][0] for e in EPISODES[:4]]
    assert together == alone


def test_low_level_mode_follows_one_instruction_until_the_separator_ends_it(
    agent: HierarchicalAgent,
) -> None:
    state = agent.start(
        [e.goal for e in EPISODES], instructions=[e.subtasks[0].plan_text for e in EPISODES]
    )
    envs = [SyntheticEnv() for _ in EPISODES]
    observations = [env.reset(e) for env, e in zip(envs, EPISODES, strict=True)]
    for _ in range(agent.config.max_subtask_steps + 1):
        actions, arguments = agent.act(state, observations)
        for i in np.flatnonzero(actions >= 0):
            observations[i] = envs[i].step(int(actions[i]), int(arguments[i])).observation
    assert bool(state.done.all())
    assert set(state.reasons) <= {SUBTASK_DONE, MAX_SUBTASK_STEPS}
    assert all(len(plan) == 1 for plan in state.plans)
    solved = sum(e.subtasks[0].end < env._t for env, e in zip(envs, EPISODES, strict=True))
    assert solved >= len(EPISODES) // 2  # the trained decoder mostly does its first subtask


def test_prefix_history_is_read_before_the_agent_acts(agent: HierarchicalAgent) -> None:
    episode = EPISODES[1]
    start = episode.subtasks[1].start
    prefix = Prefix.of_episode(episode, start)
    assert prefix.ends == (episode.subtasks[0].end,) and len(prefix) == start
    state = agent.start([episode.goal], [episode.subtasks[1].plan_text], [prefix])
    assert state.steps[0] == start and state.plans[0] == [
        episode.subtasks[0].plan_text,
        episode.subtasks[1].plan_text,
    ]
    actions, _ = agent.act(state, [episode.observations[start]])
    skills = agent.models.skills
    obs = torch.as_tensor(episode.observations[: start + 1])[None].long()
    acts = torch.as_tensor(episode.actions[: start + 1])[None]
    args = torch.as_tensor(episode.action_args[: start + 1])[None]
    segments = torch.zeros_like(acts)
    segments[0, start:] = 1
    with torch.no_grad():
        q = skills.posterior(
            obs[:, :start], acts[:, :start], args[:, :start], segments[:, :start], 1
        )
        ids, mask = agent.controller.texts.batch([episode.subtasks[1].plan_text or ""])
        z = torch.cat([q.mean, agent.models.prior(ids, mask).mean[:, None]], dim=1)
        logits, _ = skills.decode(obs, acts, args, torch.ones_like(acts).bool(), z, segments)
    assert int(actions[0]) == int(logits[0, start].argmax())


def test_forced_actions_hold_the_subtask_until_ended_and_instructions_can_be_forced(
    agent: HierarchicalAgent,
) -> None:
    episode = EPISODES[2]
    state = agent.start([episode.goal])
    first = agent.plan(state)[0]
    assert first is not None and state.plans[0] == [first]
    observation = episode.observations[0]
    for t in range(3):
        actions, _ = agent.act(state, [observation], forced_actions=[int(episode.actions[t])])
        assert int(actions[0]) == int(episode.actions[t]) and not state.subtask_ended[0]
    assert state.subtask_steps[0] == 3 and state.plans[0] == [first]
    agent.end_subtask(state, [0])
    agent.plan(state)
    assert len(state.plans[0]) == 2 or state.done[0]
    if not state.done[0]:
        agent.force_instruction(state, 0, "open the red box")
        assert state.plans[0][-1] == "open the red box" and len(state.plans[0]) == 2
        agent.act(state, [observation])
        assert state.instructions[0] == "open the red box" or state.subtask_ended[0]


def test_stopped_episodes_leave_the_batch(agent: HierarchicalAgent) -> None:
    state = agent.start([e.goal for e in EPISODES[:3]])
    observations = [e.observations[0] for e in EPISODES[:3]]
    agent.act(state, observations)
    agent.stop(state, [1])
    actions, _ = agent.act(state, observations)
    assert actions[1] == -1 and state.reasons[1] == STOPPED
    assert 1 not in state.rows and state.controller.caches[0].length == 2
    with pytest.raises(ValueError, match="3 episodes"):
        agent.act(state, observations[:2])


class _GymSynthetic(gymnasium.Env):  # type: ignore[misc]
    """A gymnasium view of SyntheticEnv (observation: the spec array)."""

    def __init__(self, episode: Episode) -> None:
        self.episode, self.env = episode, SyntheticEnv()

    def reset(self, *, seed: int | None = None, options: dict | None = None):  # type: ignore[no-untyped-def]
        return self.env.reset(self.episode), {"goal": self.episode.goal}

    def step(self, action):  # type: ignore[no-untyped-def]
        argument = int(action[1]) if self.env.action_space.needs_argument(int(action[0])) else -1
        result = self.env.step(int(action[0]), argument)
        reward = 1.0 if self.env.goal_reached() else 0.0
        return result.observation, reward, result.done, self.env.failures >= 10, {}


def test_act_in_gym_runs_one_episode(agent: HierarchicalAgent) -> None:
    taken, reward, state = act_in_gym(agent, _GymSynthetic(EPISODES[3]), seed=0)
    assert taken and state.done[0] and reward >= 0.0
    assert state.goals == [EPISODES[3].goal]


def test_teacher_forced_predictions_follow_the_expert_history(agent: HierarchicalAgent) -> None:
    predictions = agent.teacher_forced(EPISODES, "plan")
    assert [len(a) for a, _ in predictions] == [len(e) for e in EPISODES]
    right = sum(
        int((a == e.actions).sum()) for (a, _), e in zip(predictions, EPISODES, strict=True)
    )
    assert right / sum(len(e) for e in EPISODES) > 0.6  # the skills fit the synthetic task
    for (actions, arguments), _ in zip(predictions, EPISODES, strict=True):
        takes = np.isin(actions, list(agent.space.interactions))
        assert bool((arguments[~takes] == -1).all()) and bool((arguments[takes] >= 0).all())
    human = agent.teacher_forced(EPISODES[:2], "human")
    written = agent.teacher_forced(EPISODES[:2], "describer")
    assert len(human) == len(written) == 2
    with pytest.raises(ValueError, match="plan, human, describer"):
        agent.teacher_forced(EPISODES, "gold")


def test_agent_satisfies_the_policy_contract(agent: HierarchicalAgent) -> None:
    from slhsp.agent.policy import Policy

    assert isinstance(agent, Policy)
    assert agent.threshold == agent.models.boundary_threshold


class GroundedOracle(OracleDescriber):
    """A grounded describer that writes the true plan and records the groundings it reads."""

    grounded = True

    def __init__(self, episodes: list[Episode], repeat: bool = False) -> None:
        super().__init__(episodes)
        self.read: list[tuple[int, Grounding]] = []
        self.avoided: list[str | None] = []
        self.repeat = repeat  # write the last instruction again instead of the plan's next
        self.observation_reader = self.read_observation  # type: ignore[assignment]

    @staticmethod
    def read_observation(observation: np.ndarray) -> Observed:
        return Observed((f"cell{int(np.asarray(observation).sum()) % 5}",), None, False)

    def next_instructions(  # type: ignore[override]
        self,
        goals: list[str],
        previous: list[list[str]],
        groundings: list[Grounding],
        avoid: list[str | None] | None = None,
    ) -> list[str | None]:
        self.read += [(len(p), g) for p, g in zip(previous, groundings, strict=True)]
        self.avoided += avoid if avoid is not None else [None] * len(goals)
        if self.repeat:
            avoid = avoid or [None] * len(goals)
            written = [
                p[-1] if p else self.plans[g][0] for g, p in zip(goals, previous, strict=True)
            ]
            return [None if t == a else t for t, a in zip(written, avoid, strict=True)]
        return super().next_instructions(goals, previous)


@pytest.mark.parametrize("repeat_after_ok", [False, True])
def test_an_instruction_that_ended_ok_is_not_written_again_unless_allowed(
    synthetic_run: Path, repeat_after_ok: bool
) -> None:
    config = AgentConfig(repeat_after_ok=repeat_after_ok, max_subtasks=6)
    loaded = HierarchicalAgent.load(synthetic_run, config=config)
    oracle = GroundedOracle(EPISODES, repeat=True)
    loaded.planner = DescriberPlanner(oracle, 6, repeat_after_ok)  # type: ignore[arg-type]
    results = run_tasks(loaded, [SyntheticEnv() for _ in EPISODES], EPISODES)
    pairs = [(done, g, a) for (done, g), a in zip(oracle.read, oracle.avoided, strict=True)]
    asked = [a for done, g, a in pairs if done and g.verdicts[-1] == "ok"]
    assert asked and all(a is not None for a in asked) != repeat_after_ok
    assert all(a is None for done, g, a in pairs if not done or g.verdicts[-1] != "ok")
    lengths = [len(r.instructions) for r in results]
    if repeat_after_ok:  # a finished step written again and again: the plan is cut
        assert max(lengths) == 6
    else:
        assert sum(lengths) < 6 * len(results)


def test_a_grounded_describer_plans_in_closed_loop_from_what_the_agent_saw(
    synthetic_run: Path,
) -> None:
    loaded = HierarchicalAgent.load(synthetic_run)
    oracle = GroundedOracle(EPISODES)
    loaded.planner = DescriberPlanner(oracle, loaded.config.max_subtasks)  # type: ignore[arg-type]
    state = loaded.start([e.goal for e in EPISODES])
    assert state.grounding is not None and state.planned == [[] for _ in EPISODES]
    results = run_tasks(loaded, [SyntheticEnv() for _ in EPISODES], EPISODES)
    assert any(len(r.instructions) > 1 for r in results)
    # one call per instruction (and per end of plan), each with one verdict per instruction so far
    assert len(oracle.read) >= sum(len(r.instructions) for r in results)
    assert all(len(g.verdicts) == done for done, g in oracle.read)
    assert all(v in VERDICTS for _, g in oracle.read for v in g.verdicts)
    assert all(g.seen for _, g in oracle.read)  # the first observation is read before planning
    assert any(TIMEOUT in g.verdicts for _, g in oracle.read) == any(
        MAX_SUBTASK_STEPS in [rec["end"] for rec in r.records] for r in results
    )


def test_an_interaction_acts_only_on_a_class_the_observation_shows(
    synthetic_run: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    agent = HierarchicalAgent.load(synthetic_run)
    episode = EPISODES[0]
    actions = torch.zeros(1, 1, SPACE.num_actions)
    actions[..., PICKUP] = 5.0
    arguments = torch.zeros(1, 1, SPACE.num_arguments)
    arguments[..., 0] = 5.0  # the decoder's choice: the first class
    monkeypatch.setattr(agent.controller, "step", lambda rows, obs, positions: (actions, arguments))
    shapes = []

    def shows(classes: list[int]):  # type: ignore[no-untyped-def]
        def seen(observations: torch.Tensor) -> torch.Tensor:
            shapes.append(tuple(observations.shape))
            mask = torch.zeros(observations.shape[0], SPACE.num_arguments, dtype=torch.bool)
            mask[:, classes] = True
            return mask

        return seen

    def chosen() -> int:
        state = agent.start([episode.goal], instructions=["pick up the blue ball"])
        taken, argument = agent.act(state, [SyntheticEnv().reset(episode)])
        assert taken[0] == PICKUP
        return int(argument[0])

    agent.arguments = ArgumentRules()
    assert chosen() == 0
    agent.arguments = ArgumentRules(shows([2]))
    assert chosen() == 2
    agent.arguments = ArgumentRules(shows([]))  # nothing seen: the decoder's choice
    assert chosen() == 0
    assert shapes == [(1, *SPEC.shape)] * 2
    # on by default; the synthetic environment reads no classes, so nothing is restricted
    assert AgentConfig().arguments_in_view
    assert HierarchicalAgent.load(synthetic_run).arguments == ArgumentRules()
    # agent.arguments_afford: among the classes the chosen action applies to, of those seen
    affordances = torch.zeros(SPACE.num_actions, SPACE.num_arguments, dtype=torch.bool)
    affordances[PICKUP, 3] = True
    agent.arguments = ArgumentRules(None, affordances)
    assert chosen() == 3
    agent.arguments = ArgumentRules(shows([2, 3]), affordances)
    assert chosen() == 3
    agent.arguments = ArgumentRules(shows([2]), affordances)  # none afforded in view: seen
    assert chosen() == 2
    assert not AgentConfig().arguments_afford


def test_a_walked_go_to_ends_where_the_rule_says_the_next_instruction_can_act(
    synthetic_run: Path,
) -> None:
    agent = HierarchicalAgent.load(synthetic_run)
    agent.threshold = 1.0  # the separator never ends a subtask
    asked: list[tuple[str, str]] = []

    def arrived(observation: np.ndarray, text: str, following: str) -> bool | None:
        asked.append((text, following))
        return len(asked) == 2

    agent.arrival = ArrivalRule(arrived)
    episode = EPISODES[0]
    observation = SyntheticEnv().reset(episode)
    state = agent.start([episode.goal])
    agent.set_plans(state, [["go to the box", "pick up the box"]])
    agent.act(state, [observation])  # the Go to is given at this step: nothing to ask yet
    agent.act(state, [observation], forced_actions=[0])  # a forced step: not asked
    assert asked == []
    agent.act(state, [observation])  # asked: not yet
    assert asked == [("go to the box", "pick up the box")] and state.plans[0] == ["go to the box"]
    agent.act(state, [observation])  # arrived: ended before acting, the next one acts
    assert len(asked) == 2 and state.plans[0] == ["go to the box", "pick up the box"]
    assert state.subtask_causes[0] == IN_REACH and int(state.subtask_steps[0]) == 1
    assert AgentConfig().arrival == "separator"
    assert HierarchicalAgent.load(synthetic_run).arrival is None


def test_with_in_reach_only_the_separator_does_not_end_a_go_to_that_has_not_arrived(
    synthetic_run: Path,
) -> None:
    agent = HierarchicalAgent.load(synthetic_run)
    readings: list[bool | None] = [False, False, None]
    agent.arrival = ArrivalRule(lambda observation, text, following: readings.pop(0), only=True)
    episode = EPISODES[0]
    observation = SyntheticEnv().reset(episode)
    state = agent.start([episode.goal])
    agent.set_plans(state, [["go to the box", "pick up the box"]])
    agent.threshold = 1.0
    agent.act(state, [observation])  # the Go to is given
    agent.threshold = 0.0  # from now on the separator would end every subtask at once
    for _ in range(2):  # not arrived: its end is not taken
        agent.act(state, [observation])
    assert state.plans[0] == ["go to the box"] and not state.needs_instruction[0]
    assert int(state.subtask_steps[0]) == 3
    agent.act(state, [observation])  # the rule cannot tell: the separator ends it
    assert state.needs_instruction[0] and state.subtask_causes[0] == SUBTASK_DONE
    assert readings == []


NEXT_PLACE = {"go to the box": "go to the shelf", "go to the shelf": "go to the table"}


class PlacesPlanner:
    """Plans one Go to and a pickup; writes the next place in stead of one it is told to avoid."""

    stepwise, grounded, observation_reader = True, False, None

    def __init__(self) -> None:
        self.asked: list[tuple[list[str], str]] = []

    def plan_ahead(self, goals: list[str], plans: list[list[str]]) -> list[list[str | None]]:
        return [[*(p or ["go to the box"]), "pick up the box", None] for p in plans]

    def next_instructions(
        self, goals: list[str], plans: list[list[str]], groundings: object = None
    ):
        return [None] * len(goals)

    def instead(
        self, goal: str, plan: list[str], avoid: str, grounding: object = None
    ) -> str | None:
        self.asked.append((list(plan), avoid))
        return NEXT_PLACE.get(avoid)


def test_a_go_to_that_ended_out_of_reach_is_followed_by_another_place_up_to_the_limit(
    synthetic_run: Path,
) -> None:
    agent = HierarchicalAgent.load(synthetic_run)
    agent.threshold = 1.0  # the separator never ends a subtask
    planner = agent.planner = PlacesPlanner()  # type: ignore[assignment]
    agent.arrival = ArrivalRule(lambda o, text, following: False, ends=False, replaces=2)
    episode = EPISODES[0]
    observation = SyntheticEnv().reset(episode)
    state = agent.start([episode.goal])
    agent.act(state, [observation])
    assert state.plans[0] == ["go to the box"]
    for place in ("go to the shelf", "go to the table"):
        agent.end_subtask(state, [0])  # the Go to ends: its next step's object out of reach
        agent.act(state, [observation])
        assert state.plans[0][-1] == place and state.following(0) == "pick up the box"
        assert int(state.subtask_steps[0]) == 1
    assert planner.asked == [([], "go to the box"), ([], "go to the shelf")]  # as if unplanned
    agent.end_subtask(state, [0])  # out of reach again, but two places were tried: go on
    agent.act(state, [observation])
    assert state.plans[0] == [
        "go to the box",
        "go to the shelf",
        "go to the table",
        "pick up the box",
    ]
    assert len(planner.asked) == 2 and state.unreached[0] == []
    assert AgentConfig().replan_unreached == 0


@pytest.mark.parametrize(("in_reach", "hidden"), [(True, False), (False, True)])
def test_a_go_to_that_ended_in_reach_or_by_a_closed_container_keeps_its_plan(
    synthetic_run: Path, in_reach: bool, hidden: bool
) -> None:
    agent = HierarchicalAgent.load(synthetic_run)
    agent.threshold = 1.0
    planner = agent.planner = PlacesPlanner()  # type: ignore[assignment]
    agent.arrival = ArrivalRule(
        lambda o, text, following: in_reach, ends=False, replaces=2, hides=lambda o: hidden
    )
    episode = EPISODES[0]
    observation = SyntheticEnv().reset(episode)
    state = agent.start([episode.goal])
    agent.act(state, [observation])
    agent.end_subtask(state, [0])
    agent.act(state, [observation])
    assert state.plans[0] == ["go to the box", "pick up the box"] and planner.asked == []


def test_without_its_describer_the_agent_follows_the_plan_oracle_as_its_describer_would(
    synthetic_run: Path, agent: HierarchicalAgent
) -> None:
    from slhsp.evaluation.supervision import Oracles

    class Tracked(SyntheticEnv):
        """Says it tracks subgoals, so that the plan oracle may run on it."""

        def subgoals_completed(self, pose_free: bool = False) -> int | None:
            return 0

    episodes = EPISODES[:6]
    given = HierarchicalAgent.load(synthetic_run, with_describer=False)
    assert given.planner is None
    with pytest.raises(ValueError, match="without a planner"):
        given.start([episodes[0].goal])
    given.follow_given_plans()
    oracle = run_tasks(given, [Tracked() for _ in episodes], episodes, oracles=Oracles(plan=True))
    described = run_tasks(agent, [SyntheticEnv() for _ in episodes], episodes)
    for a, b in zip(oracle, described, strict=True):
        assert a.instructions == b.instructions
        assert (a.success, a.steps) == (b.success, b.steps)
        assert [r["actions"] for r in a.records] == [r["actions"] for r in b.records]
