"""The three tasks: solvable instances within the paper's plan lengths, the difficulty
order, disjoint train and test splits, determinism, and errors."""

from __future__ import annotations

import json
import os
import random
import re
import statistics
import subprocess
import sys

import pytest
from home_testlib import (
    SCENE_NUMBERS,
    SPLITS,
    TASK_NAMES,
    load_scene,
    tiny_scene,
    tiny_scene_dict,
)

from vias.home import TASKS, TaskError, get_task
from vias.home.graph import SceneGraph
from vias.home.knowledge import FOOD, TABLEWARE, UTENSILS
from vias.home.planner import plan
from vias.home.text import describe, observation_text
from vias.home.world import HELD

# the optimal plan lengths of the paper's tasks (Setup Table 3-6, Prepare Food 5-10, Turn on
# TV 5-12); a task may sample within a narrower range of its own (``Task.plan_range``)
PLAN_RANGES = {"setup-table": (3, 6), "prepare-food": (5, 10), "turn-on-tv": (5, 12)}
SEEDS = range(100)  # measured: 100 seeds x 3 tasks x 2 splits take about 4 s


def _execute(instance, actions):
    world, state = instance.world, instance.initial
    for action in actions:
        assert action in world.admissible(state)
        assert not instance.satisfied(state)
        state = world.apply(state, action)
    return state


def _start_observation(instance):
    return observation_text(instance.goal_text, describe(instance.world, instance.initial), None)


# -- solvable, within the plan lengths of the paper -----------------------------------------
@pytest.mark.parametrize("split", SPLITS)
@pytest.mark.parametrize("task", TASK_NAMES)
def test_instances_are_solvable_within_the_task_plan_range(task, split):
    low, high = PLAN_RANGES[task]
    own_low, own_high = get_task(task).plan_range
    assert low <= own_low <= own_high <= high
    for seed in SEEDS:
        instance = get_task(task).sample(seed, split)
        assert (instance.task, instance.split, instance.seed) == (task, split, seed)
        world = instance.world
        assert {world.names[room] for room in world.rooms} == set(get_task(task).rooms_in_play)
        assert instance.initial.room in world.rooms
        assert not instance.satisfied(instance.initial)
        steps = plan(instance)
        assert steps is not None and len(steps) == instance.optimal_length
        assert own_low <= instance.optimal_length <= own_high, (seed, instance.optimal_length)
        assert instance.satisfied(_execute(instance, steps))


def _difficulty(task):
    """Mean optimal plan length, and mean admissible actions over the states of random
    admissible episodes (20 steps from the start, as an exploring agent meets them)."""
    lengths, admissible = [], []
    for seed in SEEDS:
        instance = get_task(task).sample(seed, "train")
        world, state = instance.world, instance.initial
        lengths.append(instance.optimal_length)
        rng = random.Random(seed)
        for _ in range(20):
            actions = world.admissible(state)
            admissible.append(len(actions))
            state = world.apply(state, rng.choice(actions))
    return statistics.mean(lengths), statistics.mean(admissible)


def test_mean_plan_length_increases_in_task_order():
    """Measured: 4.7 / 7.6 / 7.9 steps (Setup Table / Prepare Food / Turn on TV)."""
    lengths = [_difficulty(task)[0] for task in TASK_NAMES]
    assert lengths[0] < lengths[1] < lengths[2], lengths


def test_mean_admissible_count_increases_in_task_order():
    """Measured: 6.8 / 8.7 / 10.7 admissible actions per state."""
    counts = [_difficulty(task)[1] for task in TASK_NAMES]
    assert counts[0] < counts[1] < counts[2], counts


def test_setup_table_is_easier_than_prepare_food():
    setup, prepare = _difficulty("setup-table"), _difficulty("prepare-food")
    assert setup[0] + 2 < prepare[0]


# -- what each task asks ------------------------------------------------------------------------
def test_setup_table_puts_tableware_from_the_kitchen_on_the_kitchentable():
    for seed in range(30):
        instance = get_task("setup-table").sample(seed)
        world = instance.world
        assert 1 <= len(instance.goal) <= 2
        for predicate in instance.goal:
            assert predicate.kind == "ON"
            assert world.classes[predicate.target] == "kitchentable"
            assert world.classes[predicate.obj] in TABLEWARE
            _, holder = world.location(instance.initial, predicate.obj)
            assert world.classes[holder] in ("kitchencounter", "kitchencabinet", "dishwasher")
            assert world.names[predicate.obj] in instance.goal_text
        assert instance.goal_text.startswith("put the ")
        assert instance.goal_text.endswith(" on the kitchentable.")


def test_prepare_food_puts_food_and_utensils_on_the_kitchentable():
    for seed in range(30):
        instance = get_task("prepare-food").sample(seed)
        world = instance.world
        assert 2 <= len(instance.goal) <= 3
        classes = [world.classes[p.obj] for p in instance.goal]
        assert any(c in FOOD for c in classes)
        assert all(c in FOOD or c in UTENSILS for c in classes)
        for predicate in instance.goal:
            assert predicate.kind == "ON" and world.classes[predicate.target] == "kitchentable"
            assert world.location(instance.initial, predicate.obj)[1] != predicate.target


def test_turn_on_tv_switches_the_tv_and_sits_on_the_sofa():
    kinds = set()
    for seed in range(30):
        instance = get_task("turn-on-tv").sample(seed)
        world = instance.world
        goal = {p.kind: p for p in instance.goal}
        assert world.classes[goal["SWITCHED_ON"].obj] == "tv"
        assert world.classes[goal["SITTING"].obj] == "sofa"
        if "HOLDS" in goal:
            assert world.classes[goal["HOLDS"].obj] == "remotecontrol"
            assert "remotecontrol" in instance.goal_text
        assert world.names[instance.initial.room] != "livingroom"
        kinds.add(len(instance.goal))
        assert instance.goal_text.startswith("turn on the tv and sit on the sofa")
    assert kinds <= {2, 3}


# -- splits ---------------------------------------------------------------------------------
def _home_seed(instance):
    match = re.fullmatch(r"<generated home (\d+)>", instance.world.graph.source)
    assert match, instance.world.graph.source
    return int(match.group(1))


def _combination(instance):
    """What tasks.py documents as the combination an instance stands for: the goal objects
    and where each starts, the task's variations (tv plugged, remote asked for), the start
    room, and which other props the home holds."""
    world, start = instance.world, instance.initial
    parts = []
    for predicate in instance.goal:
        if predicate.kind in ("ON", "INSIDE"):
            relation, holder = world.location(start, predicate.obj)
            parts.append(f"{world.classes[predicate.obj]}@{relation}:{world.classes[holder]}")
    if instance.task == "turn-on-tv":
        tv = next(p.obj for p in instance.goal if p.kind == "SWITCHED_ON")
        (remote,) = world.remotes
        relation, holder = world.location(start, remote)
        parts += [f"remotecontrol@{relation}:{world.classes[holder]}",
                  str(tv in start.unplugged), str(len(instance.goal))]
    goal_objects = {p.obj for p in instance.goal}
    props = sorted(world.classes[m] for m in world.movables if m not in goal_objects)
    return "|".join(sorted(parts)), world.names[start.room], ",".join(props)


@pytest.mark.parametrize("task", TASK_NAMES)
def test_train_and_test_splits_are_disjoint(task):
    seeds, combinations = {}, {}
    for split in SPLITS:
        instances = [get_task(task).sample(seed, split) for seed in SEEDS]
        seeds[split] = {_home_seed(instance) for instance in instances}
        combinations[split] = {_combination(instance) for instance in instances}
    assert len(seeds["train"]) == len(seeds["test"]) == len(SEEDS)  # a home per instance
    assert seeds["train"].isdisjoint(seeds["test"])
    assert combinations["train"].isdisjoint(combinations["test"])
    # both splits are varied: neither is a handful of combinations
    assert len(combinations["test"]) >= 10 and len(combinations["train"]) >= 15


def test_the_same_seed_gives_different_instances_in_the_two_splits():
    for task in TASK_NAMES:
        train = get_task(task).sample(7, "train")
        test = get_task(task).sample(7, "test")
        assert _start_observation(train) != _start_observation(test)


# -- determinism ----------------------------------------------------------------------------
def _fingerprint(task, split, seed, fresh=False):
    sampler = type(get_task(task))() if fresh else get_task(task)  # fresh: no cached instance
    instance = sampler.sample(seed, split)
    return {
        "goal": instance.goal_text,
        "observation": _start_observation(instance),
        "scene": instance.world.graph.to_dict(),
        "plan": [instance.world.action_script(a) for a in plan(instance)],
    }


def test_the_same_seed_gives_the_same_instance():
    for task in TASK_NAMES:
        for split in SPLITS:
            for seed in (0, 5, 123):
                assert _fingerprint(task, split, seed) == _fingerprint(task, split, seed, True)
        assert get_task(task).sample(4) is get_task(task).sample(4)  # cached
    different = {_fingerprint("setup-table", "train", seed)["observation"] for seed in range(8)}
    assert len(different) > 4


_CHILD = """
import json, sys
from vias.home import get_task
from vias.home.planner import plan
from vias.home.text import describe, observation_text
out = []
for task in ("setup-table", "prepare-food", "turn-on-tv"):
    for seed in range(4):
        i = get_task(task).sample(seed, "test")
        out.append([i.goal_text, observation_text(i.goal_text, describe(i.world, i.initial), None),
                    [i.world.action_script(a) for a in plan(i)]])
json.dump(out, sys.stdout)
"""


def test_instances_do_not_depend_on_the_process_or_its_hash_seed():
    expected = []
    for task in TASK_NAMES:
        for seed in range(4):
            fingerprint = _fingerprint(task, "test", seed)
            expected.append([fingerprint["goal"], fingerprint["observation"], fingerprint["plan"]])
    for hash_seed in ("1", "2024"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        result = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True,
                                env=env, check=True, timeout=120)
        assert json.loads(result.stdout) == expected


# -- errors ---------------------------------------------------------------------------------
def test_unknown_task_names_the_valid_ones():
    with pytest.raises(TaskError) as caught:
        get_task("make-coffee")
    message = str(caught.value)
    assert "make-coffee" in message
    for name in TASK_NAMES:
        assert name in message


@pytest.mark.parametrize(
    ("alias", "name"),
    [("setup-table", "setup-table"), ("SetupTable", "setup-table"), ("setup_table", "setup-table"),
     ("Prepare Food", "prepare-food"), ("turn-on-tv", "turn-on-tv"), ("TurnOnTV", "turn-on-tv")],
)
def test_task_names_and_aliases(alias, name):
    assert get_task(alias) is TASKS[name]


def test_bad_split_and_bad_seed():
    task = get_task("setup-table")
    with pytest.raises(TaskError, match="unknown split 'validation'") as caught:
        task.sample(0, "validation")
    assert "train" in str(caught.value) and "test" in str(caught.value)
    with pytest.raises(TaskError, match="non-negative integer"):
        task.sample(-1)
    with pytest.raises(TaskError, match="non-negative integer"):
        task.sample("3")


def test_a_scene_without_what_the_task_needs():
    data = tiny_scene_dict()
    data["nodes"] = [n for n in data["nodes"] if n["class_name"] != "tv"]
    data["edges"] = [e for e in data["edges"] if 410 not in (e["from_id"], e["to_id"])]
    with pytest.raises(TaskError, match="needs a tv"):
        get_task("turn-on-tv").sample(0, "train", SceneGraph.from_dict(data, source="no-tv"))
    data = tiny_scene_dict()
    for node in data["nodes"]:
        if node["class_name"] == "kitchentable":
            node["class_name"] = "desk"
    with pytest.raises(TaskError, match="needs a kitchentable"):
        get_task("setup-table").sample(0, "train", SceneGraph.from_dict(data))


# -- instances on loaded scenes -------------------------------------------------------------
def test_tasks_on_the_tiny_scene():
    scene = tiny_scene()
    for task in TASK_NAMES:
        instance = get_task(task).sample(0, "train", scene)
        assert instance.world.graph is scene
        assert instance.optimal_length is not None
        assert instance.satisfied(_execute(instance, plan(instance)))


@pytest.mark.parametrize("number", SCENE_NUMBERS)
@pytest.mark.parametrize("task", TASK_NAMES)
def test_instances_on_a_virtualhome_scene_use_its_own_objects(number, task):
    scene = load_scene(number)
    instance = get_task(task).sample(1, "test", scene)
    world = instance.world
    assert world.graph is scene
    for predicate in instance.goal:
        node = scene.nodes[predicate.obj]
        assert world.classes[predicate.obj] == node.class_name
        assert world.names[predicate.obj].split(" ")[0] == node.class_name
        assert world.names[predicate.obj] in instance.goal_text
        if predicate.obj in world.movable_index:
            assert world.location(instance.initial, predicate.obj)[0] != HELD
    # only a part of the apartment is interactive: the task's objects and a few others
    assert len(world.furniture) < 40 < len(scene.nodes)
    described = instance.describe()
    assert described["scene"] == scene.source and described["task"] == task
    assert described["split"] == "test" and described["seed"] == 1
