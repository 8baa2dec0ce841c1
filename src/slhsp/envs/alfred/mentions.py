"""Which object an ALFRED step instruction acts on, read from its words (for the ``scene``
navigator, which knows the planned instructions but not the expert's trajectory).

``mentioned_classes`` finds the object classes an instruction names, in order (class names,
the project's human names and their last words, "clock" for an alarm clock, and the common
words of ALFRED's annotators: "refrigerator", "counter", "trash can", ...); a word that can
mean several classes ("lamp", "table") means the one the scene has. ``acted_on`` picks the
one the step's interaction needs in reach: the receptacle of a put, the appliance of heat /
cool / clean, the lamp of a switch-on, else the first object named (what a pickup or slice
takes).
"""

from __future__ import annotations

import re
from collections.abc import Collection
from dataclasses import dataclass

from slhsp.envs.alfred.objects import (
    CLASS_ID,
    CLASSES,
    HUMAN_NAMES,
    IS_MOVABLE,
    IS_RECEPTACLE,
)

SYNONYMS: dict[str, str] = {
    "refrigerator": "Fridge", "fridge": "Fridge", "freezer": "Fridge",
    "counter": "CounterTop", "countertop": "CounterTop", "counter top": "CounterTop",
    "kitchen counter": "CounterTop", "island": "CounterTop",
    "trash": "GarbageCan", "trash can": "GarbageCan", "trashcan": "GarbageCan",
    "garbage": "GarbageCan", "garbage bin": "GarbageCan", "bin": "GarbageCan",
    "recycling bin": "GarbageCan", "waste basket": "GarbageCan", "wastebasket": "GarbageCan",
    "sink": "SinkBasin", "basin": "SinkBasin", "tub": "BathtubBasin", "bathtub": "BathtubBasin",
    "microwave": "Microwave", "oven": "Microwave", "stove": "StoveBurner", "burner": "StoveBurner",
    "cupboard": "Cabinet", "cabinet": "Cabinet", "drawer": "Drawer", "dresser": "Dresser",
    "table": "DiningTable", "dining table": "DiningTable", "kitchen table": "DiningTable",
    "coffee table": "CoffeeTable", "side table": "SideTable", "end table": "SideTable",
    "night stand": "SideTable", "nightstand": "SideTable", "desk": "Desk", "shelf": "Shelf",
    "couch": "Sofa", "sofa": "Sofa", "chair": "ArmChair", "armchair": "ArmChair",
    "bed": "Bed", "toilet": "Toilet", "lamp": "DeskLamp", "floor lamp": "FloorLamp",
    "desk lamp": "DeskLamp", "table lamp": "DeskLamp", "light": "DeskLamp",
    "butter knife": "ButterKnife", "cell phone": "CellPhone",
    "phone": "CellPhone", "cellphone": "CellPhone", "remote": "RemoteControl",
    "remote control": "RemoteControl", "controller": "RemoteControl", "tv": "Television",
    "computer": "Laptop", "laptop": "Laptop", "cd": "CD", "disc": "CD", "key": "KeyChain",
    "keys": "KeyChain", "key chain": "KeyChain", "keychain": "KeyChain", "glass": "Cup",
    "wine bottle": "WineBottle", "spray bottle": "SprayBottle", "spray": "SprayBottle",
    "soap": "SoapBar", "bar of soap": "SoapBar", "soap bottle": "SoapBottle",
    "toilet paper": "ToiletPaper", "tissue box": "TissueBox", "tissues": "TissueBox",
    "credit card": "CreditCard", "card": "CreditCard", "cd case": "CD", "pencil": "Pencil",
    "coffee mug": "Mug",
    "pen": "Pen", "watch": "Watch", "vase": "Vase", "statue": "Statue", "box": "Box",
    "newspaper": "Newspaper", "paper": "Newspaper", "pillow": "Pillow", "plate": "Plate",
    "bowl": "Bowl", "pan": "Pan", "pot": "Pot", "kettle": "Kettle",
    "spatula": "Spatula", "ladle": "Ladle", "spoon": "Spoon", "fork": "Fork",
    "egg": "Egg", "apple": "Apple", "tomato": "Tomato", "potato": "Potato", "bread": "Bread",
    "loaf": "Bread", "lettuce": "Lettuce", "cabbage": "Lettuce", "rag": "Cloth",
    "towel": "Towel", "candle": "Candle", "alarm": "AlarmClock", "tablet": "Laptop",
    "book": "Book", "notebook": "Book",
}  # fmt: skip
"""Annotators' words for object classes (the project's own names are looked up too)."""


def _vocabulary() -> dict[str, frozenset[str]]:
    """Phrase -> the classes it can mean."""
    words: dict[str, set[str]] = {}
    for name in CLASSES:
        words.setdefault(name.lower(), set()).add(name)
    for name, human in HUMAN_NAMES.items():
        words.setdefault(human.lower(), set()).add(name)
        if " " in human:
            words.setdefault(human.split()[-1].lower(), set()).add(name)
    for phrase, name in SYNONYMS.items():
        words[phrase] = {name}  # the annotators' usual meaning wins
    for lamp in ("lamp", "light"):
        words[lamp] = {"DeskLamp", "FloorLamp"}
    # words the annotators use for either of two classes
    words["knife"] = {"Knife", "ButterKnife"}
    for word in ("salt", "pepper", "shaker", "salt shaker", "pepper shaker"):
        words[word] = {"SaltShaker", "PepperShaker"}
    for word in ("cup", "mug", "coffee cup"):
        words[word] = {"Cup", "Mug"}
    return {phrase: frozenset(names) for phrase, names in words.items()}


VOCABULARY = _vocabulary()
"""Every phrase ``mentioned_classes`` knows, with the classes it can mean."""

_PUT = ("put", "place", "set", "drop", "leave", "insert", "deposit", "throw", "toss", "rest")
_HEAT = ("heat", "warm", "cook", "microwave")
_COOL = ("cool", "chill", "refrigerate", "freeze")
_CLEAN = ("clean", "wash", "rinse", "scrub")
_SWITCH = (
    "turn on",
    "switch on",
    "light",
    "toggle",
    "power on",
    "lamp on",
    "cut on",
    "turn the lamp on",
    "turn the light on",
)
_INTO = frozenset({"in", "on", "into", "onto", "inside", "atop", "within"})
_WORD = re.compile(r"[a-z]+")


@dataclass(frozen=True)
class Target:
    """What a step acts on: any instance of ``classes``, preferably in or on one of ``near``
    (the other places the instruction names)."""

    classes: frozenset[str]
    near: frozenset[str] = frozenset()


def mentioned_classes(text: str, present: Collection[str] | None = None) -> list[str]:
    """The object classes ``text`` names, in the order they appear (longest phrase first);
    with ``present`` only those, and an ambiguous word as the first present class it means."""
    return [min(names) for _, names in _mentions(_WORD.findall(text.lower()), present)]


def _mentions(
    words: list[str], present: Collection[str] | None
) -> list[tuple[int, frozenset[str]]]:
    """(word index, the classes it can mean) of each class named in ``words``."""
    found: list[tuple[int, frozenset[str]]] = []
    k = 0
    while k < len(words):
        for size in (3, 2, 1):
            if len(words) - k < size:
                continue
            phrase = " ".join(words[k : k + size])
            names = VOCABULARY.get(phrase)
            if names is None and phrase.endswith("s"):
                names = VOCABULARY.get(phrase[:-1])
            if names is None:
                continue
            if present is not None:
                names = frozenset(n for n in names if n in present)
            if names:
                found.append((k, names))
            k += size
            break
        else:
            k += 1
    return found


def acted_on(
    text: str, present: Collection[str] | None = None, destination: str | None = None
) -> Target | None:
    """What the step's interaction needs in reach (None: nothing named). ``present``: the
    classes the scene has; ``destination``: the class the agent was sent to, which is the
    receptacle of a put (as in ALFRED's plans, whose GotoLocation names it)."""
    words = _WORD.findall(text.lower())
    lowered = " " + " ".join(words) + " "
    mentions = _mentions(words, present)

    def says(verbs: tuple[str, ...]) -> bool:
        return any(f" {verb}" in lowered for verb in verbs)

    def there(names: Collection[str]) -> Target | None:
        kept = frozenset(n for n in names if present is None or n in present)
        return Target(kept) if kept else None

    for verbs, appliances in ((_HEAT, ("Microwave",)), (_COOL, ("Fridge",)),
                              (_CLEAN, ("SinkBasin", "BathtubBasin"))):  # fmt: skip
        if says(verbs):
            return there(appliances[:1]) or there(appliances)
    lamps = frozenset({"DeskLamp", "FloorLamp"})
    if says(_SWITCH):
        named_lamps = [names & lamps for _, names in mentions if names & lamps]
        return there(named_lamps[0]) if named_lamps else there(lamps)
    if says(_PUT):
        # the receptacle: the destination; else the first class named after the first "in" /
        # "on" / ... phrase
        where = [k for k, word in enumerate(words) if word in _INTO]
        after = [names for k, names in mentions if where and k > where[0]]
        if destination is not None and IS_RECEPTACLE[CLASS_ID[destination]]:
            return Target(frozenset({destination}))
        if mentions:
            return Target(after[0] if after else mentions[-1][1])
    if not mentions:
        return None
    near = frozenset(n for _, names in mentions for n in names if not IS_MOVABLE[CLASS_ID[n]])
    movable = [names for _, names in mentions if any(IS_MOVABLE[CLASS_ID[n]] for n in names)]
    if not movable:
        return Target(mentions[0][1])
    chosen = frozenset(n for n in movable[0] if IS_MOVABLE[CLASS_ID[n]])
    return Target(chosen, near)
