"""Generated homes: four rooms with furniture and props, built from a seed.

Generation uses only the project's object knowledge (``vias.home.knowledge``) and one
``random.Random(seed)``, so the same seed always gives the same home.
"""

from __future__ import annotations

import random

from vias.home.graph import Edge, Node, SceneGraph
from vias.home.knowledge import (
    CLASSES,
    DISTRACTOR_PROPS,
    PLACEMENTS,
    ROOM_FURNITURE,
    ROOMS,
)


class HomeBuilder:
    """Rooms, furniture and props with VirtualHome-style ids, turned into a ``SceneGraph``."""

    def __init__(self, source: str):
        self.source = source
        self.nodes: dict[int, Node] = {}
        self.edges: list[Edge] = []
        self.room_ids: dict[str, int] = {}
        self.furniture: dict[str, list[int]] = {}  # class -> ids
        self.room_of: dict[int, int] = {}
        self._next_id = 1

    def _node(self, class_name: str, category: str, properties=frozenset(), states=frozenset()):
        node = Node(self._next_id, class_name, category, frozenset(properties), frozenset(states))
        self.nodes[node.id] = node
        self._next_id += 1
        return node.id

    def add_room(self, name: str) -> int:
        room = self._node(name, "Rooms")
        self.room_ids[name] = room
        return room

    def add_furniture(self, class_name: str, room: int) -> int:
        spec = CLASSES[class_name]
        node_id = self._node(class_name, spec.category, spec.properties, spec.states)
        self.edges.append(Edge(node_id, "INSIDE", room))
        self.furniture.setdefault(class_name, []).append(node_id)
        self.room_of[node_id] = room
        return node_id

    def add_prop(self, class_name: str, relation: str, holder: int) -> int:
        spec = CLASSES[class_name]
        node_id = self._node(class_name, spec.category, spec.properties, spec.states)
        room = holder if holder in self.room_of.values() else self.room_of[holder]
        self.edges.append(Edge(node_id, "INSIDE", room))
        if holder != room:
            self.edges.append(Edge(node_id, relation, holder))
        self.room_of[node_id] = room
        return node_id

    def set_states(self, node_id: int, add=(), remove=()) -> None:
        node = self.nodes[node_id]
        node.states = (node.states - set(remove)) | set(add)

    def add_character(self, room: int) -> int:
        node_id = self._node("character", "Characters")
        self.edges.append(Edge(node_id, "INSIDE", room))
        return node_id

    def places_for(self, class_name: str) -> list[tuple[str, int, float]]:
        """(relation, furniture id, weight) where this home can hold the prop."""
        return [
            (relation, furniture_id, weight)
            for relation, furniture_class, weight in PLACEMENTS[class_name]
            for furniture_id in self.furniture.get(furniture_class, ())
        ]

    def build(self) -> SceneGraph:
        return SceneGraph(nodes=dict(self.nodes), edges=list(self.edges), source=self.source)


def build_home(
    seed: int, distractors: int = 7, exclude: tuple[str, ...] = (), furnishing: float = 1.0
) -> HomeBuilder:
    """Rooms and furniture of a home, with ``distractors`` props placed where they belong.

    ``exclude`` lists prop classes a task will place itself (so they are not duplicated);
    ``furnishing`` scales the chance of each optional piece of furniture (0: essentials only).
    """
    rng = random.Random(seed)
    home = HomeBuilder(source=f"<generated home {seed}>")
    for room_name in ROOMS:
        room = home.add_room(room_name)
        for class_name, probability in ROOM_FURNITURE[room_name]:
            chance = rng.random()
            if probability >= 1.0 or chance < probability * furnishing:
                home.add_furniture(class_name, room)
    candidates = [name for name in DISTRACTOR_PROPS if name not in exclude]
    for class_name in rng.sample(candidates, k=min(distractors, len(candidates))):
        places = home.places_for(class_name)
        if places:
            relation, holder, _ = rng.choices(places, weights=[w for *_, w in places])[0]
            home.add_prop(class_name, relation, holder)
    return home


def generate_home(seed: int) -> SceneGraph:
    """A complete generated home with the agent in a random room."""
    home = build_home(seed)
    home.add_character(home.room_ids[random.Random(seed + 1).choice(ROOMS)])
    return home.build()
