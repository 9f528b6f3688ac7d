"""The project's own object knowledge: what each class of object is, and where it belongs.

Class names and property names follow VirtualHome's vocabulary so that generated homes
and real VirtualHome apartments read the same to the agent. The tables are written for
this project: properties per class, the rooms furniture stands in, and the plausible
places of each prop with a weight (how often a person would find it there).
"""

from __future__ import annotations

from dataclasses import dataclass

ROOMS = ("kitchen", "livingroom", "bedroom", "bathroom")


@dataclass(frozen=True)
class ObjectClass:
    name: str
    category: str
    properties: frozenset[str]
    states: frozenset[str] = frozenset()


def _c(name: str, category: str, properties: str, states: str = "") -> ObjectClass:
    return ObjectClass(name, category, frozenset(properties.split()), frozenset(states.split()))


# Furniture and appliances: they stand in a room and never move.
FURNITURE = {
    c.name: c
    for c in (
        _c("kitchentable", "Furniture", "SURFACES"),
        _c("kitchencounter", "Furniture", "SURFACES"),
        _c("kitchencabinet", "Furniture", "CAN_OPEN CONTAINERS", "CLOSED"),
        _c("fridge", "Appliances", "CAN_OPEN CONTAINERS HAS_PLUG", "CLOSED PLUGGED_IN"),
        _c(
            "microwave",
            "Appliances",
            "CAN_OPEN CONTAINERS HAS_SWITCH HAS_PLUG",
            "CLOSED OFF PLUGGED_IN",
        ),
        _c(
            "dishwasher",
            "Appliances",
            "CAN_OPEN CONTAINERS HAS_SWITCH HAS_PLUG",
            "CLOSED OFF PLUGGED_IN",
        ),
        _c("stove", "Appliances", "CAN_OPEN CONTAINERS HAS_SWITCH", "CLOSED OFF"),
        _c("sink", "Furniture", "CONTAINERS"),
        _c("coffeemaker", "Appliances", "HAS_SWITCH HAS_PLUG", "OFF PLUGGED_IN"),
        _c("toaster", "Appliances", "HAS_SWITCH HAS_PLUG", "OFF PLUGGED_IN"),
        _c("tv", "Electronics", "HAS_SWITCH HAS_PLUG LOOKABLE", "OFF PLUGGED_IN"),
        _c("tvstand", "Furniture", "SURFACES"),
        _c("sofa", "Furniture", "SITTABLE LIEABLE SURFACES"),
        _c("coffeetable", "Furniture", "SURFACES"),
        _c("bookshelf", "Furniture", "SURFACES"),
        _c("cabinet", "Furniture", "CAN_OPEN CONTAINERS", "CLOSED"),
        _c("floorlamp", "Lamps", "HAS_SWITCH HAS_PLUG", "OFF PLUGGED_IN"),
        _c("tablelamp", "Lamps", "HAS_SWITCH HAS_PLUG", "OFF PLUGGED_IN"),
        _c("radio", "Electronics", "HAS_SWITCH HAS_PLUG", "OFF PLUGGED_IN"),
        _c("computer", "Electronics", "HAS_SWITCH HAS_PLUG", "OFF PLUGGED_IN"),
        _c("desk", "Furniture", "SURFACES"),
        _c("chair", "Furniture", "SITTABLE"),
        _c("bed", "Furniture", "SURFACES SITTABLE LIEABLE"),
        _c("nightstand", "Furniture", "SURFACES CAN_OPEN CONTAINERS", "CLOSED"),
        _c("closet", "Furniture", "CAN_OPEN CONTAINERS", "CLOSED"),
        _c("bathroomcounter", "Furniture", "SURFACES"),
        _c("bathroomcabinet", "Furniture", "CAN_OPEN CONTAINERS", "CLOSED"),
        _c("toilet", "Furniture", "SITTABLE"),
        _c(
            "washingmachine",
            "Appliances",
            "CAN_OPEN CONTAINERS HAS_SWITCH HAS_PLUG",
            "CLOSED OFF PLUGGED_IN",
        ),
    )
}

# Small things a person can carry.
PROPS = {
    c.name: c
    for c in (
        _c("plate", "Props", "GRABBABLE RECIPIENT SURFACES"),
        _c("wineglass", "Props", "GRABBABLE RECIPIENT POURABLE"),
        _c("waterglass", "Props", "GRABBABLE RECIPIENT POURABLE"),
        _c("mug", "Props", "GRABBABLE RECIPIENT POURABLE"),
        _c("bowl", "Props", "GRABBABLE RECIPIENT"),
        _c("cutleryfork", "Props", "GRABBABLE"),
        _c("cutleryknife", "Props", "GRABBABLE"),
        _c("fryingpan", "Props", "GRABBABLE RECIPIENT"),
        _c("coffeepot", "Props", "GRABBABLE RECIPIENT POURABLE"),
        _c("apple", "Food", "GRABBABLE EATABLE"),
        _c("bananas", "Food", "GRABBABLE EATABLE"),
        _c("cupcake", "Food", "GRABBABLE EATABLE"),
        _c("cereal", "Food", "GRABBABLE EATABLE"),
        _c("milk", "Food", "GRABBABLE DRINKABLE POURABLE"),
        _c("cheese", "Food", "GRABBABLE EATABLE"),
        _c("salmon", "Food", "GRABBABLE EATABLE"),
        _c("breadslice", "Food", "GRABBABLE EATABLE"),
        _c("juice", "Food", "GRABBABLE DRINKABLE POURABLE"),
        _c("remotecontrol", "Electronics", "GRABBABLE"),
        _c("book", "Props", "GRABBABLE READABLE"),
        _c("pillow", "Props", "GRABBABLE"),
        _c("cellphone", "Electronics", "GRABBABLE HAS_SWITCH"),
        _c("towel", "Props", "GRABBABLE"),
        _c("toothbrush", "Props", "GRABBABLE"),
        _c("candle", "Decor", "GRABBABLE"),
    )
}

CLASSES: dict[str, ObjectClass] = {**FURNITURE, **PROPS}

# Furniture of each room: (class, probability that a generated home has it).
ROOM_FURNITURE: dict[str, tuple[tuple[str, float], ...]] = {
    "kitchen": (
        ("kitchentable", 1.0),
        ("kitchencounter", 1.0),
        ("kitchencabinet", 1.0),
        ("fridge", 1.0),
        ("dishwasher", 1.0),
        ("microwave", 0.8),
        ("stove", 0.8),
        ("sink", 0.7),
        ("coffeemaker", 0.5),
        ("toaster", 0.4),
    ),
    "livingroom": (
        ("tv", 1.0),
        ("sofa", 1.0),
        ("tvstand", 1.0),
        ("coffeetable", 1.0),
        ("bookshelf", 0.8),
        ("cabinet", 0.7),
        ("floorlamp", 0.8),
        ("radio", 0.6),
        ("computer", 0.4),
    ),
    "bedroom": (
        ("bed", 1.0),
        ("nightstand", 1.0),
        ("closet", 0.8),
        ("desk", 0.7),
        ("tablelamp", 0.9),
        ("computer", 0.5),
        ("chair", 0.5),
    ),
    "bathroom": (
        ("bathroomcounter", 1.0),
        ("bathroomcabinet", 1.0),
        ("toilet", 1.0),
        ("washingmachine", 0.6),
        ("sink", 0.8),
    ),
}

# Where each prop plausibly is: (relation, furniture class, weight). Each prop has at most
# one place behind a closed door, as in a tidy home (plates in the kitchencabinet, cutlery in
# the dishwasher, milk in the fridge): knowing where things are kept is the common sense a
# language model brings, and what lets an agent find what it cannot see.
PLACEMENTS: dict[str, tuple[tuple[str, str, float], ...]] = {
    "plate": (
        ("ON", "kitchencounter", 3),
        ("INSIDE", "kitchencabinet", 3),
        ("ON", "coffeetable", 1),
    ),
    "wineglass": (
        ("ON", "kitchencounter", 2),
        ("INSIDE", "kitchencabinet", 3),
        ("ON", "coffeetable", 1),
    ),
    "waterglass": (
        ("ON", "kitchencounter", 2),
        ("INSIDE", "dishwasher", 2),
        ("ON", "nightstand", 1),
        ("ON", "bathroomcounter", 1),
    ),
    "mug": (
        ("ON", "kitchencounter", 2),
        ("INSIDE", "kitchencabinet", 2),
        ("ON", "desk", 1),
        ("ON", "coffeetable", 1),
    ),
    "bowl": (("ON", "kitchencounter", 2), ("INSIDE", "kitchencabinet", 3)),
    "cutleryfork": (("ON", "kitchencounter", 2), ("INSIDE", "dishwasher", 2)),
    "cutleryknife": (("ON", "kitchencounter", 2), ("INSIDE", "dishwasher", 2)),
    "fryingpan": (("ON", "stove", 2), ("INSIDE", "kitchencabinet", 2), ("ON", "kitchencounter", 1)),
    "coffeepot": (
        ("ON", "coffeemaker", 2),
        ("ON", "kitchencounter", 2),
        ("INSIDE", "kitchencabinet", 1),
    ),
    "apple": (
        ("INSIDE", "fridge", 3),
        ("ON", "kitchencounter", 2),
        ("ON", "coffeetable", 1),
        ("ON", "desk", 1),
    ),
    "bananas": (("ON", "kitchencounter", 3), ("INSIDE", "fridge", 1), ("ON", "coffeetable", 1)),
    "cupcake": (
        ("INSIDE", "fridge", 2),
        ("ON", "kitchencounter", 1),
        ("ON", "coffeetable", 2),
        ("ON", "nightstand", 1),
    ),
    "cereal": (("INSIDE", "kitchencabinet", 3), ("ON", "kitchencounter", 2)),
    "milk": (("INSIDE", "fridge", 4),),
    "cheese": (("INSIDE", "fridge", 4),),
    "salmon": (("INSIDE", "fridge", 4),),
    "breadslice": (("ON", "kitchencounter", 2), ("INSIDE", "kitchencabinet", 2)),
    "juice": (("INSIDE", "fridge", 4), ("ON", "coffeetable", 1)),
    "remotecontrol": (
        ("ON", "coffeetable", 3),
        ("ON", "sofa", 2),
        ("ON", "tvstand", 2),
        ("INSIDE", "cabinet", 2),
        ("ON", "nightstand", 1),
        ("ON", "desk", 1),
        ("ON", "bookshelf", 1),
    ),
    "book": (
        ("ON", "bookshelf", 3),
        ("ON", "nightstand", 2),
        ("ON", "coffeetable", 1),
        ("ON", "desk", 1),
    ),
    "pillow": (("ON", "sofa", 2), ("ON", "bed", 3)),
    "cellphone": (("ON", "nightstand", 2), ("ON", "desk", 2), ("ON", "coffeetable", 1)),
    "towel": (("ON", "bathroomcounter", 2), ("INSIDE", "bathroomcabinet", 2)),
    "toothbrush": (("ON", "bathroomcounter", 3), ("INSIDE", "bathroomcabinet", 1)),
    "candle": (
        ("ON", "coffeetable", 1),
        ("ON", "nightstand", 1),
        ("ON", "bathroomcounter", 1),
        ("ON", "kitchentable", 1),
    ),
}

# Props scattered through a generated home as distractors, with how many of each.
DISTRACTOR_PROPS = (
    "book",
    "pillow",
    "cellphone",
    "towel",
    "toothbrush",
    "candle",
    "mug",
    "bowl",
    "bananas",
    "cereal",
    "milk",
    "juice",
    "breadslice",
    "cheese",
)

TABLEWARE = ("plate", "wineglass", "waterglass", "cutleryfork", "cutleryknife", "bowl", "mug")
FOOD = ("apple", "bananas", "cupcake", "cereal", "milk", "cheese", "salmon", "breadslice", "juice")
UTENSILS = ("plate", "bowl", "cutleryfork", "cutleryknife", "fryingpan", "coffeepot", "mug")

# Surfaces and containers never described or used as destinations.
SCENERY_CATEGORIES = frozenset({"Walls", "Ceiling", "Floor", "Floors", "Doors", "Windows"})
SCENERY_CLASSES = frozenset({"floor", "rug", "wall", "ceiling", "door", "doorjamb", "window"})


def object_class(name: str) -> ObjectClass:
    try:
        return CLASSES[name]
    except KeyError:
        raise KeyError(
            f"unknown object class {name!r}; known classes: {', '.join(sorted(CLASSES))}"
        ) from None
