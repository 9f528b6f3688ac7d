"""The two protocols of a task: ``paper`` (one fixed home, train and test from the same
distribution, calibrated tasks) and ``heldout`` (fresh homes, disjoint splits)."""

from __future__ import annotations

from collections import Counter

import pytest
from home_testlib import TASK_NAMES, load_scene

from vias.home import TaskError, get_task
from vias.home.env import HouseholdEnv
from vias.home.planner import plan
from vias.home.tasks import HELDOUT, PAPER, PROTOCOLS

SEEDS = range(40)


def _home_without_goal_objects(instance):
    """The furniture and props of an instance's home, leaving out what the task placed."""
    world = instance.world
    placed = set(get_task(instance.task).placed_classes)
    nodes = world.graph.nodes.values()
    return Counter(
        (node.class_name, node.category) for node in nodes
        if node.class_name not in placed and node.class_name != "character"
    )


@pytest.mark.parametrize("task", TASK_NAMES)
def test_paper_instances_share_one_home_in_both_splits(task):
    homes = {
        frozenset(_home_without_goal_objects(get_task(task).sample(seed, split, protocol=PAPER))
                  .items())
        for seed in SEEDS for split in ("train", "test")
    }
    assert len(homes) == 1
    sources = {get_task(task).sample(seed, "test", protocol=PAPER).world.graph.source
               for seed in SEEDS}
    assert len(sources) == 1


@pytest.mark.parametrize("task", TASK_NAMES)
def test_heldout_instances_come_from_many_homes(task):
    sources = {get_task(task).sample(seed, "train", protocol=HELDOUT).world.graph.source
               for seed in SEEDS}
    assert len(sources) == len(SEEDS)


def test_the_home_seed_picks_the_home():
    task = get_task("prepare-food")
    first = task.sample(0, "train", protocol=PAPER, home_seed=0)
    other = task.sample(0, "train", protocol=PAPER, home_seed=1)
    assert first.world.graph.source != other.world.graph.source
    again = task.sample(0, "train", protocol=PAPER, home_seed=0)
    assert again is first


@pytest.mark.parametrize("task", TASK_NAMES)
def test_paper_test_instances_come_from_the_training_distribution(task):
    """Under heldout every combination belongs to one split; under paper the test goals
    are goals training also meets."""
    def goals(split, protocol):
        return {get_task(task).sample(seed, split, protocol=protocol).goal_text for seed in SEEDS}

    train, test = goals("train", PAPER), goals("test", PAPER)
    assert len(test & train) >= len(test) // 2
    # the splits still differ by their seeds: instance k of train is not instance k of test
    same = sum(
        get_task(task).sample(seed, "train", protocol=PAPER).initial
        == get_task(task).sample(seed, "test", protocol=PAPER).initial
        and get_task(task).sample(seed, "train", protocol=PAPER).goal_text
        == get_task(task).sample(seed, "test", protocol=PAPER).goal_text
        for seed in SEEDS
    )
    assert same < len(SEEDS)


@pytest.mark.parametrize("task", TASK_NAMES)
def test_paper_instances_are_solvable_within_their_plan_range_and_step_limit(task):
    variant = get_task(task).variant(PAPER)
    for seed in SEEDS:
        instance = get_task(task).sample(seed, "train", protocol=PAPER)
        assert instance.protocol == PAPER
        steps = plan(instance)
        assert steps is not None and len(steps) == instance.optimal_length
        low, high = variant.plan_range
        assert low <= instance.optimal_length <= high
        assert instance.step_limit == variant.step_limit
        assert {instance.world.names[r] for r in instance.world.rooms} == set(variant.rooms_in_play)


def test_paper_tasks_are_smaller_than_heldout_ones_where_calibrated():
    """Calibration makes the paper's goals no larger and its step limits no shorter."""
    for task in TASK_NAMES:
        paper, heldout = get_task(task).variant(PAPER), get_task(task).variant(HELDOUT)
        assert min(paper.goal_sizes) <= min(heldout.goal_sizes)
        assert paper.step_limit is not None and paper.step_limit >= 20
        assert set(paper.rooms_in_play) <= set(heldout.rooms_in_play)


def test_heldout_instances_are_the_ones_of_before_protocols_existed():
    """The held-out protocol draws exactly what it drew before (published numbers stay
    reproducible): pinned instances of each task."""
    pinned = {
        "setup-table": ("put the cutleryknife on the kitchentable.", 4, "<generated home 2402>"),
        "prepare-food": ("put the bananas and the juice on the kitchentable.", 8,
                         "<generated home 2404>"),
        "turn-on-tv": ("turn on the tv and sit on the sofa with the remotecontrol.", 9,
                       "<generated home 2406>"),
    }
    for task, (goal, length, source) in pinned.items():
        instance = get_task(task).sample(3, "train")
        assert (instance.goal_text, instance.optimal_length, instance.world.graph.source) == (
            goal, length, source)
        assert instance.step_limit == max(20, 4 * length)


def test_unknown_protocol_names_the_valid_ones():
    with pytest.raises(TaskError, match=r"unknown protocol 'fixed'.*paper, heldout"):
        get_task("setup-table").sample(0, protocol="fixed")
    with pytest.raises(TaskError, match="unknown protocol"):
        HouseholdEnv("setup-table", protocol="fixed")
    with pytest.raises(TaskError, match="home seed"):
        get_task("setup-table").sample(0, protocol=PAPER, home_seed=-1)
    assert set(PROTOCOLS) == {PAPER, HELDOUT}


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_the_env_plays_the_protocol_it_is_given(protocol):
    env = HouseholdEnv("turn-on-tv", "test", protocol=protocol)
    _, info = env.reset(options={"instance_seed": 5})
    assert info["instance"]["protocol"] == protocol
    assert env.max_steps == env.instance.step_limit
    expected = get_task("turn-on-tv").sample(5, "test", protocol=protocol)
    assert env.instance is expected


def test_a_loaded_scene_is_the_fixed_home_of_both_protocols():
    scene = load_scene(1)
    for protocol in PROTOCOLS:
        instance = get_task("setup-table").sample(2, "train", scene, protocol=protocol)
        assert instance.world.graph.source == scene.source
        assert plan(instance) is not None
