"""The environment registry: task names and prefixes, factories, errors, entry points."""

import textwrap
import warnings

import gymnasium as gym
import pytest

from vias.games import (
    GameError,
    RegistryError,
    UnknownTaskError,
    check_task,
    is_game_task,
    make_env,
    plugin_failures,
    register,
    registered_tasks,
    registry,
    task_forms,
    task_title,
)
from vias.home.env import HouseholdEnv
from vias.home.tasks import TaskError


@pytest.fixture
def fresh_registry(monkeypatch):
    """A registry of its own (the built-ins and whatever entry points are installed)."""
    monkeypatch.setattr(registry, "_REGISTRY", registry._Registry())
    monkeypatch.setattr(registry, "_CHECKED", set())
    return registry


class Made:
    """What a factory was called with (make_env checks plug-ins, so no env is built)."""

    def __init__(self, task, split, **keywords):
        self.task, self.split, self.keywords = task, split, keywords


def full_factory(task, split, *, max_steps=None, protocol="heldout", home_seed=0, scene=None):
    return Made(task, split, max_steps=max_steps, protocol=protocol, home_seed=home_seed,
                scene=scene)


def bare_factory(task, split):
    return Made(task, split)


def skip_contract_check(monkeypatch):
    monkeypatch.setattr("vias.games.checker.check_env", lambda *args, **kwargs: None)


def test_the_built_in_tasks_register_like_any_other(fresh_registry):
    entries = registered_tasks()
    assert {"setup-table", "prepare-food", "turn-on-tv", "tw-", "textworld:"} <= set(entries)
    assert all(entries[name].package == "vias" for name in ("setup-table", "tw-"))
    assert entries["setup-table"].gym_id == "vias/SetupTable-v0"
    assert isinstance(make_env("setup-table", "train"), HouseholdEnv)
    assert "tw-coin:LEVEL" in task_forms() and "textworld:PATH.z8" in task_forms()


def test_an_exact_name_dispatches_to_its_factory_with_its_title_and_check(fresh_registry,
                                                                           monkeypatch):
    skip_contract_check(monkeypatch)
    checked = []
    register("my-game", full_factory, title="My game", check=checked.append, package="mine")
    made = make_env("My-Game ", "test", max_steps=7, protocol="paper", home_seed=3)
    assert (made.task, made.split) == ("My-Game ", "test")
    assert made.keywords == {"max_steps": 7, "protocol": "paper", "home_seed": 3, "scene": None}
    assert check_task("my-game") == "my-game" and checked == ["My-Game ", "my-game"]
    assert task_title("my-game") == "My game" and is_game_task("my-game")
    assert not is_game_task("setup-table")


def test_the_longest_prefix_wins_and_an_exact_name_beats_every_prefix(fresh_registry,
                                                                      monkeypatch):
    skip_contract_check(monkeypatch)
    register("zork-", lambda task, split: "short", package="a")
    register("zork-deluxe:", lambda task, split: "long", package="a")
    register("zork-deluxe:classic", lambda task, split: "exact", package="a")
    assert make_env("zork-1") == "short"
    assert make_env("zork-deluxe:3") == "long"
    assert make_env("zork-deluxe:classic") == "exact"


def test_a_factory_takes_only_the_keywords_it_declares(fresh_registry, monkeypatch):
    skip_contract_check(monkeypatch)
    register("bare-game", bare_factory, package="mine")
    assert make_env("bare-game", "train", protocol="paper", home_seed=4).keywords == {}
    with pytest.raises(GameError, match="--scene applies to the household tasks"):
        make_env("bare-game", scene="scene.json")
    with pytest.raises(GameError, match="takes no max_steps"):
        make_env("bare-game", max_steps=5)


def test_a_name_two_packages_claim_is_an_error_naming_both(fresh_registry):
    register("my-game", bare_factory, package="first-pkg")
    register("my-game", full_factory, package="first-pkg")  # the same package: replaced
    assert registered_tasks()["my-game"].factory is full_factory
    with pytest.raises(RegistryError, match="by first-pkg and by second-pkg"):
        register("my-game", bare_factory, package="second-pkg")
    with pytest.raises(RegistryError, match="by vias and by second-pkg"):
        register("setup-table", bare_factory, package="second-pkg")


@pytest.mark.parametrize("name", ["", "two words", "tw-\n"])
def test_a_malformed_registration_is_refused(fresh_registry, name):
    with pytest.raises(RegistryError):
        register(name, bare_factory)


def test_an_unknown_task_lists_the_registered_names_and_forms(fresh_registry):
    register("my-game", bare_factory, forms=("my-game",), package="mine")
    with pytest.raises(UnknownTaskError) as raised:
        check_task("make-coffee")
    message = str(raised.value)
    assert isinstance(raised.value, TaskError) and isinstance(raised.value, GameError)
    for form in ("setup-table", "tw-coin:LEVEL", "textworld:PATH.z8", "my-game"):
        assert form in message
    assert "\n" not in message


def test_a_task_with_a_gym_id_is_made_through_gymnasium(fresh_registry, monkeypatch):
    skip_contract_check(monkeypatch)
    gym_id = "vias-test/Bare-v0"
    register("bare-game", full_factory, gym_id=gym_id, package="mine")
    try:
        spec = gym.envs.registration.registry[gym_id]
        assert spec.kwargs == {"task": "bare-game"}
        creator = gym.envs.registration.load_env_creator(spec.entry_point)
        built = creator(**spec.kwargs, split="test", max_steps=3)
        assert (built.task, built.split, built.keywords["max_steps"]) == ("bare-game", "test", 3)
    finally:
        gym.envs.registration.registry.pop(gym_id, None)
    with pytest.raises(RegistryError, match="prefix"):
        register("bare-", bare_factory, gym_id="vias-test/Prefix-v0", package="mine")


# -- entry points of the group vias.envs ---------------------------------------------------
def install_plugin(root, package, module, source, entry_points):
    """A distribution ``package`` with ``module``.py and its vias.envs entry points, found
    on sys.path the way an installed one is."""
    (root / f"{module}.py").write_text(textwrap.dedent(source))
    info = root / f"{package.replace('-', '_')}-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {package}\nVersion: 1.0\n")
    lines = "\n".join(f"{name} = {value}" for name, value in entry_points.items())
    (info / "entry_points.txt").write_text(f"[vias.envs]\n{lines}\n")


PLUGIN = """
from vias.games import register

def factory(task, split):
    return (task, split)

def register_{name}():
    register("{name}", factory, title="{name} title")
"""


def test_entry_points_register_through_a_callable_or_a_module_import(fresh_registry,
                                                                     tmp_path, monkeypatch):
    install_plugin(tmp_path, "called-pkg", "called_mod", PLUGIN.format(name="called"),
                   {"called": "called_mod:register_called"})
    install_plugin(tmp_path, "imported-pkg", "imported_mod",
                   PLUGIN.format(name="imported") + "\nregister_imported()\n",
                   {"imported": "imported_mod"})
    monkeypatch.syspath_prepend(str(tmp_path))
    entries = registered_tasks()
    assert entries["called"].package == "called-pkg"
    assert entries["imported"].package == "imported-pkg"
    assert task_title("imported") == "imported title"
    assert plugin_failures() == []


def test_an_entry_point_that_fails_to_import_is_reported_with_its_package(fresh_registry,
                                                                         tmp_path, monkeypatch):
    install_plugin(tmp_path, "broken-pkg", "broken_mod", "import no_such_module_here\n",
                   {"broken": "broken_mod:register"})
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.warns(RuntimeWarning, match="broken-pkg"):
        registered_tasks()
    (failure,) = plugin_failures()
    assert "broken-pkg" in failure and "ModuleNotFoundError" in failure
    assert make_env("setup-table") is not None  # the other environments still work
    with pytest.raises(UnknownTaskError, match="broken-pkg"):
        check_task("broken")


def test_two_packages_whose_entry_points_claim_one_name_fail_naming_both(fresh_registry,
                                                                        tmp_path, monkeypatch):
    for package in ("alpha-pkg", "beta-pkg"):
        module = package.replace("-", "_")
        install_plugin(tmp_path, package, module, PLUGIN.format(name="clash"),
                       {"clash": f"{module}:register_clash"})
    monkeypatch.syspath_prepend(str(tmp_path))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(RegistryError, match="by alpha-pkg and by beta-pkg"):
            registered_tasks()
