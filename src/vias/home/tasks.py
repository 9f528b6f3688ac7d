"""The paper's three tasks (Section 5.1, Table 1): Setup Table, Prepare Food, Turn on TV.

A task samples *instances*: goal predicates, the goal in words, an initial scene and the
agent's start room, all from one seed, under one of two protocols (``Variant`` holds each
task's calibration per protocol).

``paper`` (what the paper and TWOSOME evaluate): every instance is set in one fixed home
(generated from ``home_seed``, or a loaded VirtualHome scene), and training and evaluation
instances are drawn from the same distribution of goal objects, their places and the start
room; the two splits differ by the seeds of their instances only. The tasks are calibrated
so that exploration alone finds the sparse reward (TDQN learns Setup Table, Prepare Food
later, Turn on TV barely): smaller goals and homes, longer step limits (`vias tasks`).

``heldout`` (what carries over): splits are disjoint twice over: train and test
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
from dataclasses import dataclass, field, replace

from vias.home.actions import NO_OBJECT
from vias.home.generate import HomeBuilder, build_home
from vias.home.graph import SceneFormatError, SceneGraph
from vias.home.instance import Predicate, TaskError, TaskInstance
from vias.home.knowledge import FOOD, PLACEMENTS, ROOMS, TABLEWARE, UTENSILS
from vias.home.planner import PlanBudgetExceeded, plan_length
from vias.home.text import join_words
from vias.home.world import World, is_scenery

SPLITS = ("train", "test")
HELDOUT, PAPER = "heldout", "paper"
PROTOCOLS = (PAPER, HELDOUT)
PAPER_HOME_SEED_OFFSET = 10**6  # the paper's fixed homes are none of the held-out ones
TEST_SHARE = 5  # one combination in five belongs to the test split
SCENE_DISTRACTORS_PER_ROOM = 4
MAX_ATTEMPTS = 400
INSTANCE_CACHE_SIZE = 512
MIN_STEP_LIMIT = 20
STEP_LIMIT_FACTOR = 4


def default_step_limit(optimal_length: int) -> int:
    return max(MIN_STEP_LIMIT, STEP_LIMIT_FACTOR * optimal_length)


def check_protocol(protocol: str) -> str:
    if protocol not in PROTOCOLS:
        raise TaskError(f"unknown protocol {protocol!r}: use one of {', '.join(PROTOCOLS)}")
    return protocol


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


def _rng(task: str, split: str, seed: int, attempt: int, protocol: str) -> random.Random:
    stream = split if protocol == HELDOUT else f"{protocol}/{split}"
    return random.Random(f"{task}/{stream}/{seed}/{attempt}")


@dataclass(frozen=True)
class Variant:
    """How one task draws its instances under one protocol (the calibration of the task)."""

    plan_range: tuple[int, int]  # optimal plan lengths an instance may have
    home_size: dict  # build_home's distractors and furnishing
    rooms_in_play: tuple[str, ...]  # the rooms of a generated home the agent uses
    goal_sizes: tuple[int, ...] = (1,)  # how many objects a goal may have ...
    goal_size_weights: tuple[float, ...] = (1.0,)  # ... and how often each
    start_weights: dict = field(default_factory=dict)  # relative chance of a start room (1)
    chances: dict = field(default_factory=dict)  # a task's own variations, by name
    step_limit: int | None = None  # None: max(20, 4 x optimal length)
    fixed_home: bool = False  # one home for every instance (the paper's protocol)


class Task:
    name: str = ""
    title: str = ""
    env_id: str = ""
    # per protocol; Table 1: difficulty rises from task to task
    variants: dict[str, Variant] = {}  # noqa: RUF012
    placed_classes: tuple[str, ...] = ()  # what a task places itself (never a distractor)

    def __init__(self):
        self._cache: dict[tuple, tuple[SceneGraph | None, TaskInstance]] = {}

    def variant(self, protocol: str = HELDOUT) -> Variant:
        check_protocol(protocol)
        return self.variants[protocol]

    @property
    def plan_range(self) -> tuple[int, int]:
        return self.variant(HELDOUT).plan_range

    @property
    def rooms_in_play(self) -> tuple[str, ...]:
        return self.variant(HELDOUT).rooms_in_play

    def sample(
        self,
        seed: int,
        split: str = "train",
        scene: SceneGraph | None = None,
        protocol: str = HELDOUT,
        home_seed: int = 0,
    ) -> TaskInstance:
        """The instance of this seed and split (cached: instances never change).

        ``protocol`` ``heldout``: a fresh home per instance, train and test disjoint in homes
        and combinations; ``paper``: every instance in the one generated home of
        ``home_seed`` (or on ``scene``), train and test drawn from the same distribution.
        """
        key = (seed, split, id(scene), protocol, home_seed)
        cached = self._cache.get(key)
        if cached is not None and cached[0] is scene:
            return cached[1]
        instance = self._sample(seed, split, scene, protocol, home_seed)
        if len(self._cache) >= INSTANCE_CACHE_SIZE:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = (scene, instance)
        return instance

    def _sample(self, seed: int, split: str, scene: SceneGraph | None, protocol: str,
                home_seed: int) -> TaskInstance:
        if split not in SPLITS:
            raise TaskError(f"unknown split {split!r}: use one of {', '.join(SPLITS)}")
        if not isinstance(seed, int) or seed < 0:
            raise TaskError(f"instance seed must be a non-negative integer, got {seed!r}")
        if not isinstance(home_seed, int) or home_seed < 0:
            raise TaskError(f"home seed must be a non-negative integer, got {home_seed!r}")
        variant = self.variant(protocol)
        for attempt in range(MAX_ATTEMPTS):
            rng = _rng(self.name, split, seed, attempt, protocol)
            if scene is not None:
                built = self._sample_scene(rng, scene)
            elif variant.fixed_home:
                built = self._sample_home(rng, PAPER_HOME_SEED_OFFSET + home_seed, variant)
            else:
                built = self._sample_home(
                    rng, (seed * MAX_ATTEMPTS + attempt) * 2 + (split == "test"), variant
                )
            if built is None:
                continue
            instance, combination = built
            # held out by combination on generated homes only; on a loaded scene and under
            # the paper's protocol the splits differ by the seeds of their instances only
            if (
                scene is None
                and protocol == HELDOUT
                and _is_test_combination(combination) != (split == "test")
            ):
                continue
            try:
                length = instance.optimal_length = plan_length(instance, instance.initial)
            except PlanBudgetExceeded:
                continue
            if length is None:
                continue
            low, high = variant.plan_range if scene is None else (1, 60)
            if low <= length <= high:
                instance.split, instance.seed, instance.protocol = split, seed, protocol
                instance.step_limit = variant.step_limit or default_step_limit(length)
                return instance
        where = scene.source if scene is not None else "generated homes"
        raise TaskError(f"{self.title}: could not set up an instance on {where} (seed {seed})")

    # -- generated homes -------------------------------------------------------------------
    def _sample_home(self, rng: random.Random, home_seed: int, variant: Variant):
        raise NotImplementedError

    def _build_home(self, home_seed: int, variant: Variant, classes: tuple[str, ...]):
        """The rooms, furniture and distractors of a home. Under a fixed home (the paper's
        protocol) nothing the task may place is ever a distractor, so the home is the same
        whatever the goal; a fresh home only leaves out this goal's ``classes``."""
        return build_home(
            home_seed,
            exclude=self.placed_classes if variant.fixed_home else classes,
            **variant.home_size,
        )

    # -- loaded scenes ---------------------------------------------------------------------
    def _sample_scene(self, rng: random.Random, scene: SceneGraph):
        raise NotImplementedError

    def _put_on_table(self, rng, home_seed: int, variant: Variant, classes: list[str],
                      sources):
        """A home with ``classes`` placed where ``sources(class)`` allows, all to be put on
        the kitchentable."""
        home = self._build_home(home_seed, variant, tuple(classes))
        table = home.furniture["kitchentable"][0]
        objects, keys = [], []
        for class_name in classes:
            placed = _place(rng, home, class_name, sources(class_name), variant.rooms_in_play)
            if placed is None:
                return None
            objects.append(placed[0])
            keys.append(placed[1])
        goal = [Predicate("ON", obj, table) for obj in objects]
        instance = self._finish_home(rng, home, variant, goal, _put_goal(classes, "kitchentable"))
        return instance, _combination(keys, instance, single=len(keys) == 1)

    def _finish_home(
        self, rng, home: HomeBuilder, variant: Variant, goal, goal_text, extra=frozenset()
    ) -> TaskInstance:
        rooms = [room for room in ROOMS if room in variant.rooms_in_play]
        weights = [variant.start_weights.get(room, 1) for room in rooms]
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


def _goal_size(rng: random.Random, variant: Variant) -> int:
    return rng.choices(variant.goal_sizes, weights=variant.goal_size_weights)[0]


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


_SETUP_HELDOUT = Variant(
    plan_range=(3, 6),
    home_size={"distractors": 2, "furnishing": 0.3},
    rooms_in_play=("kitchen",),
    goal_sizes=(1, 2),
    goal_size_weights=(3, 2),
)


class SetupTable(Task):
    name, title, env_id = "setup-table", "Setup Table", "vias/SetupTable-v0"
    placed_classes = TABLEWARE
    sources = ("kitchencounter", "kitchencabinet", "dishwasher")
    variants = {  # noqa: RUF012
        HELDOUT: _SETUP_HELDOUT,
        PAPER: replace(_SETUP_HELDOUT, step_limit=30, fixed_home=True),
    }

    def _sample_home(self, rng, home_seed, variant):
        classes = rng.sample(TABLEWARE, k=_goal_size(rng, variant))
        return self._put_on_table(rng, home_seed, variant, classes, lambda name: self.sources)

    def _sample_scene(self, rng, scene):
        return _scene_put_task(self, rng, scene, TABLEWARE, (1, 2), "kitchentable")


class PrepareFood(Task):
    name, title, env_id = "prepare-food", "Prepare Food", "vias/PrepareFood-v0"
    placed_classes = (*FOOD, *UTENSILS)
    variants = {  # noqa: RUF012
        # two things to gather over three rooms: two foods, or a food and a utensil
        HELDOUT: Variant(
            plan_range=(5, 8),
            home_size={"distractors": 4, "furnishing": 0.6},
            rooms_in_play=("kitchen", "livingroom", "bedroom"),
            goal_sizes=(2,),
        ),
        # one food, sometimes with a second thing, over the kitchen and the livingroom
        PAPER: Variant(
            plan_range=(3, 8),
            home_size={"distractors": 2, "furnishing": 0.3},
            rooms_in_play=("kitchen", "livingroom"),
            goal_sizes=(1, 2),
            goal_size_weights=(3, 1),
            step_limit=40,
            fixed_home=True,
        ),
    }

    def _sample_home(self, rng, home_seed, variant):
        food = rng.choice(FOOD)
        classes = [food]
        if _goal_size(rng, variant) > 1:
            classes.append(rng.choice([c for c in (*FOOD, *UTENSILS) if c != food]))
        return self._put_on_table(
            rng,
            home_seed,
            variant,
            classes,
            lambda name: tuple(f for _, f, _ in PLACEMENTS[name] if f != "kitchentable"),
        )

    def _sample_scene(self, rng, scene):
        return _scene_put_task(self, rng, scene, FOOD + UTENSILS, (2, 3), "kitchentable")


_TV_HELDOUT = Variant(
    plan_range=(7, 12),
    home_size={"distractors": 7, "furnishing": 1.0},
    rooms_in_play=ROOMS,
    start_weights={"livingroom": 0},
    chances={"unplugged": 0.6, "appliance_on": 0.3, "remote_in_goal": 0.7},
)


class TurnOnTV(Task):
    name, title, env_id = "turn-on-tv", "Turn on TV", "vias/TurnOnTV-v0"
    placed_classes = ("remotecontrol",)
    variants = {  # noqa: RUF012
        HELDOUT: _TV_HELDOUT,
        PAPER: replace(
            _TV_HELDOUT,
            plan_range=(3, 12),
            chances={"unplugged": 0.3, "appliance_on": 0.3, "remote_in_goal": 0.3},
            step_limit=40,
            fixed_home=True,
        ),
    }

    def _sample_home(self, rng, home_seed, variant):
        home = self._build_home(home_seed, variant, self.placed_classes)
        chances = variant.chances
        tv = home.furniture["tv"][0]
        sofa = home.furniture["sofa"][0]
        # the remote is as often left in the bedroom as in the livingroom
        remote_room = rng.choice((("livingroom",), ("bedroom",)))
        remote, key = _place(rng, home, "remotecontrol", None, remote_room)
        unplugged = rng.random() < chances["unplugged"]
        if unplugged:
            home.set_states(tv, add={"PLUGGED_OUT"}, remove={"PLUGGED_IN"})
        for appliance in ("floorlamp", "radio", "tablelamp", "computer"):
            for node_id in home.furniture.get(appliance, ()):
                if rng.random() < chances["appliance_on"]:
                    home.set_states(node_id, add={"ON"}, remove={"OFF"})
        goal, text = _tv_goal(rng, tv, sofa, remote, chances["remote_in_goal"])
        instance = self._finish_home(rng, home, variant, goal, text, extra={remote})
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


def _tv_goal(rng, tv, sofa, remote, remote_in_goal: float = 0.7):
    if remote != NO_OBJECT and rng.random() < remote_in_goal:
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
