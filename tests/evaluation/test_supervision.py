"""Who executes each instruction (policy, navigator, expert), the records, verdicts, oracles."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from slhsp.cli import app
from slhsp.data.episode import Episode
from slhsp.envs.alfred import ACTION_SPACE, AlfredEnv, SceneLibrary
from slhsp.envs.alfred.episodes import build_episodes
from slhsp.evaluation.metrics import failure_summary, task_metrics
from slhsp.evaluation.online import run_tasks
from slhsp.evaluation.scripted import ExpertPolicy, NoPolicy, RandomPolicy
from slhsp.evaluation.supervision import (
    ARRIVED,
    CHECK_MET,
    EXPERT,
    EXPERT_DONE,
    NAVIGATOR,
    PLAN_ENDED,
    REPLANNED,
    SUBTASK_FAILED,
    SUCCESS,
    Oracles,
)
from slhsp.training.synthetic import SPACE, SyntheticEnv, synthetic_episodes
from tests.envs.alfred.conftest import write_toy_root


@pytest.fixture
def toy(tmp_path: Path) -> tuple[Path, Episode, SceneLibrary]:
    root = write_toy_root(tmp_path / "alfred")
    episode = build_episodes("train", root, progress=False).episodes[0]
    return root, episode, SceneLibrary(root)


ALL = Oracles(plan=True, manipulation=True)


@pytest.mark.parametrize("navigator", ["expert", "pose", "scene"])
def test_oracles_and_a_navigator_reach_the_toy_goal_with_nothing_learned(
    toy: tuple[Path, Episode, SceneLibrary], navigator: str
) -> None:
    _, episode, library = toy
    envs = AlfredEnv.many(1, library, navigator=navigator)
    [outcome] = run_tasks(NoPolicy(ACTION_SPACE), envs, [episode], navigate=True, oracles=ALL)
    assert outcome.success and outcome.verdict == SUCCESS, outcome.records
    assert outcome.goal_conditions == (3, 3)
    kinds = [s.kind for s in episode.subtasks]
    executors = [r["executor"] for r in outcome.records]
    assert executors == [NAVIGATOR if k == "GotoLocation" else EXPERT for k in kinds]
    assert all(r["end"] in (ARRIVED, EXPERT_DONE) for r in outcome.records)
    assert [len(r["actions"]) for r in outcome.records] == [r["steps"] for r in outcome.records]
    assert "PickupObject(Apple)" in outcome.records[1]["actions"]
    if navigator != "scene":  # the scene navigator does not go to the expert's target poses
        assert outcome.subgoals_completed == outcome.subgoals == 6
        assert [r["subgoals_before"] for r in outcome.records] == list(range(6))
    assert outcome.records[-1]["pose_free_after"] == outcome.subgoals == 6


def test_an_unforced_step_ends_the_ceiling_episode_and_the_verdict_names_the_subgoal(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy
    last = len(episode.subtasks) - 1
    lost = replace(episode, subtasks=tuple(
        replace(s, template="Go to the toilet") if s.kind == "GotoLocation"
        else replace(s, instruction="Finish.") if j == last else s
        for j, s in enumerate(episode.subtasks)))  # fmt: skip
    [outcome] = run_tasks(NoPolicy(ACTION_SPACE), AlfredEnv.many(1, library), [lost],
                          navigate=True, oracles=ALL)  # fmt: skip
    assert not outcome.success and outcome.end_reason == "policy:no_oracle_action"
    assert outcome.verdict == SUBTASK_FAILED and outcome.failed_subgoal == "GotoLocation"
    assert outcome.failed_instruction == len(outcome.records) - 1
    assert outcome.failed_subgoal_pose_free == "PutObject"  # the interaction never reached
    # no toilet in the toy scene: the navigator goes where the next instruction acts, and where
    # that names nothing ("Finish.") after the last "Go to the toilet" it refuses, and the
    # record says why
    first, last = outcome.records[0], outcome.records[-1]
    assert first["executor"] == NAVIGATOR and first["navigator_refused"] == ""
    assert last["executor"] == "policy" and last["navigator_refused"] == "absent"
    summary = failure_summary([outcome])
    assert summary["first_failed_subgoal_by_type"] == {
        "pick_heat_then_place_in_recep": {"GotoLocation": 1}
    }
    assert summary["navigator_refused"] == {"absent": 1}
    assert summary["first_failed_subgoal_pose_free"] == {"PutObject": 1}


class ReplanningPolicy(NoPolicy):
    """NoPolicy whose "describer" writes ``instead`` in place of a refused Go to."""

    def __init__(self, instead: list[str | None]) -> None:
        super().__init__(ACTION_SPACE)
        self.instead: list[str | None] = instead
        self.asked: list[tuple[str, tuple[str, ...]]] = []
        self.steps_asked: list[tuple[str, str]] = []

    def replan(
        self,
        state: Any,
        i: int,
        refused: str,
        tried: tuple[str, ...] = (),
        interaction: bool = False,
        ahead: bool = False,
    ) -> str | None:
        if interaction or ahead:  # agent.replan_steps
            self.steps_asked.append((refused, "ahead" if ahead else "in place"))
        else:
            self.asked.append((refused, tuple(tried)))
        if not self.instead or self.instead[0] is None:
            return self.instead.pop(0) if self.instead else None
        text = self.instead.pop(0)
        done = len(state.plans[i])
        if ahead:  # the step planned after the current one
            state.planned[i][done] = text
        else:
            state.plans[i][-1] = state.instructions[i] = state.planned[i][done - 1] = text
        return text


def _lost_last_go_to(episode: Episode) -> Episode:
    """The toy episode whose last Go to names a class the scene lacks and whose last
    instruction names nothing (so the navigator finds nothing to go to)."""
    last = len(episode.subtasks) - 1
    return replace(episode, subtasks=tuple(
        replace(s, template="Go to the toilet") if j == last - 1
        else replace(s, instruction="Finish.") if j == last else s
        for j, s in enumerate(episode.subtasks)))  # fmt: skip


def test_a_go_to_of_an_absent_class_is_replanned_and_the_record_says_so(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy
    policy = ReplanningPolicy(["Go to the bathtub", "Go to the microwave"])
    lost = _lost_last_go_to(episode)
    [outcome] = run_tasks(policy, AlfredEnv.many(1, library), [lost], navigate=True, oracles=ALL)
    toilet, bathtub, microwave = outcome.records[-4:-1]
    assert (toilet["text"], toilet["end"], toilet["navigator_refused"]) == (
        "Go to the toilet", REPLANNED, "absent"
    )  # fmt: skip
    assert toilet["steps"] == 0 and bathtub["end"] == REPLANNED and bathtub["steps"] == 0
    assert microwave["text"] == "Go to the microwave" and microwave["executor"] == NAVIGATOR
    assert outcome.instructions[-2] == "Go to the microwave"  # the plan holds what was followed
    # the second refusal is asked with both refused texts, so that neither comes back
    assert policy.asked == [
        ("Go to the toilet", ("Go to the toilet",)),
        ("Go to the bathtub", ("Go to the toilet", "Go to the bathtub")),
    ]
    summary = failure_summary([outcome])
    assert summary["replanned"] == 2 and summary["navigator_refused"] == {}


def _absent_pickup(episode: Episode) -> Episode:
    """The toy episode whose first Pick up names an object the scene lacks."""
    return replace(episode, subtasks=tuple(
        replace(s, instruction="Pick up the toilet paper.") if s.kind == "PickupObject" else s
        for s in episode.subtasks))  # fmt: skip


def test_a_step_of_an_absent_object_is_replanned_before_its_go_to(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy
    policy = ReplanningPolicy(["Pick up the apple."])
    [env] = AlfredEnv.many(1, library)
    [outcome] = run_tasks(policy, [env], [_absent_pickup(episode)], navigate=True, oracles=ALL)
    go_to = outcome.records[0]
    assert go_to["executor"] == NAVIGATOR and go_to["next_refused"] == ["Pick up the toilet paper."]
    assert outcome.instructions[1] == "Pick up the apple." and outcome.success
    assert policy.steps_asked == [("Pick up the toilet paper.", "ahead")]
    assert failure_summary([outcome])["replanned_next"] == 1


def test_a_step_of_an_absent_object_is_replanned_in_its_place_when_not_before(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy
    policy = ReplanningPolicy([None, "Pick up the apple."])  # nothing instead before the Go to
    [env] = AlfredEnv.many(1, library)
    [outcome] = run_tasks(policy, [env], [_absent_pickup(episode)], navigate=True, oracles=ALL)
    assert outcome.records[0]["next_refused"] == []
    refused, instead = outcome.records[1:3]
    assert (refused["text"], refused["end"], refused["navigator_refused"], refused["steps"]) == (
        "Pick up the toilet paper.", REPLANNED, "absent", 0
    )  # fmt: skip
    assert instead["text"] == "Pick up the apple." and instead["executor"] == EXPERT
    assert policy.steps_asked == [
        ("Pick up the toilet paper.", "ahead"), ("Pick up the toilet paper.", "in place")
    ]  # fmt: skip


def test_a_refused_go_to_stays_with_the_policy_when_nothing_replaces_it(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy
    policy = ReplanningPolicy([])
    lost = _lost_last_go_to(episode)
    [outcome] = run_tasks(policy, AlfredEnv.many(1, library), [lost], navigate=True, oracles=ALL)
    refused = outcome.records[-1]  # the policy takes it (NoPolicy: the episode ends)
    assert refused["navigator_refused"] == "absent" and refused["executor"] == "policy"
    assert refused["end"] != REPLANNED and len(policy.asked) == 1
    assert failure_summary([outcome])["navigator_refused"] == {"absent": 1}


def test_a_refusal_tells_an_absent_class_from_an_unreachable_one(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy
    [env] = AlfredEnv.many(1, library)
    env.reset(episode)
    goto = next(s.template for s in episode.subtasks if s.kind == "GotoLocation")
    assert goto is not None
    assert env.navigation_refusal(goto) == "unreachable"
    assert env.navigation_refusal("Go to the toilet") == "absent"
    # a step's objects: any class its words can mean, a slice only once something is sliced
    assert not env.lacks("Put the apple in the microwave") and env.lacks("Pick up the vase")
    assert not env.lacks("Pick up the cup")  # "cup" can mean the scene's mug
    assert env.lacks("Pick up the apple slice") and not env.lacks("Walk on.")


def test_a_plan_that_ends_early_is_told_from_a_failed_subtask(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy
    end = episode.subtasks[1].end + 1  # the expert stops after the pickup
    short = replace(episode, observations=episode.observations[:end],
                    actions=episode.actions[:end], action_args=episode.action_args[:end],
                    subtasks=episode.subtasks[:2])  # fmt: skip
    expert = ExpertPolicy([short], ACTION_SPACE)
    [outcome] = run_tasks(expert, AlfredEnv.many(1, library), [short])
    assert not outcome.success and outcome.end_reason == "policy:end_of_plan"
    assert outcome.verdict == PLAN_ENDED and outcome.subgoals_completed == 2
    assert [r["subgoals_after"] - r["subgoals_before"] for r in outcome.records] == [1, 1]
    metrics = task_metrics([outcome])
    assert outcome.goal_conditions == (0, 3) and metrics["gc"] == metrics["v_task"] == 0.0


def test_the_expert_is_found_by_episode_id_when_goals_repeat() -> None:
    episodes = synthetic_episodes(2, seed=3)
    twin = replace(episodes[1], goal=episodes[0].goal)  # same goal, other actions
    expert = ExpertPolicy([episodes[0], twin], SPACE)
    outcomes = run_tasks(expert, [SyntheticEnv(), SyntheticEnv()], [episodes[0], twin])
    assert [o.success for o in outcomes] == [True, True]
    assert [o.steps for o in outcomes] == [len(episodes[0]), len(twin)]


def test_the_boundaries_oracle_switches_the_separator_off_for_its_run_only(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy

    class WithSeparator(ExpertPolicy):
        threshold = 0.5

    policy = WithSeparator([episode], ACTION_SPACE)
    run_tasks(policy, AlfredEnv.many(1, library), [episode], oracles=Oracles(boundaries=True))
    assert policy.threshold == 0.5


def test_oracles_refuse_policies_they_cannot_stand_in_for(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy
    policy = ExpertPolicy([episode], ACTION_SPACE)
    with pytest.raises(ValueError, match="separator"):
        run_tasks(policy, AlfredEnv.many(1, library), [episode], oracles=Oracles(boundaries=True))
    random = RandomPolicy(ACTION_SPACE, seed=0, max_steps=30)
    with pytest.raises(ValueError, match="plans nothing"):
        run_tasks(random, AlfredEnv.many(1, library), [episode], oracles=Oracles(plan=True))
    with pytest.raises(ValueError, match="unknown oracle 'psychic'"):
        Oracles.parse(["plan", "psychic"])
    assert Oracles.parse(["manipulation", "plan"]).label == "plan+manipulation"


def test_a_forced_instruction_is_what_the_navigator_reads() -> None:
    episodes = synthetic_episodes(1, seed=5)

    class Navigating(SyntheticEnv):
        def navigate(self, target: str, following: str | None = None) -> list | None:
            return [(0, -1)] * 3 if target == "go to the moon" else None

    expert = ExpertPolicy(episodes, SPACE)
    state = expert.start([episodes[0].goal], episode_ids=[episodes[0].episode_id])
    from slhsp.evaluation.supervision import Supervisor

    env = Navigating()
    env.reset(episodes[0])
    supervisor = Supervisor(expert, state, [env], episodes, navigate=True)
    expert.force_instruction(state, 0, "go to the moon")
    actions, _ = supervisor.forced()
    assert actions[0] == 0 and supervisor.tracks[0].records[-1].executor == NAVIGATOR
    assert supervisor.tracks[0].records[-1].text == "go to the moon"
    assert np.all(actions >= 0)


@pytest.mark.parametrize("navigator", ["expert", "pose"])
def test_sim_ceiling_on_the_toy_data(
    toy: tuple[Path, Episode, SceneLibrary], navigator: str
) -> None:
    root, _, _ = toy
    result = CliRunner().invoke(app, ["sim", "ceiling", "--split", "train", "--nav", navigator,
                                      "--alfred-root", str(root), "--json"])  # fmt: skip
    assert result.exit_code == 0, result.output
    import json

    summary = json.loads(result.output.strip().splitlines()[-1])
    assert summary["split"] == "train" and summary["nav"] == navigator and "task" not in summary
    assert summary["tasks"] == 2 and summary["goal_success"] == 1.0


def test_sim_ceiling_of_a_task_no_trial_has_says_so(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    root, _, _ = toy
    result = CliRunner().invoke(app, ["sim", "ceiling", "--split", "train", "--task", "no-such",
                                      "--alfred-root", str(root), "--json"])  # fmt: skip
    assert result.exit_code != 0
    assert "no trial whose task contains 'no-such'" in result.output


@pytest.mark.alfred
def test_sim_ceiling_of_slices_put_where_they_were_cut_on_real_data(alfred_root: Path) -> None:
    """Cool or heat an apple slice, put it on the dining table where the apple was cut: the
    pieces cut there do not count as the one put there (0.7 before session 31's fix)."""
    from slhsp.evaluation.ceiling import ceiling

    summary, _ = ceiling(
        "valid_seen", "pose", alfred_root, progress=False, task="AppleSliced-None-DiningTable"
    )
    assert summary["task"] == "AppleSliced-None-DiningTable"  # the summary says it is a subset
    assert summary["tasks"] == 10 and summary["goal_success"] == 1.0


@pytest.mark.alfred
@pytest.mark.parametrize(("navigator", "least"), [("expert", 1.0), ("pose", 0.995)])
def test_sim_ceiling_on_real_data(alfred_root: Path, navigator: str, least: float) -> None:
    from slhsp.evaluation.ceiling import ceiling

    summary, _ = ceiling("valid_unseen", navigator, alfred_root, limit=12, progress=False)
    assert summary["goal_success"] >= least


def test_the_boundaries_oracle_ends_a_subtask_when_its_check_holds(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy

    class Wandering(NoPolicy):
        """Follows its plan turning left and right in turn; never ends a subtask itself."""

        threshold = 0.5

        def _choose(self, state, i, observation):  # type: ignore[no-untyped-def]
            self.steps = getattr(self, "steps", 0) + 1
            return (self.steps % 2) + 1, -1  # RotateLeft / RotateRight in turn

    plan = Oracles(plan=True)
    both = Oracles(plan=True, boundaries=True)
    env = AlfredEnv.many(1, library, max_steps=40)
    [free] = run_tasks(Wandering(ACTION_SPACE), env, [episode], oracles=plan)
    [bounded] = run_tasks(Wandering(ACTION_SPACE), env, [episode], oracles=both)
    assert len(free.records) == 1 and free.end_reason == "max_steps"  # never ends a subtask
    first = bounded.records[0]
    assert first["end"] == CHECK_MET and first["steps"] == 1 and first["subgoals_after"] == 1
    assert bounded.records[1]["text"] == episode.subtasks[1].plan_text


def test_every_step_is_named_in_its_record_and_failed_ones_are_marked(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy
    first = int(np.flatnonzero(episode.action_args >= 0)[0])  # the expert's first interaction
    arguments = episode.action_args.copy()
    arguments[first] = ACTION_SPACE.arguments.index("Toilet")  # not in the toy scene
    wrong = replace(episode, action_args=arguments)
    [outcome] = run_tasks(ExpertPolicy([wrong], ACTION_SPACE), AlfredEnv.many(1, library), [wrong])
    steps = [a for r in outcome.records for a in r["actions"]]
    assert len(steps) == outcome.steps and outcome.failures >= 1
    assert sum(a.endswith("!") for a in steps) == outcome.failures
    assert steps[first] == f"{ACTION_SPACE.actions[episode.actions[first]]}(Toilet)!"
    assert {a.rstrip("!").split("(")[0] for a in steps} <= set(ACTION_SPACE.actions)


class UnreachedPolicy(NoPolicy):
    """NoPolicy that marks its second instruction as one written after a Go to that ended out
    of reach (as ``agent.replan_unreached`` does)."""

    def _next_instruction(self, state: Any, i: int) -> None:
        state.unreached[i] = ["Go to the shelf"] if len(state.plans[i]) == 1 else []
        super()._next_instruction(state, i)


def test_a_go_to_written_after_one_that_ended_out_of_reach_is_counted(
    toy: tuple[Path, Episode, SceneLibrary],
) -> None:
    _, episode, library = toy
    policy = UnreachedPolicy(ACTION_SPACE)
    [outcome] = run_tasks(policy, AlfredEnv.many(1, library), [episode], navigate=True, oracles=ALL)
    assert [r["after_unreached"] for r in outcome.records[:3]] == [0, 1, 0]
    assert failure_summary([outcome])["replaced_unreached"] == 1
