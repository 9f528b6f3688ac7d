"""check_env: every registered environment keeps the contract; a broken one is named."""

from pathlib import Path

import numpy as np
import pytest

from vias.games import ContractError, check_env, make_env, register, registered_tasks
from vias.games import registry as registry_module
from vias.home.tasks import PAPER

EXAMPLE = Path(__file__).parents[2] / "examples" / "my_text_env" / "src"
TEXTWORLD = "tw-coin:3:train=1:test=1"  # a small instance of each TextWorld prefix
SMALL_TASKS = {"tw-": TEXTWORLD}


def small_task(name: str, entry) -> str | None:
    """A cheap task of a registration: its own name, or a small instance of a prefix."""
    if not entry.is_prefix:
        return name
    return SMALL_TASKS.get(name, "textworld:" if name == "textworld:" else None)


@pytest.mark.parametrize("name", sorted(registered_tasks()))
@pytest.mark.parametrize("max_steps", [None, 3])
def test_every_registered_environment_keeps_the_contract(name, max_steps):
    task = small_task(name, registered_tasks()[name])
    if task is None:
        pytest.skip(f"no small instance of the prefix {name!r} is known here")
    if task.startswith(("tw-", "textworld:")):
        pytest.importorskip("textworld", reason="TextWorld is not installed")
    if task == "textworld:":  # a game a user brings: one the coin collector generated
        task = f"textworld:{make_env(TEXTWORLD).games[0]}"
    env = make_env(task, "train", max_steps=max_steps, protocol=PAPER)
    check_env(env, steps=25, close=True)


@pytest.fixture(scope="module")
def key_door():
    """The example package's environment, a conforming one to break piece by piece."""
    import sys

    sys.path.insert(0, str(EXAMPLE))
    try:
        from my_text_env.env import KeyDoorEnv
    finally:
        sys.path.remove(str(EXAMPLE))
    return KeyDoorEnv


def test_the_example_environment_conforms(key_door):
    check_env(key_door("train"), steps=60)
    check_env(key_door("test", max_steps=2), steps=20)


def _step_with(change):
    """A step method whose 5-tuple goes through ``change(self, result)``."""

    def step(self, action):
        return change(self, type(self).__mro__[1].step(self, action))

    return step


def _double_reward(self, result):
    observation, reward, terminated, truncated, info = result
    return observation, 2.0 * reward, terminated, truncated, info


def _truncate_at_two(self, result):
    observation, reward, terminated, _, info = result
    return observation, reward, terminated, not terminated and info["steps"] >= 2, info


def _never_truncate(self, result):
    observation, reward, terminated, _, info = result
    return observation, reward, terminated, False, info


def _never_invalid(self, result):
    observation, reward, terminated, truncated, info = result
    return observation, reward, terminated, truncated, {**info, "invalid_action": False}


def _bytes_observation(self, result):
    return (result[0].encode(), *result[1:])


def _no_previous_action(self, result):
    observation, *rest = result
    return (observation.split(" Previous action")[0], *rest)


def _without_program(self, result):
    *rest, info = result
    return (*rest, {k: v for k, v in info.items() if k != "program"})


def _refresh_with_cup_for_rooms(self):
    """The ids of "go to ROOM" name the cup: they no longer render to the text."""
    type(self).__mro__[1]._refresh(self)
    self.admissible_ids = self.admissible_ids.copy()
    self.admissible_ids[self.admissible_ids[:, 0] == 0, 1] = self.object_vocabulary.id_of("cup")


def _vocabulary_without_hall(self):
    return [w for w in type(self).__mro__[1].vocabulary_words(self) if w != "hall"]


class _WrongLengthOracle:
    def action_values(self, gamma):
        return np.zeros(99)

    def best_action_index(self):
        return None


BREAKS = {
    "reward outside [0, 1]": ({"step": _step_with(_double_reward)}, "reward 2.0 outside [0, 1]"),
    "early truncation": ({"step": _step_with(_truncate_at_two)}, "truncated before max_steps"),
    "no truncation": ({"step": _step_with(_never_truncate)}, "not truncated at max_steps"),
    "invalid not marked": ({"step": _step_with(_never_invalid)}, "not marked info['invalid"),
    "bytes observation": ({"step": _step_with(_bytes_observation)}, "is a bytes, not a str"),
    "markers": ({"step": _step_with(_no_previous_action)}, "lacks the marker words"),
    "info key": ({"step": _step_with(_without_program)}, "lacks 'program'"),
    "ids": ({"_refresh": _refresh_with_cup_for_rooms}, "is not renderable by the grammar"),
    "vocabulary": ({"vocabulary_words": _vocabulary_without_hall},
                   "words outside vocabulary_words(): hall"),
    "arity": ({"template_arity": (1, 1, 1, 1, 1)}, "does not have 1 OBJ slots"),
    "snapshot": ({"snapshot": lambda self: {"again": lambda: None}}, "not picklable"),
    "oracle": ({"oracle_context": lambda self: _WrongLengthOracle()}, "action_values() has shape"),
    "domain": ({"domain": "kitchen"}, "domain 'kitchen' is not one of"),
}


@pytest.mark.parametrize("broken", sorted(BREAKS))
def test_a_broken_promise_is_named(key_door, broken):
    attributes, says = BREAKS[broken]
    env = type(f"Broken{key_door.__name__}", (key_door,), attributes)("train")
    with pytest.raises(ContractError) as raised:
        check_env(env, steps=30)
    assert says in str(raised.value), str(raised.value)
    assert str(raised.value).startswith("BrokenKeyDoorEnv: ")


def test_make_env_checks_a_plugin_on_its_first_build_only(key_door, monkeypatch):
    monkeypatch.setattr(registry_module, "_REGISTRY", registry_module._Registry())
    monkeypatch.setattr(registry_module, "_CHECKED", set())
    broken = type("Broken", (key_door,), {"step": _step_with(_double_reward)})
    register("broken-door", lambda task, split, max_steps=None: broken(split, max_steps),
             package="mine")
    with pytest.raises(ContractError, match="outside"):
        make_env("broken-door")
    register("fine-door", lambda task, split, max_steps=None: key_door(split, max_steps),
             package="mine")
    checks = []
    monkeypatch.setattr("vias.games.checker.check_env",
                        lambda env, **kwargs: checks.append(env))
    make_env("fine-door")
    make_env("fine-door", "test")
    make_env("setup-table")  # a built-in: not checked
    assert len(checks) == 1
