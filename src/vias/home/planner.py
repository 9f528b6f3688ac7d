"""Optimal plans by breadth-first search over the task-relevant part of the state.

The search expands only actions on the instance's relevant objects (goal objects, their
holders, goal targets, remote controls, rooms), plus walking to, putting in, opening and
switching off the goal objects' current holders (an appliance that is on does not open)
and, while the agent holds something the goal does not need, putting that object down at
the furniture it stands at or on one surface of the room: an action on anything else
never shortens a plan, so the search stays exact while its branching stays small. Tests
check this against a search over every admissible action, from initial and from
mid-episode states.
"""

from __future__ import annotations

from heapq import heappop, heappush
from itertools import count

from vias.home.actions import NO_OBJECT, OPEN, PUT_IN, PUT_ON, SWITCH_OFF, WALK, Action
from vias.home.instance import TaskInstance
from vias.home.world import State

MAX_EXPANSIONS = 200_000


class PlanBudgetExceeded(RuntimeError):
    """The search expanded ``MAX_EXPANSIONS`` states without an answer: no verdict either way.

    Distinct from ``plan`` returning None, which means no action sequence reaches the goal.
    """


def relevant_actions(instance: TaskInstance, state: State) -> list[Action]:
    relevant = instance.relevant
    extra = _relevant_now(instance, state)
    return [
        action
        for action in instance.world.admissible(state)
        if _touches_only(action, relevant)
        or (action.template in _EXTRA_TEMPLATES and _touches_only(action, extra))
    ]


_EXTRA_TEMPLATES = frozenset({WALK, PUT_ON, PUT_IN, OPEN, SWITCH_OFF})


def _touches_only(action: Action, ids) -> bool:
    return (action.arg0 == NO_OBJECT or action.arg0 in ids) and (
        action.arg1 == NO_OBJECT or action.arg1 in ids
    )


def plan(instance: TaskInstance, state: State | None = None, *, prune: bool = True,
         max_expansions: int = MAX_EXPANSIONS):
    """A shortest action list from ``state`` to the goal, or None when none exists.

    A* with an admissible heuristic (``lower_bound``); with ``prune=False`` it is a plain
    breadth-first search over every admissible action, the reference the tests use.
    Raises ``PlanBudgetExceeded`` after ``max_expansions`` expanded states.
    """
    world = instance.world
    start = instance.initial if state is None else state
    if instance.satisfied(start):
        return []
    cache = _cache(instance)
    if prune and start in cache:
        return cache[start]
    successors = relevant_actions if prune else (lambda inst, s: inst.world.admissible(s))
    heuristic = lower_bound if prune else (lambda inst, s: 0)
    parents: dict[State, tuple[State, Action] | None] = {start: None}
    cost = {start: 0}
    tie = count()
    frontier = [(heuristic(instance, start), next(tie), start)]
    expansions = 0
    found = None
    while frontier:
        _, _, current = heappop(frontier)
        if instance.satisfied(current):
            found = current
            break
        expansions += 1
        if expansions > max_expansions:
            raise PlanBudgetExceeded(
                f"{instance.task}: no plan found within {max_expansions:,} expanded states; "
                "the goal may still be reachable (a larger scene needs a larger budget)")
        step_cost = cost[current] + 1
        for action in successors(instance, current):
            following = world.apply(current, action)
            if cost.get(following, step_cost + 1) <= step_cost:
                continue
            cost[following] = step_cost
            parents[following] = (current, action)
            heappush(frontier, (step_cost + heuristic(instance, following), next(tie), following))
    result = None
    if found is not None:
        result = []
        node = found
        while parents[node] is not None:
            node, action = parents[node]
            result.append(action)
        result.reverse()
    if prune:
        cache[start] = result
    return result


def _relevant_now(instance: TaskInstance, state: State) -> frozenset[int]:
    """What this state adds to the relevant objects, for walking, putting, opening and
    switching off only.

    Mid-episode the agent may have moved a goal object into other furniture (which must
    then be reached, maybe switched off and opened), or hold objects the goal does not need
    (which must be put down, at the furniture it stands at or on a surface of the room, to
    free a hand).
    """
    world = instance.world
    relevant = instance.relevant
    extra = set(relevant)
    for node_id in relevant:
        if node_id in world.movable_index:
            holder = world.location(state, node_id)[1]
            if holder in world.room_of_furniture:
                extra.add(holder)
    if not relevant.issuperset(state.held):
        # any one surface of the room is as good a place to put it down as another
        extra.update(state.held)
        furniture = world.furniture_in_room[state.room]
        surfaces = [f for f in furniture if f in world.has["SURFACES"]]
        extra.update(surfaces[:1] or furniture)
        if state.anchor != NO_OBJECT:
            extra.add(state.anchor)
    return frozenset(extra)


def lower_bound(instance: TaskInstance, state: State) -> int:
    """Actions still needed, counted so as never to overestimate (A* stays optimal).

    Each unmet ON/INSIDE goal needs a put, and a grab first unless the object is held; a
    hold goal needs a grab; a sit goal a sit; a switch goal a switch, and a plug-in first
    when the appliance is unplugged. Besides, every place the agent must stand at (where a
    goal object lies, the destination, the sofa, an unplugged tv) needs a walk of its own
    unless the agent stands there already, every other room holding such a place needs a
    walk to that room, every closed container to take a goal object from needs an open,
    and a sitting agent that must walk needs to stand up first. All these actions are
    distinct, so their count is a lower bound.
    """
    world = instance.world
    needed = 0
    places: set[int] = set()
    rooms: set[int] = set()
    opens: set[int] = set()

    def fetch(obj: int) -> None:
        relation, holder = world.location(state, obj)
        places.add(world.anchor_of(state, obj))
        if relation == "INSIDE" and holder in world.has["CAN_OPEN"] and holder not in state.opened:
            opens.add(holder)

    for predicate in instance.goal:
        if predicate.holds(world, state):
            continue
        kind, obj = predicate.kind, predicate.obj
        if kind in ("ON", "INSIDE"):
            needed += 1
            places.add(predicate.target)
            if obj not in state.held:
                needed += 1
                fetch(obj)
        elif kind == "HOLDS":
            needed += 1
            fetch(obj)
        elif kind == "SITTING":
            needed += 1
            places.add(obj)
        else:  # SWITCHED_ON
            needed += 1
            rooms.add(world.room_of(state, obj))
            if obj in state.unplugged:
                needed += 1
                places.add(obj)
    walks = places - {state.anchor}
    rooms |= {world.room_of(state, place) for place in places}
    rooms.discard(state.room)
    stand_up = 1 if state.sitting != NO_OBJECT and (walks or rooms) else 0
    return needed + len(walks) + len(rooms) + len(opens) + stand_up


def plan_length(instance: TaskInstance, state: State | None = None) -> int | None:
    steps = plan(instance, state)
    return None if steps is None else len(steps)


def q_star(instance: TaskInstance, state: State, actions: list[Action], gamma: float):
    """Exact optimal action values: gamma ** (optimal steps left after the action).

    An action that reaches the goal is worth 1 (the reward); one after which the goal
    cannot be reached is worth 0. The step limit is ignored. Raises ``PlanBudgetExceeded``
    rather than guess a value when a search runs out of budget.
    """
    values = []
    for action in actions:
        following = instance.world.apply(state, action)
        remaining = plan_length(instance, following)
        values.append(0.0 if remaining is None else gamma**remaining)
    return values


def _cache(instance: TaskInstance) -> dict:
    cache = instance.__dict__.get("_planner_cache")
    if cache is None or len(cache) > 50_000:
        cache = instance.__dict__["_planner_cache"] = {}
    return cache
