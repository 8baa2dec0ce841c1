"""BabyAI's lexicon: object descriptions as slots, their placeholders, back to the same words."""

from __future__ import annotations

from slhsp.envs.babyai.lexicon import LEXICON
from slhsp.envs.babyai.spec import BABYAI
from slhsp.envs.lexicon import PLACEHOLDERS

GOAL = "open the red door and open a door on your left, then put the purple ball next to the door"


def test_slots_are_whole_descriptions_in_order_of_first_use() -> None:
    slots = LEXICON.slots(GOAL)
    assert [s.words for s in slots] == [
        "the red door", "a door on your left", "the purple ball", "the door",
    ]  # fmt: skip
    assert [s.placeholder for s in slots] == list(PLACEHOLDERS)
    delexicalised = LEXICON.delexicalize(GOAL, slots)
    assert delexicalised == "open <o1> and open <o2>, then put <o3> next to <o4>"
    assert LEXICON.relexicalize(delexicalised, slots) == GOAL


def test_instructions_share_the_goals_placeholders() -> None:
    slots = LEXICON.slots(GOAL)
    step = "put the purple ball next to the door"
    assert LEXICON.delexicalize(step, slots) == "put <o3> next to <o4>"
    assert LEXICON.relexicalize("put <o4> next to <o3>", slots) == (
        "put the door next to the purple ball"
    )
    assert (
        LEXICON.relexicalize("go to <o1> and <o2>", slots[:1]) == "go to the red door and"
    )  # no slot: out


def test_a_repeated_description_is_one_slot_and_the_fifth_is_left_as_words() -> None:
    goal = (
        "pick up the key and put the key next to a ball, then put the grey box next to "
        "the blue ball behind you after you go to the green object in front of you"
    )
    slots = LEXICON.slots(goal)
    assert [s.key for s in slots] == [
        "the key",
        "a ball",
        "the grey box",
        "the blue ball behind you",
    ]
    assert LEXICON.delexicalize(goal, slots).endswith("go to the green object in front of you")
    assert LEXICON.named("go to the green object in front of you") == (
        "the green object in front of you",
    )


def test_words_that_are_no_description_stay() -> None:
    assert LEXICON.slots("go to the hall") == ()
    assert LEXICON.delexicalize("pick up a ballot", LEXICON.slots("pick up a ball")) == (
        "pick up a ballot"
    )


def test_babyai_offers_it_to_a_delexicalised_describer() -> None:
    assert BABYAI.lexicon is LEXICON
