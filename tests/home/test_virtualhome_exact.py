"""Where the simulator follows VirtualHome's evolving-graph simulator to the letter: no
opening an appliance that is on, the sitting character in the scene graph, hands that keep
their objects, a free hand to plug in (a remote control that switches nothing from afar is
tested in test_world.py). Besides, a check of VirtualHome's own preconditions on
``World.to_graph`` accepts every admissible action of random episodes (Hypothesis)."""

from __future__ import annotations

import pickle
from dataclasses import fields

from home_testlib import (
    CHARACTER,
    COUNTER,
    FORK,
    KITCHEN,
    LIVINGROOM,
    MUG,
    PLATE,
    SOFA,
    SPLITS,
    TABLE,
    TASK_NAMES,
    TV,
    load_scene,
    run,
    tiny_scene_dict,
    tiny_world,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vias.home import get_task
from vias.home.actions import (
    CLOSE,
    GRAB,
    OPEN,
    PLUG_IN,
    PUT_IN,
    PUT_ON,
    SIT,
    STAND_UP,
    SWITCH_OFF,
    SWITCH_ON,
    WALK,
    Action,
)
from vias.home.graph import SceneGraph
from vias.home.planner import plan
from vias.home.tasks import Predicate, TaskInstance
from vias.home.world import LEFT_HAND, RIGHT_HAND, State, World

MICROWAVE = 250
STAND = Action(STAND_UP)


def _microwave_world() -> tuple[World, State]:
    """The tiny scene with a microwave (closed, off) in the kitchen."""
    data = tiny_scene_dict()
    data["nodes"].append({
        "id": MICROWAVE, "class_name": "microwave", "category": "Appliances",
        "properties": ["CAN_OPEN", "CONTAINERS", "HAS_SWITCH", "HAS_PLUG"],
        "states": ["CLOSED", "OFF", "PLUGGED_IN"],
    })
    data["edges"].append({"from_id": MICROWAVE, "relation_type": "INSIDE", "to_id": KITCHEN})
    world = World(SceneGraph.from_dict(data, source="<tiny scene with a microwave>"))
    return world, world.initial_state()


def _hands(graph: SceneGraph) -> dict[int, str]:
    """Held object -> HOLDS_RH / HOLDS_LH, from the character's edges."""
    character = graph.character().id
    return {
        e.to_id: e.relation_type
        for e in graph.edges
        if e.from_id == character and e.relation_type in (RIGHT_HAND, LEFT_HAND)
    }


def _character_edges(graph: SceneGraph) -> set[tuple[str, int]]:
    character = graph.character().id
    return {(e.relation_type, e.to_id) for e in graph.edges if e.from_id == character}


# -- 1. an appliance that is on does not open ------------------------------------------------
def test_an_appliance_that_is_switched_on_does_not_open():
    world, state = _microwave_world()
    at_microwave = run(world, state, Action(WALK, MICROWAVE))
    assert Action(OPEN, MICROWAVE) in world.admissible(at_microwave)
    on = run(world, at_microwave, Action(SWITCH_ON, MICROWAVE))
    assert Action(OPEN, MICROWAVE) not in world.admissible(on)  # "is still on"
    assert "[open] <microwave> (250)" not in [world.action_script(a) for a in world.admissible(on)]
    off = run(world, on, Action(SWITCH_OFF, MICROWAVE))
    assert Action(OPEN, MICROWAVE) in world.admissible(off)
    # an open appliance switched on still closes, and then stays shut until switched off
    opened_on = run(world, at_microwave, Action(OPEN, MICROWAVE), Action(SWITCH_ON, MICROWAVE))
    assert Action(CLOSE, MICROWAVE) in world.admissible(opened_on)
    shut = run(world, opened_on, Action(CLOSE, MICROWAVE))
    assert Action(OPEN, MICROWAVE) not in world.admissible(shut)


def test_a_real_scene_microwave_that_is_on_does_not_open():
    scene = load_scene(1)
    microwave = scene.by_class("microwave")[0].id
    world = World(scene)
    state = world.initial_state(world.room_of_furniture[microwave])
    state = run(world, state, Action(WALK, microwave))
    assert Action(OPEN, microwave) in world.admissible(state)
    state = run(world, state, Action(SWITCH_ON, microwave))
    assert Action(OPEN, microwave) not in world.admissible(state)


def test_the_planner_switches_off_an_appliance_to_take_a_goal_object_out():
    """Mid-episode the plate is in a microwave that is on (its first holder was the counter):
    the plan switches it off before it opens it, as a search over every action does."""
    world, start = _microwave_world()
    goal = (Predicate("ON", PLATE, TABLE),)
    instance = TaskInstance("setup-table", "train", 0, world, start, goal, "put it.")
    assert MICROWAVE not in instance.relevant
    state = run(world, start, Action(WALK, MICROWAVE), Action(OPEN, MICROWAVE),
                Action(WALK, COUNTER), Action(GRAB, PLATE), Action(WALK, MICROWAVE),
                Action(PUT_IN, PLATE, MICROWAVE),
                Action(CLOSE, MICROWAVE), Action(SWITCH_ON, MICROWAVE), Action(WALK, TABLE))
    steps = plan(instance, state)
    assert steps is not None
    assert len(steps) == len(plan(instance, state, prune=False)) == 6
    assert steps[:3] == [Action(WALK, MICROWAVE), Action(SWITCH_OFF, MICROWAVE),
                         Action(OPEN, MICROWAVE)]


# -- 2. the sitting character in the scene graph --------------------------------------------
def test_to_graph_writes_the_sitting_character_on_its_seat():
    world, state = tiny_world()
    at_sofa = run(world, state, Action(WALK, LIVINGROOM), Action(WALK, SOFA))
    graph = world.to_graph(at_sofa)
    assert "SITTING" not in graph.nodes[CHARACTER].states
    assert ("ON", SOFA) not in _character_edges(graph)
    seated = run(world, at_sofa, Action(SIT, SOFA))
    graph = world.to_graph(seated)
    assert "SITTING" in graph.nodes[CHARACTER].states
    assert _character_edges(graph) == {("INSIDE", LIVINGROOM), ("CLOSE", SOFA), ("ON", SOFA)}
    again = SceneGraph.from_dict(graph.to_dict())  # still a valid VirtualHome graph
    assert again.nodes == graph.nodes and again.edges == graph.edges
    graph = world.to_graph(run(world, seated, STAND))
    assert "SITTING" not in graph.nodes[CHARACTER].states
    assert ("ON", SOFA) not in _character_edges(graph)


def test_to_graph_clears_a_sitting_state_of_the_scene_once_standing():
    data = tiny_scene_dict()
    for node in data["nodes"]:
        if node["id"] == CHARACTER:
            node["states"] = ["SITTING"]
    world = World(SceneGraph.from_dict(data))
    assert "SITTING" not in world.to_graph(world.initial_state()).nodes[CHARACTER].states


# -- 3. hands as VirtualHome assigns them ----------------------------------------------------
def test_a_grab_takes_the_right_hand_if_free_else_the_left_and_objects_keep_their_hand():
    world, state = tiny_world()
    state = run(world, state, Action(WALK, COUNTER), Action(GRAB, MUG))
    assert _hands(world.to_graph(state)) == {MUG: RIGHT_HAND}
    state = run(world, state, Action(GRAB, PLATE))  # the plate's id is the smaller one
    assert state.held == (PLATE, MUG)  # held stays the sorted ids
    assert _hands(world.to_graph(state)) == {MUG: RIGHT_HAND, PLATE: LEFT_HAND}
    state = run(world, state, Action(PUT_ON, MUG, COUNTER))
    assert _hands(world.to_graph(state)) == {PLATE: LEFT_HAND}  # it does not change hands
    state = run(world, state, Action(GRAB, FORK))  # the free hand is the right one
    assert _hands(world.to_graph(state)) == {FORK: RIGHT_HAND, PLATE: LEFT_HAND}
    state = run(world, state, Action(PUT_ON, PLATE, COUNTER), Action(GRAB, MUG))
    assert _hands(world.to_graph(state)) == {FORK: RIGHT_HAND, MUG: LEFT_HAND}


def test_states_differing_in_hands_differ_and_states_pickle():
    world, state = tiny_world()
    at_counter = run(world, state, Action(WALK, COUNTER))
    mug_first = run(world, at_counter, Action(GRAB, MUG), Action(GRAB, PLATE))
    plate_first = run(world, at_counter, Action(GRAB, PLATE), Action(GRAB, MUG))
    assert mug_first.held == plate_first.held
    assert mug_first != plate_first
    assert mug_first == run(world, at_counter, Action(GRAB, MUG), Action(GRAB, PLATE))
    assert hash(mug_first) == hash(run(world, at_counter, Action(GRAB, MUG), Action(GRAB, PLATE)))
    for kept in (state, mug_first, plate_first):
        loaded = pickle.loads(pickle.dumps(kept))
        assert loaded == kept and hash(loaded) == hash(kept)
        assert loaded.right_hand == kept.right_hand


def test_a_state_pickled_before_hands_were_kept_loads_with_its_old_hands():
    world, state = tiny_world()
    state = run(world, state, Action(WALK, COUNTER), Action(GRAB, MUG), Action(GRAB, PLATE))
    old_values = [getattr(state, f.name) for f in fields(State) if f.name != "right_hand"]
    old = State.__new__(State)
    old.__setstate__(old_values)
    assert old.held == state.held and old.right_hand == PLATE  # the smaller id, as before
    assert _hands(world.to_graph(old)) == {PLATE: RIGHT_HAND, MUG: LEFT_HAND}
    empty = State.__new__(State)
    empty.__setstate__([getattr(world.initial_state(), f.name) for f in fields(State)][:-1])
    assert empty == world.initial_state()


# -- plug in needs a free hand ---------------------------------------------------------------
def test_plug_in_needs_a_free_hand():
    world, state = tiny_world(tv_unplugged=True)
    state = run(world, state, Action(WALK, COUNTER), Action(GRAB, PLATE), Action(GRAB, MUG),
                Action(WALK, LIVINGROOM), Action(WALK, TV))
    assert Action(PLUG_IN, TV) not in world.admissible(state)
    state = run(world, state, Action(WALK, SOFA), Action(PUT_ON, MUG, SOFA), Action(WALK, TV))
    assert Action(PLUG_IN, TV) in world.admissible(state)


# -- VirtualHome's preconditions on the graph of each state ----------------------------------
def _close(graph: SceneGraph, character: int, node_id: int) -> bool:
    """VirtualHome's closeness: a CLOSE edge, or (its loose rule) lying on something close.

    Walking to an openable container, VirtualHome also makes the character close to what is
    inside it, which ``to_graph`` leaves out (it writes one CLOSE edge, to the anchor).
    """
    close = {e.to_id for e in graph.edges if e.from_id == character and e.relation_type == "CLOSE"}
    return node_id in close or any(
        e.from_id == node_id and e.relation_type in ("ON", "INSIDE") and e.to_id in close
        for e in graph.edges
    )


def virtualhome_rejects(graph: SceneGraph, action: Action) -> str | None:
    """Why VirtualHome's executors would refuse the action's program line on this graph, if
    they would (the checks of its SwitchExecutor, OpenExecutor, PlugExecutor, SitExecutor,
    StandUpExecutor, GrabExecutor, PutExecutor and WalkExecutor that need no geometry)."""
    character = graph.character().id
    sitting = "SITTING" in graph.nodes[character].states
    template, node_id = action.template, action.arg0
    node = graph.nodes.get(node_id)
    states = node.states if node is not None else frozenset()
    needs_close = (GRAB, SWITCH_ON, SWITCH_OFF, OPEN, CLOSE, PLUG_IN, SIT)
    held = _hands(graph)
    free_hand = len(held) < 2
    if template in needs_close and node_id not in held and not _close(graph, character, node_id):
        return "is not close"
    if template in (PUT_ON, PUT_IN):
        if node_id not in held:
            return "is not holding"
        if not _close(graph, character, action.arg1):
            return "is not close to the destination"
    if template in (SWITCH_ON, SWITCH_OFF):
        if "HAS_SWITCH" not in node.properties:
            return "does not have a switch"
        if ("OFF" if template == SWITCH_ON else "ON") not in states:
            return "is not off" if template == SWITCH_ON else "is not on"
        if template == SWITCH_ON and "PLUGGED_OUT" in states:
            return "is unplugged"
    if template in (OPEN, CLOSE):
        if ("CLOSED" if template == OPEN else "OPEN") not in states:
            return "is not closed" if template == OPEN else "is not open"
        if template == OPEN and not free_hand:
            return "does not have a free hand"
        if template == OPEN and "ON" in states:
            return "is still on"
    if template == PLUG_IN and (not free_hand or "PLUGGED_OUT" not in states):
        return "no free hand or not unplugged"
    if template == SIT and (sitting or "SITTABLE" not in node.properties):
        return "is sitting or not sittable"
    if template == STAND_UP and not sitting:
        return "is not sitting"
    if template == WALK and sitting:
        return "is sitting"
    if template == GRAB and not free_hand:
        return "does not have a free hand"
    if template == GRAB and any(
        e.from_id == node_id and e.relation_type == "INSIDE"
        and "CLOSED" in graph.nodes[e.to_id].states for e in graph.edges
    ):
        return "is inside other closed thing"
    return None


def _check_episode(world: World, state, choices) -> None:
    graph = world.to_graph(state)
    for choice in choices:
        admissible = world.admissible(state)
        for action in admissible:
            reason = virtualhome_rejects(graph, action)
            assert reason is None, (world.action_script(action), reason)
        state = world.apply(state, admissible[choice % len(admissible)])
        hands, graph = _hands(graph), world.to_graph(state)
        holds = [e.to_id for e in graph.edges if e.relation_type in (RIGHT_HAND, LEFT_HAND)]
        assert sorted(holds) == sorted(state.held)  # one HOLDS edge per held object
        for node_id, hand in _hands(graph).items():
            assert hands.get(node_id, hand) == hand, "an object changed hands"


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    task=st.sampled_from(TASK_NAMES),
    split=st.sampled_from(SPLITS),
    seed=st.integers(0, 5_000),
    choices=st.lists(st.integers(0, 10_000), min_size=1, max_size=30),
)
def test_virtualhome_accepts_every_admissible_action_of_random_episodes(task, split, seed, choices):
    instance = get_task(task).sample(seed, split)
    _check_episode(instance.world, instance.initial, choices)


@settings(max_examples=40, deadline=None)
@given(choices=st.lists(st.integers(0, 10_000), min_size=20, max_size=60))
def test_virtualhome_accepts_every_admissible_action_on_the_tiny_scene(choices):
    world, state = _microwave_world()
    _check_episode(world, state, choices)
