"""The fixed table of ALFRED object classes and what each class can do.

Models name an object by its class id (an index into :data:`CLASSES`); the table is fixed in
code so that ids never depend on which data was read. It holds every object type of the ALFRED
floor plans (the union of the ``FloorPlanN-objects.json`` files of the release) plus the pieces
that slicing creates (``AppleSliced`` ... ``EggCracked``): 116 classes, sorted by name.

The property sets below are the symbolic simulator's physics: what can be picked up, what holds
other objects, what opens, what switches on, what a knife cuts. They follow the expert data
(every class the ALFRED expert opens, toggles, slices or puts into is in the matching set).
"""

from __future__ import annotations

import re

import numpy as np

CLASSES: tuple[str, ...] = (
    "AlarmClock", "Apple", "AppleSliced", "ArmChair", "BaseballBat", "BasketBall", "Bathtub",
    "BathtubBasin", "Bed", "Blinds", "Book", "Boots", "Bowl", "Box", "Bread", "BreadSliced",
    "ButterKnife", "Cabinet", "Candle", "Cart", "CD", "CellPhone", "Chair", "Cloth",
    "CoffeeMachine", "CoffeeTable", "CounterTop", "CreditCard", "Cup", "Curtains", "Desk",
    "DeskLamp", "DiningTable", "DishSponge", "Drawer", "Dresser", "Egg", "EggCracked", "Faucet",
    "FloorLamp", "Footstool", "Fork", "Fridge", "GarbageCan", "Glassbottle", "HandTowel",
    "HandTowelHolder", "HousePlant", "Kettle", "KeyChain", "Knife", "Ladle", "Lamp", "Laptop",
    "LaundryHamper", "LaundryHamperLid", "Lettuce", "LettuceSliced", "LightSwitch", "Microwave",
    "Mirror", "Mug", "Newspaper", "Ottoman", "Painting", "Pan", "PaperTowelRoll", "Pen", "Pencil",
    "PepperShaker", "Pillow", "Plate", "Plunger", "Poster", "Pot", "Potato", "PotatoSliced",
    "RemoteControl", "Safe", "SaltShaker", "ScrubBrush", "Shelf", "ShowerCurtain", "ShowerDoor",
    "ShowerGlass", "ShowerHead", "SideTable", "Sink", "SinkBasin", "SoapBar", "SoapBottle", "Sofa",
    "Spatula", "Spoon", "SprayBottle", "Statue", "StoveBurner", "StoveKnob", "TeddyBear",
    "Television", "TennisRacket", "TissueBox", "Toaster", "Toilet", "ToiletPaper",
    "ToiletPaperHanger", "Tomato", "TomatoSliced", "Towel", "TowelHolder", "TVStand", "Vase",
    "Watch", "WateringCan", "Window", "WineBottle",
)  # fmt: skip
"""Every object class, in id order."""

CLASS_ID: dict[str, int] = {name: index for index, name in enumerate(CLASSES)}
"""Class name -> class id."""

NUM_CLASSES = len(CLASSES)

MOVABLE: frozenset[str] = frozenset(
    {
        "AlarmClock", "Apple", "AppleSliced", "BaseballBat", "BasketBall", "Book", "Boots", "Bowl",
        "Box", "Bread", "BreadSliced", "ButterKnife", "CD", "Candle", "CellPhone", "Cloth",
        "CreditCard", "Cup", "DishSponge", "Egg", "EggCracked", "Footstool", "Fork", "Glassbottle",
        "HandTowel", "Kettle", "KeyChain", "Knife", "Ladle", "Laptop", "Lettuce", "LettuceSliced",
        "Mug", "Newspaper", "Pan", "PaperTowelRoll", "Pen", "Pencil", "PepperShaker", "Pillow",
        "Plate", "Plunger", "Pot", "Potato", "PotatoSliced", "RemoteControl", "SaltShaker",
        "ScrubBrush", "SoapBar", "SoapBottle", "Spatula", "Spoon", "SprayBottle", "Statue",
        "TeddyBear", "TennisRacket", "TissueBox", "ToiletPaper", "Tomato", "TomatoSliced", "Towel",
        "Vase", "Watch", "WateringCan", "WineBottle",
    }
)  # fmt: skip
"""Classes that can be picked up (the types of ``scene.object_poses`` plus slices); the rest
are static: their position comes from the objectIds seen in the expert data."""

RECEPTACLES: frozenset[str] = frozenset(
    {
        "ArmChair", "BathtubBasin", "Bed", "Bowl", "Box", "Cabinet", "Cart", "Chair",
        "CoffeeMachine", "CoffeeTable", "CounterTop", "Cup", "Desk", "DiningTable", "Drawer",
        "Dresser", "Fridge", "GarbageCan", "HandTowelHolder", "LaundryHamper", "Microwave", "Mug",
        "Ottoman", "Pan", "Plate", "Pot", "Safe", "Shelf", "SideTable", "SinkBasin", "Sofa",
        "StoveBurner", "Toaster", "Toilet", "ToiletPaperHanger", "TowelHolder", "TVStand",
    }
)  # fmt: skip
"""Classes that other objects can be put into or onto."""

MOVABLE_RECEPTACLES: frozenset[str] = RECEPTACLES & MOVABLE
"""Receptacles that can be carried (Bowl, Box, Cup, Mug, Pan, Plate, Pot): their contents move
with them."""

OPENABLE: frozenset[str] = frozenset(
    {"Box", "Cabinet", "Drawer", "Fridge", "Laptop", "Microwave", "Safe"}
)
"""Classes that open and close; an openable receptacle takes and gives objects only when open
and hides its contents when closed."""

OPEN_AT_START: frozenset[str] = frozenset({"Box", "Laptop"})
"""Openable classes that start open (the expert's first action on them is always a close)."""

TOGGLEABLE: frozenset[str] = frozenset(
    {
        "CoffeeMachine", "DeskLamp", "Faucet", "FloorLamp", "Lamp", "LightSwitch", "Microwave",
        "StoveKnob", "Television", "Toaster",
    }
)  # fmt: skip
"""Classes that switch on and off."""

SLICES: dict[str, tuple[str, int]] = {
    "Apple": ("AppleSliced", 3),
    "Bread": ("BreadSliced", 9),
    "Egg": ("EggCracked", 1),
    "Lettuce": ("LettuceSliced", 8),
    "Potato": ("PotatoSliced", 9),
    "Tomato": ("TomatoSliced", 7),
}
"""Sliceable class -> (class of its pieces, number of pieces). The counts are one more than the
highest piece index in the expert data (pieces are numbered from 0)."""

SLICED_PARENT: dict[str, str] = {piece: parent for parent, (piece, _) in SLICES.items()}
"""Piece class -> the class it was cut from."""

KNIVES: frozenset[str] = frozenset({"Knife", "ButterKnife"})
"""Classes that slice when held."""

DIRTYABLE: frozenset[str] = frozenset(
    {"Bed", "Bowl", "Cloth", "Cup", "Mirror", "Mug", "Pan", "Plate", "Pot"}
)
"""Classes that start dirty in scenes set up with ``dirty_and_empty``."""

FILLABLE: frozenset[str] = frozenset(
    {
        "Bowl",
        "Cup",
        "Glassbottle",
        "HousePlant",
        "Kettle",
        "Mug",
        "Pot",
        "WateringCan",
        "WineBottle",
    }
)
"""Classes that fill with water under a running faucet."""

_NAME_OVERRIDES = {
    "AppleSliced": "apple slice",
    "BathtubBasin": "bathtub",
    "BreadSliced": "bread slice",
    "CD": "CD",
    "CounterTop": "counter",
    "EggCracked": "cracked egg",
    "Glassbottle": "glass bottle",
    "KeyChain": "keychain",
    "LettuceSliced": "lettuce slice",
    "PotatoSliced": "potato slice",
    "SinkBasin": "sink",
    "TomatoSliced": "tomato slice",
    "TVStand": "TV stand",
}


def _human(name: str) -> str:
    if name in _NAME_OVERRIDES:
        return _NAME_OVERRIDES[name]
    return " ".join(part.lower() for part in re.findall(r"[A-Z][a-z]*", name))


HUMAN_NAMES: dict[str, str] = {name: _human(name) for name in CLASSES}
"""Class name -> the name people use ("GarbageCan" -> "garbage can", "CounterTop" -> "counter")."""

_LOOKUP: dict[str, str] = {
    **{name.lower(): name for name in CLASSES},
    **{human.lower(): name for name, human in HUMAN_NAMES.items()},
}


def class_id(name: str) -> int:
    """The id of class ``name`` (exact class name); KeyError names the unknown class."""
    try:
        return CLASS_ID[name]
    except KeyError:
        raise KeyError(f"unknown ALFRED object class {name!r}") from None


def lookup_class(text: str) -> str | None:
    """The class meant by ``text``: a class name in any case ("countertop", "CounterTop") or a
    human name ("garbage can"); None when it names no class."""
    if text in CLASS_ID:
        return text
    key = " ".join(text.strip().lower().split())
    return _LOOKUP.get(key) or _LOOKUP.get(key.replace(" ", ""))


def object_class(object_id: str) -> str:
    """The class written in an ALFRED objectId.

    ``Type|x|y|z`` has its type first; basins (``Sink|x|y|z|SinkBasin``) and pieces
    (``Apple|x|y|z|AppleSliced_1``) have it last, the pieces with a ``_k`` suffix.
    """
    parts = object_id.split("|")
    if len(parts) > 4:
        return parts[-1].split("_", 1)[0]
    return parts[0]


def human_name(name: str) -> str:
    """The human name of class ``name``."""
    return HUMAN_NAMES[name]


def _mask(names: frozenset[str]) -> np.ndarray:
    mask = np.zeros(NUM_CLASSES, dtype=bool)
    mask[[CLASS_ID[name] for name in names]] = True
    mask.flags.writeable = False
    return mask


IS_MOVABLE = _mask(MOVABLE)
IS_RECEPTACLE = _mask(RECEPTACLES)
IS_OPENABLE = _mask(OPENABLE)
IS_TOGGLEABLE = _mask(TOGGLEABLE)
IS_SLICEABLE = _mask(frozenset(SLICES))
IS_KNIFE = _mask(KNIVES)
"""Read-only boolean arrays over class ids, for vectorised checks."""
