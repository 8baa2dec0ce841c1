"""Which object an ALFRED step instruction acts on, read from its words (for the ``scene``
navigator, which knows the planned instructions but not the expert's trajectory).

``mentioned_classes`` finds the object classes an instruction names, in order (class names,
the project's human names, and the common words of ALFRED's annotators: "refrigerator",
"counter", "trash can", ...). ``acted_on`` picks the one the step's interaction needs in reach:
the receptacle of a put, the appliance of heat / cool / clean, the lamp of a switch-on, else
the first object named (what a pickup or slice takes).
"""

from __future__ import annotations

import re

from slhsp.envs.alfred.objects import CLASS_ID, IS_MOVABLE, lookup_class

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
    "knife": "Knife", "butter knife": "ButterKnife", "cell phone": "CellPhone",
    "phone": "CellPhone", "cellphone": "CellPhone", "remote": "RemoteControl",
    "remote control": "RemoteControl", "controller": "RemoteControl", "tv": "Television",
    "computer": "Laptop", "laptop": "Laptop", "cd": "CD", "disc": "CD", "key": "KeyChain",
    "keys": "KeyChain", "key chain": "KeyChain", "keychain": "KeyChain", "glass": "Cup",
    "wine bottle": "WineBottle", "bottle": "WineBottle", "spray bottle": "SprayBottle",
    "soap": "SoapBar", "bar of soap": "SoapBar", "soap bottle": "SoapBottle",
    "toilet paper": "ToiletPaper", "tissue box": "TissueBox", "tissues": "TissueBox",
    "credit card": "CreditCard", "card": "CreditCard", "cd case": "CD", "pencil": "Pencil",
    "pen": "Pen", "watch": "Watch", "vase": "Vase", "statue": "Statue", "box": "Box",
    "newspaper": "Newspaper", "paper": "Newspaper", "pillow": "Pillow", "plate": "Plate",
    "bowl": "Bowl", "mug": "Mug", "cup": "Cup", "pan": "Pan", "pot": "Pot", "kettle": "Kettle",
    "spatula": "Spatula", "ladle": "Ladle", "spoon": "Spoon", "fork": "Fork",
    "egg": "Egg", "apple": "Apple", "tomato": "Tomato", "potato": "Potato", "bread": "Bread",
    "loaf": "Bread", "lettuce": "Lettuce", "cabbage": "Lettuce",
}  # fmt: skip
"""Annotators' words for object classes (the project's own names are looked up too)."""

_PUT = ("put", "place", "set", "drop", "leave", "insert", "deposit", "throw", "toss", "rest")
_HEAT = ("heat", "warm", "cook", "microwave")
_COOL = ("cool", "chill", "refrigerate", "freeze")
_CLEAN = ("clean", "wash", "rinse", "scrub")
_SWITCH = ("turn on", "switch on", "light", "toggle", "power on", "lamp on")
_INTO = frozenset({"in", "on", "into", "onto", "inside", "atop", "within"})
_WORD = re.compile(r"[a-z]+")


def mentioned_classes(text: str) -> list[str]:
    """The object classes ``text`` names, in the order they appear (longest phrase first)."""
    return [name for _, name in _mentions(_WORD.findall(text.lower()))]


def _mentions(words: list[str]) -> list[tuple[int, str]]:
    """(word index, class) of each class named in ``words``."""
    found: list[tuple[int, str]] = []
    k = 0
    while k < len(words):
        for size in (3, 2, 1):
            phrase = " ".join(words[k : k + size])
            if len(words) - k < size:
                continue
            name = SYNONYMS.get(phrase) or _singular(phrase)
            if name is not None:
                found.append((k, name))
                k += size
                break
        else:
            k += 1
    return found


def _singular(phrase: str) -> str | None:
    name = lookup_class(phrase)
    if name is None and phrase.endswith("s"):
        name = SYNONYMS.get(phrase[:-1]) or lookup_class(phrase[:-1])
    return name


def acted_on(text: str) -> str | None:
    """The class whose instance the step's interaction needs in reach (None: none named)."""
    words = _WORD.findall(text.lower())
    lowered = " " + " ".join(words) + " "
    mentions = _mentions(words)
    named = [name for _, name in mentions]

    def says(verbs: tuple[str, ...]) -> bool:
        return any(f" {verb}" in lowered for verb in verbs)

    if says(_HEAT):
        return "Microwave"
    if says(_COOL):
        return "Fridge"
    if says(_CLEAN):
        return "SinkBasin"
    if says(_SWITCH):
        lamps = [n for n in named if n in ("DeskLamp", "FloorLamp")]
        return lamps[0] if lamps else "DeskLamp"
    if not named:
        return None
    if says(_PUT):
        # the receptacle: the first class named after the first "in" / "on" / ... phrase
        where = [k for k, word in enumerate(words) if word in _INTO]
        after = [name for k, name in mentions if where and k > where[0]]
        return after[0] if after else named[-1]
    movable = [n for n in named if IS_MOVABLE[CLASS_ID[n]]]
    return movable[0] if movable else named[0]
