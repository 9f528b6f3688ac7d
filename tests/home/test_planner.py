"""The planner: optimal against a search over every admissible action, from the start and
from mid-episode states; its plans run to success in the environment; exact Q-values."""

from __future__ import annotations

import random

import pytest
from home_testlib import (
    CABINET,
    COUNTER,
    FORK,
    LIVINGROOM,
    MUG,
    PLATE,
    PLATE_IN_CABINET,
    SCENE_NUMBERS,
    SOFA,
    TABLE,
    TASK_NAMES,
    TV,
    run,
    scene_path,
    tiny_world,
)

from vias.home import get_task
from vias.home.actions import CLOSE, GRAB, OPEN, PUT_IN, PUT_ON, SIT, WALK, Action
from vias.home.env import HouseholdEnv
from vias.home.planner import PlanBudgetExceeded, lower_bound, plan, plan_length, q_star
from vias.home.tasks import Predicate, TaskInstance

GAMMA = 0.9


def _brute_force_length(instance, state=None):
    steps = plan(instance, state, prune=False)
    assert steps is not None, "the reference search ran out of expansions"
    return len(steps)


def _short_instances(task, count, longest):
    """The first instances of a task whose optimal plans are at most ``longest`` steps (the
    reference search grows fast with plan length)."""
    found = []
    for seed in range(200):
        instance = get_task(task).sample(seed)
        if instance.optimal_length <= longest:
            found.append(instance)
        if len(found) == count:
            return found
    raise AssertionError(f"fewer than {count} {task} instances of at most {longest} steps")


def _random_state(instance, rng, steps, eager=0.6, start=None):
    """A mid-episode state: random admissible actions, biased towards moving things."""
    world = instance.world
    state = instance.initial if start is None else start
    for _ in range(steps):
        admissible = world.admissible(state)
        moving = [a for a in admissible if a.template in (GRAB, PUT_ON, PUT_IN, OPEN, CLOSE, SIT)]
        state = world.apply(state, rng.choice(moving if moving and rng.random() < eager
                                              else admissible))
    return state


def _run_plan(instance, state, steps):
    world = instance.world
    for action in steps:
        assert not instance.satisfied(state)
        assert action in world.admissible(state)
        state = world.apply(state, action)
    assert instance.satisfied(state)
    return state


# -- optimality -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("task", "count", "longest"),
    [("setup-table", 15, 6), ("turn-on-tv", 4, 7), ("prepare-food", 1, 8)],
)
def test_plans_are_as_short_as_a_search_over_every_admissible_action(task, count, longest):
    for instance in _short_instances(task, count, longest):
        steps = plan(instance)
        assert len(steps) == instance.optimal_length == _brute_force_length(instance)
        _run_plan(instance, instance.initial, steps)


@pytest.mark.parametrize(("task", "instances", "states", "longest"), [
    ("setup-table", 15, 4, 7),
    ("turn-on-tv", 8, 3, 7),
    pytest.param("setup-table", 60, 8, 8, marks=pytest.mark.slow),
    pytest.param("turn-on-tv", 20, 4, 8, marks=pytest.mark.slow),
    pytest.param("prepare-food", 10, 3, 8, marks=pytest.mark.slow),
])
def test_plans_from_mid_episode_states_are_optimal(task, instances, states, longest):
    """Random mid-episode states (objects moved, held, hidden in other furniture) whose plans
    are at most ``longest`` steps: the reference search's cost grows fast with length."""
    rng = random.Random(f"{task}/{instances}")
    checked = 0
    shortest_task = get_task(task).plan_range[0]
    for instance in _short_instances(task, instances, max(longest, shortest_task)):
        optimal = plan(instance)
        for _ in range(states):
            for _ in range(50):
                # some way along an optimal plan, then astray
                start = instance.initial
                for action in optimal[: rng.randint(0, len(optimal) - 1)]:
                    start = instance.world.apply(start, action)
                state = _random_state(instance, rng, rng.randint(2, 10), start=start)
                steps = plan(instance, state)
                assert steps is not None, "every state of these tasks can still reach the goal"
                if len(steps) <= longest:
                    break
            assert len(steps) == _brute_force_length(instance, state)
            _run_plan(instance, state, steps)
            checked += 1
    assert checked == instances * states


def test_holding_two_objects_the_goal_does_not_need():
    """Both hands full of distractors: the plan puts one down first (a planner that only
    looks at the goal's objects finds no plan at all here)."""
    world, state = tiny_world()
    goal = (Predicate("ON", PLATE_IN_CABINET, TABLE),)
    instance = TaskInstance("setup-table", "train", 0, world, state, goal, "put it.")
    state = run(world, state, Action(WALK, COUNTER), Action(GRAB, MUG), Action(GRAB, FORK),
                Action(WALK, LIVINGROOM), Action(WALK, SOFA))
    steps = plan(instance, state)
    assert steps is not None
    assert len(steps) == _brute_force_length(instance, state) == 7
    # put a distractor down on the sofa, walk to the kitchen and the cabinet, open, grab,
    # walk to the table and put the plate there
    assert steps[0] in (Action(PUT_ON, MUG, SOFA), Action(PUT_ON, FORK, SOFA))
    _run_plan(instance, state, steps)


def test_a_goal_object_moved_into_other_furniture():
    """Mid-episode the plate is inside the (closed) cabinet it was not in at the start."""
    world, start = tiny_world()
    goal = (Predicate("ON", PLATE, TABLE),)
    instance = TaskInstance("setup-table", "train", 0, world, start, goal, "put it.")
    assert CABINET not in instance.relevant
    state = run(world, start, Action(WALK, CABINET), Action(OPEN, CABINET),
                Action(WALK, COUNTER), Action(GRAB, PLATE), Action(WALK, CABINET),
                Action(PUT_IN, PLATE, CABINET), Action(CLOSE, CABINET), Action(WALK, LIVINGROOM))
    steps = plan(instance, state)
    assert steps is not None
    assert len(steps) == _brute_force_length(instance, state) == 6
    _run_plan(instance, state, steps)


def test_no_plan_for_an_impossible_goal_and_none_needed_for_a_reached_one():
    world, start = tiny_world()
    impossible = TaskInstance("x", "train", 0, world, start,
                              (Predicate("ON", PLATE, TV),), "put the plate on the tv.")
    assert plan(impossible) is None
    assert plan_length(impossible) is None
    assert q_star(impossible, start, world.admissible(start), GAMMA) == [0.0] * len(
        world.admissible(start)
    )
    reached = TaskInstance("x", "train", 0, world, start,
                           (Predicate("ON", PLATE, COUNTER),), "leave the plate.")
    assert plan(reached) == [] and plan_length(reached) == 0


def test_the_lower_bound_never_overestimates():
    rng = random.Random(5)
    for task in TASK_NAMES:
        for seed in range(10):
            instance = get_task(task).sample(seed)
            for _ in range(3):
                state = _random_state(instance, rng, rng.randint(0, 10))
                assert 0 <= lower_bound(instance, state) <= plan_length(instance, state)


# -- plans in the environment ---------------------------------------------------------------
@pytest.mark.parametrize("task", TASK_NAMES)
def test_executing_the_plan_in_the_environment_succeeds_exactly_at_the_last_step(task):
    env = HouseholdEnv(task)
    for seed in range(5):
        env.reset(options={"instance_seed": seed})
        steps = plan(env.instance)
        assert len(steps) == env.instance.optimal_length
        for k, action in enumerate(steps, start=1):
            text = env.instance.world.action_text(action)
            _, reward, terminated, truncated, info = env.step(text)
            assert not info["invalid_action"] and not truncated
            last = k == len(steps)
            assert terminated is last and info["success"] is last
            assert reward == (1.0 if last else 0.0)


def test_planning_from_the_middle_of_an_episode_in_the_environment():
    env = HouseholdEnv("prepare-food")
    rng = random.Random(11)
    for seed in range(4):
        env.reset(options={"instance_seed": seed})
        for _ in range(6):
            env.step(rng.choice(env.admissible_texts))
        steps = plan(env.instance, env.state)
        for k, action in enumerate(steps, start=1):
            _, reward, terminated, _, _ = env.step(env.instance.world.action_text(action))
            assert terminated is (k == len(steps))
        assert reward == 1.0


# -- exact Q-values -------------------------------------------------------------------------
@pytest.mark.parametrize("task", TASK_NAMES)
def test_q_star_values(task):
    rng = random.Random(task)
    worse_seen = False
    for seed in range(6):
        instance = get_task(task).sample(seed)
        world = instance.world
        for state in (instance.initial, _random_state(instance, rng, 5)):
            actions = world.admissible(state)
            values = q_star(instance, state, actions, GAMMA)
            assert len(values) == len(actions)
            best = plan(instance, state)
            first = actions.index(best[0])
            assert values[first] == max(values)
            assert values[first] == pytest.approx(GAMMA ** (len(best) - 1))
            for action, value in zip(actions, values, strict=True):
                remaining = plan_length(instance, world.apply(state, action))
                assert value == GAMMA**remaining
                assert remaining >= len(best) - 1  # no action beats the plan
            worse_seen = worse_seen or min(values) < max(values)
    assert worse_seen, "some action is worse than the best one"


def test_q_star_of_the_last_action_is_one():
    instance = get_task("setup-table").sample(2)
    world, state = instance.world, instance.initial
    steps = plan(instance)
    for action in steps[:-1]:
        state = world.apply(state, action)
    actions = world.admissible(state)
    values = q_star(instance, state, actions, GAMMA)
    assert values[actions.index(steps[-1])] == 1.0
    assert sorted(values)[-1] == 1.0


def test_the_planner_cache_gives_the_same_plans_as_fresh_searches():
    rng = random.Random(3)
    for task in TASK_NAMES:
        instance = get_task(task).sample(9)
        states = [_random_state(instance, rng, k) for k in (0, 3, 6, 9)]
        cached = [plan(instance, s) for s in states]
        instance.__dict__.pop("_planner_cache", None)
        assert [plan(instance, s) for s in states] == cached
        assert [plan(instance, s) for s in states] == cached


# -- the VirtualHome scenes -----------------------------------------------------------------
@pytest.mark.parametrize("number", SCENE_NUMBERS)
@pytest.mark.parametrize("task", TASK_NAMES)
def test_every_task_is_solvable_on_every_virtualhome_scene(number, task):
    env = HouseholdEnv(task, scene=scene_path(number))
    for seed in (0, 1):
        env.reset(options={"instance_seed": seed})
        steps = plan(env.instance)
        assert steps, "a plan of at least one step"
        programs = []
        for k, action in enumerate(steps, start=1):
            _, reward, terminated, _, info = env.step(env.instance.world.action_text(action))
            programs.append(info["program"])
            assert terminated is (k == len(steps))
        assert reward == 1.0
        # the program lines name the scene's real nodes
        for line, action in zip(programs, steps, strict=True):
            for node_id in (action.arg0, action.arg1):
                if node_id >= 0:
                    node = env.scene.nodes[node_id]
                    assert f"<{node.class_name}> ({node_id})" in line
        assert env.instance.world.names[env.instance.initial.room] in (
            "kitchen", "livingroom", "bedroom", "bathroom"
        )


def test_a_tiny_budget_raises_instead_of_answering_none():
    world, start = tiny_world()
    goal = (Predicate("ON", PLATE, TABLE),)
    instance = TaskInstance("x", "train", 0, world, start, goal, "put the plate on the table.")
    with pytest.raises(PlanBudgetExceeded, match="within 1 expanded states"):
        plan(instance, max_expansions=1)
    fresh = TaskInstance("x", "train", 0, world, start, goal, "put the plate on the table.")
    assert len(plan(fresh, max_expansions=100)) >= 2  # the same search with room succeeds
