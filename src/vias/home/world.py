"""The household simulator: a scene's static facts (``World``) and its changing state (``State``).

Rules follow VirtualHome's preconditions and effects:

- ``walk to ROOM`` moves the agent into the room; ``walk to OBJ`` (an object of the current
  room that the agent can see) brings the agent close to it: the agent then stands at the
  *anchor*, the piece of furniture the object stands on or in (or the object itself when it
  lies directly in the room), and is close to the anchor and to everything on or in it.
- ``grab OBJ`` needs the object close, visible (not inside a closed container) and a free
  hand (two hands): the right hand when it is free, else the left, and the object stays
  in that hand until it is put down. ``put OBJ on/in DEST`` needs the object held and
  DEST close (DEST is the anchor), with SURFACES or CONTAINERS, and open if it opens.
- ``open``/``close`` need the object close, CAN_OPEN and a free hand (VirtualHome would
  close with both hands full too); an appliance that is switched on does not open
  (VirtualHome: "is still on").
- ``switch on/off OBJ`` needs HAS_SWITCH and the object close, and a plugged-in appliance
  to switch on. A held remote control changes nothing: VirtualHome switches the tv only
  when the agent is close to it, so the agent walks to the tv, remote or not.
- ``plug in OBJ`` needs the object close, unplugged and a free hand. ``sit on OBJ`` needs
  a SITTABLE object close; a sitting agent must ``stand up`` before walking.

Instances of one class are told apart by number: when several interactive objects share a
class name, they are named ``<class> 1``, ``<class> 2``, ... in ascending node id order
(``display_names``). The rule is applied to the objects of one task instance, so the names
never change during an episode.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, fields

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
    render,
    script_line,
)
from vias.home.graph import Edge, Node, SceneFormatError, SceneGraph
from vias.home.knowledge import SCENERY_CATEGORIES, SCENERY_CLASSES

HELD = "HELD"
REMOTE_CLASS = "remotecontrol"
RIGHT_HAND, LEFT_HAND = "HOLDS_RH", "HOLDS_LH"


class InadmissibleAction(ValueError):
    """An action whose preconditions do not hold in the current state."""


@dataclass(frozen=True, slots=True)
class State:
    """Everything that changes during an episode. Immutable: actions return a new state."""

    room: int
    anchor: int  # the furniture (or lone object) the agent stands at; NO_OBJECT when none
    held: tuple[int, ...]  # sorted node ids, at most two
    sitting: int  # NO_OBJECT when standing
    where: tuple[tuple[str, int], ...]  # per movable object (World.movables order)
    opened: frozenset[int]
    switched_on: frozenset[int]
    unplugged: frozenset[int]
    right_hand: int = NO_OBJECT  # the one of ``held`` in the right hand; any other: left

    def __setstate__(self, values) -> None:
        values = list(values)
        if len(values) == len(fields(self)) - 1:
            # pickled before right_hand existed, when the smallest held id was in the right hand
            held = values[2]
            values.append(held[0] if held else NO_OBJECT)
        for field, value in zip(fields(self), values, strict=True):
            object.__setattr__(self, field.name, value)


def display_names(nodes: Iterable[Node]) -> dict[int, str]:
    """Class names, numbered by ascending id where several instances share a class."""
    by_class: dict[str, list[int]] = {}
    for node in nodes:
        by_class.setdefault(node.class_name, []).append(node.id)
    names: dict[int, str] = {}
    for class_name, ids in by_class.items():
        ids.sort()
        for number, node_id in enumerate(ids, start=1):
            names[node_id] = class_name if len(ids) == 1 else f"{class_name} {number}"
    return names


def is_scenery(node: Node) -> bool:
    return node.category in SCENERY_CATEGORIES or node.class_name in SCENERY_CLASSES


class World:
    """The static part of a scene for one task instance.

    ``interactive`` limits the objects the agent can see and act on (a task instance on a
    full VirtualHome apartment picks its objects and a few distractors); by default every
    furniture, appliance and prop of the scene is interactive. ``rooms`` limits the rooms
    in play (the agent can walk to these only; objects elsewhere are not interactive).
    """

    def __init__(
        self,
        graph: SceneGraph,
        interactive: Iterable[int] | None = None,
        rooms: Iterable[int] | None = None,
    ):
        self.graph = graph
        all_rooms = {room.id for room in graph.rooms()}
        room_set = set(all_rooms if rooms is None else rooms)
        if not room_set <= all_rooms or not room_set:
            raise SceneFormatError(f"{graph.source}: rooms {sorted(room_set)} are not its rooms")
        self.rooms: tuple[int, ...] = tuple(sorted(room_set))
        placement = _initial_placement(graph, all_rooms)
        if interactive is None:
            interactive = [
                node.id
                for node in graph.nodes.values()
                if not node.is_room
                and not is_scenery(node)
                and node.class_name != "character"
                and node.id in placement
                and _room_of(node.id, placement, all_rooms) in room_set
            ]
        chosen = sorted(set(interactive))
        for node_id in chosen:
            if node_id not in graph.nodes:
                raise SceneFormatError(f"{graph.source}: no node {node_id} in the scene")
            if node_id not in placement:
                raise SceneFormatError(
                    f"{graph.source}: node {node_id} ({graph.nodes[node_id].class_name}) "
                    "is in no room"
                )
        self.properties = {i: graph.nodes[i].properties for i in (*self.rooms, *chosen)}
        self.classes = {i: graph.nodes[i].class_name for i in (*self.rooms, *chosen)}
        self.movables: tuple[int, ...] = tuple(
            i for i in chosen if "GRABBABLE" in self.properties[i]
        )
        self.movable_index = {node_id: k for k, node_id in enumerate(self.movables)}
        self.furniture: tuple[int, ...] = tuple(i for i in chosen if i not in self.movable_index)
        chosen_set = set(chosen)
        # Furniture stays in its room; a movable's initial holder must be interactive
        # furniture or a room (otherwise it lies in the room, as if on the floor).
        self.room_of_furniture = {i: _room_of(i, placement, all_rooms) for i in self.furniture}
        outside = [i for i in chosen if _room_of(i, placement, all_rooms) not in room_set]
        if outside:
            raise SceneFormatError(
                f"{graph.source}: objects {outside} are outside the rooms in play"
            )
        self.initial_where = []
        for node_id in self.movables:
            relation, holder = placement[node_id]
            if holder not in room_set and (
                holder not in chosen_set or holder in self.movable_index
            ):
                relation, holder = "INSIDE", _room_of(node_id, placement, all_rooms)
            self.initial_where.append((relation, holder))
        self.furniture_in_room: dict[int, tuple[int, ...]] = {
            room: tuple(f for f in self.furniture if self.room_of_furniture[f] == room)
            for room in self.rooms
        }
        self.names = display_names(graph.nodes[i] for i in (*self.rooms, *chosen))
        self.has = {
            prop: frozenset(i for i, props in self.properties.items() if prop in props)
            for prop in ("SURFACES", "CONTAINERS", "CAN_OPEN", "HAS_SWITCH", "SITTABLE", "HAS_PLUG")
        }
        self.remotes = frozenset(i for i in self.movables if self.classes[i] == REMOTE_CLASS)
        self._texts: dict[Action, str] = {}

    # -- the initial state -----------------------------------------------------------------
    def initial_state(self, agent_room: int | None = None) -> State:
        graph = self.graph
        if agent_room is None:
            character = graph.character()
            agent_room = self.rooms[0]
            if character is not None:
                for edge in graph.edges:
                    if edge.from_id == character.id and edge.to_id in self.rooms:
                        agent_room = edge.to_id
                        break
        if agent_room not in self.rooms:
            raise SceneFormatError(f"{graph.source}: {agent_room} is not a room of the scene")
        states = {i: graph.nodes[i].states for i in self.properties}
        return State(
            room=agent_room,
            anchor=NO_OBJECT,
            held=(),
            sitting=NO_OBJECT,
            where=tuple(self.initial_where),
            opened=frozenset(i for i in self.has["CAN_OPEN"] if "OPEN" in states[i]),
            switched_on=frozenset(i for i in self.has["HAS_SWITCH"] if "ON" in states[i]),
            unplugged=frozenset(i for i, s in states.items() if "PLUGGED_OUT" in s),
        )

    # -- where things are ------------------------------------------------------------------
    def location(self, state: State, node_id: int) -> tuple[str, int]:
        """(relation, holder) of a movable object; ('HELD', -1) when in the agent's hands."""
        return state.where[self.movable_index[node_id]]

    def room_of(self, state: State, node_id: int) -> int:
        if node_id in self.room_of_furniture:
            return self.room_of_furniture[node_id]
        relation, holder = state.where[self.movable_index[node_id]]
        if relation == HELD:
            return state.room
        return self.room_of_furniture.get(holder, holder)

    def is_hidden(self, state: State, node_id: int) -> bool:
        """Inside a closed container."""
        relation, holder = state.where[self.movable_index[node_id]]
        return (
            relation == "INSIDE" and holder in self.has["CAN_OPEN"] and holder not in state.opened
        )

    def anchor_of(self, state: State, node_id: int) -> int:
        """Where the agent stands after walking to this object."""
        if node_id in self.room_of_furniture:
            return node_id
        _, holder = state.where[self.movable_index[node_id]]
        return self.anchor_of_place(node_id, holder)

    def anchor_of_place(self, node_id: int, holder: int) -> int:
        return holder if holder in self.room_of_furniture else node_id

    def visible_movables(self, state: State) -> list[int]:
        """Movables in the agent's room that it can see and that it does not hold."""
        visible = []
        rooms = self.rooms
        for node_id, (relation, holder) in zip(self.movables, state.where, strict=True):
            if relation == HELD:
                continue
            room = holder if holder in rooms else self.room_of_furniture[holder]
            if room != state.room:
                continue
            if (
                relation == "INSIDE"
                and holder in self.has["CAN_OPEN"]
                and holder not in state.opened
            ):
                continue
            visible.append(node_id)
        return visible

    # -- actions ---------------------------------------------------------------------------
    def admissible(self, state: State) -> list[Action]:
        """Every action whose preconditions hold, in a deterministic order."""
        actions: list[Action] = []
        anchor = state.anchor
        free_hand = len(state.held) < 2
        visible = self.visible_movables(state)
        if state.sitting == NO_OBJECT:
            actions.extend(Action(WALK, room) for room in self.rooms if room != state.room)
            for furniture in self.furniture_in_room[state.room]:
                if furniture != anchor:
                    actions.append(Action(WALK, furniture))
            for node_id in visible:
                if self.anchor_of(state, node_id) != anchor:
                    actions.append(Action(WALK, node_id))
        close = [n for n in visible if self.anchor_of(state, n) == anchor] if anchor != -1 else []
        if free_hand:
            actions.extend(Action(GRAB, node_id) for node_id in close)
        if anchor != NO_OBJECT and anchor in self.room_of_furniture:
            has = self.has
            can_put_in = anchor in has["CONTAINERS"] and (
                anchor not in has["CAN_OPEN"] or anchor in state.opened
            )
            for held in state.held:
                if anchor in has["SURFACES"]:
                    actions.append(Action(PUT_ON, held, anchor))
                if can_put_in:
                    actions.append(Action(PUT_IN, held, anchor))
            if anchor in has["CAN_OPEN"] and free_hand:
                if anchor in state.opened:
                    actions.append(Action(CLOSE, anchor))
                elif anchor not in state.switched_on:
                    actions.append(Action(OPEN, anchor))
            if anchor in state.unplugged and free_hand:
                actions.append(Action(PLUG_IN, anchor))
            if anchor in has["SITTABLE"] and state.sitting == NO_OBJECT:
                actions.append(Action(SIT, anchor))
        switchable = [anchor] if anchor in self.has["HAS_SWITCH"] else []
        switchable.extend(n for n in (*close, *state.held) if n in self.has["HAS_SWITCH"])
        for node_id in dict.fromkeys(switchable):
            if node_id in state.switched_on:
                actions.append(Action(SWITCH_OFF, node_id))
            elif node_id not in state.unplugged:
                actions.append(Action(SWITCH_ON, node_id))
        if state.sitting != NO_OBJECT:
            actions.append(Action(STAND_UP))
        return actions

    def apply(self, state: State, action: Action) -> State:
        """The state after an admissible action (preconditions are not checked here)."""
        template, arg0, arg1 = action
        if template == WALK:
            if arg0 in self.rooms:
                return _replace(state, room=arg0, anchor=NO_OBJECT)
            return _replace(state, anchor=self.anchor_of(state, arg0))
        if template == GRAB:
            return _replace(
                state,
                held=tuple(sorted((*state.held, arg0))),
                where=self._moved(state, arg0, (HELD, NO_OBJECT)),
                right_hand=arg0 if state.right_hand == NO_OBJECT else state.right_hand,
            )
        if template in (PUT_ON, PUT_IN):
            relation = "ON" if template == PUT_ON else "INSIDE"
            return _replace(
                state,
                held=tuple(h for h in state.held if h != arg0),
                where=self._moved(state, arg0, (relation, arg1)),
                right_hand=NO_OBJECT if arg0 == state.right_hand else state.right_hand,
            )
        if template == OPEN:
            return _replace(state, opened=state.opened | {arg0})
        if template == CLOSE:
            return _replace(state, opened=state.opened - {arg0})
        if template == SWITCH_ON:
            return _replace(state, switched_on=state.switched_on | {arg0})
        if template == SWITCH_OFF:
            return _replace(state, switched_on=state.switched_on - {arg0})
        if template == PLUG_IN:
            return _replace(state, unplugged=state.unplugged - {arg0})
        if template == SIT:
            return _replace(state, sitting=arg0)
        if template == STAND_UP:
            return _replace(state, sitting=NO_OBJECT)
        raise InadmissibleAction(f"unknown template id {template}")

    def _moved(self, state: State, node_id: int, place: tuple[str, int]):
        where = list(state.where)
        where[self.movable_index[node_id]] = place
        return tuple(where)

    def hand_of(self, state: State, node_id: int) -> str:
        """The relation VirtualHome writes for a held object: HOLDS_RH or HOLDS_LH."""
        return RIGHT_HAND if node_id == state.right_hand else LEFT_HAND

    # -- text ------------------------------------------------------------------------------
    def action_text(self, action: Action) -> str:
        text = self._texts.get(action)
        if text is None:
            text = self._texts[action] = render(action, self.names)
        return text

    def action_script(self, action: Action) -> str:
        return script_line(action, self.classes)

    # -- back to VirtualHome ---------------------------------------------------------------
    def to_graph(self, state: State) -> SceneGraph:
        """The scene graph of a state: relations and object states as VirtualHome writes them.

        Held objects hang from the hand that grabbed them (HOLDS_RH / HOLDS_LH); a sitting
        character has the SITTING state and an ON edge to its seat. (VirtualHome's stand up
        clears SITTING but leaves the ON edge; vias drops both.)
        """
        nodes = {}
        character = self.graph.character()
        for node_id, node in self.graph.nodes.items():
            states = set(node.states)
            if character is not None and node_id == character.id:
                states.discard("SITTING")
                if state.sitting != NO_OBJECT:
                    states.add("SITTING")
            if node_id in self.has["CAN_OPEN"]:
                states -= {"OPEN", "CLOSED"}
                states.add("OPEN" if node_id in state.opened else "CLOSED")
            if node_id in self.has["HAS_SWITCH"]:
                states -= {"ON", "OFF"}
                states.add("ON" if node_id in state.switched_on else "OFF")
            if node_id in self.has["HAS_PLUG"] or node_id in state.unplugged:
                states -= {"PLUGGED_IN", "PLUGGED_OUT"}
                states.add("PLUGGED_OUT" if node_id in state.unplugged else "PLUGGED_IN")
            nodes[node_id] = Node(
                node.id,
                node.class_name,
                node.category,
                node.properties,
                frozenset(states),
                dict(node.extra),
            )
        moved = set(self.movables)
        edges = [
            edge
            for edge in self.graph.edges
            if edge.from_id not in moved
            and edge.to_id not in moved
            and not (character and character.id in (edge.from_id, edge.to_id))
        ]
        for node_id, (relation, holder) in zip(self.movables, state.where, strict=True):
            room = self.room_of(state, node_id)
            edges.append(Edge(node_id, "INSIDE", room))
            if relation == HELD and character is not None:
                edges.append(Edge(character.id, self.hand_of(state, node_id), node_id))
            elif relation != HELD and holder != room:
                edges.append(Edge(node_id, relation, holder))
        if character is not None:
            edges.append(Edge(character.id, "INSIDE", state.room))
            if state.anchor != NO_OBJECT:
                edges.append(Edge(character.id, "CLOSE", state.anchor))
            if state.sitting != NO_OBJECT:
                edges.append(Edge(character.id, "ON", state.sitting))
        return SceneGraph(nodes=nodes, edges=edges, source=self.graph.source)


def _replace(
    state: State,
    room=None,
    anchor=None,
    held=None,
    sitting=None,
    where=None,
    opened=None,
    switched_on=None,
    unplugged=None,
    right_hand=None,
) -> State:
    return State(
        state.room if room is None else room,
        state.anchor if anchor is None else anchor,
        state.held if held is None else held,
        state.sitting if sitting is None else sitting,
        state.where if where is None else where,
        state.opened if opened is None else opened,
        state.switched_on if switched_on is None else switched_on,
        state.unplugged if unplugged is None else unplugged,
        state.right_hand if right_hand is None else right_hand,
    )


def _initial_placement(graph: SceneGraph, rooms: set[int]) -> dict[int, tuple[str, int]]:
    """One (relation, holder) per object: its container or surface, else its room.

    VirtualHome graphs list several ON/INSIDE edges per object (the room, the floor, a rug,
    the furniture); vias keeps the one a person would name: inside a container, else on a
    surface that is not scenery, else inside the room.
    """
    nodes = graph.nodes
    room_of: dict[int, int] = {}
    inside: dict[int, list[int]] = {}
    on: dict[int, list[int]] = {}
    for edge in graph.edges:
        if edge.relation_type == "INSIDE":
            if edge.to_id in rooms:
                room_of.setdefault(edge.from_id, edge.to_id)
            else:
                inside.setdefault(edge.from_id, []).append(edge.to_id)
        elif edge.relation_type == "ON":
            on.setdefault(edge.from_id, []).append(edge.to_id)
    placement: dict[int, tuple[str, int]] = {}
    for node_id in room_of:
        node = nodes[node_id]
        if node.is_room:
            continue
        holder = None
        if "GRABBABLE" in node.properties:
            for target in sorted(inside.get(node_id, ())):
                if "CONTAINERS" in nodes[target].properties and not is_scenery(nodes[target]):
                    holder = ("INSIDE", target)
                    break
            if holder is None:
                for target in sorted(on.get(node_id, ())):
                    target_node = nodes[target]
                    if not is_scenery(target_node) and "GRABBABLE" not in target_node.properties:
                        holder = ("ON", target)
                        break
        placement[node_id] = holder or ("INSIDE", room_of[node_id])
    # a holder must itself be in the holder's room, or the object lies in its own room
    for node_id, (_, holder) in list(placement.items()):
        if holder not in rooms and room_of.get(holder) != room_of[node_id]:
            placement[node_id] = ("INSIDE", room_of[node_id])
    return placement


def _room_of(node_id: int, placement: dict[int, tuple[str, int]], rooms: set[int]) -> int:
    seen = set()
    while node_id not in rooms:
        if node_id in seen or node_id not in placement:
            raise SceneFormatError(f"node {node_id} is in no room")
        seen.add(node_id)
        node_id = placement[node_id][1]
    return node_id
