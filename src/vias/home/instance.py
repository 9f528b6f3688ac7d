"""A task instance: goal predicates over a world and the state it starts from.

Kept apart from ``vias.home.tasks`` so that the planner, which reads instances, and the
tasks, which ask the planner to measure them, do not import each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

from vias.home.actions import NO_OBJECT
from vias.home.world import HELD, State, World


class TaskError(ValueError):
    """An unknown task, a bad split, or a scene on which a task cannot be set up."""


@dataclass(frozen=True)
class Predicate:
    kind: str  # ON, INSIDE, SWITCHED_ON, SITTING, HOLDS
    obj: int
    target: int = NO_OBJECT

    def holds(self, world: World, state: State) -> bool:
        if self.kind in ("ON", "INSIDE"):
            return state.where[world.movable_index[self.obj]] == (self.kind, self.target)
        if self.kind == "SWITCHED_ON":
            return self.obj in state.switched_on
        if self.kind == "SITTING":
            return state.sitting == self.obj
        if self.kind == "HOLDS":
            return self.obj in state.held
        raise TaskError(f"unknown predicate kind {self.kind!r}")


@dataclass
class TaskInstance:
    task: str
    split: str
    seed: int
    world: World
    initial: State
    goal: tuple[Predicate, ...]
    goal_text: str
    relevant_extra: frozenset[int] = field(default_factory=frozenset)
    # set by the task once its planner has measured it (None: the goal cannot be reached)
    optimal_length: int | None = None
    protocol: str = "heldout"  # set by the task
    step_limit: int = 0  # set by the task: the episode is truncated after this many steps

    def satisfied(self, state: State) -> bool:
        return all(predicate.holds(self.world, state) for predicate in self.goal)

    @cached_property
    def relevant(self) -> frozenset[int]:
        """Objects a shortest plan may touch: goal objects, their holders, targets, remotes."""
        world = self.world
        ids = set(self.relevant_extra) | set(world.rooms)
        for predicate in self.goal:
            ids.add(predicate.obj)
            if predicate.target != NO_OBJECT:
                ids.add(predicate.target)
        for node_id in list(ids):
            if node_id in world.movable_index:
                relation, holder = world.location(self.initial, node_id)
                if relation != HELD and holder not in world.rooms:
                    ids.add(holder)
        return frozenset(ids)

    def describe(self) -> dict:
        return {
            "task": self.task,
            "protocol": self.protocol,
            "split": self.split,
            "seed": self.seed,
            "goal": self.goal_text,
            "scene": self.world.graph.source,
            "start_room": self.world.names[self.initial.room],
        }
