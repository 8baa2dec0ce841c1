"""Which object an ALFRED step instruction acts on, read from its words (for the ``scene``
navigator, which knows the planned instructions but not the expert's trajectory).

``mentioned_classes`` finds the object classes an instruction names, in order (class names,
the project's human names and their last words, "clock" for an alarm clock, and the words of
ALFRED's annotators: "refrigerator", "counter", "set of keys", "cushion", "skillet", ...); a
word that can mean several classes ("lamp", "knife") means the ones the scene has. The
annotators' words (``SYNONYMS``) are written by hand, many of them picked from the train
split's statistics (each pickup instruction's words against the class its subgoal picked up);
so are the classes a word often means besides its own ("pan" for a pot, "spoon" for a ladle,
"soap" for a soap bottle: ``ALSO_MEANT``, used where the scene lacks the named class, or has
none at the place) and the words that single out one meaning of an ambiguous word ("the knife
with the yellow handle": ``CUES``).

``acted_on`` picks the one the step's interaction needs in reach, by the step's verbs (words in
a verb's place: not after "the" or "a", so "the heated potato", "the set of keys", "the light
blue book" are no verbs) and the class the agent was sent to: after going to a lamp, the lamp;
after going to a movable object, that object; after going to an appliance, the appliance
(unless the step picks something up); else heat / cool / clean act on the appliance, a
switch-on on the lamp, a put on the receptacle, a slice on the sliceable object named, a
pickup on the first movable object named after its verb. A pickup of what is in hand is done
already (the next verb counts; with none left, a full hand means a put). Pieces ("a slice of
apple", "the apple piece") are named by their whole, with ``Target.pieces`` set; the other
objects named are landmarks (``Target.beside``: "the knife next to the apple").
"""

from __future__ import annotations

import functools
import re
from collections.abc import Collection
from dataclasses import dataclass

from slhsp.envs.alfred.objects import (
    CLASS_ID,
    CLASSES,
    HUMAN_NAMES,
    IS_MOVABLE,
    IS_RECEPTACLE,
    SLICED_PARENT,
    SLICES,
)

SYNONYMS: dict[str, str] = {
    "refrigerator": "Fridge", "fridge": "Fridge", "freezer": "Fridge",
    "counter": "CounterTop", "countertop": "CounterTop", "counter top": "CounterTop",
    "kitchen counter": "CounterTop", "island": "CounterTop",
    "trash": "GarbageCan", "trash can": "GarbageCan", "trashcan": "GarbageCan",
    "garbage": "GarbageCan", "garbage bin": "GarbageCan", "bin": "GarbageCan",
    "recycling bin": "GarbageCan", "waste basket": "GarbageCan", "wastebasket": "GarbageCan",
    "sink": "SinkBasin", "basin": "SinkBasin", "tub": "BathtubBasin", "bathtub": "BathtubBasin",
    "bath tub": "BathtubBasin", "bath": "BathtubBasin",
    "microwave": "Microwave", "oven": "Microwave", "stove": "StoveBurner", "burner": "StoveBurner",
    "stove top": "StoveBurner", "stovetop": "StoveBurner",
    "cupboard": "Cabinet", "cabinet": "Cabinet", "drawer": "Drawer", "dresser": "Dresser",
    "table": "DiningTable", "dining table": "DiningTable", "kitchen table": "DiningTable",
    "coffee table": "CoffeeTable", "side table": "SideTable", "end table": "SideTable",
    "night stand": "SideTable", "nightstand": "SideTable", "desk": "Desk", "shelf": "Shelf",
    "couch": "Sofa", "sofa": "Sofa", "chair": "ArmChair", "armchair": "ArmChair",
    "bed": "Bed", "toilet": "Toilet", "lamp": "DeskLamp", "floor lamp": "FloorLamp",
    "desk lamp": "DeskLamp", "table lamp": "DeskLamp", "light": "DeskLamp",
    "coffee maker": "CoffeeMachine", "coffee machine": "CoffeeMachine",
    "coffee pot": "CoffeeMachine", "towel rack": "HandTowelHolder",
    "butter knife": "ButterKnife", "cell phone": "CellPhone", "smartphone": "CellPhone",
    "smart phone": "CellPhone", "phone": "CellPhone", "cellphone": "CellPhone",
    "remote": "RemoteControl", "remote control": "RemoteControl", "controller": "RemoteControl",
    "tv": "Television", "computer": "Laptop", "laptop": "Laptop", "lap top": "Laptop",
    "cd": "CD", "disc": "CD", "disk": "CD", "dvd": "CD", "compact disc": "CD",
    "key": "KeyChain", "keys": "KeyChain", "key chain": "KeyChain", "keychain": "KeyChain",
    "set of keys": "KeyChain", "key ring": "KeyChain", "glass": "Cup", "wine": "WineBottle",
    "wine bottle": "WineBottle", "spray bottle": "SprayBottle", "spray": "SprayBottle",
    "spray cleaner": "SprayBottle", "cleaner": "SprayBottle", "sprayer": "SprayBottle",
    "soap": "SoapBar", "bar of soap": "SoapBar", "soap bar": "SoapBar", "soap bottle": "SoapBottle",
    "lotion": "SoapBottle", "soap dispenser": "SoapBottle", "dispenser": "SoapBottle",
    "hand soap": "SoapBottle", "liquid soap": "SoapBottle", "soap pump": "SoapBottle",
    "toilet paper": "ToiletPaper", "roll": "ToiletPaper", "toilet paper roll": "ToiletPaper",
    "paper towel": "PaperTowelRoll", "paper towels": "PaperTowelRoll",
    "paper towel roll": "PaperTowelRoll",
    "tissue box": "TissueBox", "tissues": "TissueBox", "tissue": "TissueBox",
    "box of tissues": "TissueBox", "kleenex": "TissueBox",
    "credit card": "CreditCard", "card": "CreditCard", "cd case": "CD", "pencil": "Pencil",
    "coffee mug": "Mug", "coffee cup": "Mug", "mug": "Mug",
    "pen": "Pen", "watch": "Watch", "wristwatch": "Watch", "wrist watch": "Watch",
    "vase": "Vase", "statue": "Statue", "figurine": "Statue", "sculpture": "Statue",
    "trophy": "Statue", "box": "Box", "cardboard box": "Box",
    "newspaper": "Newspaper", "paper": "Newspaper", "pillow": "Pillow", "cushion": "Pillow",
    "plate": "Plate", "bowl": "Bowl", "pan": "Pan", "skillet": "Pan", "frying pan": "Pan",
    "fry pan": "Pan", "sauce pan": "Pan", "saucepan": "Pan", "pot": "Pot", "kettle": "Kettle",
    "tea kettle": "Kettle", "teakettle": "Kettle", "tea pot": "Kettle", "teapot": "Kettle",
    "spatula": "Spatula", "ladle": "Ladle", "scoop": "Ladle", "spoon": "Spoon", "fork": "Fork",
    "egg": "Egg", "apple": "Apple", "tomato": "Tomato", "potato": "Potato", "bread": "Bread",
    "loaf": "Bread", "lettuce": "Lettuce", "cabbage": "Lettuce", "head of lettuce": "Lettuce",
    "lettuce head": "Lettuce", "rag": "Cloth",
    "cloth": "Cloth", "wash cloth": "Cloth", "washcloth": "Cloth", "wash rag": "Cloth",
    "towel": "HandTowel", "hand towel": "HandTowel", "candle": "Candle", "alarm": "AlarmClock",
    "tablet": "Laptop", "book": "Book", "notebook": "Book", "textbook": "Book",
    "bread knife": "Knife", "chef knife": "Knife", "tube": "ToiletPaper", "wine glass": "Cup",
    "wine cup": "Cup", "vegetable": "Lettuce", "pepper grinder": "PepperShaker", "tray": "Plate",
    "jar": "Glassbottle", "carafe": "Glassbottle", "glass bottle": "Glassbottle",
    "sponge": "DishSponge", "dish sponge": "DishSponge", "racket": "TennisRacket",
    "racquet": "TennisRacket", "tennis racket": "TennisRacket", "bat": "BaseballBat",
    "baseball bat": "BaseballBat", "watering can": "WateringCan", "basketball": "BasketBall",
    "ball": "BasketBall",
}  # fmt: skip
"""Annotators' words for object classes (the project's own names are looked up too)."""

ALSO_MEANT: dict[str, tuple[str, ...]] = {
    "Pan": ("Pot", "Plate"), "Pot": ("Kettle", "WateringCan", "Pan"), "Plate": ("Bowl", "Pan"),
    "Bowl": ("Cup", "Pot", "Vase", "Plate"), "Cup": ("Bowl", "Glassbottle", "Vase"),
    "Mug": ("Cup",), "Spoon": ("Ladle", "Spatula"), "Ladle": ("Spoon",),
    "SoapBar": ("SoapBottle", "DishSponge"), "SoapBottle": ("SoapBar",),
    "DishSponge": ("SoapBar",), "Cloth": ("HandTowel",), "HandTowel": ("Cloth", "Towel"),
    "Box": ("TissueBox", "AlarmClock"), "Vase": ("Glassbottle",),
    "Pencil": ("Pen",), "Pen": ("Pencil",), "Egg": ("Potato",), "Potato": ("Egg",),
    "Apple": ("Tomato",), "Tomato": ("Apple",), "Kettle": ("WateringCan", "Pot"),
    "SprayBottle": ("SoapBottle",), "Newspaper": ("TissueBox", "ToiletPaper"),
    "ToiletPaper": ("PaperTowelRoll",), "PaperTowelRoll": ("ToiletPaper",),
    "Candle": ("Vase",), "Book": ("Laptop",), "Laptop": ("Book", "CellPhone"),
    "BaseballBat": ("TennisRacket",), "WineBottle": ("Glassbottle",),
    "Glassbottle": ("Vase", "WineBottle"),
}  # fmt: skip
"""Class -> the classes the annotators' words for it also mean, most often first (from the
train split's pickups): meant where the scene lacks the named class, and tried where it has
none of it at the place."""

CUES: dict[str, frozenset[str]] = {
    "Knife": frozenset({"yellow", "handle", "handled", "large", "big", "sharp", "chef", "gold",
                        "golden", "bread", "long", "metal"}),
    "ButterKnife": frozenset({"silver", "gray", "grey", "small", "little", "dinner"}),
    "Cup": frozenset({"green", "orange", "gold", "glass"}),
    "Mug": frozenset({"coffee"}),
    "PepperShaker": frozenset({"pepper", "grinder"}),
}  # fmt: skip
"""Words that single out one class of a word of several meanings (from the train split: "the
knife with the yellow handle" is a knife, "the silver knife" a butter knife)."""

PIECE_WORDS = frozenset(
    {"slice", "slices", "piece", "pieces", "section", "sections", "chunk", "chunks", "wedge",
     "wedges", "half", "halves", "sliced", "portion", "bit"}
)  # fmt: skip
"""Words that make the whole named next to them mean one of its pieces."""


def _vocabulary() -> dict[str, frozenset[str]]:
    """Phrase -> the classes it can mean."""
    words: dict[str, set[str]] = {}
    for name in CLASSES:
        words.setdefault(name.lower(), set()).add(name)
    for name, human in HUMAN_NAMES.items():
        words.setdefault(human.lower(), set()).add(name)
        if " " in human and name not in SLICED_PARENT:
            words.setdefault(human.split()[-1].lower(), set()).add(name)
    for phrase, name in SYNONYMS.items():
        words[phrase] = {name}  # the annotators' usual meaning wins
    for lamp in ("lamp", "light"):
        words[lamp] = {"DeskLamp", "FloorLamp"}
    # words the annotators use for either of two classes
    words["knife"] = {"Knife", "ButterKnife"}
    for word in ("salt", "pepper", "shaker", "salt shaker", "pepper shaker"):
        words[word] = {"SaltShaker", "PepperShaker"}
    for word in ("cup",):
        words[word] = {"Cup", "Mug"}
    return {phrase: frozenset(names) for phrase, names in words.items()}


VOCABULARY = _vocabulary()
"""Every phrase ``mentioned_classes`` knows, with the classes it can mean."""

PICK, PUT, HEAT, COOL, CLEAN, SLICE, SWITCH = (
    "pick", "put", "heat", "cool", "clean", "slice", "switch",
)  # fmt: skip
VERBS: dict[str, str] = {
    **dict.fromkeys(("pick", "take", "grab", "get", "remove", "retrieve", "lift", "collect",
                     "fetch", "obtain", "pickup"), PICK),
    **dict.fromkeys(("put", "place", "set", "drop", "leave", "insert", "deposit", "throw",
                     "toss", "rest", "dump", "return", "lay", "position", "stick"), PUT),
    **dict.fromkeys(("heat", "warm", "cook", "microwave", "nuke", "reheat"), HEAT),
    **dict.fromkeys(("cool", "chill", "refrigerate", "freeze"), COOL),
    **dict.fromkeys(("clean", "wash", "rinse", "scrub"), CLEAN),
    **dict.fromkeys(("slice", "cut", "chop", "dice"), SLICE),
    "toggle": SWITCH,
}  # fmt: skip
"""Verb -> the kind of step it asks for."""
_CLAUSE_ONLY = frozenset({"microwave", "light", "rest", "stick", "position", "return", "lay"})
"""Verbs that are mostly nouns: verbs only where a clause starts."""
_SWITCHERS = frozenset({"turn", "switch", "power", "flip", "click"})
_NOT_BEFORE_VERB = frozenset(
    {"the", "a", "an", "this", "that", "these", "those", "its", "your", "his", "her", "their",
     "some", "one", "another", "other", "of", "any", "each", "clean", "dirty", "more"}
)  # fmt: skip
_CLAUSE_START = frozenset({"and", "then", "to", "please", "now", "also", "finally", "next"})
_APPLIANCES = {HEAT: ("Microwave",), COOL: ("Fridge",), CLEAN: ("SinkBasin", "BathtubBasin")}
APPLIANCES = frozenset(n for names in _APPLIANCES.values() for n in names)
LAMPS = frozenset({"DeskLamp", "FloorLamp"})
_INTO = frozenset({"in", "on", "into", "onto", "inside", "atop", "within"})
_TOKEN = re.compile(r"[a-z]+|[.,;:!?]")
_WORD = re.compile(r"[a-z]+")


@dataclass(frozen=True)
class Target:
    """What a step acts on: any instance of ``classes`` (an instance of each where a pose has
    them all), preferably in or on one of ``near`` (the other places the instruction names);
    ``also``: classes its words may mean instead, where none of ``classes`` is at the place;
    ``pieces``: a piece of a whole in ``classes`` (where it has been cut); ``kind``: the verb's
    kind (``PICK``, ``PUT``, ``SLICE``, ...); ``beside``: the other classes named (landmarks
    of a pickup or slice: "the knife next to the apple")."""

    classes: frozenset[str]
    near: frozenset[str] = frozenset()
    also: tuple[str, ...] = ()
    pieces: bool = False
    kind: str = PICK
    beside: frozenset[str] = frozenset()


def mentioned_classes(text: str, present: Collection[str] | None = None) -> list[str]:
    """The object classes ``text`` names, in the order they appear (longest phrase first);
    with ``present`` only those, and an ambiguous word as the first present class it means."""
    return [min(names) for _, _, names in _mentions(_WORD.findall(text.lower()), present)]


@functools.lru_cache(maxsize=4096)
def mentioned_class_ids(text: str) -> tuple[frozenset[int], ...]:
    """The class ids each mention of ``text`` can mean, in the order of the mentions (read
    once per text: the agent asks every step)."""
    from slhsp.envs.alfred.objects import CLASS_ID

    spans = mention_spans(text)
    return tuple(frozenset(CLASS_ID[n] for n in names if n in CLASS_ID) for *_, names in spans)


def named_class_ids(text: str) -> tuple[int, ...]:
    """The ids of every object class ``text`` can name (each meaning of an ambiguous word),
    for ``agent.arguments_named``."""
    return tuple(sorted(set().union(*mentioned_class_ids(text))))


def mention_spans(text: str) -> list[tuple[int, int, str, frozenset[str]]]:
    """(start, end, phrase, classes) of each class ``text`` names: character offsets into
    ``text``, and the phrase as ``VOCABULARY`` knows it (singular where ``text`` has a plural)."""
    words = list(_WORD.finditer(text.lower()))
    spans = []
    for first, end, names in _mentions([w.group() for w in words], None):
        phrase = " ".join(w.group() for w in words[first:end])
        for known in (phrase, phrase[:-1], phrase[:-2]):
            if known in VOCABULARY:
                phrase = known
                break
        spans.append((words[first].start(), words[end - 1].end(), phrase, names))
    return spans


def _mentions(
    words: list[str], present: Collection[str] | None
) -> list[tuple[int, int, frozenset[str]]]:
    """(first word index, end index, the classes it can mean) of each class named in
    ``words`` (tokens that are no words are skipped over)."""
    found: list[tuple[int, int, frozenset[str]]] = []
    k = 0
    while k < len(words):
        for size in (4, 3, 2, 1):
            if len(words) - k < size:
                continue
            phrase = " ".join(words[k : k + size])
            names = VOCABULARY.get(phrase)
            if names is None and phrase.endswith("s"):
                names = VOCABULARY.get(phrase[:-1])
            if names is None and phrase.endswith("es"):
                names = VOCABULARY.get(phrase[:-2])
            if names is None:
                continue
            if present is not None:
                # a class the scene lacks: what the word also means
                names = frozenset(n for n in names if n in present) or _also_present(names, present)
            if names:
                found.append((k, k + size, names))
            k += size
            break
        else:
            k += 1
    return found


def _also_present(names: frozenset[str], present: Collection[str]) -> frozenset[str]:
    """The first class the words for ``names`` also mean that the scene has (empty: none)."""
    for name in sorted(names):
        for other in ALSO_MEANT.get(name, ()):
            if other in present:
                return frozenset({other})
    return frozenset()


def _verbs(tokens: list[str]) -> list[tuple[int, str]]:
    """(token index, kind) of each verb of ``tokens``: a word of ``VERBS`` not after an article
    (and for the nouns among them only where a clause starts), "set" not before "of", and a
    switch-on ("turn on the lamp", "turn the lamp on")."""
    found: list[tuple[int, str]] = []
    for k, word in enumerate(tokens):
        previous = tokens[k - 1] if k else "."
        starts = not previous.isalpha() or previous in _CLAUSE_START
        following = tokens[k + 1] if k + 1 < len(tokens) else "."
        if word in _SWITCHERS and previous not in _NOT_BEFORE_VERB:
            ahead = tokens[k + 1 : k + 6]
            stop = next((i for i, t in enumerate(ahead) if not t.isalpha()), len(ahead))
            if "on" in ahead[:stop]:
                found.append((k, SWITCH))
            continue
        kind = VERBS.get(word)
        if kind is None or previous in _NOT_BEFORE_VERB:
            continue
        if word in _CLAUSE_ONLY and not starts:
            continue
        if word == "set" and following == "of":
            continue
        if word == "light" and following not in ("up", "the", "on"):
            continue
        found.append((k, SWITCH if word == "light" else kind))
    return found


def acted_on(
    text: str,
    present: Collection[str] | None = None,
    destination: str | None = None,
    held: str | None = None,
) -> Target | None:
    """What the step's interaction needs in reach (None: nothing named). ``present``: the
    classes the scene has; ``destination``: the class the agent was sent to, as in ALFRED's
    plans, whose GotoLocation names the receptacle of a put, the appliance of a heat / cool /
    clean, the lamp of a switch-on, the usual place of what a pickup takes, or the movable
    object the step acts on itself; ``held``: the class in hand (a pickup of it is done)."""
    tokens = _TOKEN.findall(text.lower())
    words = [t for t in tokens if t.isalpha()]
    at_word = [k for k, t in enumerate(tokens) if t.isalpha()]  # word index -> token index
    mentions = [(at_word[a], at_word[b - 1] + 1, names)
                for a, b, names in _mentions(words, present)]  # fmt: skip
    verbs = _verbs(tokens)

    def there(names: Collection[str], kind: str) -> Target | None:
        kept = frozenset(n for n in names if present is None or n in present)
        return Target(kept, kind=kind) if kept else None

    def after(start: int, end: int) -> list[tuple[int, int, frozenset[str]]]:
        return [m for m in mentions if start <= m[0] < end]

    # the first verb that is not a pickup while the hands are full (of what it names, or of
    # nothing named: "take it to the shelf")
    bounds = [k for k, _ in verbs] + [len(tokens)]
    chosen, start, end = "", 0, len(tokens)
    for j, (k, kind) in enumerate(verbs):
        objects = _movables(after(k, bounds[j + 1]))
        if kind == PICK and held is not None and (not objects or held in objects[0][2]):
            continue
        chosen, start, end = kind, k, bounds[j + 1]
        break
    if not chosen:  # no verb left: a put where the hands are full, else a pickup
        chosen = PUT if held is not None else PICK
    if destination is not None:
        sent = frozenset({destination})
        if destination in LAMPS:  # no receptacle: a switch (on, or off as some say)
            return Target(sent, kind=SWITCH)
        if IS_MOVABLE[CLASS_ID[destination]]:  # the object itself (a pickup, put or slice)
            named = _movables(after(start, end)) or _movables(mentions)
            pieces = bool(named) and _names_piece(tokens, named[0])
            pieces = pieces and destination in {_whole(n) for n in named[0][2]}
            beside = _beside(mentions, sent, destination, held)
            return Target(sent, _places(mentions), kind=chosen, pieces=pieces, beside=beside)
        if destination in APPLIANCES and chosen != PICK:
            return Target(sent, kind=chosen)
    if chosen in (HEAT, COOL, CLEAN):
        appliances = _APPLIANCES[chosen]
        return there(appliances[:1], chosen) or there(appliances, chosen)
    if chosen == SWITCH:
        named_lamps = [names & LAMPS for _, _, names in mentions if names & LAMPS]
        return there(named_lamps[0] if named_lamps else LAMPS, SWITCH)
    if chosen == PUT:
        if destination is not None and IS_RECEPTACLE[CLASS_ID[destination]]:
            return Target(frozenset({destination}), kind=PUT)
        into = [k for k in range(start, end) if tokens[k] in _INTO]
        places = [m for m in after(into[0], end) if not _is_piece_mention(m)] if into else []
        if places:
            return Target(places[0][2], kind=PUT)
        return Target(mentions[-1][2], kind=PUT) if mentions else None
    if chosen == SLICE:
        named = [m for m in after(start, len(tokens)) + mentions
                 if any(_whole(n) in SLICES for n in m[2])]  # fmt: skip
        if not named:
            return None
        sliceable = frozenset(_whole(n) for n in named[0][2] if _whole(n) in SLICES)
        beside = _beside(mentions, sliceable, destination, held)
        return Target(sliceable, _places(mentions), kind=SLICE, beside=beside)
    if not mentions:
        return None
    near = _places(mentions)
    movable = _movables(after(start, end)) or _movables(mentions)
    if held is not None:
        movable = [m for m in movable if held not in m[2]] or movable
    if not movable:
        return Target(mentions[0][2], kind=PICK)
    first = movable[0]
    classes = frozenset(_whole(n) for n in first[2] if IS_MOVABLE[CLASS_ID[n]])
    if len(classes) > 1:  # a word of several meanings: the one the other words single out
        cued = frozenset(n for n in classes if CUES.get(n, frozenset()).intersection(words))
        classes = cued if len(cued) == 1 else classes
    also = tuple(dict.fromkeys(
        a for n in sorted(classes) for a in ALSO_MEANT.get(n, ())
        if a not in classes and (present is None or a in present)
    ))  # fmt: skip
    beside = _beside(mentions, classes, destination, held)
    return Target(classes, near, also, _names_piece(tokens, first), PICK, beside)


def _beside(
    mentions: list[tuple[int, int, frozenset[str]]],
    target: frozenset[str],
    destination: str | None,
    held: str | None,
) -> frozenset[str]:
    """The other classes ``mentions`` name (landmarks: "the knife next to the apple"), but
    not a word that may mean the target, the destination or the one in hand."""
    skip = {_whole(n) for n in target} | {destination, held}
    return frozenset(
        n
        for _, _, names in mentions
        if not skip.intersection(_whole(m) for m in names)
        for n in names
    )


def _movables(
    mentions: list[tuple[int, int, frozenset[str]]],
) -> list[tuple[int, int, frozenset[str]]]:
    return [m for m in mentions if any(IS_MOVABLE[CLASS_ID[n]] for n in m[2])]


def _places(mentions: list[tuple[int, int, frozenset[str]]]) -> frozenset[str]:
    """The static classes among ``mentions`` (the places an instruction names)."""
    return frozenset(n for _, _, names in mentions for n in names if not IS_MOVABLE[CLASS_ID[n]])


def _whole(name: str) -> str:
    return SLICED_PARENT.get(name, name)


def _is_piece_mention(mention: tuple[int, int, frozenset[str]]) -> bool:
    return all(n in SLICED_PARENT for n in mention[2])


def _names_piece(tokens: list[str], mention: tuple[int, int, frozenset[str]]) -> bool:
    """Whether ``mention`` names a piece: a piece class, or a piece word just before ("a slice
    of apple", "the sliced apple") or after it ("the apple slice")."""
    start, end, _ = mention
    if _is_piece_mention(mention):
        return True
    before = tokens[max(0, start - 3) : start]
    return bool(PIECE_WORDS.intersection(before + tokens[end : end + 1]))
