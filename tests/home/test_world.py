"""The simulator's rules, action by action, on a tiny hand-made scene, and invariants of
random admissible episodes of every task (Hypothesis)."""

from __future__ import annotations

import pytest
from home_testlib import (
    APPLE,
    BOOK,
    CABINET,
    CEILING,
    CHARACTER,
    COFFEETABLE,
    COUNTER,
    FLOOR,
    FORK,
    FRIDGE,
    KITCHEN,
    LAMP,
    LIVINGROOM,
    MUG,
    PLATE,
    PLATE_IN_CABINET,
    REMOTE,
    SOFA,
    SPLITS,
    TABLE,
    TASK_NAMES,
    TV,
    WALL,
    mentions,
    run,
    templates_of,
    tiny_scene,
    tiny_scene_dict,
    tiny_world,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vias.home import get_task
from vias.home.actions import (
    CLOSE,
    GRAB,
    NO_OBJECT,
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
from vias.home.graph import Node, SceneFormatError, SceneGraph
from vias.home.text import describe
from vias.home.world import HELD, InadmissibleAction, World, display_names


def walk(x):
    return Action(WALK, x)


def grab(x):
    return Action(GRAB, x)


def put_on(x, y):
    return Action(PUT_ON, x, y)


def put_in(x, y):
    return Action(PUT_IN, x, y)


def open_(x):
    return Action(OPEN, x)


def close(x):
    return Action(CLOSE, x)


def switch_on(x):
    return Action(SWITCH_ON, x)


def switch_off(x):
    return Action(SWITCH_OFF, x)


def plug_in(x):
    return Action(PLUG_IN, x)


def sit(x):
    return Action(SIT, x)


STAND = Action(STAND_UP)


# -- the initial state ---------------------------------------------------------------------
def test_initial_state_reads_the_scene():
    world, state = tiny_world()
    assert state.room == KITCHEN  # the character's room, not the first room by id order
    assert state.anchor == NO_OBJECT and state.held == () and state.sitting == NO_OBJECT
    assert set(world.movables) == {PLATE, PLATE_IN_CABINET, APPLE, MUG, FORK, REMOTE, BOOK}
    assert set(world.furniture) == {TABLE, COUNTER, CABINET, FRIDGE, TV, SOFA, COFFEETABLE, LAMP}
    # the floor under the plate and the CLOSE edge are ignored: it is on the counter
    assert world.location(state, PLATE) == ("ON", COUNTER)
    assert world.location(state, PLATE_IN_CABINET) == ("INSIDE", CABINET)
    assert world.location(state, APPLE) == ("INSIDE", FRIDGE)
    assert world.location(state, REMOTE) == ("ON", COFFEETABLE)
    assert world.location(state, BOOK) == ("INSIDE", LIVINGROOM)  # lying in the room
    assert state.opened == frozenset() and state.switched_on == frozenset()
    assert state.unplugged == frozenset()
    for scenery in (FLOOR, WALL, CEILING, CHARACTER):
        assert scenery not in world.names


def test_initial_state_reads_open_on_and_unplugged_states():
    data = tiny_scene_dict(tv_unplugged=True)
    for node in data["nodes"]:
        if node["id"] == CABINET:
            node["states"] = ["OPEN"]
        if node["id"] == LAMP:
            node["states"] = ["ON", "PLUGGED_IN"]
    world = World(SceneGraph.from_dict(data))
    state = world.initial_state()
    assert state.opened == {CABINET}
    assert state.switched_on == {LAMP}
    assert state.unplugged == {TV}
    assert PLATE_IN_CABINET in world.visible_movables(state)


def test_initial_state_in_a_given_room_and_a_bad_room():
    world, _ = tiny_world()
    assert world.initial_state(LIVINGROOM).room == LIVINGROOM
    with pytest.raises(SceneFormatError, match="not a room"):
        world.initial_state(TABLE)


def test_initial_admissible_actions_are_walks_to_rooms_furniture_and_visible_objects():
    world, state = tiny_world()
    assert set(world.admissible(state)) == {
        walk(LIVINGROOM), walk(TABLE), walk(COUNTER), walk(CABINET), walk(FRIDGE),
        walk(PLATE), walk(MUG), walk(FORK),
    }


# -- walking ---------------------------------------------------------------------------------
def test_walking_to_an_object_brings_the_agent_close_to_it_and_its_furniture():
    world, state = tiny_world()
    state = run(world, state, walk(PLATE))
    assert state.room == KITCHEN
    assert state.anchor == COUNTER
    admissible = set(world.admissible(state))
    # close to the plate, to the counter and to everything on the counter
    assert {grab(PLATE), grab(MUG), grab(FORK)} <= admissible
    assert walk(COUNTER) not in admissible and walk(MUG) not in admissible
    assert walk(TABLE) in admissible
    # walking to the counter itself is the same place
    assert run(world, world.initial_state(), walk(COUNTER)).anchor == COUNTER


def test_grab_needs_the_object_close():
    world, state = tiny_world()
    assert GRAB not in templates_of(world, state)
    state = run(world, state, walk(TABLE))
    assert GRAB not in templates_of(world, state)  # the plate is on the counter
    state = run(world, state, walk(COUNTER), grab(PLATE))
    assert state.held == (PLATE,)
    assert world.location(state, PLATE) == (HELD, NO_OBJECT)
    assert PLATE not in world.visible_movables(state)


def test_walking_to_a_room_changes_room_and_clears_the_anchor():
    world, state = tiny_world()
    state = run(world, state, walk(COUNTER), grab(MUG), walk(LIVINGROOM))
    assert state.room == LIVINGROOM and state.anchor == NO_OBJECT
    assert world.room_of(state, MUG) == LIVINGROOM  # held things travel along
    admissible = set(world.admissible(state))
    assert walk(LIVINGROOM) not in admissible and walk(KITCHEN) in admissible
    for kitchen_thing in (TABLE, COUNTER, CABINET, FRIDGE, PLATE, FORK):
        assert walk(kitchen_thing) not in admissible
    assert {walk(TV), walk(SOFA), walk(COFFEETABLE), walk(LAMP), walk(REMOTE), walk(BOOK)} <= (
        admissible
    )
    assert PUT_ON not in templates_of(world, state)  # close to nothing


def test_walking_to_an_object_lying_in_the_room():
    world, state = tiny_world()
    state = run(world, state, walk(LIVINGROOM), walk(BOOK))
    assert state.anchor == BOOK
    assert grab(BOOK) in world.admissible(state)
    assert grab(REMOTE) not in world.admissible(state)  # the remote is on the coffeetable
    state = run(world, state, walk(COFFEETABLE), grab(REMOTE))
    assert all(action.arg1 != BOOK for action in world.admissible(state))


# -- grab: closed containers and two hands ---------------------------------------------------
def test_grab_needs_the_object_not_inside_a_closed_container():
    world, state = tiny_world()
    assert walk(PLATE_IN_CABINET) not in world.admissible(state)
    state = run(world, state, walk(CABINET))
    assert world.is_hidden(state, PLATE_IN_CABINET)
    assert grab(PLATE_IN_CABINET) not in world.admissible(state)
    state = run(world, state, open_(CABINET))
    assert not world.is_hidden(state, PLATE_IN_CABINET)
    assert grab(PLATE_IN_CABINET) in world.admissible(state)
    # once open, its contents are walk targets from elsewhere in the room
    assert walk(PLATE_IN_CABINET) in world.admissible(run(world, state, walk(TABLE)))
    state = run(world, state, close(CABINET))
    assert grab(PLATE_IN_CABINET) not in world.admissible(state)
    assert walk(PLATE_IN_CABINET) not in world.admissible(run(world, state, walk(TABLE)))


def test_two_hands_a_third_grab_is_not_admissible():
    world, state = tiny_world()
    state = run(world, state, walk(COUNTER), grab(PLATE), grab(MUG))
    assert state.held == (PLATE, MUG)
    assert GRAB not in templates_of(world, state)  # the fork stays on the counter
    state = run(world, state, put_on(MUG, COUNTER))
    assert state.held == (PLATE,)
    assert grab(FORK) in world.admissible(state) and grab(MUG) in world.admissible(state)
    state = run(world, state, grab(FORK))
    assert state.held == (PLATE, FORK)  # sorted ids


# -- put ------------------------------------------------------------------------------------
def test_put_needs_the_destination_close():
    world, state = tiny_world()
    state = run(world, state, walk(COUNTER), grab(PLATE))
    assert put_on(PLATE, COUNTER) in world.admissible(state)  # back where it was
    assert put_on(PLATE, TABLE) not in world.admissible(state)
    state = run(world, state, walk(TABLE))
    admissible = world.admissible(state)
    assert put_on(PLATE, TABLE) in admissible
    assert put_on(PLATE, COUNTER) not in admissible
    assert put_in(PLATE, TABLE) not in admissible  # a table is no container
    state = run(world, state, put_on(PLATE, TABLE))
    assert state.held == ()
    assert world.location(state, PLATE) == ("ON", TABLE)
    assert state.anchor == TABLE and grab(PLATE) in world.admissible(state)


def test_put_in_needs_a_container_that_is_open():
    world, state = tiny_world()
    state = run(world, state, walk(COUNTER), grab(MUG), walk(CABINET))
    admissible = world.admissible(state)
    assert put_in(MUG, CABINET) not in admissible  # closed
    assert put_on(MUG, CABINET) not in admissible  # no SURFACES
    state = run(world, state, open_(CABINET))
    assert put_in(MUG, CABINET) in world.admissible(state)
    assert put_on(MUG, CABINET) not in world.admissible(state)
    state = run(world, state, put_in(MUG, CABINET), close(CABINET))
    assert world.location(state, MUG) == ("INSIDE", CABINET)
    assert world.is_hidden(state, MUG)
    assert MUG not in world.visible_movables(state)


def test_put_on_needs_surfaces():
    world, state = tiny_world()
    state = run(world, state, walk(COUNTER), grab(MUG), walk(LIVINGROOM), walk(TV))
    assert PUT_ON not in templates_of(world, state) and PUT_IN not in templates_of(world, state)
    state = run(world, state, walk(SOFA), put_on(MUG, SOFA))
    assert world.location(state, MUG) == ("ON", SOFA)
    assert world.room_of(state, MUG) == LIVINGROOM


# -- open and close -------------------------------------------------------------------------
def test_open_and_close_need_can_open_proximity_and_a_free_hand():
    world, state = tiny_world()
    assert OPEN not in templates_of(world, state)  # not close to the cabinet
    at_table = run(world, state, walk(TABLE))
    assert {OPEN, CLOSE}.isdisjoint(templates_of(world, at_table))  # no CAN_OPEN
    at_cabinet = run(world, state, walk(CABINET))
    assert open_(CABINET) in world.admissible(at_cabinet)
    assert close(CABINET) not in world.admissible(at_cabinet)
    opened = run(world, at_cabinet, open_(CABINET))
    assert opened.opened == {CABINET}
    assert close(CABINET) in world.admissible(opened)
    assert open_(CABINET) not in world.admissible(opened)
    assert run(world, opened, close(CABINET)).opened == frozenset()
    # both hands full: neither open nor close
    full = run(world, state, walk(COUNTER), grab(PLATE), grab(MUG), walk(CABINET))
    assert {OPEN, CLOSE}.isdisjoint(templates_of(world, full))
    full_open = run(world, opened, walk(COUNTER), grab(PLATE), grab(MUG), walk(CABINET))
    assert {OPEN, CLOSE}.isdisjoint(templates_of(world, full_open))
    # one hand free is enough
    one = run(world, state, walk(COUNTER), grab(PLATE), walk(CABINET))
    assert open_(CABINET) in world.admissible(one)


def test_the_fridge_hides_the_apple_until_opened():
    world, state = tiny_world()
    state = run(world, state, walk(FRIDGE))
    assert grab(APPLE) not in world.admissible(state)
    state = run(world, state, open_(FRIDGE), grab(APPLE))
    assert state.held == (APPLE,)


# -- switches, plugs, the remote control ----------------------------------------------------
def test_switch_needs_has_switch_and_proximity():
    world, state = tiny_world()
    state = run(world, state, walk(LIVINGROOM))
    assert SWITCH_ON not in templates_of(world, state)
    at_sofa = run(world, state, walk(SOFA))
    assert SWITCH_ON not in templates_of(world, at_sofa)  # the tv is not close
    at_table = run(world, state, walk(COFFEETABLE))
    assert SWITCH_ON not in templates_of(world, at_table)  # no HAS_SWITCH
    at_tv = run(world, state, walk(TV))
    assert [a for a in world.admissible(at_tv) if a.template in (SWITCH_ON, SWITCH_OFF)] == [
        switch_on(TV)
    ]
    on = run(world, at_tv, switch_on(TV))
    assert on.switched_on == {TV}
    assert switch_off(TV) in world.admissible(on) and switch_on(TV) not in world.admissible(on)
    assert run(world, on, switch_off(TV)).switched_on == frozenset()
    lamp = run(world, on, walk(LAMP), switch_on(LAMP))
    assert lamp.switched_on == {TV, LAMP}


def test_switch_is_not_admissible_when_unplugged_and_plug_in_fixes_it():
    world, state = tiny_world(tv_unplugged=True)
    at_sofa = run(world, state, walk(LIVINGROOM), walk(SOFA))
    assert PLUG_IN not in templates_of(world, at_sofa)  # plug in needs the tv close
    at_tv = run(world, at_sofa, walk(TV))
    admissible = world.admissible(at_tv)
    assert switch_on(TV) not in admissible
    assert plug_in(TV) in admissible
    plugged = run(world, at_tv, plug_in(TV))
    assert plugged.unplugged == frozenset()
    assert plug_in(TV) not in world.admissible(plugged)
    assert switch_on(TV) in world.admissible(plugged)
    # a plugged-in appliance offers no plug in
    world, state = tiny_world()
    assert PLUG_IN not in templates_of(world, run(world, state, walk(LIVINGROOM), walk(TV)))


def test_a_held_remote_control_switches_the_tv_only_close_to_it():
    """VirtualHome accepts ``[switchon] <tv>`` only when the character is close to the tv."""
    world, state = tiny_world()
    state = run(world, state, walk(LIVINGROOM), walk(COFFEETABLE), grab(REMOTE))
    assert switch_on(TV) not in world.admissible(state)  # at the coffeetable, remote in hand
    at_sofa = run(world, state, walk(SOFA))
    assert switch_on(TV) not in world.admissible(at_sofa)
    assert switch_on(TV) not in world.admissible(run(world, at_sofa, sit(SOFA)))
    at_tv = run(world, state, walk(TV))
    assert switch_on(TV) in world.admissible(at_tv)
    assert switch_on(LAMP) not in world.admissible(at_tv)  # the remote is no lamp switch
    on = run(world, at_tv, switch_on(TV))
    assert on.switched_on == {TV}
    assert switch_off(TV) in world.admissible(on)
    assert switch_off(TV) not in world.admissible(run(world, on, walk(SOFA)))
    # the same without the remote: it adds nothing
    dropped = run(world, at_tv, walk(COFFEETABLE), put_on(REMOTE, COFFEETABLE), walk(TV))
    assert switch_on(TV) in world.admissible(dropped)


def test_a_remote_control_does_not_switch_an_unplugged_tv():
    world, state = tiny_world(tv_unplugged=True)
    state = run(world, state, walk(LIVINGROOM), walk(REMOTE), grab(REMOTE), walk(TV))
    assert SWITCH_ON not in templates_of(world, state)
    assert plug_in(TV) in world.admissible(state)


# -- sitting --------------------------------------------------------------------------------
def test_sit_and_stand_up():
    world, state = tiny_world()
    state = run(world, state, walk(LIVINGROOM))
    assert SIT not in templates_of(world, run(world, state, walk(COFFEETABLE)))  # not SITTABLE
    at_sofa = run(world, state, walk(SOFA))
    assert sit(SOFA) in world.admissible(at_sofa)
    assert STAND not in world.admissible(at_sofa)
    seated = run(world, at_sofa, sit(SOFA))
    assert seated.sitting == SOFA
    admissible = world.admissible(seated)
    assert WALK not in {a.template for a in admissible}  # a sitting agent cannot walk
    assert STAND in admissible and sit(SOFA) not in admissible
    standing = run(world, seated, STAND)
    assert standing.sitting == NO_OBJECT and standing.anchor == SOFA
    assert walk(KITCHEN) in world.admissible(standing)


# -- program lines and action texts ---------------------------------------------------------
def test_program_lines_name_class_and_scene_id():
    world, state = tiny_world(tv_unplugged=True)
    expected = [
        (walk(PLATE), "[walk] <plate> (257)", "walk to the plate 1"),
        (grab(PLATE), "[grab] <plate> (257)", "grab the plate 1"),
        (grab(MUG), "[grab] <mug> (263)", "grab the mug"),
        (walk(TABLE), "[walk] <kitchentable> (226)", "walk to the kitchentable"),
        (put_on(PLATE, TABLE), "[putback] <plate> (257) <kitchentable> (226)",
         "put the plate 1 on the kitchentable"),
        (walk(CABINET), "[walk] <kitchencabinet> (230)", "walk to the kitchencabinet"),
        (open_(CABINET), "[open] <kitchencabinet> (230)", "open the kitchencabinet"),
        (put_in(MUG, CABINET), "[putin] <mug> (263) <kitchencabinet> (230)",
         "put the mug in the kitchencabinet"),
        (close(CABINET), "[close] <kitchencabinet> (230)", "close the kitchencabinet"),
        (walk(LIVINGROOM), "[walk] <livingroom> (2)", "walk to the livingroom"),
        (walk(TV), "[walk] <tv> (410)", "walk to the tv"),
        (plug_in(TV), "[plugin] <tv> (410)", "plug in the tv"),
        (switch_on(TV), "[switchon] <tv> (410)", "switch on the tv"),
        (switch_off(TV), "[switchoff] <tv> (410)", "switch off the tv"),
        (walk(SOFA), "[walk] <sofa> (411)", "walk to the sofa"),
        (sit(SOFA), "[sit] <sofa> (411)", "sit on the sofa"),
        (STAND, "[standup]", "stand up"),
    ]
    for action, line, text in expected:
        state = run(world, state, action)
        assert world.action_script(action) == line
        assert world.action_text(action) == text


def test_display_names_number_duplicate_classes_by_ascending_id():
    nodes = [Node(30, "plate", "Props"), Node(4, "plate", "Props"), Node(12, "plate", "Props"),
             Node(7, "mug", "Props"), Node(1, "kitchen", "Rooms")]
    assert display_names(nodes) == {
        4: "plate 1", 12: "plate 2", 30: "plate 3", 7: "mug", 1: "kitchen",
    }
    # the order of the nodes in the scene file does not matter
    world = World(tiny_scene(reverse_nodes=True))
    assert world.names[PLATE] == "plate 1" and world.names[PLATE_IN_CABINET] == "plate 2"
    assert world.names[MUG] == "mug" and world.names[TV] == "tv"


def test_display_names_count_only_the_interactive_objects():
    scene = tiny_scene()
    world = World(scene, interactive=[CABINET, PLATE_IN_CABINET, TABLE])
    assert world.names[PLATE_IN_CABINET] == "plate"
    assert PLATE not in world.names


# -- interactive subsets --------------------------------------------------------------------
def test_an_object_whose_holder_is_not_interactive_lies_in_the_room():
    world = World(tiny_scene(), interactive=[PLATE_IN_CABINET, TABLE, APPLE, FRIDGE])
    state = world.initial_state()
    assert world.location(state, PLATE_IN_CABINET) == ("INSIDE", KITCHEN)
    assert world.location(state, APPLE) == ("INSIDE", FRIDGE)
    assert PLATE_IN_CABINET in world.visible_movables(state)
    assert APPLE not in world.visible_movables(state)
    assert set(world.furniture_in_room[KITCHEN]) == {TABLE, FRIDGE}
    assert world.furniture_in_room[LIVINGROOM] == ()


def test_interactive_objects_must_exist_and_be_in_a_room():
    data = tiny_scene_dict()
    data["nodes"].append({"id": 900, "class_name": "box", "category": "Props",
                          "properties": ["GRABBABLE"]})
    scene = SceneGraph.from_dict(data)
    assert 900 not in World(scene).names  # by default, objects in no room are left out
    with pytest.raises(SceneFormatError, match="no node 999"):
        World(scene, interactive=[999])
    with pytest.raises(SceneFormatError, match=r"node 900 \(box\) is in no room"):
        World(scene, interactive=[TABLE, 900])


def test_rooms_in_play_limit_where_the_agent_goes_and_what_it_sees():
    world = World(tiny_scene(), rooms=[KITCHEN])
    state = world.initial_state()
    assert world.rooms == (KITCHEN,)
    assert walk(LIVINGROOM) not in world.admissible(state)
    assert {TV, SOFA, REMOTE, BOOK, LAMP}.isdisjoint(world.names)
    assert set(world.movables) == {PLATE, PLATE_IN_CABINET, APPLE, MUG, FORK}
    with pytest.raises(SceneFormatError, match="outside the rooms in play"):
        World(tiny_scene(), interactive=[TABLE, TV], rooms=[KITCHEN])
    with pytest.raises(SceneFormatError, match="are not its rooms"):
        World(tiny_scene(), rooms=[TABLE])
    with pytest.raises(SceneFormatError, match="are not its rooms"):
        World(tiny_scene(), rooms=[])


def test_apply_rejects_an_unknown_template():
    world, state = tiny_world()
    with pytest.raises(InadmissibleAction, match="unknown template"):
        world.apply(state, Action(99, TABLE))


# -- invariants of random episodes ----------------------------------------------------------
def check_invariants(world: World, state, admissible) -> None:
    movables = set(world.movables)
    rooms = set(world.rooms)
    # every movable object is in exactly one place: held, or on/in one holder or a room
    held_by_location = []
    for node_id, (relation, holder) in zip(world.movables, state.where, strict=True):
        if relation == HELD:
            assert holder == NO_OBJECT
            held_by_location.append(node_id)
        else:
            assert relation in ("ON", "INSIDE")
            assert holder in rooms or holder in world.room_of_furniture, (node_id, holder)
            if holder in rooms:
                assert relation == "INSIDE"
    assert state.held == tuple(sorted(held_by_location))
    assert len(state.held) <= 2
    assert state.right_hand in (NO_OBJECT, *state.held)
    if len(state.held) == 2:  # one object in each hand
        assert state.right_hand != NO_OBJECT
    graph = world.to_graph(state)
    character = graph.character().id
    placed: dict[int, list[tuple[str, int]]] = {i: [] for i in movables}
    for edge in graph.edges:
        if edge.from_id in movables:
            placed[edge.from_id].append((edge.relation_type, edge.to_id))
        if edge.to_id in movables:
            assert edge.from_id == character
            if edge.relation_type == "CLOSE":  # standing at an object lying in the room
                assert edge.to_id == state.anchor
            else:
                assert edge.relation_type in ("HOLDS_RH", "HOLDS_LH")
                assert edge.to_id in state.held
                placed[edge.to_id].append((HELD, character))
    for node_id, places in placed.items():
        in_rooms = [p for p in places if p[0] == "INSIDE" and p[1] in rooms]
        assert in_rooms == [("INSIDE", world.room_of(state, node_id))]
        others = [p for p in places if p not in in_rooms]
        relation, holder = world.location(state, node_id)
        if relation == HELD:
            assert others == [(HELD, character)]
        elif holder in rooms:
            assert others == []
        else:
            assert others == [(relation, holder)]
    # the agent stands somewhere in its room
    if state.anchor != NO_OBJECT:
        assert world.room_of(state, state.anchor) == state.room or state.anchor in state.held
    # admissible actions: no duplicates, distinct texts, no hidden or held targets
    assert len(set(admissible)) == len(admissible)
    texts = [world.action_text(a) for a in admissible]
    assert len(set(texts)) == len(texts)
    hidden = [m for m in world.movables if world.is_hidden(state, m)]
    for action in admissible:
        if action.template in (WALK, GRAB):
            assert action.arg0 not in hidden and action.arg0 not in state.held
        if action.template in (PUT_ON, PUT_IN):
            assert action.arg0 in state.held and action.arg1 == state.anchor
        if action.template == OPEN:  # VirtualHome: "is still on"
            assert action.arg0 not in state.switched_on
        if action.template in (SWITCH_ON, SWITCH_OFF):  # close, remote control or not
            target = action.arg0
            assert target == state.anchor or target in state.held or (
                target in world.movable_index and world.anchor_of(state, target) == state.anchor
            )
    templates = {a.template for a in admissible}
    if state.sitting != NO_OBJECT:
        assert WALK not in templates
    if len(state.held) == 2:  # two hands, both full
        assert templates.isdisjoint({GRAB, OPEN, CLOSE, PLUG_IN})
    # the description: nothing hidden, nothing held described as lying somewhere
    description = describe(world, state)
    names = world.names
    for node_id in hidden:
        assert not mentions(description, names[node_id]), (names[node_id], description)
    seen = description.split(" You see ", 1)[1].split(". You ", 1)[0]
    for node_id in state.held:
        assert not mentions(seen, names[node_id]), (names[node_id], description)
        assert mentions(description.split("You hold ")[1], names[node_id])
    if not state.held:
        assert description.endswith("You hold nothing.")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    task=st.sampled_from(TASK_NAMES),
    split=st.sampled_from(SPLITS),
    seed=st.integers(0, 5_000),
    choices=st.lists(st.integers(0, 10_000), min_size=1, max_size=40),
)
def test_random_admissible_episodes_keep_the_invariants(task, split, seed, choices):
    instance = get_task(task).sample(seed, split)
    world, state = instance.world, instance.initial
    admissible = world.admissible(state)
    check_invariants(world, state, admissible)
    for choice in choices:
        assert admissible, "an episode never runs out of admissible actions"
        state = world.apply(state, admissible[choice % len(admissible)])
        admissible = world.admissible(state)
        check_invariants(world, state, admissible)


@settings(max_examples=40, deadline=None)
@given(choices=st.lists(st.integers(0, 10_000), min_size=1, max_size=60))
def test_random_episodes_on_the_tiny_scene_keep_the_invariants(choices):
    world, state = tiny_world(tv_unplugged=True)
    admissible = world.admissible(state)
    for choice in choices:
        state = world.apply(state, admissible[choice % len(admissible)])
        admissible = world.admissible(state)
        check_invariants(world, state, admissible)
