"""ALFRED's lexicon: the goal's objects as placeholders in instructions, and filled back."""

from __future__ import annotations

from slhsp.envs.alfred.lexicon import LEXICON
from slhsp.envs.alfred.spec import ALFRED, ALFRED_FEATURES


def test_slots_are_the_objects_of_the_goal_in_order() -> None:
    slots = LEXICON.slots("Heat a tomato and place it in a bin with another tomato.")
    assert [(s.placeholder, s.key, s.words, s.name) for s in slots] == [
        ("<o1>", "Tomato", "tomato", "tomato"),
        ("<o2>", "GarbageCan", "bin", "garbage can"),
    ]
    # "lamp" may be a desk or a floor lamp: no slot
    assert [s.key for s in LEXICON.slots("Look at a mug under a lamp.")] == ["Mug"]
    assert LEXICON.slots("Turn around twice.") == ()
    # a head of lettuce is lettuce, not the shower head
    for goal in ("Place a chilled head of lettuce on a plate.", "Put a lettuce head in the sink."):
        assert LEXICON.slots(goal)[0].key == "Lettuce"


def test_any_words_for_a_slot_class_become_its_placeholder() -> None:
    slots = LEXICON.slots("Heat a tomato and place it in a bin.")
    assert LEXICON.delexicalize("Put the tomatoes in the trash can.", slots) == (
        "Put the <o1> in the <o2>."
    )
    assert LEXICON.delexicalize("Go to the garbage can", slots) == "Go to the <o2>"
    # other classes stay as they are
    assert LEXICON.delexicalize("pick up the knife on the counter", slots) == (
        "pick up the knife on the counter"
    )


def test_placeholders_are_filled_with_the_goal_words_or_in_a_go_to_the_class_name() -> None:
    slots = LEXICON.slots("Heat a tomato and place it in a bin.")
    assert LEXICON.relexicalize("put the <o1> in the <o2> .", slots) == (
        "put the tomato in the bin."
    )
    # the navigators read class names only ("bin" is none)
    assert LEXICON.relexicalize("Go to the <o2>", slots) == "Go to the garbage can"
    # a placeholder without a slot is left out
    assert LEXICON.relexicalize("pick up the <o3>", slots) == "pick up the"
    # plans in templates name every object by its class's name
    assert LEXICON.relexicalize("put the <o1> in the <o2>", slots, names=True) == (
        "put the tomato in the garbage can"
    )


def test_delexicalised_text_round_trips_to_the_goal_words() -> None:
    goal = "Put a clean mug in the coffee machine."
    slots = LEXICON.slots(goal)
    text = "Rinse the mug in the sink, then put the mug in the coffee machine."
    assert LEXICON.relexicalize(LEXICON.delexicalize(text, slots), slots) == text
    assert LEXICON.named(text) == ("Mug", "SinkBasin", "Mug", "CoffeeMachine")


def test_alfred_and_its_feature_episodes_have_the_lexicon() -> None:
    assert ALFRED.lexicon is LEXICON
    assert ALFRED_FEATURES.lexicon is LEXICON
