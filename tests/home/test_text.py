"""Observation text: its three parts, what the description says and leaves out, and its
length on the built-in tasks."""

from __future__ import annotations

import random
import statistics

import pytest
from home_testlib import (
    CABINET,
    COUNTER,
    FRIDGE,
    LIVINGROOM,
    MUG,
    PLATE,
    SCENE_NUMBERS,
    SOFA,
    SPLITS,
    TASK_NAMES,
    TV,
    load_scene,
    mentions,
    mentions_scenery,
    run,
    tiny_world,
)

from vias.home import get_task
from vias.home.actions import GRAB, OPEN, PLUG_IN, PUT_ON, SIT, SWITCH_ON, WALK, Action
from vias.home.env import CHARSET, MAX_OBSERVATION_CHARS
from vias.home.text import article, describe, join_words, observation_text
from vias.home.world import World

KITCHEN_START = (
    "You are in the kitchen. You see a kitchentable, a kitchencounter with a plate 1, a mug "
    "and a cutleryfork on it, a kitchencabinet (closed) and a fridge (closed). You hold "
    "nothing."
)


# -- the description, on the tiny scene -----------------------------------------------------
def test_description_of_the_start():
    world, state = tiny_world()
    assert describe(world, state) == KITCHEN_START
    assert not mentions(describe(world, state), "plate 2")  # inside the closed cabinet
    assert not mentions(describe(world, state), "apple")  # inside the closed fridge


def test_description_after_opening_grabbing_and_sitting():
    world, state = tiny_world(tv_unplugged=True)
    state = run(world, state, Action(WALK, CABINET), Action(OPEN, CABINET))
    assert describe(world, state) == (
        "You are in the kitchen. You see a kitchentable, a kitchencounter with a plate 1, a mug "
        "and a cutleryfork on it, a kitchencabinet (open) with a plate 2 in it and a fridge "
        "(closed). You are close to the kitchencabinet. You hold nothing."
    )
    state = run(world, state, Action(WALK, COUNTER), Action(GRAB, PLATE), Action(GRAB, MUG))
    assert describe(world, state) == (
        "You are in the kitchen. You see a kitchentable, a kitchencounter with a cutleryfork on "
        "it, a kitchencabinet (open) with a plate 2 in it and a fridge (closed). You are close "
        "to the kitchencounter. You hold the plate 1 and the mug."
    )
    state = run(world, state, Action(WALK, LIVINGROOM))
    assert describe(world, state) == (
        "You are in the livingroom. You see a tv (off, unplugged), a sofa, a coffeetable with a "
        "remotecontrol on it, a floorlamp (off) and a book. You hold the plate 1 and the mug."
    )
    state = run(world, state, Action(WALK, SOFA), Action(PUT_ON, MUG, SOFA), Action(WALK, TV),
                Action(PLUG_IN, TV), Action(SWITCH_ON, TV), Action(WALK, SOFA), Action(SIT, SOFA))
    assert describe(world, state) == (
        "You are in the livingroom. You see a tv (on), a sofa with a mug on it, a coffeetable "
        "with a remotecontrol on it, a floorlamp (off) and a book. You sit on the sofa. You "
        "hold the plate 1."
    )


def test_an_open_fridge_shows_its_contents():
    world, state = tiny_world()
    state = run(world, state, Action(WALK, FRIDGE), Action(OPEN, FRIDGE))
    assert "a fridge (open) with an apple in it" in describe(world, state)


def test_articles_and_lists():
    assert article("plate") == "a plate"
    assert article("apple") == "an apple"
    assert article("plate 2") == "a plate 2"
    assert article("milk") == "some milk"
    assert article("bananas 1") == "some bananas 1"
    assert join_words([]) == ""
    assert join_words(["a tv"]) == "a tv"
    assert join_words(["a tv", "a sofa"]) == "a tv and a sofa"
    assert join_words(["a", "b", "c"]) == "a, b and c"


def test_observation_text_has_goal_observation_and_previous_action():
    text = observation_text("put the plate on the kitchentable.", KITCHEN_START, None)
    assert text == (
        f"Goal: put the plate on the kitchentable. Obs: {KITCHEN_START} Previous action: none."
    )
    text = observation_text("g.", "You are in the kitchen.", "grab the plate 1")
    assert text.endswith("Previous action: grab the plate 1.")


# -- the built-in tasks ---------------------------------------------------------------------
def _observations(task: str, split: str, seeds, steps: int):
    """Observation texts of the start and of random admissible episodes."""
    for seed in seeds:
        instance = get_task(task).sample(seed, split)
        world, state = instance.world, instance.initial
        rng = random.Random(seed)
        previous = None
        for step in range(steps + 1):
            text = observation_text(instance.goal_text, describe(world, state), previous)
            yield instance, world, state, text, step, previous
            action = rng.choice(world.admissible(state))
            state, previous = world.apply(state, action), world.action_text(action)


@pytest.mark.parametrize("task", TASK_NAMES)
def test_observations_of_the_built_in_tasks(task):
    for instance, world, state, text, _, previous in _observations(task, "train", range(40), 15):
        assert text.startswith(f"Goal: {instance.goal_text} Obs: You are in the ")
        assert f"Obs: You are in the {world.names[state.room]}. You see " in text
        assert text.endswith(f". Previous action: {previous or 'none'}.")
        assert text.count("Previous action: ") == 1 and text.count("Goal: ") == 1
        assert not mentions_scenery(text), text
        assert len(text) <= MAX_OBSERVATION_CHARS
        assert set(text) <= set(CHARSET), set(text) - set(CHARSET)


@pytest.mark.parametrize("task", TASK_NAMES)
def test_observations_of_the_built_in_tasks_stay_short(task):
    """The paper's observations are under ~80 words. Measured on seeds 0-199 of both splits:
    a mean of 44-51 words at the start (at most 72) and 53-60 words along random episodes of
    20 steps (at most 90, with containers opened and things held: bounded looser here)."""
    start, along = [], []
    for split in SPLITS:
        for _, _, _, text, step, _ in _observations(task, split, range(120), 12):
            (start if step == 0 else along).append(len(text.split()))
    assert max(start) <= 90 and statistics.mean(start) <= 60, (max(start), statistics.mean(start))
    assert max(along) <= 100 and statistics.mean(along) <= 68, (max(along), statistics.mean(along))


def test_previous_action_is_the_text_of_the_action_taken():
    instance = get_task("setup-table").sample(3)
    world, state = instance.world, instance.initial
    action = world.admissible(state)[0]
    state = world.apply(state, action)
    text = observation_text(instance.goal_text, describe(world, state), world.action_text(action))
    assert text.endswith(f"Previous action: {world.action_text(action)}.")


# -- VirtualHome scenes: no walls, floors or ceilings ---------------------------------------
@pytest.mark.parametrize("number", SCENE_NUMBERS)
def test_descriptions_of_a_full_virtualhome_scene_leave_out_scenery(number):
    world = World(load_scene(number))
    state = world.initial_state()
    for room in world.rooms:
        state = world.apply(state, Action(WALK, room)) if room != state.room else state
        text = describe(world, state)
        assert text.startswith(f"You are in the {world.names[room]}. You see ")
        assert not mentions_scenery(text), text
        assert set(text) <= set(CHARSET)


@pytest.mark.parametrize("number", SCENE_NUMBERS)
@pytest.mark.parametrize("task", TASK_NAMES)
def test_task_observations_on_a_virtualhome_scene(number, task):
    instance = get_task(task).sample(0, "train", load_scene(number))
    world, state = instance.world, instance.initial
    rng = random.Random(number)
    for _ in range(15):
        text = observation_text(instance.goal_text, describe(world, state), None)
        assert not mentions_scenery(text), text
        assert len(text.split()) <= 90
        assert set(text) <= set(CHARSET)
        state = world.apply(state, rng.choice(world.admissible(state)))
