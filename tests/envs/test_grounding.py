"""The grounding a closed-loop describer reads: verdicts from observations, what was seen."""

from __future__ import annotations

import numpy as np

from slhsp.data.episode import Episode, Subtask
from slhsp.envs.grounding import (
    FAILED,
    MAX_SEEN,
    OK,
    TIMEOUT,
    GroundingMemory,
    Observed,
    expert_groundings,
    grounding_text,
)


def read(observation: np.ndarray) -> Observed:
    """[3] ints: object word id (0: none), held word id (0: none), last action failed."""
    word, held, failed = (int(v) for v in observation)
    objects = (f"thing{word}",) if word else ()
    return Observed(objects, f"held{held}" if held else None, bool(failed))


def obs(word: int = 0, held: int = 0, failed: int = 0) -> np.ndarray:
    return np.array([word, held, failed])


def test_verdicts_come_with_the_observation_after_the_last_action() -> None:
    memory = GroundingMemory(read)
    memory.note(obs(1))
    memory.end_subtask(timed_out=False)
    memory.note(obs(2))  # the last action of subtask 1 worked
    assert memory.verdicts == [OK]
    memory.note(obs(2, failed=1))  # an action of subtask 2 failed, later ones worked
    memory.note(obs(3))
    memory.end_subtask(timed_out=False)
    memory.note(obs(3))
    memory.end_subtask(timed_out=True)
    memory.note(obs(3))
    memory.end_subtask(timed_out=False)
    memory.note(obs(4, held=5, failed=1))  # the ending action itself failed
    assert memory.verdicts == [OK, FAILED, TIMEOUT, FAILED]
    grounding = memory.current(4)
    assert grounding.seen == ("thing4", "thing3", "thing2", "thing1")  # the latest first
    assert grounding.holding == "held5" and grounding.verdicts == (OK, FAILED, TIMEOUT, FAILED)
    # instructions whose subtask has not ended yet count as ok
    assert memory.current(5).verdicts[-1] == OK and len(memory.current(2).verdicts) == 2


def test_the_most_recently_seen_words_are_kept_up_to_the_cap() -> None:
    memory = GroundingMemory(read)
    for word in [*range(1, MAX_SEEN + 6), 1, 2]:
        memory.note(obs(word))
    seen = memory.current(0).seen
    assert len(seen) == MAX_SEEN and seen[:3] == ("thing2", "thing1", f"thing{MAX_SEEN + 5}")
    assert "thing3" not in seen and seen[-1] == "thing8"  # the oldest dropped


def test_without_a_reader_only_timeouts_are_known() -> None:
    memory = GroundingMemory(None)
    memory.note(obs(1, failed=1))
    memory.end_subtask(timed_out=True)
    memory.note(obs(1))
    assert memory.verdicts == [TIMEOUT] and memory.current(1).seen == ()


def test_expert_grounding_sees_up_to_each_subtask_start() -> None:
    observations = np.array([obs(1), obs(2), obs(3, held=7), obs(4, held=7), obs(5)])
    episode = Episode(
        episode_id="e", trajectory_id="t", env="toy", goal="g",
        observations=observations, actions=np.zeros(5, np.int64),
        action_args=np.full(5, -1, np.int64),
        subtasks=(Subtask(0, 1, "a"), Subtask(2, 3, "b"), Subtask(4, 4, "c")),
    )  # fmt: skip
    groundings = expert_groundings(episode, read)
    assert len(groundings) == 4
    assert [g.seen for g in groundings] == [
        ("thing1",),
        ("thing3", "thing2", "thing1"),
        ("thing5", "thing4", "thing3", "thing2", "thing1"),
        ("thing5", "thing4", "thing3", "thing2", "thing1"),
    ]
    assert [g.verdicts for g in groundings] == [(), (OK,), (OK, OK), (OK, OK, OK)]
    assert groundings[1].holding == "held7" and groundings[2].holding is None
    assert grounding_text(groundings[1]) == "holding: held7 seen: thing3 , thing2 , thing1"


def test_a_subtask_ended_after_its_last_observation_gets_its_verdict_at_once() -> None:
    memory = GroundingMemory(read)
    memory.note(obs(1), step=0)
    memory.note(obs(1, failed=1), step=1)  # a navigator's forced action failed
    memory.note(obs(1, failed=1), step=1)  # the same observation again is not read twice
    memory.end_subtask(timed_out=False, observed=True)
    assert memory.verdicts == [FAILED]
    memory.note(obs(2), step=2)
    memory.end_subtask(timed_out=False, observed=True)
    assert memory.verdicts == [FAILED, OK]
