"""The fixed class table and name lookups."""

from __future__ import annotations

from slhsp.envs.alfred.objects import (
    CLASSES,
    MOVABLE,
    NUM_CLASSES,
    OPENABLE,
    RECEPTACLES,
    SLICES,
    TOGGLEABLE,
    class_id,
    human_name,
    lookup_class,
    object_class,
)


def test_table_is_fixed_and_covers_the_alfred_types() -> None:
    assert NUM_CLASSES == 116 == len(set(CLASSES))
    assert list(CLASSES) == sorted(CLASSES, key=str.lower)
    assert class_id("AlarmClock") == 0 and CLASSES[class_id("WineBottle")] == "WineBottle"
    for names in (MOVABLE, RECEPTACLES, OPENABLE, TOGGLEABLE, set(SLICES)):
        assert set(names) <= set(CLASSES)
    assert {piece for piece, _ in SLICES.values()} <= MOVABLE


def test_human_names_and_lookup() -> None:
    assert human_name("GarbageCan") == "garbage can"
    assert human_name("CounterTop") == "counter"
    assert lookup_class("garbage can") == "GarbageCan"
    assert lookup_class("sinkbasin") == "SinkBasin"
    assert lookup_class("Sink") == "Sink"  # an exact class name wins over a human name
    assert lookup_class("Pot") == "Pot" and lookup_class("potato") == "Potato"
    assert lookup_class("unicorn") is None


def test_object_class_of_ids() -> None:
    assert object_class("Apple|+00.10|+00.90|-01.00") == "Apple"
    assert object_class("Sink|+00.16|+00.82|-01.80|SinkBasin") == "SinkBasin"
    assert object_class("Apple|+00.10|+00.90|-01.00|AppleSliced_2") == "AppleSliced"
