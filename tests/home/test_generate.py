"""Generated homes: deterministic from a seed, four rooms with their furniture, props where
they plausibly are; and the object knowledge they are built from."""

from __future__ import annotations

from collections import Counter

import pytest

from vias.home.generate import build_home, generate_home
from vias.home.graph import SceneGraph
from vias.home.knowledge import (
    CLASSES,
    DISTRACTOR_PROPS,
    FOOD,
    FURNITURE,
    PLACEMENTS,
    PROPS,
    ROOM_FURNITURE,
    ROOMS,
    TABLEWARE,
    UTENSILS,
    object_class,
)
from vias.home.world import World


def _inside_room(graph, node_id):
    rooms = {room.id for room in graph.rooms()}
    return [e.to_id for e in graph.edges if e.from_id == node_id and e.relation_type == "INSIDE"
            and e.to_id in rooms]


def _holders(graph, node_id):
    rooms = {room.id for room in graph.rooms()}
    return [(e.relation_type, e.to_id) for e in graph.edges
            if e.from_id == node_id and e.to_id not in rooms]


def test_the_same_seed_gives_the_same_home():
    assert generate_home(12).to_dict() == generate_home(12).to_dict()
    homes = {repr(generate_home(seed).to_dict()) for seed in range(10)}
    assert len(homes) == 10


@pytest.mark.parametrize("seed", range(0, 60, 3))
def test_a_generated_home_is_four_rooms_of_furniture_and_props(seed):
    graph = generate_home(seed)
    assert SceneGraph.from_dict(graph.to_dict()).to_dict() == graph.to_dict()  # a valid scene
    assert sorted(graph.nodes) == list(range(1, len(graph.nodes) + 1))
    rooms = {room.class_name: room.id for room in graph.rooms()}
    assert sorted(rooms) == sorted(ROOMS)
    character = graph.character()
    assert len(_inside_room(graph, character.id)) == 1
    props = []
    for node in graph.nodes.values():
        if node.is_room or node is character:
            continue
        (room,) = _inside_room(graph, node.id)  # in exactly one room
        room_name = graph.nodes[room].class_name
        spec = object_class(node.class_name)
        assert node.properties == spec.properties and node.states == spec.states
        assert node.category == spec.category
        if node.class_name in FURNITURE:
            assert node.class_name in dict(ROOM_FURNITURE[room_name])
            assert _holders(graph, node.id) == []
        else:
            props.append(node.class_name)
            (place,) = _holders(graph, node.id)
            relation, holder = place
            holder_class = graph.nodes[holder].class_name
            assert (relation, holder_class) in {(r, f) for r, f, _ in PLACEMENTS[node.class_name]}
            assert _inside_room(graph, holder) == [room]  # the holder is in the same room
    # the mandatory furniture of every room is there
    for room_name, furniture in ROOM_FURNITURE.items():
        present = {graph.nodes[e.from_id].class_name for e in graph.edges
                   if e.to_id == rooms[room_name] and e.relation_type == "INSIDE"}
        for class_name, probability in furniture:
            if probability >= 1.0:
                assert class_name in present, (room_name, class_name)
    # distractors: seven different props
    assert len(props) == 7 and len(set(props)) == 7
    assert set(props) <= set(DISTRACTOR_PROPS)


def test_optional_furniture_appears_as_often_as_its_probability():
    counts = Counter()
    seeds = range(300)
    for seed in seeds:
        home = build_home(seed)
        for class_name in ("microwave", "toaster", "cabinet"):
            counts[class_name] += class_name in home.furniture
    assert 0.7 <= counts["microwave"] / len(seeds) <= 0.9
    assert 0.3 <= counts["toaster"] / len(seeds) <= 0.5
    assert 0.6 <= counts["cabinet"] / len(seeds) <= 0.8


def test_the_start_room_varies_with_the_seed():
    starts = Counter()
    for seed in range(40):
        graph = generate_home(seed)
        (room,) = _inside_room(graph, graph.character().id)
        starts[graph.nodes[room].class_name] += 1
    assert set(starts) == set(ROOMS)


def test_excluded_props_are_not_placed():
    for seed in range(20):
        home = build_home(seed, distractors=len(DISTRACTOR_PROPS), exclude=("mug", "book"))
        classes = {node.class_name for node in home.nodes.values()}
        assert "mug" not in classes and "book" not in classes
        assert classes & set(DISTRACTOR_PROPS) == set(DISTRACTOR_PROPS) - {"mug", "book"}


def test_a_world_on_a_generated_home_starts_where_the_graph_says():
    for seed in range(10):
        graph = generate_home(seed)
        world = World(graph)
        state = world.initial_state()
        assert state.room == _inside_room(graph, graph.character().id)[0]
        assert len(world.movables) == 7
        for node_id in world.movables:
            assert world.location(state, node_id) == _holders(graph, node_id)[0]
        for node_id in world.furniture:
            assert world.room_of_furniture[node_id] == _inside_room(graph, node_id)[0]


# -- the object knowledge -------------------------------------------------------------------
def test_every_place_is_furniture_of_some_room_and_inside_means_a_container():
    furnished = {f for furniture in ROOM_FURNITURE.values() for f, _ in furniture}
    assert furnished == set(FURNITURE)
    for prop, places in PLACEMENTS.items():
        assert prop in PROPS
        assert places, prop
        for relation, furniture, weight in places:
            assert relation in ("ON", "INSIDE") and weight > 0
            assert furniture in furnished, (prop, furniture)
            if relation == "INSIDE":
                assert "CONTAINERS" in FURNITURE[furniture].properties, (prop, furniture)


def test_each_prop_has_at_most_one_place_behind_a_closed_door():
    for prop, places in PLACEMENTS.items():
        closed = [f for r, f, _ in places if r == "INSIDE" and "CAN_OPEN" in CLASSES[f].properties]
        assert len(closed) <= 1, (prop, closed)


def test_task_objects_are_known_grabbable_props_with_places():
    for name in (*TABLEWARE, *FOOD, *UTENSILS, *DISTRACTOR_PROPS, "remotecontrol"):
        assert "GRABBABLE" in object_class(name).properties
        assert name in PLACEMENTS
    for name in FURNITURE:
        assert "GRABBABLE" not in object_class(name).properties
    openable = [c for c in CLASSES.values() if "CAN_OPEN" in c.properties]
    assert all("CLOSED" in c.states for c in openable)
    switchable = [c for c in FURNITURE.values() if "HAS_SWITCH" in c.properties]
    assert all("OFF" in c.states for c in switchable)


def test_an_unknown_class_lists_the_known_ones():
    with pytest.raises(KeyError, match="unknown object class 'spaceship'") as caught:
        object_class("spaceship")
    assert "kitchentable" in str(caught.value) and "plate" in str(caught.value)
