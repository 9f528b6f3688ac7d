"""The Gymnasium environment: registration, the env checker, seeding, text and id-triple
actions, no-op invalid actions, success, truncation, info."""

from __future__ import annotations

import random
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from home_testlib import SPLITS, TASK_NAMES, scene_path
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import vias  # noqa: F401  (registers the environments)
from vias.home import ENV_IDS, SceneFormatError, TaskError
from vias.home.actions import TEMPLATE_INDEX, TEMPLATES
from vias.home.env import HouseholdEnv, default_step_limit
from vias.home.planner import plan, plan_length

INFO_KEYS = {"admissible", "admissible_ids", "success", "program", "instance", "invalid_action",
             "feedback", "goal", "steps", "max_steps"}


def _env(task="setup-table", **kwargs) -> HouseholdEnv:
    return HouseholdEnv(task, **kwargs)


def _away_from_goal(env):
    """An admissible action that brings the goal no closer (so never reaches it)."""
    instance, world = env.instance, env.instance.world
    now = plan_length(instance, env.state)
    return next(world.action_text(a) for a in env.admissible
                if plan_length(instance, world.apply(env.state, a)) >= now)


# -- registration and the checker -----------------------------------------------------------
@pytest.mark.parametrize("task", TASK_NAMES)
def test_gymnasium_make_after_import_vias(task):
    env = gym.make(ENV_IDS[task])
    assert isinstance(env.unwrapped, HouseholdEnv)
    assert env.unwrapped.task.name == task
    observation, info = env.reset(seed=0)
    assert observation.startswith("Goal: ") and info["instance"]["task"] == task
    env.close()
    assert gym.make(ENV_IDS[task], split="test").unwrapped.split == "test"


@pytest.mark.parametrize("task", TASK_NAMES)
def test_the_gymnasium_env_checker_passes(task):
    env = gym.make(ENV_IDS[task]).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # render_fps and the like
        check_env(env)


def test_bad_arguments():
    with pytest.raises(TaskError, match="setup-table"):
        HouseholdEnv("fold-laundry")
    with pytest.raises(ValueError, match="unknown split"):
        HouseholdEnv("setup-table", split="dev")
    with pytest.raises(ValueError, match="max_steps"):
        HouseholdEnv("setup-table", max_steps=0)
    with pytest.raises(ValueError, match="render_mode"):
        HouseholdEnv("setup-table", render_mode="rgb_array")
    with pytest.raises(SceneFormatError, match="not found"):
        HouseholdEnv("setup-table", scene="/nonexistent/scene.json")
    with pytest.raises(RuntimeError, match="reset"):
        HouseholdEnv("setup-table").step("walk to the kitchen")


# -- seeding --------------------------------------------------------------------------------
def _trajectory(env, seed, choices):
    observation, info = env.reset(seed=seed)
    out = [(observation, info["instance"]["seed"])]
    for choice in choices:
        observation, reward, terminated, truncated, info = env.step(
            info["admissible"][choice % len(info["admissible"])]
        )
        out.append((observation, reward, terminated, truncated, info["program"]))
        if terminated or truncated:
            break
    return out


@pytest.mark.parametrize("task", TASK_NAMES)
def test_the_same_seed_gives_the_same_episode(task):
    choices = list(range(3, 60, 7))
    first = _trajectory(_env(task), 42, choices)
    second = _trajectory(_env(task), 42, choices)
    assert first == second
    # and on the same env object, after other episodes
    env = _env(task)
    _trajectory(env, 7, choices)
    assert _trajectory(env, 42, choices) == first
    starts = {_trajectory(_env(task), seed, [])[0] for seed in range(6)}
    assert len(starts) >= 4


def test_instance_seed_option_picks_the_instance():
    env = _env("turn-on-tv")
    observation, info = env.reset(options={"instance_seed": 17})
    assert info["instance"]["seed"] == 17 and env.instance.seed == 17
    assert observation == env.reset(seed=999, options={"instance_seed": 17})[0]


# -- actions as text and as id triples ------------------------------------------------------
def test_text_and_id_triple_are_the_same_action():
    by_text, by_ids = _env("prepare-food"), _env("prepare-food")
    by_text.reset(seed=5)
    by_ids.reset(seed=5)
    rng = random.Random(0)
    for _ in range(25):
        k = rng.randrange(len(by_text.admissible_texts))
        text, ids = by_text.admissible_texts[k], by_ids.admissible_ids[k]
        a = by_text.step(text)
        b = by_ids.step(ids if rng.random() < 0.5 else tuple(int(x) for x in ids))
        assert a[0] == b[0] and a[1:4] == b[1:4]
        assert a[4]["program"] == b[4]["program"] is not None
        assert not a[4]["invalid_action"] and not b[4]["invalid_action"]
        assert a[0].endswith(f"Previous action: {text}.")
        if a[2] or a[3]:
            break


def test_action_text_is_matched_without_case_or_extra_spaces():
    env = _env()
    env.reset(seed=1)
    text = env.admissible_texts[0]
    _, _, _, _, info = env.step("  " + text.upper().replace(" ", "   ") + " ")
    assert not info["invalid_action"] and info["program"]


def test_id_triples_spell_the_action_over_the_object_vocabulary():
    env = _env("turn-on-tv")
    vocabulary = env.object_vocabulary
    assert vocabulary.names[0] == ""
    for seed in range(5):
        _, info = env.reset(seed=seed)
        ids = info["admissible_ids"]
        assert ids.dtype == np.int64 and ids.shape == (len(info["admissible"]), 3)
        for text, (template, arg0, arg1) in zip(info["admissible"], ids, strict=True):
            pattern = TEMPLATES[template].text.replace("OBJ", "the (.+)")
            match = re.fullmatch(pattern, text)
            assert match, (text, TEMPLATES[template].text)
            names = [vocabulary.names[arg0], vocabulary.names[arg1]]
            arity = TEMPLATES[template].arity
            assert list(match.groups()) == names[:arity]
            assert all(arg == 0 for arg in (arg0, arg1)[arity:])
            assert 0 <= template < len(TEMPLATE_INDEX)


def test_the_object_vocabulary_is_fixed():
    one, two = _env("setup-table"), _env("turn-on-tv")
    assert one.object_vocabulary.names == two.object_vocabulary.names
    size = len(one.object_vocabulary)
    for seed in range(5):
        one.reset(seed=seed)
        assert len(one.object_vocabulary) == size
        assert one.admissible_ids[:, 1:].max() < size


def test_every_word_is_in_the_environment_vocabulary():
    rng = random.Random(2)
    for task in TASK_NAMES:
        env = _env(task)
        words = set(env.vocabulary_words())
        for seed in range(10):
            observation, info = env.reset(seed=seed)
            for _ in range(12):
                for text in (observation, *info["admissible"]):
                    assert set(re.findall(r"[a-z0-9_]+", text.lower())) <= words, text
                observation, _, terminated, truncated, info = env.step(
                    rng.choice(info["admissible"])
                )
                if terminated or truncated:
                    break


# -- invalid actions ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "action",
    ["grab the tv", "dance", "", "put the plate on the moon", (1, 10_000, 0), (2, 0, 0),
     [0, 0], (None, 1, 2), 3.5],
)
def test_an_inadmissible_or_unknown_action_is_a_no_op(action):
    env = _env()
    observation, _ = env.reset(seed=3)
    state, steps = env.state, env.steps
    admissible = list(env.admissible_texts)
    new_observation, reward, terminated, truncated, info = env.step(action)
    assert info["invalid_action"] is True
    assert reward == 0.0 and not terminated and not truncated
    assert env.state == state and new_observation == observation
    assert info["admissible"] == admissible
    assert info["program"] is None
    assert "not possible" in info["feedback"]
    assert env.steps == info["steps"] == steps + 1  # the step counts


def test_an_action_admissible_elsewhere_is_a_no_op_here():
    env = _env()
    env.reset(seed=3)
    world = env.instance.world
    admissible = set(env.admissible_texts)
    some_grab = next(f"grab the {name}" for node_id, name in world.names.items()
                     if node_id in world.movable_index and f"grab the {name}" not in admissible)
    _, _, _, _, info = env.step(some_grab)
    assert info["invalid_action"] and some_grab in info["feedback"]


def test_a_valid_step_after_an_invalid_one_reports_no_feedback():
    env = _env()
    env.reset(seed=3)
    env.step("dance")
    _, _, _, _, info = env.step(env.admissible_texts[0])
    assert info["invalid_action"] is False and info["feedback"] == ""


# -- success and truncation -----------------------------------------------------------------
@pytest.mark.parametrize("task", TASK_NAMES)
def test_success_gives_reward_one_and_terminates(task):
    env = _env(task)
    env.reset(seed=8)
    steps = plan(env.instance)
    for action in steps[:-1]:
        env.step(env.instance.world.action_text(action))
    _, reward, terminated, truncated, info = env.step(env.instance.world.action_text(steps[-1]))
    assert reward == 1.0 and terminated is True and truncated is False
    assert info["success"] is True and info["program"] == env.instance.world.action_script(
        steps[-1]
    )
    assert env.instance.satisfied(env.state)


@pytest.mark.parametrize("split", SPLITS)
@pytest.mark.parametrize("task", TASK_NAMES)
def test_default_step_limit(task, split):
    env = _env(task, split=split)
    limits = set()
    for seed in range(12):
        _, info = env.reset(seed=seed)
        optimal = env.instance.optimal_length
        assert env.max_steps == info["max_steps"] == max(20, 4 * optimal)
        assert info["instance"]["optimal_length"] == optimal
        limits.add(env.max_steps)
    assert default_step_limit(3) == 20 and default_step_limit(9) == 36
    if task == "prepare-food":
        assert max(limits) > 20  # long instances get four times their optimal length


@pytest.mark.parametrize("task", TASK_NAMES)
def test_truncation_at_the_step_limit(task):
    env = _env(task)
    for seed in range(3):
        env.reset(seed=seed)
        limit = env.max_steps
        for k in range(1, limit + 1):
            action = _away_from_goal(env) if k % 3 else "an action the env does not know"
            _, reward, terminated, truncated, info = env.step(action)
            assert reward == 0.0 and terminated is False and info["success"] is False
            assert truncated is (k == limit), (k, limit)


def test_max_steps_override():
    env = _env("setup-table", max_steps=4)
    env.reset(seed=0)
    results = [env.step("dance")[3] for _ in range(4)]
    assert results == [False, False, False, True]
    assert env.max_steps == 4


def test_success_at_the_last_allowed_step_is_not_truncated():
    env = _env("setup-table")
    env.reset(seed=2)
    optimal = env.instance.optimal_length
    env = _env("setup-table", max_steps=optimal)
    env.reset(seed=2)
    for action in plan(env.instance):
        result = env.step(env.instance.world.action_text(action))
    assert result[2] is True and result[3] is False


# -- info -----------------------------------------------------------------------------------
def test_info_keys_and_contents():
    env = _env("turn-on-tv", split="test")
    observation, info = env.reset(seed=4)
    assert set(info) >= INFO_KEYS
    assert info["admissible"] == env.admissible_texts
    assert info["program"] is None and info["invalid_action"] is False
    assert info["success"] is False and info["steps"] == 0
    assert info["goal"] == env.instance.goal_text and f"Goal: {info['goal']} " in observation
    assert info["instance"] == {**env.instance.describe(),
                                "optimal_length": env.instance.optimal_length}
    assert set(info["instance"]) >= {"task", "split", "seed", "goal", "scene", "start_room",
                                     "optimal_length"}
    assert info["instance"]["split"] == "test"
    _, _, _, _, step_info = env.step(info["admissible"][0])
    assert set(step_info) >= INFO_KEYS
    assert step_info["program"].startswith("[walk] <")
    assert step_info["steps"] == 1
    # returned data is the caller's: changing it changes nothing in the env
    step_info["admissible"].clear()
    step_info["admissible_ids"][:] = -1
    step_info["instance"]["seed"] = -1
    assert env.admissible_texts and env.admissible_ids.min() >= 0
    assert env.step("dance")[4]["instance"]["seed"] == env.instance.seed


def test_render():
    env = _env(render_mode="ansi")
    assert env.render() == ""
    observation, info = env.reset(seed=0)
    text = env.render()
    lines = text.splitlines()
    assert lines[0] == observation and lines[1] == "Admissible actions:"
    assert lines[2:] == [f"  {k}. {a}" for k, a in enumerate(info["admissible"], start=1)]


def test_snapshot_and_restore_continue_the_episode():
    env = _env("prepare-food")
    env.reset(seed=6)
    for text in env.admissible_texts[:1] * 3:
        env.step(text)
    snapshot = env.snapshot()
    expected = [env.step(env.admissible_texts[-1])[0] for _ in range(4)]
    other = _env("prepare-food")
    _, info = other.restore(snapshot)
    assert info["steps"] == snapshot["steps"]
    assert [other.step(other.admissible_texts[-1])[0] for _ in range(4)] == expected


def test_an_env_on_a_virtualhome_scene():
    env = _env("turn-on-tv", scene=scene_path(1))
    observation, info = env.reset(seed=0)
    assert info["instance"]["scene"].endswith("TestScene1_graph.json")
    assert observation.startswith("Goal: turn on the tv")
    assert len(env.object_vocabulary) > len(_env().object_vocabulary)  # the scene's classes


# -- text and id triples, one to one, along random episodes --------------------------------
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    task=st.sampled_from(TASK_NAMES),
    seed=st.integers(0, 2**31 - 2),
    choices=st.lists(st.integers(0, 10_000), min_size=1, max_size=25),
)
def test_admissible_texts_and_id_triples_map_one_to_one(task, seed, choices):
    by_text, by_ids = _env(task), _env(task)
    by_text.reset(seed=seed)
    by_ids.reset(seed=seed)
    for choice in choices:
        texts = by_text.admissible_texts
        triples = [tuple(int(x) for x in row) for row in by_text.admissible_ids]
        assert len(set(texts)) == len(texts) == len(set(triples)) == len(triples)
        assert triples == [tuple(int(x) for x in row) for row in by_ids.admissible_ids]
        k = choice % len(texts)
        a, b = by_text.step(texts[k]), by_ids.step(triples[k])
        assert a[0] == b[0] and a[1:4] == b[1:4] and a[4]["program"] == b[4]["program"]
        assert by_text.state == by_ids.state
        if a[2] or a[3]:
            break
