"""Task names and the environment each makes: one registry that every environment joins.

An environment registers a factory under an exact task name (``setup-table``) or under a
prefix (a name that ends in ``-`` or ``:``, such as ``tw-`` or ``textworld:``: every task
that starts with it is that environment's to parse). The built-in environments register
here through ``vias.games.builtin``; other packages through the entry-point group
``vias.envs`` (each entry point names a callable that registers, or a module whose import
registers), loaded once, the first time a task name is looked up. ``make_env``,
``check_task``, ``task_title`` and ``is_game_task`` look the task up and dispatch to its
entry; nothing here knows an environment by name.

A factory is called as ``factory(task, split, max_steps=..., protocol=..., home_seed=...,
scene=...)``; it may accept only ``(task, split)`` and any subset of the keywords (or
``**kwargs``): ``protocol`` and ``home_seed`` are left out when it does not take them (they
are the household simulator's), while a ``max_steps`` or a ``scene`` it cannot take is an
error, since the run would not be what was asked.
"""

from __future__ import annotations

import inspect
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import EntryPoint, entry_points
from types import ModuleType

from vias.games.contract import GameError, TextEnv
from vias.home.tasks import HELDOUT, TaskError

ENTRY_POINT_GROUP = "vias.envs"
BUILTIN_PACKAGE = "vias"
PREFIX_ENDINGS = ("-", ":")
FACTORY_KEYWORDS = ("max_steps", "protocol", "home_seed", "scene")

# The built-in forms (help texts are written at import time, before any plug-in loads);
# ``task_forms()`` lists every registered one.
GAME_TASK_FORMS = ("tw-coin:LEVEL", "tw-treasure:LEVEL", "tw-cooking:LEVEL",
                   "textworld:PATH.z8")


class RegistryError(ValueError):
    """A registration that cannot stand: a name two packages claim, a malformed entry."""


class UnknownTaskError(TaskError, GameError):
    """A task name no registered environment makes (both a TaskError and a GameError, the
    errors a household and a game task name raised before the registry)."""


@dataclass(frozen=True)
class EnvEntry:
    """One registration: what makes the environments of a task name or a prefix."""

    name: str  # an exact task name, or a prefix ending in "-" or ":"
    factory: Callable[..., TextEnv]
    package: str  # who registered it (a distribution name; "vias" for the built-ins)
    title: str | Callable[[str], str] | None = None
    forms: tuple[str, ...] = ()
    check: Callable[[str], object] | None = None
    builtin: bool = False
    gym_id: str | None = None
    household: bool = False  # the household simulator's (scenes, protocols, its planner)

    @property
    def is_prefix(self) -> bool:
        return self.name.endswith(PREFIX_ENDINGS)

    def title_of(self, task: str) -> str:
        if callable(self.title):
            return self.title(task)
        return self.title or task


@dataclass
class _Registry:
    entries: dict[str, EnvEntry] = field(default_factory=dict)
    loaded: bool = False
    loading_package: str | None = None  # the distribution whose entry point is loading
    failures: list[str] = field(default_factory=list)  # plug-ins that failed to load


_REGISTRY = _Registry()
_CHECKED: set[str] = set()


def normalize(task: str) -> str:
    return task.strip().lower()


def register(name: str, factory: Callable[..., TextEnv], *,
             title: str | Callable[[str], str] | None = None,
             forms: tuple[str, ...] | list[str] = (),
             check: Callable[[str], object] | None = None,
             gym_id: str | None = None, package: str | None = None,
             household: bool = False) -> EnvEntry:
    """Make ``factory`` the environment of the task ``name`` (or of every task that starts
    with it, when ``name`` ends in ``-`` or ``:``).

    ``title``: a human title, or a function of the task name that gives one. ``forms``: the
    task names it accepts, as a user would write them (``mygame:LEVEL``), for help texts and
    errors. ``check(task)``: a cheap validation of a task name that raises a ValueError
    (best a ``GameError``) naming the problem, without building the environment.
    ``gym_id``: also register the task with Gymnasium under this id (exact names only).
    ``package``: who registers (default: the distribution whose entry point is loading, else
    the factory's top-level module; "vias" marks the built-ins, which skip the contract
    check of ``make_env``). ``household``: the household simulator's tasks set it (they
    take scenes and protocols, and ``vias plan`` runs its planner). Registering a name
    again from the same package replaces the entry; from another package it is a
    ``RegistryError`` naming both.
    """
    key = normalize(name)
    if not key or name != name.strip() or any(c.isspace() for c in key):
        raise RegistryError(f"cannot register {name!r}: a task name or prefix is one word")
    if not callable(factory):
        raise RegistryError(f"cannot register {name!r}: its factory {factory!r} is not callable")
    if check is not None and not callable(check):
        raise RegistryError(f"cannot register {name!r}: check must be callable")
    owner = package or _REGISTRY.loading_package or _top_module(factory)
    default_form = f"{key}..." if key.endswith(PREFIX_ENDINGS) else key
    entry = EnvEntry(name=key, factory=factory, package=owner, title=title,
                     forms=tuple(forms) or (default_form,), check=check,
                     builtin=owner == BUILTIN_PACKAGE, gym_id=gym_id, household=household)
    if gym_id is not None and entry.is_prefix:
        raise RegistryError(f"cannot register {name!r} with Gymnasium: a prefix names many "
                            "tasks; register each task's exact name with its gym_id")
    previous = _REGISTRY.entries.get(key)
    if previous is not None and previous.package != owner:
        raise RegistryError(f"the task {'prefix' if entry.is_prefix else 'name'} {key!r} is "
                            f"registered twice: by {previous.package} and by {owner}; "
                            "uninstall one of them or register another name")
    _REGISTRY.entries[key] = entry
    if gym_id is not None:
        _register_with_gymnasium(gym_id, key)
    return entry


def unregister(name: str) -> None:
    """Remove a registration (tests, and a plug-in that replaces its own names)."""
    _REGISTRY.entries.pop(normalize(name), None)
    _CHECKED.discard(normalize(name))


def registered_tasks() -> dict[str, EnvEntry]:
    """Every registration, by task name or prefix (the entry points loaded first)."""
    _load()
    return dict(_REGISTRY.entries)


def plugin_failures() -> list[str]:
    """One line per entry point of the ``vias.envs`` group that failed to load."""
    _load()
    return list(_REGISTRY.failures)


def task_forms() -> tuple[str, ...]:
    """The task names every registered environment accepts, as a user writes them."""
    return tuple(form for entry in registered_tasks().values() for form in entry.forms)


def find_entry(task: str) -> EnvEntry | None:
    """The entry that makes ``task``: its exact name, else its longest registered prefix."""
    if not isinstance(task, str):
        return None
    entries = registered_tasks()
    key = normalize(task)
    if key in entries and not entries[key].is_prefix:
        return entries[key]
    prefixes = [e for e in entries.values() if e.is_prefix and key.startswith(e.name)]
    return max(prefixes, key=lambda e: len(e.name), default=None)


def entry_of(task: str) -> EnvEntry:
    """``find_entry``, or an ``UnknownTaskError`` listing the registered names and forms."""
    entry = find_entry(task)
    if entry is None:
        failed = _REGISTRY.failures
        note = f" ({'; '.join(failed)})" if failed else ""
        raise UnknownTaskError(f"unknown task {task!r}: use one of {', '.join(task_forms())}"
                               f"{note}")
    return entry


def is_registered_task(task: str) -> bool:
    return find_entry(task) is not None


def is_game_task(task: str) -> bool:
    """Whether ``task`` names a registered environment other than the household
    simulator's tasks (a text game: no scenes, no protocols, no planner)."""
    entry = find_entry(task)
    return entry is not None and not entry.household


def check_task(task: str) -> str:
    """``task`` if a registered environment makes it and its ``check`` passes, else an
    error (a ValueError: ``UnknownTaskError``, or what the check raised) that says the valid
    forms. Nothing is built: a game task is parsed, a game file a user brings is checked."""
    entry = entry_of(task)
    if entry.check is not None:
        entry.check(task)
    return task


def task_title(task: str) -> str:
    """A human title of a task: "Setup Table", "TextWorld coin collector, level 5"."""
    entry = find_entry(task)
    return task if entry is None else entry.title_of(task)


def make_env(task: str, split: str = "train", *, max_steps: int | None = None,
             scene=None, protocol: str = HELDOUT, home_seed: int = 0) -> TextEnv:
    """The environment of ``task`` on ``split``, from its registered factory. The first
    build of a plug-in environment's task in a process is checked against the contract
    (``vias.games.checker.check_env``, a few steps on an instance of its own)."""
    entry = entry_of(task)
    if entry.check is not None:
        entry.check(task)
    keywords = factory_keywords(entry, task, max_steps=max_steps, scene=scene,
                                protocol=protocol, home_seed=home_seed)
    if not entry.builtin and normalize(task) not in _CHECKED:
        from vias.games.checker import CHECK_STEPS, check_env

        check_env(_build(entry, task, split, keywords), steps=CHECK_STEPS, close=True)
        _CHECKED.add(normalize(task))
    return _build(entry, task, split, keywords)


def factory_keywords(entry: EnvEntry, task: str, **given) -> dict:
    """The keywords ``entry``'s factory takes of ``given`` (see the module's docstring)."""
    accepted = _accepted_keywords(entry.factory)
    keywords = {}
    for name, value in given.items():
        if name in accepted:
            keywords[name] = value
        elif name == "scene" and value is not None:
            raise GameError(f"--scene applies to the household tasks, not to {task!r} (the "
                            f"environment of {entry.package} takes no scene)")
        elif name == "max_steps" and value is not None:
            raise GameError(f"the environment of {task!r} ({entry.package}) takes no "
                            "max_steps, which this run sets: add a max_steps keyword to its "
                            "factory")
    return keywords


def gym_env(task: str, split: str = "train", **keywords) -> TextEnv:
    """Gymnasium's entry point of a task registered with a ``gym_id``."""
    return make_env(task, split, **keywords)


def _build(entry: EnvEntry, task: str, split: str, keywords: dict) -> TextEnv:
    return entry.factory(task, split, **keywords)


def _accepted_keywords(factory: Callable) -> set[str]:
    try:
        parameters = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):  # a builtin without a signature: give it everything
        return set(FACTORY_KEYWORDS)
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters):
        return set(FACTORY_KEYWORDS)
    return {p.name for p in parameters if p.kind is not inspect.Parameter.POSITIONAL_ONLY}


def _top_module(factory: Callable) -> str:
    module = getattr(factory, "__module__", None) or "unknown"
    return module.split(".")[0]


def _register_with_gymnasium(gym_id: str, task: str) -> None:
    try:
        from gymnasium.envs.registration import register as gym_register
        from gymnasium.envs.registration import registry as gym_registry
    except ImportError:  # gymnasium missing: the registry still works without it
        return
    if gym_id not in gym_registry:
        gym_register(id=gym_id, entry_point="vias.games.registry:gym_env",
                     kwargs={"task": task})


def _load() -> None:
    """The built-ins, then every entry point of the ``vias.envs`` group, once."""
    if _REGISTRY.loaded:
        return
    _REGISTRY.loaded = True
    from vias.games.builtin import register_builtins

    register_builtins()  # also from a source checkout, whose entry points are not installed
    try:
        for point in _entry_points():
            _load_entry_point(point)
    except RegistryError:
        _REGISTRY.loaded = False  # the next look-up reports it again
        raise


def _entry_points() -> list[EntryPoint]:
    return sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda p: (_package_of(p), p.name))


def _package_of(point: EntryPoint) -> str:
    dist = getattr(point, "dist", None)
    return dist.name if dist is not None else point.module.split(".")[0]


def _load_entry_point(point: EntryPoint) -> None:
    package = _package_of(point)
    _REGISTRY.loading_package = package
    try:
        loaded = point.load()
        if callable(loaded) and not isinstance(loaded, ModuleType):
            loaded()
    except RegistryError:
        raise
    except Exception as error:
        line = (f"the {ENTRY_POINT_GROUP} entry point {point.name!r} of package {package} "
                f"({point.value}) failed to load: {type(error).__name__}: {error}")
        _REGISTRY.failures.append(line)
        warnings.warn(f"vias: {line}; reinstall or uninstall {package}", RuntimeWarning,
                      stacklevel=3)
    finally:
        _REGISTRY.loading_package = None
