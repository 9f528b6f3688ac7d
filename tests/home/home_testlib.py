"""Shared helpers of the household simulator's tests: a tiny hand-made scene, the shared
VirtualHome scenes, and small utilities to drive a world.

The tiny scene has VirtualHome-style ids so that program lines can be checked exactly:

    kitchen (1): kitchentable 226, kitchencounter 227 (plate 257, mug 263, cutleryfork 264
                 on it), kitchencabinet 230 (closed, plate 258 inside), fridge 240 (closed,
                 apple 262 inside)
    livingroom (2): tv 410, sofa 411, coffeetable 412 (remotecontrol 420 on it),
                    floorlamp 430, a book 421 lying in the room
    scenery: floors 5 and 8, a wall 6, a ceiling 7 (never interactive)
    character 100, in the kitchen
"""

from __future__ import annotations

import os
import re
from functools import cache
from pathlib import Path

import pytest

from vias.home.actions import Action
from vias.home.graph import SceneGraph
from vias.home.world import State, World

KITCHEN, LIVINGROOM = 1, 2
FLOOR, WALL, CEILING, LIVINGROOM_FLOOR = 5, 6, 7, 8
CHARACTER = 100
TABLE, COUNTER, CABINET, FRIDGE = 226, 227, 230, 240
PLATE, PLATE_IN_CABINET, APPLE, MUG, FORK = 257, 258, 262, 263, 264
TV, SOFA, COFFEETABLE, BOOK, REMOTE, LAMP = 410, 411, 412, 421, 420, 430

TASK_NAMES = ("setup-table", "prepare-food", "turn-on-tv")
SPLITS = ("train", "test")
SCENE_NUMBERS = (1, 2, 3, 4)

_SCENERY_WORDS = re.compile(r"\b(wall|floor|ceiling|door|doorjamb|window)s?\b")


def _node(node_id, class_name, category, properties=(), states=(), **extra):
    return {"id": node_id, "class_name": class_name, "category": category,
            "properties": list(properties), "states": list(states), **extra}


def _edge(from_id, relation, to_id):
    return {"from_id": from_id, "relation_type": relation, "to_id": to_id}


def tiny_scene_dict(*, tv_unplugged: bool = False, reverse_nodes: bool = False) -> dict:
    """The tiny scene as VirtualHome JSON data (a fresh copy each call)."""
    plug = "PLUGGED_OUT" if tv_unplugged else "PLUGGED_IN"
    nodes = [
        _node(KITCHEN, "kitchen", "Rooms"),
        _node(LIVINGROOM, "livingroom", "Rooms"),
        _node(FLOOR, "floor", "Floor", prefab_name="PRE_FLO_Tile_01"),
        _node(WALL, "wall", "Walls"),
        _node(CEILING, "ceiling", "Ceiling"),
        _node(LIVINGROOM_FLOOR, "floor", "Floor"),
        _node(CHARACTER, "character", "Characters"),
        _node(TABLE, "kitchentable", "Furniture", ["SURFACES"],
              bounding_box={"center": [1.5, 0.4, -2.25], "size": [2.0, 0.8, 1.0]}),
        _node(COUNTER, "kitchencounter", "Furniture", ["SURFACES"]),
        _node(CABINET, "kitchencabinet", "Furniture", ["CAN_OPEN", "CONTAINERS"], ["CLOSED"]),
        _node(FRIDGE, "fridge", "Appliances", ["CAN_OPEN", "CONTAINERS", "HAS_PLUG"],
              ["CLOSED", "PLUGGED_IN"]),
        _node(PLATE, "plate", "Props", ["GRABBABLE", "RECIPIENT", "SURFACES"]),
        _node(PLATE_IN_CABINET, "plate", "Props", ["GRABBABLE", "RECIPIENT", "SURFACES"]),
        _node(APPLE, "apple", "Food", ["GRABBABLE", "EATABLE"]),
        _node(MUG, "mug", "Props", ["GRABBABLE", "RECIPIENT", "POURABLE"]),
        _node(FORK, "cutleryfork", "Props", ["GRABBABLE"]),
        _node(TV, "tv", "Electronics", ["HAS_SWITCH", "HAS_PLUG", "LOOKABLE"], ["OFF", plug]),
        _node(SOFA, "sofa", "Furniture", ["SITTABLE", "LIEABLE", "SURFACES"]),
        _node(COFFEETABLE, "coffeetable", "Furniture", ["SURFACES"]),
        _node(REMOTE, "remotecontrol", "Electronics", ["GRABBABLE"]),
        _node(BOOK, "book", "Props", ["GRABBABLE", "READABLE"]),
        _node(LAMP, "floorlamp", "Lamps", ["HAS_SWITCH", "HAS_PLUG"], ["OFF", "PLUGGED_IN"]),
    ]
    kitchen_things = (FLOOR, WALL, CEILING, CHARACTER, TABLE, COUNTER, CABINET, FRIDGE, PLATE,
                      PLATE_IN_CABINET, APPLE, MUG, FORK)
    livingroom_things = (LIVINGROOM_FLOOR, TV, SOFA, COFFEETABLE, REMOTE, BOOK, LAMP)
    edges = [_edge(i, "INSIDE", KITCHEN) for i in kitchen_things]
    edges += [_edge(i, "INSIDE", LIVINGROOM) for i in livingroom_things]
    edges += [_edge(i, "ON", FLOOR) for i in (TABLE, COUNTER, CABINET, FRIDGE)]
    edges += [_edge(i, "ON", LIVINGROOM_FLOOR) for i in (TV, SOFA, COFFEETABLE, BOOK, LAMP)]
    edges += [
        # VirtualHome lists several relations per object; the floor and CLOSE are noise
        _edge(PLATE, "ON", FLOOR), _edge(PLATE, "ON", COUNTER), _edge(PLATE, "CLOSE", TABLE),
        _edge(MUG, "ON", COUNTER), _edge(FORK, "ON", COUNTER),
        _edge(PLATE_IN_CABINET, "INSIDE", CABINET), _edge(APPLE, "INSIDE", FRIDGE),
        _edge(REMOTE, "ON", COFFEETABLE), _edge(CHARACTER, "CLOSE", TABLE),
    ]
    if reverse_nodes:
        nodes.reverse()
    return {"nodes": nodes, "edges": edges}


def tiny_scene(**options) -> SceneGraph:
    return SceneGraph.from_dict(tiny_scene_dict(**options), source="<tiny scene>")


def tiny_world(**options) -> tuple[World, State]:
    world = World(tiny_scene(**options))
    return world, world.initial_state()


def run(world: World, state: State, *actions: Action) -> State:
    """Apply actions one by one, each of which must be admissible where it is taken."""
    for action in actions:
        admissible = world.admissible(state)
        assert action in admissible, (
            f"{world.action_text(action)} is not admissible; admissible: "
            f"{[world.action_text(a) for a in admissible]}"
        )
        state = world.apply(state, action)
    return state


def templates_of(world: World, state: State) -> set[int]:
    return {action.template for action in world.admissible(state)}


def mentions(text: str, name: str) -> bool:
    """Whether a display name ('plate', 'plate 2') occurs in a text as whole words."""
    return re.search(rf"(?<![\w]){re.escape(name)}(?![\w])", text) is not None


def mentions_scenery(text: str) -> bool:
    return _SCENERY_WORDS.search(text) is not None


# -- the shared VirtualHome scenes --------------------------------------------------------
def virtualhome_dir() -> Path:
    configured = os.environ.get("VIAS_VIRTUALHOME_DIR")
    if configured:
        return Path(configured)
    return Path(__file__).resolve().parents[2].parent / "shared" / "virtualhome"


def scene_path(number: int) -> Path:
    """The path of TestScene<number>_graph.json; skips the test when it is not there."""
    path = virtualhome_dir() / "scenes" / f"TestScene{number}_graph.json"
    if not path.is_file():
        pytest.skip(
            f"VirtualHome scene {path} is not available (set VIAS_VIRTUALHOME_DIR to a "
            "folder with scenes/TestScene{1..4}_graph.json)"
        )
    return path


@cache
def _load_scene(path: str) -> SceneGraph:
    return SceneGraph.load(path)


def load_scene(number: int) -> SceneGraph:
    """A shared VirtualHome scene, loaded once per test run (tests must not mutate it)."""
    return _load_scene(str(scene_path(number)))
