"""The baselines' agents: the Policy contract, lockstep acting, caches, Stop, teacher forcing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from slhsp.agent.lockstep import LockstepAgent
from slhsp.agent.planners import GoalPlanner
from slhsp.agent.policy import (
    MAX_SUBTASK_STEPS,
    STOP_ACTION,
    STOPPED,
    SUBTASK_DONE,
    Policy,
    Prefix,
)
from slhsp.baselines.agent import TextController, load_baseline
from slhsp.baselines.examples import PolicyExample, stop_action
from slhsp.baselines.methods import STAGES as BASELINE_STAGES
from slhsp.baselines.teacher_forcing import conditioned_examples, predict_steps
from slhsp.data.store import load_episodes
from slhsp.envs.babyai import BabyAIEnv
from slhsp.methods import load_policy
from slhsp.training.synthetic import SyntheticEnv
from tests.baselines.helpers import STOP_SPACE, SYNTHETIC_TRAIN, SYNTHETIC_VALID


@pytest.mark.parametrize("method", BASELINE_STAGES)
def test_each_baseline_is_a_policy_that_acts_in_lockstep_in_babyai(
    babyai_baselines: dict[str, Path], babyai_stores: tuple[Path, Path], method: str
) -> None:
    agent = load_policy(babyai_baselines[method])
    assert isinstance(agent, Policy) and isinstance(agent, LockstepAgent)
    assert isinstance(agent.controller, TextController)
    assert isinstance(agent.planner, GoalPlanner) == (method == "seq2seq")
    episodes = load_episodes(babyai_stores[1])[:4]
    envs = [BabyAIEnv() for _ in episodes]
    observations = [env.reset(e) for env, e in zip(envs, episodes, strict=True)]
    state = agent.start([e.goal for e in episodes])
    for _ in range(25):
        running = state.running
        actions, arguments = agent.act(state, observations)
        assert all(0 <= actions[i] < agent.space.num_actions for i in running if not state.done[i])
        assert all(actions[i] == -1 for i in range(len(episodes)) if i not in running)
        assert (arguments == -1).all()  # BabyAI actions take no object
        for i in np.flatnonzero(actions >= 0):
            result = envs[i].step(int(actions[i]), int(arguments[i]))
            observations[i] = result.observation
            if result.done:
                agent.stop(state, [int(i)])
    assert state.steps.max() > 0
    predictions = agent.teacher_forced(episodes, "plan")
    assert [len(a) for a, _ in predictions] == [len(e) for e in episodes]


@pytest.mark.parametrize("method", BASELINE_STAGES)
def test_lockstep_actions_after_expert_prefixes_equal_the_teacher_forced_ones(
    synthetic_baselines: dict[str, Path], method: str
) -> None:
    agent = load_baseline(synthetic_baselines[method], method, with_planner=False)
    episodes = SYNTHETIC_VALID[:6]
    expected = agent.teacher_forced(episodes, "plan")
    goals, texts, prefixes, observations, wanted = [], [], [], [], []
    for episode, (actions, _) in zip(episodes, expected, strict=True):
        for t in range(len(episode)):  # every step: at, inside and between subtasks
            subtask = next(s for s in episode.subtasks if s.start <= t <= s.end)
            goals.append(episode.goal)
            texts.append(subtask.plan_text or "")
            prefixes.append(Prefix.of_episode(episode, t))
            observations.append(episode.observations[t])
            wanted.append(int(actions[t]))
    state = agent.start(goals, instructions=texts, prefixes=prefixes)
    actions, _ = agent.act(state, observations)
    assert actions.tolist() == wanted


@pytest.mark.parametrize("method", ["seq2seq", "seq2seq2seq"])
def test_cached_steps_equal_a_full_pass_over_the_history_and_batches_do_not_mix(
    synthetic_baselines: dict[str, Path], method: str
) -> None:
    agent = load_baseline(synthetic_baselines[method], method, with_planner=False)
    episodes = SYNTHETIC_VALID[:4]

    def run(batch: list) -> tuple[list[list[np.ndarray]], list[list[int]]]:
        envs = [SyntheticEnv() for _ in batch]
        observations = [env.reset(e) for env, e in zip(envs, batch, strict=True)]
        state = agent.start([e.goal for e in batch], [e.subtasks[0].plan_text for e in batch])
        seen: list[list[np.ndarray]] = [[] for _ in batch]
        taken: list[list[int]] = [[] for _ in batch]
        for _ in range(6):
            running = state.running
            actions, arguments = agent.act(state, observations)
            for i in running:
                seen[i].append(observations[i])
                taken[i].append(int(actions[i]))
                result = envs[i].step(int(actions[i]), int(arguments[i]))
                observations[i] = result.observation
                if result.done:
                    agent.stop(state, [i])
        return seen, taken

    seen, taken = run(episodes)
    assert taken == [run([e])[1][0] for e in episodes]
    text = agent.controller.texts
    examples = [
        PolicyExample(
            np.stack(obs), np.asarray(acts), np.full(len(acts), -1), ends=(len(acts) - 1,),
            texts=((text(e.goal if method == "seq2seq" else e.subtasks[0].plan_text or ""),),),
        )
        for obs, acts, e in zip(seen, taken, episodes, strict=True)
    ]  # fmt: skip
    full = predict_steps(agent.controller.policy, examples, agent.space, agent.device)
    assert [a.tolist() for a, _ in full] == taken


def test_the_low_level_mode_ends_subtasks_by_separator_or_step_limit(
    synthetic_baselines: dict[str, Path],
) -> None:
    agent = load_baseline(synthetic_baselines["seq2seq2seq"], "seq2seq2seq")
    episodes = SYNTHETIC_VALID
    envs = [SyntheticEnv() for _ in episodes]
    observations = [env.reset(e) for env, e in zip(envs, episodes, strict=True)]
    state = agent.start([e.goal for e in episodes], [e.subtasks[0].plan_text for e in episodes])
    for _ in range(agent.config.max_subtask_steps + 1):
        actions, arguments = agent.act(state, observations)
        for i in np.flatnonzero(actions >= 0):
            observations[i] = envs[i].step(int(actions[i]), int(arguments[i])).observation
    assert state.done.all() and set(state.reasons) <= {SUBTASK_DONE, MAX_SUBTASK_STEPS}
    solved = sum(e.subtasks[0].end < env._t for env, e in zip(envs, episodes, strict=True))
    assert solved >= len(episodes) // 2


def test_external_control_of_the_instruction_agent(synthetic_baselines: dict[str, Path]) -> None:
    agent = load_baseline(synthetic_baselines["pseudo_label"], "pseudo_label")
    episodes = SYNTHETIC_VALID[:3]
    state = agent.start([e.goal for e in episodes])
    observations = [e.observations[0] for e in episodes]
    first = agent.plan(state)
    assert all(text is not None for text in first) and state.plans == [[t] for t in first]
    forced = [int(e.actions[0]) for e in episodes]
    actions, _ = agent.act(state, observations, forced_actions=forced)
    assert actions.tolist() == forced and not state.subtask_ended.any()
    agent.end_subtask(state, [0])
    agent.force_instruction(state, 1, "open the red box")
    assert state.instructions[1] == "open the red box"
    agent.stop(state, [2])
    actions, _ = agent.act(state, observations)
    assert actions[2] == -1 and state.reasons[2] == STOPPED and 2 not in state.rows
    assert state.controller.memory is not None
    assert state.controller.memory.shape[0] == len(state.rows)
    assert len(state.plans[0]) == 2 or state.done[0]


def test_teacher_forcing_reads_the_chosen_instructions(
    synthetic_baselines: dict[str, Path],
) -> None:
    folder = synthetic_baselines["seq2seq2seq"]
    agent = load_baseline(folder, "seq2seq2seq")
    plan = agent.teacher_forced(SYNTHETIC_VALID, "plan")
    described = agent.teacher_forced(SYNTHETIC_VALID, "describer")
    human = agent.teacher_forced(SYNTHETIC_VALID, "human")
    assert [len(a) for a, _ in described] == [len(a) for a, _ in plan] == [len(a) for a, _ in human]
    assert any(not np.array_equal(a, b) for (a, _), (b, _) in zip(plan, human, strict=True))
    with pytest.raises(ValueError, match="unknown instruction source"):
        agent.teacher_forced(SYNTHETIC_VALID, "oracle")
    with pytest.raises(ValueError, match="describer"):
        load_baseline(folder, "seq2seq2seq", with_planner=False).teacher_forced(
            SYNTHETIC_VALID, "describer"
        )
    with pytest.raises(ValueError, match="seq2seq2seq"):
        load_baseline(folder, "seq2seq")


def test_seq2seq_learns_to_take_the_environment_s_stop_action(stop_run: Path) -> None:
    agent = load_baseline(stop_run, "seq2seq")
    stop = stop_action(STOP_SPACE)
    assert stop is not None and agent.controller.stop_action == stop
    assert not any((e.actions == stop).any() for e in SYNTHETIC_TRAIN)  # the expert never stops
    figures = json.loads((stop_run / "metrics.json").read_text())["policy"]["valid"]
    assert figures["stop_at_end"] >= 90.0 and figures["stop_before_end"] <= 10.0
    episodes = SYNTHETIC_TRAIN[:16]
    examples = conditioned_examples(episodes, agent.controller.texts, None, stop)
    predicted = predict_steps(agent.controller.policy, examples, agent.space, "cpu")
    at_end = [int(a[-1]) for a, _ in predicted]
    state = agent.start([e.goal for e in episodes])
    taken = {}
    for t in range(max(len(e) for e in episodes) + 1):  # the expert's steps, then the policy's
        forced = [int(e.actions[t]) if t < len(e) else -1 for e in episodes]
        given = [int(e.action_args[t]) if t < len(e) else -1 for e in episodes]
        observations = [e.observations[min(t, len(e) - 1)] for e in episodes]
        actions, _ = agent.act(state, observations, forced, given)
        taken.update({i: int(actions[i]) for i, e in enumerate(episodes) if t == len(e)})
    assert [taken[i] for i in range(len(episodes))] == at_end
    assert sum(a == stop for a in at_end) >= 14
    for i, action in enumerate(at_end):
        if action == stop:
            assert state.done[i] and state.reasons[i] == STOP_ACTION
    predictions = agent.teacher_forced(episodes)
    assert [len(a) for a, _ in predictions] == [len(e) for e in episodes]
