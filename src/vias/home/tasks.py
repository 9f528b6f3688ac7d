"""The paper's three tasks (Section 5.1, Table 1): Setup Table, Prepare Food, Turn on TV.

A task samples *instances*: goal predicates, the goal in words, an initial scene and the
agent's start room, all from one seed. Splits are disjoint twice over: train and test
instances come from different home seeds, and every *combination* (the goal objects, where
each starts, the task's other variations such as an unplugged tv, and the agent's start
room) belongs to exactly one split, by a stable hash of the combination. Test instances
of two-object goals therefore pair objects and places in ways never seen in training, in
homes never seen in training. A goal with one thing to fetch also counts its home's other
props in its combination, so that every single object-and-place pair (a plate in the
kitchencabinet) occurs in training: an agent cannot know where an object hides behind
closed doors unless it has met that place for that object before. On a loaded VirtualHome
scene the two splits differ only by the seeds of their instances.

On a loaded VirtualHome scene the task picks its objects among the scene's own
instances; the interactive objects are then the task's objects, the furniture holding
them, the destination, and a few distractors per room (``SCENE_DISTRACTORS_PER_ROOM``);
the rest of the apartment stays in the graph but is not described to the agent.
"""

from __future__ import annotations

import random
import zlib
from dataclasses import dataclass, field
from functools import cached_property

from vias.home.actions import NO_OBJECT
from vias.home.generate import HomeBuilder, build_home
from vias.home.graph import SceneFormatError, SceneGraph
from vias.home.knowledge import FOOD, PLACEMENTS, ROOMS, TABLEWARE, UTENSILS
from vias.home.planner import PlanBudgetExceeded, plan_length
from vias.home.text import join_words
from vias.home.world import HELD, State, World, is_scenery

SPLITS = ("train", "test")
TEST_SHARE = 5  # one combination in five belongs to the test split
SCENE_DISTRACTORS_PER_ROOM = 4
MAX_ATTEMPTS = 400
INSTANCE_CACHE_SIZE = 512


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

    @cached_property
    def optimal_length(self) -> int | None:
        return plan_length(self, self.initial)

    def describe(self) -> dict:
        return {
            "task": self.task,
            "split": self.split,
            "seed": self.seed,
            "goal": self.goal_text,
            "scene": self.world.graph.source,
            "start_room": self.world.names[self.initial.room],
        }


def _combination(parts: list[str], instance: TaskInstance, single: bool) -> str:
    """The combination an instance stands for: each goal object and where it starts, the
    task's other variations and the room the agent starts in.

    A goal with one object to fetch (``single``) also counts the other props of its home:
    holding out a lone object-and-place pair would ask the agent to find an object in a
    place it has never seen it kept, which no amount of training teaches; its test
    instances are new by their homes instead.
    """
    world = instance.world
    key = [*sorted(parts), f"start@{world.names[instance.initial.room]}"]
    if single:
        goal_objects = {p.obj for p in instance.goal}
        key.append(
            "props@"
            + ",".join(sorted(world.classes[m] for m in world.movables if m not in goal_objects))
        )
    return "|".join(key)


def _is_test_combination(key: str) -> bool:
    return zlib.crc32(key.encode()) % TEST_SHARE == 0


def _rng(task: str, split: str, seed: int, attempt: int) -> random.Random:
    return random.Random(f"{task}/{split}/{seed}/{attempt}")


class Task:
    name: str = ""
    title: str = ""
    env_id: str = ""
    plan_range: tuple[int, int] = (1, 40)
    # how furnished and cluttered the generated homes are (Table 1: difficulty rises)
    home_size: dict = {"distractors": 7, "furnishing": 1.0}  # noqa: RUF012
    rooms_in_play: tuple[str, ...] = ROOMS  # the rooms of a generated home the agent uses
    start_weights: dict = {}  # noqa: RUF012  (relative chance of each start room; default 1)

    def __init__(self):
        self._cache: dict[tuple, tuple[SceneGraph | None, TaskInstance]] = {}

    def sample(
        self, seed: int, split: str = "train", scene: SceneGraph | None = None
    ) -> TaskInstance:
        """The instance of this seed and split (cached: instances never change)."""
        key = (seed, split, id(scene))
        cached = self._cache.get(key)
        if cached is not None and cached[0] is scene:
            return cached[1]
        instance = self._sample(seed, split, scene)
        if len(self._cache) >= INSTANCE_CACHE_SIZE:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = (scene, instance)
        return instance

    def _sample(self, seed: int, split: str, scene: SceneGraph | None) -> TaskInstance:
        if split not in SPLITS:
            raise TaskError(f"unknown split {split!r}: use one of {', '.join(SPLITS)}")
        if not isinstance(seed, int) or seed < 0:
            raise TaskError(f"instance seed must be a non-negative integer, got {seed!r}")
        for attempt in range(MAX_ATTEMPTS):
            rng = _rng(self.name, split, seed, attempt)
            built = (
                self._sample_scene(rng, scene)
                if scene is not None
                else self._sample_home(
                    rng, home_seed=(seed * MAX_ATTEMPTS + attempt) * 2 + (split == "test")
                )
            )
            if built is None:
                continue
            instance, combination = built
            # on a loaded scene the splits differ by the seeds of their instances only
            if scene is None and _is_test_combination(combination) != (split == "test"):
                continue
            try:
                length = instance.optimal_length
            except PlanBudgetExceeded:
                continue
            if length is None:
                continue
            low, high = self.plan_range if scene is None else (1, 60)
            if low <= length <= high:
                instance.split, instance.seed = split, seed
                return instance
        where = scene.source if scene is not None else "generated homes"
        raise TaskError(f"{self.title}: could not set up an instance on {where} (seed {seed})")

    # -- generated homes -------------------------------------------------------------------
    def _sample_home(self, rng: random.Random, home_seed: int):
        raise NotImplementedError

    # -- loaded scenes ---------------------------------------------------------------------
    def _sample_scene(self, rng: random.Random, scene: SceneGraph):
        raise NotImplementedError

    def _put_on_table(self, rng, home_seed: int, classes: list[str], sources):
        """A home with ``classes`` placed where ``sources(class)`` allows, all to be put on
        the kitchentable."""
        home = build_home(home_seed, exclude=tuple(classes), **self.home_size)
        table = home.furniture["kitchentable"][0]
        objects, keys = [], []
        for class_name in classes:
            placed = _place(rng, home, class_name, sources(class_name), self.rooms_in_play)
            if placed is None:
                return None
            objects.append(placed[0])
            keys.append(placed[1])
        goal = [Predicate("ON", obj, table) for obj in objects]
        instance = self._finish_home(rng, home, goal, _put_goal(classes, "kitchentable"))
        return instance, _combination(keys, instance, single=len(keys) == 1)

    def _finish_home(
        self, rng, home: HomeBuilder, goal, goal_text, extra=frozenset()
    ) -> TaskInstance:
        rooms = [room for room in ROOMS if room in self.rooms_in_play]
        weights = [self.start_weights.get(room, 1) for room in rooms]
        start = home.room_ids[rng.choices(rooms, weights=weights)[0]]
        home.add_character(start)
        world = World(home.build(), rooms=[home.room_ids[room] for room in rooms])
        return TaskInstance(
            self.name,
            "",
            0,
            world,
            world.initial_state(start),
            tuple(goal),
            goal_text,
            frozenset(extra),
        )


def _place(
    rng: random.Random,
    home: HomeBuilder,
    class_name: str,
    allowed: tuple[str, ...] | None,
    rooms: tuple[str, ...] = ROOMS,
):
    in_play = {home.room_ids[room] for room in rooms}
    places = [
        (relation, holder, weight)
        for relation, holder, weight in home.places_for(class_name)
        if (allowed is None or home.nodes[holder].class_name in allowed)
        and home.room_of[holder] in in_play
    ]
    if not places:
        return None
    relation, holder, _ = rng.choices(places, weights=[w for *_, w in places])[0]
    return home.add_prop(class_name, relation, holder), f"{class_name}@{relation}:" + (
        home.nodes[holder].class_name
    )


def _put_goal(names: list[str], destination: str) -> str:
    return f"put {join_words([f'the {n}' for n in names])} on the {destination}."


class SetupTable(Task):
    name, title, env_id = "setup-table", "Setup Table", "vias/SetupTable-v0"
    plan_range = (3, 6)
    home_size = {"distractors": 2, "furnishing": 0.3}  # noqa: RUF012
    rooms_in_play = ("kitchen",)
    sources = ("kitchencounter", "kitchencabinet", "dishwasher")

    def _sample_home(self, rng, home_seed):
        classes = rng.sample(TABLEWARE, k=rng.choices((1, 2), weights=(3, 2))[0])
        return self._put_on_table(rng, home_seed, classes, lambda name: self.sources)

    def _sample_scene(self, rng, scene):
        return _scene_put_task(self, rng, scene, TABLEWARE, (1, 2), "kitchentable")


class PrepareFood(Task):
    name, title, env_id = "prepare-food", "Prepare Food", "vias/PrepareFood-v0"
    plan_range = (5, 8)
    home_size = {"distractors": 4, "furnishing": 0.6}  # noqa: RUF012
    rooms_in_play = ("kitchen", "livingroom", "bedroom")

    def _sample_home(self, rng, home_seed):
        # two things to gather: two foods, or a food and a utensil
        food = rng.choice(FOOD)
        second = rng.choice([c for c in (*FOOD, *UTENSILS) if c != food])
        classes = [food, second]
        return self._put_on_table(
            rng,
            home_seed,
            classes,
            lambda name: tuple(f for _, f, _ in PLACEMENTS[name] if f != "kitchentable"),
        )

    def _sample_scene(self, rng, scene):
        return _scene_put_task(self, rng, scene, FOOD + UTENSILS, (2, 3), "kitchentable")


class TurnOnTV(Task):
    name, title, env_id = "turn-on-tv", "Turn on TV", "vias/TurnOnTV-v0"
    plan_range = (7, 12)
    start_weights = {"livingroom": 0}  # noqa: RUF012

    def _sample_home(self, rng, home_seed):
        home = build_home(home_seed, exclude=("remotecontrol",), **self.home_size)
        tv = home.furniture["tv"][0]
        sofa = home.furniture["sofa"][0]
        # the remote is as often left in the bedroom as in the livingroom
        remote_room = rng.choice((("livingroom",), ("bedroom",)))
        remote, key = _place(rng, home, "remotecontrol", None, remote_room)
        unplugged = rng.random() < 0.6
        if unplugged:
            home.set_states(tv, add={"PLUGGED_OUT"}, remove={"PLUGGED_IN"})
        for appliance in ("floorlamp", "radio", "tablelamp", "computer"):
            for node_id in home.furniture.get(appliance, ()):
                if rng.random() < 0.3:
                    home.set_states(node_id, add={"ON"}, remove={"OFF"})
        goal, text = _tv_goal(rng, tv, sofa, remote)
        instance = self._finish_home(rng, home, goal, text, extra={remote})
        return instance, _combination(
            [key, "unplugged" if unplugged else "plugged", f"{len(goal)} goals"],
            instance,
            single=True,  # one thing to fetch: the remote
        )

    def _sample_scene(self, rng, scene):
        tvs = scene.by_class("tv")
        if not tvs:
            raise TaskError(f"{scene.source}: Turn on TV needs a tv and the scene has none")
        probe = World(scene, [n.id for n in scene.nodes.values() if not n.is_room])
        state = probe.initial_state()
        sofas = {
            probe.room_of(state, s.id): s.id
            for s in scene.by_class("sofa")
            if s.id in probe.room_of_furniture
        }
        with_sofa = [tv for tv in tvs if probe.room_of_furniture.get(tv.id) in sofas]
        tv = rng.choice(with_sofa or tvs).id
        sofa = sofas.get(probe.room_of_furniture.get(tv), NO_OBJECT)
        remotes = [n.id for n in scene.by_class("remotecontrol") if n.id in probe.movable_index]
        remote = rng.choice(remotes) if remotes else NO_OBJECT
        if sofa == NO_OBJECT:
            goal, text = [Predicate("SWITCHED_ON", tv)], "turn on the tv."
        else:
            goal, text = _tv_goal(rng, tv, sofa, remote)
        extra = {remote} if remote != NO_OBJECT else set()
        return _scene_instance(self, rng, scene, probe, goal, text, extra), "scene"


def _tv_goal(rng, tv, sofa, remote):
    if remote != NO_OBJECT and rng.random() < 0.7:
        return (
            [Predicate("SWITCHED_ON", tv), Predicate("SITTING", sofa), Predicate("HOLDS", remote)],
            "turn on the tv and sit on the sofa with the remotecontrol.",
        )
    return [Predicate("SWITCHED_ON", tv), Predicate("SITTING", sofa)], (
        "turn on the tv and sit on the sofa."
    )


def _scene_put_task(task, rng, scene, classes, count_range, destination_class):
    destinations = scene.by_class(destination_class)
    if not destinations:
        raise TaskError(
            f"{scene.source}: {task.title} needs a {destination_class} and the scene has none"
        )
    probe = World(scene, [n.id for n in scene.nodes.values() if not n.is_room])
    destination = destinations[0].id
    state = probe.initial_state()
    candidates = [
        node_id
        for node_id in probe.movables
        if probe.classes[node_id] in classes
        and probe.location(state, node_id) != ("ON", destination)
    ]
    if not candidates:
        raise TaskError(f"{scene.source}: no object for {task.title} ({', '.join(classes)})")
    count = min(rng.randint(*count_range), len(candidates))
    objects = rng.sample(candidates, k=count)
    goal = [Predicate("ON", obj, destination) for obj in objects]
    instance = _scene_instance(task, rng, scene, probe, goal, "", set())
    names = instance.world.names
    instance.goal_text = _put_goal([names[o] for o in objects], names[destination])
    key = "|".join(
        sorted(
            f"{probe.classes[o]}@{probe.classes.get(probe.location(state, o)[1], 'room')}"
            for o in objects
        )
    )
    return instance, key


def _scene_instance(task, rng, scene, probe: World, goal, text, extra) -> TaskInstance:
    """Interactive set: task objects, their holders, targets, plus distractors per room."""
    state = probe.initial_state()
    chosen = set(extra)
    for predicate in goal:
        chosen.add(predicate.obj)
        if predicate.target != NO_OBJECT:
            chosen.add(predicate.target)
    for node_id in list(chosen):
        if node_id in probe.movable_index:
            holder = probe.location(state, node_id)[1]
            if holder in probe.room_of_furniture:
                chosen.add(holder)
    interesting = ("CAN_OPEN", "HAS_SWITCH", "SURFACES", "CONTAINERS")
    for room in probe.rooms:
        pool = [
            f
            for f in probe.furniture_in_room[room]
            if f not in chosen
            and any(p in probe.properties[f] for p in interesting)
            and not is_scenery(scene.nodes[f])
        ]
        chosen.update(rng.sample(pool, k=min(SCENE_DISTRACTORS_PER_ROOM, len(pool))))
    world = World(scene, chosen)
    if any(p.obj not in world.properties for p in goal):
        raise SceneFormatError(f"{scene.source}: a goal object is not interactive")
    return TaskInstance(
        task.name, "", 0, world, world.initial_state(), tuple(goal), text, frozenset(extra)
    )


TASKS: dict[str, Task] = {task.name: task for task in (SetupTable(), PrepareFood(), TurnOnTV())}


def get_task(name: str) -> Task:
    key = name.lower().replace("_", "-").replace(" ", "-")
    aliases = {"setuptable": "setup-table", "preparefood": "prepare-food", "turnontv": "turn-on-tv"}
    key = aliases.get(key.replace("-", ""), key)
    if key not in TASKS:
        raise TaskError(f"unknown task {name!r}: use one of {', '.join(TASKS)}")
    return TASKS[key]
